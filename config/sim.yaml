# PyBullet drop rig (leg_sim_bridge): physics, contact model, motors, sensor noise, hand-shake.
# The leg itself (lengths, masses, joint limits) is config/leg.yaml; the load-cell calibration and
# ADC range are config/force_sensor.yaml (shared, so driver and sim agree). docs/leg_sim_bridge.md
# explains every value and how the peak contact force depends on the contact ones.
leg_sim_bridge:
  ros__parameters:
    physics:
      time_step: 0.001          # [s] 1 kHz: one sensor sample and one command per step
      substeps: 1               # solver substeps per step (commands held); >1 for stiffer contact
      solver_iterations: 20     # per substep; 20 -> 100 changes the peak force by < 0.02 %
    drop:
      height: 0.1               # [m] foot above the ground at release (the paper: 100 mm -> 1.40 m/s)
    model:
      hip_block_size: [0.12, 0.12, 0.08]   # [m] box, for the picture (it only moves on the rail)
      thigh_width: 0.05         # [m] square cross-section -> link inertia
      shank_width: 0.03         # [m]
      foot_radius: 0.015        # [m] rubber foot, sphere centred at the shank tip (Eq. 1 foot point)
      joint_damping: 0.0        # [N m s/rad]
    contact:
      # Rubber foot pad (docs/leg_sim_bridge.md). hunt_crossley: F = k d (1 + beta d_dot), computed by
      # the rig, force rising from zero at first contact; kelvin_voigt: PyBullet's k d + c d_dot, whose
      # c v jump at first contact caps what any buffer can do (kept to compare).
      model: hunt_crossley
      stiffness: 100000.0       # [N/m] ~1.9 mm static deflection under the 186.4 N leg; with the leg
                                #   held stiff the contact lasts ~40 ms, well resolved at 1 kHz
      hunt_crossley_damping: 0.7  # [s/m] restitution ~ 1 - 2/3 beta v: ~0.35 at 1.4 m/s, joints held;
                                  #   at rest ~130 N s/m, so the standing leg settles in ~0.3 s
      tangential_stiffness: 100000.0  # [N/m] foot stick spring (hunt_crossley)
      tangential_damping: 300.0 # [N s/m] foot stick damper (hunt_crossley)
      damping: 1000.0           # [N s/m] kelvin_voigt only
      lateral_friction: 0.8
      restitution: 0.0          # kelvin_voigt only
      # A named ground (concrete, wood, rubber_mat, grass_over_soil, forest_soil; figures and sources in
      # docs/leg_sim_bridge.md) replaces stiffness, hunt_crossley_damping and lateral_friction above;
      # '' keeps them. The controller is not told (buffer_controller.yaml has its own assumption).
      terrain: ''
    motors:
      max_torque: [150.0, 150.0]   # [N m] hip, knee: torque the ideal velocity loop may use
    actuator:
      # ideal: PyBullet's velocity motor (perfect tracking up to motors.max_torque);
      # datasheet: the actuator of config/actuator.yaml with its own law (MIT velocity mode
      # tau = kd (v_des - v), clipped by the torque-speed envelope, friction, reflected rotor inertia,
      # its bus delay), applied as joint torques
      model: datasheet
    delay:
      # Command latency in physics steps, on top of the lockstep's one step (and, with the datasheet
      # actuator, its bus_delay). One value: fixed; several: drawn per command with these weights
      # (e.g. a measured histogram), seeded, in order (a command never overtakes an earlier one).
      steps: [0]
      weights: [1.0]
      seed: 1
    sensors:
      seed: 1
      load_cell:
        noise_stddev: 0.003     # [V] ~0.2 N through Eq. 14
      imu:
        accel_noise_stddev: 0.0 # [m/s^2]
        gyro_noise_stddev: 0.0  # [rad/s]
    mode: lockstep              # lockstep | realtime
    lockstep:
      timeout: 0.5              # [s wall] no command for this long -> free-run with a warning
      first_answer_timeout: 0.2 # [s wall] the same before the loop's first answer (its first sample
                                #   can go out before the loop's subscription matched: never answered)
      resync_quiet: 0.02        # [s wall] pause before (re-)entering lockstep (drains stale commands)
      lead_steps: 0             # >0: physics runs that many steps ahead of the command loop
                                # (deterministic still; adds lead_steps x time_step of latency)
    command_timeout: 0.05       # [s sim] no command -> joints hold, diagnostics WARN
    realtime_factor: 1.0        # wall-clock pacing (realtime mode and free-run)
    realtime_priority: 0        # SCHED_FIFO priority of the bridge's threads (0 = normal; HIL: e.g. 50)
    cpu: -1                     # pin the bridge's threads to this CPU (-1 = any; with leg_buffer_stack
                                #   pinned to another, realtime trials were worse than the bridge free)
    gui: false
    sensor_data_qos: false
    imu_frame: hip
    world_frame: world
    diagnostics_period: 1.0     # [s]
    # The bridge's own six streams written into a bag in-process (no DDS hop to a recorder): drop_trial
    # sets the path per trial and joins this part bag into the trial's bag. '' = publish only.
    record:
      bag_path: ''
      checkpoint_period: 1.0    # [s wall] pending chunk handed to the kernel (recoverable after a kill)
