"""The leg model (Eq. 1-5, centre of mass, link frames) against hand computations and numerics."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from leg_common.leg_model import (LegGeometry, LegModel, SingularPoseError, UnreachableError)

MASSES = (8.0, 8.0, 3.0)                       # Table 2: hip block, thigh, shank with foot [kg]
LEG = LegModel(0.3, 0.3, *MASSES)              # Table 1
UNEQUAL = LegModel(0.35, 0.25, 5.0, 4.0, 2.0)
TOUCHDOWN = (-math.pi / 6, math.pi / 3)        # config/leg.yaml: foot right under the hip


def test_from_leg_takes_the_lengths_and_masses_of_a_leg_config():
    leg = SimpleNamespace(thigh_length=0.35, shank_length=0.25, hip_mass=5.0, thigh_mass=4.0,
                          shank_mass=2.0, gravity=9.81)
    model = LegModel.from_leg(leg)
    assert (model.l1, model.l2) == (0.35, 0.25)
    assert (model.hip_mass, model.thigh_mass, model.shank_mass, model.total_mass) == (5.0, 4.0, 2.0, 11.0)


@pytest.mark.parametrize('args', [(0.0, 0.3, *MASSES), (0.3, -0.1, *MASSES), (0.3, 0.3, -1.0, 8.0, 3.0),
                                  (0.3, 0.3, 0.0, 0.0, 0.0)])
def test_bad_lengths_or_masses_are_refused(args):
    with pytest.raises(ValueError, match='lengths|masses'):
        LegModel(*args)


def test_eq1_by_hand():
    # Leg hanging straight: foot l1 + l2 below the hip; thigh horizontal backwards, shank down.
    np.testing.assert_allclose(UNEQUAL.forward([0.0, 0.0]), [0.0, 0.6], atol=1e-15)
    np.testing.assert_allclose(UNEQUAL.forward([math.pi / 2, -math.pi / 2]), [0.35, 0.25], atol=1e-15)
    np.testing.assert_allclose(UNEQUAL.knee_point(math.pi / 2, -math.pi / 2), [0.35, 0.0], atol=1e-15)


def test_element_wise_on_arrays_equals_the_per_sample_floats():
    rng = np.random.default_rng(5)
    q = rng.uniform(-1.5, 2.5, size=(50, 2))
    x1, x2 = UNEQUAL.foot_point(q[:, 0], q[:, 1])
    c1, c2 = UNEQUAL.com_point(q[:, 0], q[:, 1])
    height = UNEQUAL.com_height_above_foot(q[:, 0], q[:, 1])
    for i, (a, b) in enumerate(q):
        assert (x1[i], x2[i]) == pytest.approx(UNEQUAL.foot_point(float(a), float(b)), abs=1e-15)
        assert (c1[i], c2[i]) == pytest.approx(UNEQUAL.com_point(float(a), float(b)), abs=1e-15)
        assert height[i] == pytest.approx(UNEQUAL.com_height_above_foot(float(a), float(b)), abs=1e-15)


@pytest.mark.parametrize('model', [LEG, UNEQUAL])
@pytest.mark.parametrize('knee_positive', [True, False])
def test_forward_of_inverse_is_identity_on_both_branches(model, knee_positive):
    rng = np.random.default_rng(3)
    for _ in range(200):
        radius = rng.uniform(abs(model.l1 - model.l2) + 1e-3, model.l1 + model.l2 - 1e-3)
        angle = rng.uniform(-math.pi, math.pi)
        x = np.array([radius * math.sin(angle), radius * math.cos(angle)])
        q = model.inverse(x, knee_positive=knee_positive)
        assert (q[1] >= 0.0) == knee_positive or abs(q[1]) < 1e-9
        np.testing.assert_allclose(model.forward(q), x, atol=1e-12)


def test_inverse_matches_eq2_at_the_touchdown_pose():
    # Eq. 1 at q = (-30 deg, 60 deg): foot right under the hip, 0.3 sqrt(3) m down.
    x = LEG.forward(TOUCHDOWN)
    np.testing.assert_allclose(x, [0.0, 0.6 * math.cos(math.pi / 6)], atol=1e-15)
    np.testing.assert_allclose(LEG.inverse(x), TOUCHDOWN, atol=1e-12)
    # The other branch mirrors the knee.
    np.testing.assert_allclose(LEG.inverse(x, knee_positive=False), [math.pi / 6, -math.pi / 3],
                               atol=1e-12)


@pytest.mark.parametrize('x', [(0.0, 0.61), (0.5, 0.5), (0.0, 0.0), (0.01, 0.02)])
def test_unreachable_targets_raise_a_clear_error(x):
    model = UNEQUAL if x == (0.01, 0.02) else LEG
    with pytest.raises(UnreachableError, match='leg reaches'):
        model.inverse(x)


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


def test_foot_state_is_eq1_and_its_time_derivative():
    q, rate = np.array([-0.4, 1.3]), np.array([2.0, -3.5])
    x1, x2, v1, v2 = UNEQUAL.foot_state(q[0], q[1], rate[0], rate[1])
    assert (x1, x2) == pytest.approx(tuple(UNEQUAL.forward(q)), abs=1e-15)
    h = 1e-7
    numeric = (UNEQUAL.forward(q + h * rate) - UNEQUAL.forward(q - h * rate)) / (2 * h)
    np.testing.assert_allclose([v1, v2], numeric, atol=1e-7)


def test_joint_rates_invert_the_jacobian_and_refuse_a_straight_knee():
    q = np.array([-0.4, 1.3])
    xdot = np.array([0.2, -1.4])
    np.testing.assert_allclose(UNEQUAL.jacobian(q) @ UNEQUAL.joint_rates(q, xdot), xdot, atol=1e-12)
    with pytest.raises(SingularPoseError, match='singular'):
        LEG.joint_rates([0.1, 0.0], xdot)


def test_static_torques_match_hand_statics():
    # Touchdown pose, vertical load F: the foot is under the hip (no hip moment arm), the knee sits
    # l1 sin 30 deg = 0.15 m behind the foot line, so the knee must hold 0.15 F, extending (q2 down).
    F = 186.39
    torques = LEG.joint_torques(TOUCHDOWN, [0.0, F])
    np.testing.assert_allclose(torques, [0.0, -0.15 * F], atol=1e-9)
    # A horizontal push H at the foot: the hip's arm is the full height 0.52 m, the knee's is the
    # knee height above the foot l2 cos 30 deg.
    H = 50.0
    np.testing.assert_allclose(LEG.joint_torques(TOUCHDOWN, [H, 0.0]),
                               [H * 0.6 * math.cos(math.pi / 6), H * 0.3 * math.cos(math.pi / 6)],
                               atol=1e-9)
    # Virtual work: tau . qdot == F . xdot for any motion.
    qdot = np.array([0.7, -1.9])
    f = np.array([H, F])
    assert LEG.joint_torques(TOUCHDOWN, f) @ qdot == pytest.approx(f @ (LEG.jacobian(TOUCHDOWN) @ qdot))


def test_axial_force_split_eq3():
    # A vertical shank (q1 + q2 = 0) carries the whole load as normal force.
    assert LEG.split_axial_force([-0.5, 0.5], 100.0) == pytest.approx((100.0, 0.0))
    # Inclined 30 deg from vertical: cos / sin split.
    normal, tangential = LEG.split_axial_force(TOUCHDOWN, 100.0)
    assert normal == pytest.approx(100.0 * math.cos(math.pi / 6))
    assert tangential == pytest.approx(50.0)
    np.testing.assert_allclose(LEG.foot_force_from_axial(TOUCHDOWN, 100.0), [tangential, normal])


def test_centre_of_mass_by_hand():
    # Touchdown pose: knee at l1 (sin -30°, cos -30°) = (-0.15, 0.2598); the shank goes from there
    # to the foot at (0, 0.5196), its midpoint at (-0.075, 0.3897); the thigh's midpoint is half the knee.
    knee = np.array([-0.15, 0.3 * math.cos(math.pi / 6)])
    foot = np.array([0.0, 0.6 * math.cos(math.pi / 6)])
    by_hand = (8.0 * np.zeros(2) + 8.0 * knee / 2 + 3.0 * (knee + foot) / 2) / 19.0
    np.testing.assert_allclose(LEG.com_point(*TOUCHDOWN), by_hand, atol=1e-15)
    assert LEG.com_height_above_foot(*TOUCHDOWN) == pytest.approx(foot[1] - by_hand[1], abs=1e-15)
    # l1 = l2 with the foot under the hip: the CoM height is (m_h + 3/4 m_t + 1/4 m_s) / M of the hip's.
    assert LEG.com_height_above_foot(*TOUCHDOWN) == pytest.approx((8 + 6 + 0.75) / 19 * foot[1], rel=1e-12)
    # Hanging straight: every link below the hip on the vertical.
    m_h, m_t, m_s = 5.0, 4.0, 2.0
    depth = (m_t * 0.35 / 2 + m_s * (0.35 + 0.25 / 2)) / (m_h + m_t + m_s)
    np.testing.assert_allclose(UNEQUAL.com_point(0.0, 0.0), [0.0, depth], atol=1e-15)


def _rotation_y(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@pytest.mark.parametrize('q', [TOUCHDOWN, (0.0, 0.0), (0.4, -1.2), (-1.3, 2.4)])
def test_link_frames_chain_to_the_eq1_foot_in_world_axes(q):
    hip_height = 0.8
    frames = UNEQUAL.link_frames(q, hip_height)
    assert [(f.parent, f.child) for f in frames] == [('world', 'hip'), ('hip', 'thigh'),
                                                      ('thigh', 'shank'), ('shank', 'foot')]
    for frame in frames:
        assert np.linalg.norm(frame.rotation) == pytest.approx(1.0)
    chain = np.eye(4)
    placed = []
    for frame in frames:
        chain = chain @ frame.as_matrix()
        placed.append(chain.copy())
    # World = REP-103 x forward, z up; the hip frame's x1 is -x and x2 is -z (the URDF's convention).
    knee = UNEQUAL.knee_point(*q)
    foot = UNEQUAL.foot_point(*q)
    np.testing.assert_allclose(placed[0][:3, 3], [0.0, 0.0, hip_height], atol=1e-15)
    np.testing.assert_allclose(placed[2][:3, 3], [-knee[0], 0.0, hip_height - knee[1]], atol=1e-12)
    np.testing.assert_allclose(placed[3][:3, 3], [-foot[0], 0.0, hip_height - foot[1]], atol=1e-12)
    np.testing.assert_allclose(placed[1][:3, :3], _rotation_y(q[0]), atol=1e-12)
    np.testing.assert_allclose(placed[3][:3, :3], _rotation_y(q[0] + q[1]), atol=1e-12)


def test_geometry_alone_has_no_centre_of_mass():
    geometry = LegGeometry(0.3, 0.3)
    assert geometry.foot_point(*TOUCHDOWN) == LEG.foot_point(*TOUCHDOWN)
    assert not hasattr(geometry, 'com_point')
