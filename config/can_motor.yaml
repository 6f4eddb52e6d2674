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
      # The motors: RobStride RS04 (MIT mode) on both joints, CAN ids 1 and 2, replies on master id 0.
      # What they are - MIT frame ranges, peak torque, the velocity-mode kd/kp - is config/actuator.yaml
      # (the one actuator definition, also the sim's); here only the wiring and the driver's limits.
      protocol: [mit, mit]                 # mit (RobStride, T-Motor AK, CubeMars, Damiao) or odrive (CANSimple)
      motor_id: [1, 2]                     # MIT CAN id / ODrive node id (0..63)
      master_id: [0, 0]                    # MIT: arbitration id of the replies
      reply_format: [tmotor, tmotor]       # cheetah (6 bytes), tmotor (+temperature, error), damiao
      direction: [1, 1]                    # +1 / -1: motor positive = joint positive (Eq. 1 angles)
      gear_ratio: [1.0, 1.0]               # motor turns per joint turn after the actuator's own 9:1
      zero_offset: [0.0, 0.0]              # [rad] motor position at joint zero (motor side)
      velocity_limit: [20.0, 20.0]         # [rad/s] joint side; the smaller of this and joints.velocity_limit
      #                                      (torque: the smaller of actuator.peak_torque and joints.effort_limit)
    safety:
      firmware_timeout: 0.1    # [s] the CAN timeout set on the motors: a longer reply gap = out of motor mode
      braking_zone: 0.1        # [rad] soft stop: motion towards a position limit ramps to 0 over this
      fault_policy: hold_others  # a motor faulted / out of motor mode: hold_others (damp all) or disable_all
      enable_timeout: 0.2      # [s] ~/enable waits this long for replies inside the limits, no fault
      shutdown_damping: 0.3    # [s] SIGINT/SIGTERM: zero-velocity damping this long, then exit motor mode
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
      inertia: [0.1, 0.1]          # [kg m^2] motor side: the leg's lightest joint, the shank about the knee
                                   #   (0.09) + the RS04's reflected rotor (0.0097); the torque envelope
                                   #   is the actuator's (config/actuator.yaml)
      damping: [1.0, 1.0]          # [N m s/rad] gear + load friction: a released joint coasts to rest in ~0.3 s
      start_position: [0.0, 1.0]   # [rad] joint side, inside joints.position_min/max (~/enable checks it)
      firmware_timeout: 0.1        # [s] the firmware's CAN timeout (0 = off)
      step: 0.0002                 # [s] model integration step
      odrive_feedback_period: 0.001  # [s] ODrive encoder_msg_rate / torques_msg_rate
      heartbeat_period: 0.1        # [s]
      temperature: 35.0            # [degC]
