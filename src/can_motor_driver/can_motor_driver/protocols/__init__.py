"""Motor CAN protocols, one pure module each (like python-can's ``can/interfaces``).

* ``mit`` — the MIT mini-cheetah protocol (T-Motor AK, CubeMars MIT mode, Damiao MIT mode);
* ``odrive`` — ODrive CANSimple.

The driver-side link of each (what to send, which replies are its own) and the registry of protocol
names are in ``can_motor_driver.motors``.
"""
