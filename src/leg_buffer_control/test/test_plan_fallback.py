"""A plan that cannot be made falls back to the paper's cubic (Eq. 12), never to a rigid hold; a load-cell
glitch in the fall is rejected by the IMU cross-check at controller level."""
import os
import sys

import numpy as np
import pytest

from leg_buffer_control.controller import Phase

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: reuse the helpers next door
from test_controller import DT, G, drop, make  # noqa: E402

IMPOSSIBLE = {'strategy': 'min_peak_force', 'min_peak_force.start_time_constant': 0.2}


def test_an_impossible_plan_buffers_with_the_cubic():
    c = make(**IMPOSSIBLE)
    commands, _ = drop(c, after=50)
    touchdown = 50 + 143
    assert c.fallbacks == 1 and 'no plan stops' in c.fallback_reason
    assert commands[touchdown].phase == Phase.BUFFERING
    # The cubic's first command: S(0) = v_r, the knee flexing at the full touchdown rate.
    assert commands[touchdown].planned_hip_velocity == pytest.approx(-c.touchdown_speed, rel=1e-2)
    assert commands[touchdown].values[1] > 5.0
    assert c.status()['plan_fallbacks'] == 1


def test_with_plan_fallback_fault_the_old_fault_and_hold_remain():
    c = make(plan_fallback='fault', **IMPOSSIBLE)
    commands, _ = drop(c, after=50)
    assert c.phase == Phase.FAULT and 'cannot plan from the touchdown pose' in c.fault_reason
    assert all(np.all(cmd.values == 0.0) for cmd in commands)


def test_a_load_cell_glitch_in_the_fall_is_rejected_by_the_imu_cross_check():
    for confirmation, expect_early in (('none', True), ('imu', False)):
        c = make(strategy='velocity_planning', **{'contact.confirmation': confirmation})
        leg_q = c.leg.touchdown_position.copy()
        phases = []
        for i in range(260):
            t = i * DT
            falling = 50 <= i < 193
            decel = 0.0 if falling else G if i < 50 else G + 15.0
            c.on_imu(t, np.array([0.0, 0.0, decel]))
            c.on_joint_state(t, leg_q, np.zeros(2), np.zeros(2))
            force = 0.0 if i < 193 else 300.0
            if 120 <= i < 123:
                force = 200.0          # a 3-sample glitch 70 ms before the contact
            phases.append(c.on_force(t, force).phase)
        first = phases.index(Phase.BUFFERING)
        if expect_early:
            assert first == 120
        else:
            assert first == 193 and c.touchdown_time == pytest.approx(193 * DT)
            assert c.status()['rejected_touchdowns'] == 1
