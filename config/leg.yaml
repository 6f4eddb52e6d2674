# The leg: geometry and masses of the paper's single-leg bench (Tables 1-2), joint names and limits.
# Shared by every node (/** wildcard) and by the pure cores (rig, in-process trials).
/**:
  ros__parameters:
    leg:
      thigh_length: 0.3        # l1, Table 1 [m]
      shank_length: 0.3        # l2, Table 1 [m]
      hip_mass: 8.0            # Table 2 [kg] (the block on the vertical rail)
      thigh_mass: 8.0          # Table 2 [kg]
      shank_mass: 3.0          # Table 2 [kg] (includes foot and load cell)
      gravity: 9.81            # [m/s^2] for the rig and the weight W = m g (calibration uses its own g)
    joints:
      names: [hip_joint, knee_joint]      # order of every joint list on every topic
      # Touchdown pose (Eq. 1 angles): q1 = -30 deg, q2 = 60 deg puts the foot right under the hip
      # (x1 = 0) with the hip 0.52 m above the foot.
      touchdown_position: [-0.5235987755982988, 1.0471975511965976]   # [rad]
      position_min: [-1.5707963267948966, 0.05]    # [rad]; knee > 0 keeps away from the straight-leg singularity
      position_max: [1.5707963267948966, 2.6]      # [rad]
      velocity_limit: [20.0, 20.0]                 # [rad/s]
      effort_limit: [150.0, 150.0]                 # [N m]
