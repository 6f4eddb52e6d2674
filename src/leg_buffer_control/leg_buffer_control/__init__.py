"""Landing buffer control of the two-joint leg.

Pure core (no rclpy): ``kinematics`` (Eq. 1-5: the shared ``leg_common.leg_model``), ``profiles``
(hip velocity plans, Eq. 11-12), ``joint_mapping`` (hip plan -> joint rates, the corrected Eq. 13),
``contact`` (touchdown and free-fall detection), ``strategies``, ``parameters``, ``controller`` (the
phase machine).
Node: ``buffer_controller_node``.
"""
