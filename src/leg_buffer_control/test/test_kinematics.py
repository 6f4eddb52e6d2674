import math

import numpy as np
import pytest

from leg_buffer_control.kinematics import LegKinematics, SingularPoseError, UnreachableError

LEG = LegKinematics(0.3, 0.3)
UNEQUAL = LegKinematics(0.35, 0.25)


@pytest.mark.parametrize('kin', [LEG, UNEQUAL])
@pytest.mark.parametrize('knee_positive', [True, False])
def test_forward_of_inverse_is_identity_on_both_branches(kin, knee_positive):
    rng = np.random.default_rng(3)
    for _ in range(200):
        radius = rng.uniform(abs(kin.l1 - kin.l2) + 1e-3, kin.l1 + kin.l2 - 1e-3)
        angle = rng.uniform(-math.pi, math.pi)
        x = np.array([radius * math.sin(angle), radius * math.cos(angle)])
        q = kin.inverse(x, knee_positive=knee_positive)
        assert (q[1] >= 0.0) == knee_positive or abs(q[1]) < 1e-9
        np.testing.assert_allclose(kin.forward(q), x, atol=1e-12)


def test_inverse_matches_eq2_at_the_touchdown_pose():
    # Eq. 1 at q = (-30 deg, 60 deg): foot right under the hip, 0.3 sqrt(3) m down.
    x = LEG.forward([-math.pi / 6, math.pi / 3])
    np.testing.assert_allclose(x, [0.0, 0.6 * math.cos(math.pi / 6)], atol=1e-15)
    np.testing.assert_allclose(LEG.inverse(x), [-math.pi / 6, math.pi / 3], atol=1e-12)
    # The other branch mirrors the knee.
    np.testing.assert_allclose(LEG.inverse(x, knee_positive=False), [math.pi / 6, -math.pi / 3],
                               atol=1e-12)


@pytest.mark.parametrize('x', [(0.0, 0.61), (0.5, 0.5), (0.0, 0.0), (0.01, 0.02)])
def test_unreachable_targets_raise_a_clear_error(x):
    kin = UNEQUAL if x == (0.01, 0.02) else LEG
    with pytest.raises(UnreachableError, match='leg reaches'):
        kin.inverse(x)


@pytest.mark.parametrize('q', [(-0.5, 1.0), (0.3, 0.4), (-1.2, 2.5), (0.7, -1.1)])
def test_jacobian_matches_finite_differences_and_eq5_is_its_transpose(q):
    q = np.array(q)
    h = 1e-7
    numeric = np.column_stack([(UNEQUAL.forward(q + h * e) - UNEQUAL.forward(q - h * e)) / (2 * h)
                               for e in np.eye(2)])
    np.testing.assert_allclose(UNEQUAL.jacobian(q), numeric, atol=1e-7)
    l1, l2 = UNEQUAL.l1, UNEQUAL.l2
    q1, q2 = q
    eq5 = np.array([[l1 * math.cos(q1) + l2 * math.cos(q1 + q2), -(l1 * math.sin(q1) + l2 * math.sin(q1 + q2))],
                    [l2 * math.cos(q1 + q2), -l2 * math.sin(q1 + q2)]])
    np.testing.assert_allclose(UNEQUAL.jacobian_transpose(q), eq5, atol=1e-15)


def test_joint_rates_invert_the_jacobian_and_refuse_a_straight_knee():
    q = np.array([-0.4, 1.3])
    xdot = np.array([0.2, -1.4])
    np.testing.assert_allclose(UNEQUAL.jacobian(q) @ UNEQUAL.joint_rates(q, xdot), xdot, atol=1e-12)
    with pytest.raises(SingularPoseError, match='singular'):
        LEG.joint_rates([0.1, 0.0], xdot)


def test_static_torques_match_hand_statics():
    # Touchdown pose, vertical load F: the foot is under the hip (no hip moment arm), the knee sits
    # l1 sin 30 deg = 0.15 m behind the foot line, so the knee must hold 0.15 F, extending (q2 down).
    q = [-math.pi / 6, math.pi / 3]
    F = 186.39
    torques = LEG.joint_torques(q, [0.0, F])
    np.testing.assert_allclose(torques, [0.0, -0.15 * F], atol=1e-9)
    # A horizontal push H at the foot: the hip's arm is the full height 0.52 m, the knee's is the
    # knee height above the foot l2 cos 30 deg.
    H = 50.0
    np.testing.assert_allclose(LEG.joint_torques(q, [H, 0.0]),
                               [H * 0.6 * math.cos(math.pi / 6), H * 0.3 * math.cos(math.pi / 6)],
                               atol=1e-9)
    # Virtual work: tau . qdot == F . xdot for any motion.
    qdot = np.array([0.7, -1.9])
    f = np.array([H, F])
    assert LEG.joint_torques(q, f) @ qdot == pytest.approx(f @ (LEG.jacobian(q) @ qdot))


def test_axial_force_split_eq3():
    # A vertical shank (q1 + q2 = 0) carries the whole load as normal force.
    assert LEG.split_axial_force([-0.5, 0.5], 100.0) == pytest.approx((100.0, 0.0))
    # Inclined 30 deg from vertical: cos / sin split.
    normal, tangential = LEG.split_axial_force([-math.pi / 6, math.pi / 3], 100.0)
    assert normal == pytest.approx(100.0 * math.cos(math.pi / 6))
    assert tangential == pytest.approx(50.0)
    np.testing.assert_allclose(LEG.foot_force_from_axial([-math.pi / 6, math.pi / 3], 100.0),
                               [tangential, normal])
