import math

import numpy as np
import pytest

from leg_buffer_control.joint_mapping import FootPinnedMapping
from leg_buffer_control.profiles import CubicProfile, SigmoidProfile
from leg_common.leg_model import LegModel

KIN = LegModel(0.3, 0.3, 8.0, 8.0, 3.0)
TOUCHDOWN = np.array([-math.pi / 6, math.pi / 3])


@pytest.mark.parametrize('profile', [CubicProfile(-1.4), SigmoidProfile(-1.4, 0.3, 8.0),
                                     CubicProfile(-0.9, 0.25, 1.0)])
@pytest.mark.parametrize('start', [TOUCHDOWN, np.array([-0.35, 0.9])])
def test_integrated_joint_rates_follow_the_hip_plan_with_the_foot_pinned(profile, start):
    mapping = FootPinnedMapping(KIN, start)
    foot = KIN.forward(start)
    dt = 1e-4
    q = start.copy()
    t = 0.0
    # RK4 on q̇ = J(q)⁻¹ [0, S(t)], using the measured (integrated) pose: closed-loop kinematics.
    while t < profile.duration - 1e-12:
        f = lambda tt, qq: mapping.joint_rates(qq, profile.velocity(tt))
        k1 = f(t, q)
        k2 = f(t + dt / 2, q + dt / 2 * k1)
        k3 = f(t + dt / 2, q + dt / 2 * k2)
        k4 = f(t + dt, q + dt * k3)
        q = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        x = KIN.forward(q)
        assert x[0] == pytest.approx(foot[0], abs=1e-9)                 # no horizontal slip
        assert x[1] - foot[1] == pytest.approx(profile.displacement(t), abs=1e-8)
    # And the planned pose (Eq. 2) agrees with the integration.
    np.testing.assert_allclose(mapping.pose(profile.displacement(profile.duration)), q, atol=1e-7)


def test_eq13_as_printed_is_not_a_velocity_mapping():
    # Eq. 13 (q̇ = Jᵀ S) applied to ẋ = [0, S]: the foot would not stay pinned, nor the hip follow S.
    mapping = FootPinnedMapping(KIN, TOUCHDOWN)
    S = -1.4
    printed = KIN.jacobian_transpose(TOUCHDOWN) @ np.array([0.0, S])
    realised = KIN.jacobian(TOUCHDOWN) @ printed
    assert abs(realised[1] - S) > 1.0 or abs(realised[0]) > 0.1
    corrected = mapping.joint_rates(TOUCHDOWN, S)
    np.testing.assert_allclose(KIN.jacobian(TOUCHDOWN) @ corrected, [0.0, S], atol=1e-12)
    # Falling: the knee folds (q2 grows) and the hip swings back (q1 falls) at half the rate.
    assert corrected[1] > 0 and corrected[0] == pytest.approx(-corrected[1] / 2)
