"""CAN motor driver for the leg: pure codecs, joint conversion and driver core, a thin rclpy node, an emulator.

Pure modules (no rclpy): ``frames``, ``protocols.mit``, ``protocols.odrive``, ``motors``, ``joint_map``,
``parameters``, ``driver_core``, ``motor_model``, ``emulator_core``, ``bus``.
Nodes / scripts: ``driver_node`` (can_motor_driver), ``emulator`` (can_motor_emulator, no rclpy).
"""
