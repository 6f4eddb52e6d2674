"""PyBullet drop rig of the paper's single-leg bench and the ROS 2 node around it.

Pure modules (no rclpy): ``parameters``, ``sim_config``, ``urdf``, ``rig``, ``load_cell``, ``lockstep``,
``render``. The node: ``bridge_node``.
"""
