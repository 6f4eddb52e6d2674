# The joint actuators, from their datasheet: read by leg_sim_bridge (the sim applies the motor's own law
# with actuator.model: datasheet, config/sim.yaml) and by can_motor_driver (MIT ranges, velocity gain).
# Arrays in joints.names order (config/leg.yaml): [hip_joint, knee_joint]. All figures output side.
# Sources and the torque-speed line: docs/leg_sim_bridge.md ("The actuator").
/**:
  ros__parameters:
    actuator:
      name: RobStride RS04            # 9:1 planetary quasi-direct-drive joint, 48 V, MIT protocol on CAN
      gear_ratio: [9.0, 9.0]          # the RS04's own planetary stage, no external reduction
      peak_torque: [120.0, 120.0]     # [N m] datasheet peak
      continuous_torque: [40.0, 40.0] # [N m] datasheet rated
      no_load_speed: [20.94, 20.94]   # [rad/s] 200 rpm at 48 V
      corner_speed: [9.95, 9.95]      # [rad/s] 95 rpm: the T-N curve holds 120 N m to here, then falls
                                      #   about linearly to 0 at the no-load speed
      rotor_inertia: [1.2e-4, 1.2e-4] # [kg m^2] motor side: 0.0097 kg m^2 reflected (x 81); NOT on the
                                      #   datasheet - a published robot model's armature, see the docs
      coulomb_friction: [0.5, 0.5]    # [N m] estimate (not on the datasheet): a 9:1 planetary QDD
      viscous_friction: [0.05, 0.05]  # [N m s/rad] estimate
      velocity_kd: [40.0, 40.0]       # [N m s/rad] MIT velocity mode: kd on v_des - v. The sim's
                                      #   1 kHz loop carries <= ~50 stably (the rig refuses more unless
                                      #   physics.substeps is raised); the firmware's own loop takes up to
                                      #   the frame's kd_max (docs/leg_sim_bridge.md)
      velocity_kp: [1000.0, 1000.0]   # [N m/rad] MIT velocity mode: kp on p_ref - p, p_ref = the integrated
                                      #   velocity command (kept within peak_torque / kp = 0.12 rad of p: no
                                      #   wind-up). Not a datasheet figure (the frame takes 0-5000): our
                                      #   choice. Standing, the knee's 25.7 N m leaves 0.026 rad (hip
                                      #   2.7 mm) and no drift; with kd 40 about critically damped on the
                                      #   standing leg; the 1 kHz loop rings from ~2e4 (the rig refuses
                                      #   kd dt + kp dt^2 > J/2). 0 = damping only: a hold sinks at tau / kd
                                      #   (0.1 m/s standing). Measured: docs/leg_sim_bridge.md
      bus_delay: 0.001                # [s] command + reply of two motors at 1 Mbit/s (~0.5 ms) and the
                                      #   firmware's pick-up, rounded up to one 1 kHz step
      mit:                            # MIT frame ranges of the RS04 (its manual's MIT/operation mode)
        p_max: [12.566, 12.566]       # [rad]  +/- 4 pi
        v_max: [15.0, 15.0]           # [rad/s]
        t_max: [120.0, 120.0]         # [N m]
        kp_max: [5000.0, 5000.0]      # [N m/rad]
        kd_max: [100.0, 100.0]        # [N m s/rad]
