"""Shared pieces of the leg buffer node set.

Pure modules (no rclpy): ``params_file``, ``param_spec``, ``health``, ``leg_config``, ``leg_model``
(the leg's kinematics, statics, centre of mass and link frames).
ROS modules (thin wrappers for nodes): ``ros_params``, ``qos``, ``diagnostics``, ``node_main``.
Test/benchmark support: ``testing``.
"""
