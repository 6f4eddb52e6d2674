# CAN motor driver (can_motor_driver) and its motor emulator (can_motor_emulator): bus, one motor per joint.
# Per-motor values are arrays in joints.names order (config/leg.yaml): [hip_joint, knee_joint].
# Bring-up on the robot: docs/can_motor_driver.md.
can_motor_driver:
  ros__parameters:
    bus:
      interface: socketcan     # python-can interface; tests/bench here: udp_multicast inside a netns
      channel: can0            # udp_multicast: an IPv4 group like 239.74.163.2
      bitrate: 1000000         # [bit/s] set on the link (ip link set can0 type can bitrate 1000000)
      port: 43113              # udp_multicast only: UDP port of the group
      reopen_period: 0.02      # [s] first wait before reopening a failed bus: below safety.firmware_timeout
      reopen_max_period: 1.0   # [s] the wait doubles after every failed reopen, up to this
      max_send_errors: 3       # consecutive send failures -> reopen
      error_window: 5.0        # [s] bus / reply errors warn while one happened within this window
    motors:
      # T-Motor AK80-9 (MIT mode) on both joints, CAN ids 1 and 2, replies on master id 0.
      protocol: [mit, mit]                 # mit (T-Motor AK, CubeMars, Damiao) or odrive (CANSimple)
      motor_id: [1, 2]                     # MIT CAN id / ODrive node id (0..63)
      master_id: [0, 0]                    # MIT: arbitration id of the replies
      reply_format: [tmotor, tmotor]       # cheetah (6 bytes), tmotor (+temperature, error), damiao
      p_max: [12.5, 12.5]                  # [rad]     MIT ranges of the model (AK80-9)
      v_max: [50.0, 50.0]                  # [rad/s]
      t_max: [18.0, 18.0]                  # [N m]
      kp_max: [500.0, 500.0]               # [N m/rad]
      kd_max: [5.0, 5.0]                   # [N m s/rad]
      velocity_kd: [2.0, 2.0]              # [N m s/rad] MIT velocity command: kp = 0, kd = this, v_des
      hold_kd: [1.0, 1.0]                  # [N m s/rad] damping of the zero-velocity hold
      direction: [1, 1]                    # +1 / -1: motor positive = joint positive (Eq. 1 angles)
      gear_ratio: [1.0, 1.0]               # motor turns per joint turn after the AK's own 9:1
      zero_offset: [0.0, 0.0]              # [rad] motor position at joint zero (motor side)
      velocity_limit: [20.0, 20.0]         # [rad/s] joint side; the smaller of this and joints.velocity_limit
      effort_limit: [18.0, 18.0]           # [N m]   joint side; the smaller of this and joints.effort_limit
    safety:
      firmware_timeout: 0.1    # [s] the CAN timeout set on the motors: a longer reply gap = out of motor mode
      braking_zone: 0.1        # [rad] soft stop: motion towards a position limit ramps to 0 over this
      fault_policy: hold_others  # a motor faulted / out of motor mode: hold_others (damp all) or disable_all
      enable_timeout: 0.2      # [s] ~/enable waits this long for replies inside the limits, no fault
      shutdown_damping: 0.3    # [s] SIGINT/SIGTERM: zero-velocity damping this long, then exit motor mode
    velocity_topic: /leg_velocity_controller/commands
    effort_topic: /leg_effort_controller/commands
    joint_state_topic: /joint_states
    sensor_data_qos: false
    command_timeout: 0.05      # [s] no command for longer -> zero-velocity damping hold + diagnostics WARN
    watchdog_period: 0.005     # [s]
    keepalive_period: 0.01     # [s] hold/poll frames while idle (MIT motors reply only to frames)
    reply_timeout: 0.1         # [s] no reply for longer -> ERROR, the joint is left out of /joint_states
    joint_state_period: 0.01   # [s] latest states published at least this often
    enable_on_start: false     # safety: motors enter motor mode only on ~/enable
    realtime_priority: 0       # SCHED_FIFO priority of the driver threads (robot: e.g. 80; 0 = off)
    diagnostics_period: 1.0    # [s]
can_motor_emulator:
  ros__parameters:
    emulator:
      inertia: [0.002, 0.002]      # [kg m^2] motor side
      damping: [0.01, 0.01]        # [N m s/rad]
      torque_limit: [18.0, 18.0]   # [N m]
      start_position: [0.0, 1.0]   # [rad] joint side, inside joints.position_min/max (~/enable checks it)
      firmware_timeout: 0.1        # [s] the firmware's CAN timeout (0 = off)
      step: 0.0002                 # [s] model integration step
      odrive_feedback_period: 0.001  # [s] ODrive encoder_msg_rate / torques_msg_rate
      heartbeat_period: 0.1        # [s]
      temperature: 35.0            # [degC]
