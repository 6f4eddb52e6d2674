"""~/enable is the gate: while the CAN motor driver is disabled, commands from any publisher move
nothing (docs/reliability.md, "Who may command the leg"). Driver and emulator as processes on a real
python-can bus (udp_multicast, loopback-only namespace), the test publishing commands as a stranger
on the domain would."""
from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: reuse the helpers next door
from test_can_motor_driver import (RANGES, bus_port, mit, mit_frames, probe, start_pair,  # noqa: E402,F401
                                   tap, values_of, wait_until)


def _velocities(frames, motor_id):
    return [mit.decode_command(bytes(f.data), RANGES).velocity for f in mit_frames(frames, motor_id)
            if mit.special_frame(bytes(f.data)) is None]


def test_commands_while_disabled_move_nothing(start_node, probe, tap, bus_port):  # noqa: F811
    emulator, driver = start_pair(start_node, bus_port)
    assert wait_until(lambda: len(probe.joint_states) > 5, 20.0, spin=probe.spin), driver.output()
    start = [tuple(s.position) for s in probe.joint_states[-1:]][0]
    sent = probe.stream([3.0, -3.0], 1.0)
    assert sent > 20
    wait_until(lambda: False, 0.3, spin=probe.spin)          # whatever the commands caused has arrived
    for motor_id in (1, 2):
        assert all(abs(v) < 0.03 for v in _velocities(tap.snapshot(), motor_id)), motor_id
    assert not [f for f in tap.snapshot() if bytes(f.data) == mit.ENTER_MOTOR_MODE]
    last = probe.joint_states[-1]
    assert max(abs(v) for v in last.velocity) < 0.03
    assert max(abs(a - b) for a, b in zip(last.position, start)) < 0.01
    assert wait_until(lambda: any(int(values_of(s).get('ignored_disabled', 0)) > 10
                                  for s in probe.statuses('')), 10.0, spin=probe.spin)

    # Control: the same stream after ~/enable does move the joints (so the checks above can fail).
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([3.0, -3.0], 0.5)
    assert any(abs(v - 3.0) < 0.05 for v in _velocities(tap.snapshot(), 1))
    assert driver.poll() is None and emulator.poll() is None
