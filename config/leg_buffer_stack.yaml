# leg_buffer_stack: force_sensor_driver + buffer_controller (+ can_motor_driver, or + leg_sim_bridge) in one
# process.
# The composed nodes read their own sections (force_sensor.yaml, buffer_controller.yaml, can_motor.yaml, sim.yaml);
# this file only holds the process's real-time options (docs/architecture.md, "Real time").
leg_buffer_stack:
  ros__parameters:
    motor_driver: false          # true on the robot: commands straight to the CAN driver core in-process
    sim_bridge: false            # true: leg_sim_bridge (lockstep) in this process too, its own section's parameters
    trial_recorder: false        # true (with sim_bridge): trial_recorder in this process too (drop_trial)
    realtime_priority: 0         # SCHED_FIFO priority of every thread (0 = off; needs CAP_SYS_NICE)
    lock_memory: false           # mlockall after start-up (needs CAP_IPC_LOCK / RLIMIT_MEMLOCK)
    cpu: -1                      # pin every thread to one CPU (-1 = no pinning)
    gc_freeze: true              # gc.freeze() after start-up
    gc_hold_while_buffering: true  # no garbage collection while FALLING / BUFFERING
    diagnostics_period: 1.0      # [s]
