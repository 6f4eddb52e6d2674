# leg_view: the live view (Foxglove WebSocket server) and the robot model / TF publisher.
leg_foxglove:
  ros__parameters:
    host: 127.0.0.1            # loopback only; 0.0.0.0 exposes the leg's data to the network
    port: 8765                 # Foxglove's default (ws://localhost:8765); 0 = any free port
    # The interface contract's topics, forwarded as received (CDR); /tf, /tf_static and
    # /robot_description are made by the node from /joint_states and the URDF generator.
    # '*': the interface table's recorded topics (leg_common.interfaces) and the trial metadata;
    # or entries '/topic pkg/msg/Type'.
    topics: ['*']
    tf_period: 0.005           # [s] of message time between two /tf messages (the joints come at 1 kHz)
    rig_params_file: ''        # params file of the rig (as given to leg_sim_bridge), for the URDF
leg_state_publisher:
  ros__parameters:
    tf_period: 0.005           # [s]
    rig_params_file: ''
