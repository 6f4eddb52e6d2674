# leg_view: the live view (Foxglove WebSocket server) and the robot model / TF publisher.
leg_foxglove:
  ros__parameters:
    host: 127.0.0.1            # loopback only; 0.0.0.0 exposes the leg's data to the network
    port: 8765                 # Foxglove's default (ws://localhost:8765); 0 = any free port
    # The interface contract's topics, forwarded as received (CDR); /tf, /tf_static and
    # /robot_description are made by the node from /joint_states and the URDF generator.
    topics:
      - /foot_load_cell/voltage std_msgs/msg/Float64
      - /foot_force geometry_msgs/msg/WrenchStamped
      - /joint_states sensor_msgs/msg/JointState
      - /imu sensor_msgs/msg/Imu
      - /leg_velocity_controller/commands std_msgs/msg/Float64MultiArray
      - /leg_effort_controller/commands std_msgs/msg/Float64MultiArray
      - /buffer_controller/phase std_msgs/msg/String
      - /buffer_controller/plan geometry_msgs/msg/TwistStamped
      - /diagnostics diagnostic_msgs/msg/DiagnosticArray
      - /sim/foot_contact_wrench geometry_msgs/msg/WrenchStamped
      - /sim/hip_odometry nav_msgs/msg/Odometry
      - /trial_recorder/metadata std_msgs/msg/String
    tf_period: 0.005           # [s] of message time between two /tf messages (the joints come at 1 kHz)
    rig_params_file: ''        # params file of the rig (as given to leg_sim_bridge), for the URDF
leg_state_publisher:
  ros__parameters:
    tf_period: 0.005           # [s]
    rig_params_file: ''
