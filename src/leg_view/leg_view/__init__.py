"""Live view of the leg: the robot model, TF and a Foxglove WebSocket server; topic tools.

Pure modules (no rclpy): ``frames`` (the TF tree from joint states), ``ros2_types`` (schemas and CDR
of types without a Python package, e.g. tf2_msgs/msg/TFMessage), ``parameters``, ``rates``. Nodes and
tools: ``foxglove_node`` (leg_foxglove), ``state_publisher_node`` (leg_state_publisher),
``topic_tools`` (leg_echo, leg_hz).
"""
