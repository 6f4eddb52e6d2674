"""Motor CAN protocols, one pure module each (like python-can's ``can/interfaces``).

* ``mit`` — the MIT mini-cheetah protocol (T-Motor AK, CubeMars MIT mode, Damiao MIT mode);
* ``odrive`` — ODrive CANSimple.
"""
PROTOCOLS = ('mit', 'odrive')
