"""The drop rig core (no ROS): physics, Eq. 1 geometry, sensors, determinism, configuration.

With PyBullet's ideal velocity motor (actuator.model: ideal), whose exact tracking these mechanics tests
rely on; the datasheet actuator, terrains and delay are tested in test_leg_sim_bridge_realism.py."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from force_sensor_driver.calibration import LinearCalibration
from leg_common.param_spec import ParameterValidationError
from leg_sim_bridge.rig import HIP, KNEE, RAIL, SHANK_LINK, DropRig
from leg_sim_bridge.sim_config import load_rig_config
from leg_sim_bridge.urdf import box_inertia

HOLD = np.zeros(2)
IDEAL = {'actuator.model': 'ideal'}


@pytest.fixture(scope='module')
def rig():
    with DropRig.from_config(overrides=IDEAL) as rig:
        yield rig


def fall_until_contact(rig, height=None, max_steps=2000):
    samples = [rig.drop(height)]
    for _ in range(max_steps):
        samples.append(rig.step('velocity', HOLD))
        if samples[-1].in_contact:
            return samples
    raise AssertionError('no touchdown')


def test_free_fall_from_100_mm_touches_down_at_1_40(rig):
    samples = fall_until_contact(rig)
    before = samples[-2]
    assert not before.in_contact and before.foot_height > 0.0
    # speed at the last sample in the air, and at the exact crossing (constant g within the step)
    touchdown_speed = math.sqrt(before.rail_velocity ** 2 + 2 * rig.leg.gravity * before.foot_height)
    assert touchdown_speed == pytest.approx(1.40, abs=0.02)
    assert abs(before.rail_velocity) == pytest.approx(1.40, abs=0.02)
    assert samples[0].foot_height == pytest.approx(0.100, abs=1e-9)
    # in free fall the accelerometer reads ~0 (specific force), joints stay at the touchdown pose
    assert np.allclose(before.imu_linear_acceleration, 0.0, atol=1e-6)
    assert np.allclose(before.joint_position, rig.leg.touchdown_position, atol=1e-6)
    t_fall = before.time - samples[0].time
    assert t_fall == pytest.approx(math.sqrt(2 * 0.1 / rig.leg.gravity), abs=2 * rig.time_step)


def test_standing_contact_force_equals_total_weight(rig):
    sample = rig.reset()
    for _ in range(1500):
        sample = rig.step('velocity', HOLD)
    weight = rig.leg.weight
    assert weight == pytest.approx(186.4, abs=0.05)
    assert sample.in_contact
    assert sample.contact_force_world[2] == pytest.approx(weight, rel=0.01)
    assert sample.imu_linear_acceleration[2] == pytest.approx(rig.leg.gravity, abs=0.05)
    # the hip stays where the spring's static deflection puts it
    assert sample.foot_height == pytest.approx(-weight / rig.sim.contact_stiffness, abs=2e-4)


def test_touchdown_pose_puts_the_foot_under_the_hip_per_eq1(rig):
    leg = rig.leg
    x1, x2 = rig.model.foot_point(*leg.touchdown_position)
    assert x1 == pytest.approx(0.0, abs=1e-12)
    assert x2 == pytest.approx(0.5196, abs=1e-4)
    c = rig.client
    rng = np.random.default_rng(3)
    for q in [leg.touchdown_position, np.array([0.3, 0.9]), np.array([-0.8, 2.0]),
              rng.uniform(leg.position_min, leg.position_max)]:
        sample = rig.drop(0.3)
        c.resetJointState(rig.body, HIP, float(q[0]))
        c.resetJointState(rig.body, KNEE, float(q[1]))
        state = c.getLinkState(rig.body, SHANK_LINK, computeForwardKinematics=True)
        knee, orientation = np.array(state[4]), state[5]     # shank link frame = knee joint
        shank_axis = np.array(c.getMatrixFromQuaternion(orientation))
        tip = knee + shank_axis.reshape(3, 3) @ np.array([0, 0, -leg.shank_length])
        x1, x2 = rig.model.foot_point(*q)
        # the paper's x1 points backwards (-x), x2 down (-z), origin at the hip
        assert tip[0] == pytest.approx(-x1, abs=1e-6)
        assert tip[2] == pytest.approx(sample.rail_height - x2, abs=1e-6)
        # the model's link frames (for TF) put the shank frame and the foot where PyBullet has them
        transforms = [frame.as_matrix() for frame in rig.model.link_frames(q, sample.rail_height)]
        shank_frame, foot_frame = np.linalg.multi_dot(transforms[:3]), np.linalg.multi_dot(transforms)
        np.testing.assert_allclose(shank_frame[:3, 3], knee, atol=1e-6)
        np.testing.assert_allclose(shank_frame[:3, :3], shank_axis.reshape(3, 3), atol=1e-6)
        np.testing.assert_allclose(foot_frame[:3, 3], tip, atol=1e-6)


def test_the_pad_sees_the_rate_of_change_of_its_contact_point(rig):
    # The foot pad's input (Eq. 1 and J q̇ plus the rail) while the joints swing in the air: its velocity
    # is the rate of its position (backward difference: PyBullet integrates semi-implicitly).
    rig.drop(0.3)
    points = []
    for _ in range(20):
        rig.step('velocity', (2.0, -3.0))
        points.append(rig._foot_kinematics(rig._joint_states(rig.body, (RAIL, HIP, KNEE))))
    points = np.array(points[10:])                 # the velocity motors have reached their targets
    rates = np.diff(points[:, :2], axis=0) / rig.time_step
    assert np.abs(points[:, 2]).max() > 0.2 and np.abs(points[:, 3]).max() > 0.2
    np.testing.assert_allclose(points[1:, 2:], rates, atol=2e-3)


def test_voltage_through_the_calibration_gives_back_the_axial_load(rig):
    calibration = LinearCalibration(rig.sim.calibration_gain, rig.sim.calibration_offset)
    samples = fall_until_contact(rig)
    for _ in range(400):
        samples.append(rig.step('velocity', HOLD))
    truth = np.array([s.foot_axial_force for s in samples])
    measured = calibration.force(np.array([s.load_cell_voltage for s in samples]))
    noise_newtons = rig.sim.load_cell_noise * rig.sim.calibration_gain
    lsb_newtons = (rig.sim.adc_max_voltage - rig.sim.adc_min_voltage) / (2 ** rig.sim.adc_bits - 1) \
        * rig.sim.calibration_gain
    error = measured - truth
    assert truth.max() > 500.0                        # the impact is in there
    assert np.abs(error).max() < 5 * noise_newtons + lsb_newtons
    assert np.std(error) == pytest.approx(noise_newtons, rel=0.2)
    assert abs(np.mean(error)) < 3 * noise_newtons / math.sqrt(len(error)) + lsb_newtons
    assert not any(s.load_cell_saturated for s in samples)


def test_axial_force_is_the_contact_force_along_the_shank(rig):
    sample = rig.reset()
    for _ in range(200):
        sample = rig.step('velocity', HOLD)
    angle = sample.joint_position.sum()
    toward_knee = np.array([math.sin(angle), 0.0, math.cos(angle)])   # foot -> knee, world
    assert sample.foot_axial_force == pytest.approx(sample.contact_force_world @ toward_knee,
                                                    rel=1e-9)
    assert sample.foot_axial_force > 0.0              # compression positive


def test_same_trial_twice_is_identical(rig):
    def trial(r):
        fall_until_contact(r)
        forces = []
        for k in range(300):
            command = np.array([0.0, 2.0 if k < 100 else 0.0])
            forces.append(r.step('velocity', command).contact_force_world[2])
        return np.array(forces)

    first = trial(rig)
    for _ in range(50):                                # unrelated motion in between
        rig.step('effort', np.array([5.0, -3.0]))
    second = trial(rig)
    with DropRig.from_config(overrides=IDEAL) as fresh:
        third = trial(fresh)
    assert np.array_equal(first, second)
    assert np.array_equal(first, third)


def test_velocity_and_effort_commands_drive_the_joints(rig):
    rig.drop(0.5)
    for _ in range(50):
        sample = rig.step('velocity', np.array([1.0, -2.0]))
    assert sample.joint_velocity == pytest.approx([1.0, -2.0], abs=1e-3)
    assert sample.mode == 'velocity'
    start = sample.joint_velocity.copy()
    sample = rig.step('effort', np.array([0.0, 10.0]))
    assert sample.mode == 'effort'
    assert sample.joint_effort == pytest.approx([0.0, 10.0])
    for _ in range(20):
        sample = rig.step('effort', np.array([0.0, 10.0]))
    assert sample.joint_velocity[1] > start[1] + 0.5    # positive torque speeds the knee up (+q2)
    # back to velocity: the motors hold again
    for _ in range(30):
        sample = rig.step('velocity', HOLD)
    assert sample.joint_velocity == pytest.approx([0.0, 0.0], abs=1e-3)
    with pytest.raises(ValueError):
        rig.step('position', HOLD)


def test_load_cell_saturates_at_the_adc_range():
    with DropRig.from_config(overrides={**IDEAL, 'adc.max_voltage': 5.0}) as small_range:
        samples = fall_until_contact(small_range)
        for _ in range(100):
            samples.append(small_range.step('velocity', HOLD))
        saturated = [s for s in samples if s.load_cell_saturated]
        assert saturated
        assert max(s.load_cell_voltage for s in samples) == pytest.approx(5.0)


def test_generated_urdf_carries_the_config(rig, tmp_path):
    path = rig.write_urdf(tmp_path / 'rig.urdf')
    robot = ET.parse(path).getroot()
    masses = {link.get('name'): float(link.find('inertial/mass').get('value'))
              for link in robot.findall('link') if link.find('inertial') is not None}
    assert masses == {'hip': 8.0, 'thigh': 8.0, 'shank': 3.0}
    joints = {j.get('name'): j for j in robot.findall('joint')}
    assert joints['rail_joint'].get('type') == 'prismatic'
    assert joints['hip_joint'].find('axis').get('xyz') == joints['knee_joint'].find('axis').get('xyz')
    thigh = robot.find("link[@name='thigh']/inertial/inertia")
    expected = box_inertia(8.0, 0.05, 0.05, 0.3)
    assert float(thigh.get('ixx')) == pytest.approx(expected.ixx)
    assert expected.ixx == pytest.approx(8.0 * (0.05 ** 2 + 0.3 ** 2) / 12)
    # the generated model is what PyBullet simulates
    c = rig.client
    assert c.getDynamicsInfo(rig.body, SHANK_LINK)[0] == pytest.approx(3.0)


def test_bad_config_names_the_key(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('leg_sim_bridge:\n  ros__parameters:\n    contact:\n      stiffness: -5.0\n')
    with pytest.raises(ParameterValidationError, match="'contact.stiffness'"):
        load_rig_config([bad])
    with pytest.raises(ParameterValidationError, match="'adc.min_voltage'"):
        load_rig_config(overrides={'adc.min_voltage': 50.0})
    with pytest.raises(ValueError):
        DropRig.from_config().drop(-1.0)


def test_substeps_resolve_the_same_contact():
    peaks = {}
    for substeps in (1, 4):
        with DropRig.from_config(overrides={**IDEAL, 'physics.substeps': substeps}) as r:
            sample = r.reset()
            for _ in range(1000):
                sample = r.step('velocity', HOLD)
            assert sample.contact_force_world[2] == pytest.approx(r.leg.weight, rel=0.01)
            fall_until_contact(r)
            peaks[substeps] = max(r.step('velocity', HOLD).contact_force_world[2]
                                  for _ in range(100))
    # the compliant contact is resolved at 1 kHz: finer substeps change the peak only slightly
    assert peaks[4] == pytest.approx(peaks[1], rel=0.05)


def test_render_strip_headless(tmp_path):
    import matplotlib.image as mpimg

    from leg_sim_bridge.render import render_strip, snapshot
    with DropRig.from_config(overrides=IDEAL) as r:
        image = snapshot(r, 64, 48)
        assert image.shape == (48, 64, 3) and image.std() > 5      # something drawn, not blank
        shown = render_strip(r, tmp_path / 'strip.png', frames=4, duration=0.2, size=64)
    assert [round(s.time - shown[0].time, 3) for s in shown] == pytest.approx([0.0, 0.067, 0.133, 0.2],
                                                                             abs=0.0011)
    assert mpimg.imread(tmp_path / 'strip.png').shape[1] > 4 * 64


def test_contact_force_rises_from_zero_at_touchdown_with_the_default_pad(rig):
    # The default pad (Hunt-Crossley) gives no c*v jump at first contact: the first contact
    # sample carries at most k * (v dt) * (1 + beta v), the force of one step of compression.
    samples = fall_until_contact(rig)
    first, sim = samples[-1], rig.sim
    speed = abs(samples[-2].rail_velocity)
    assert sim.contact_model == 'hunt_crossley'
    assert 0.0 < first.contact_force_world[2] <= (sim.contact_stiffness * speed * rig.time_step
                                                 * (1.0 + sim.hunt_crossley_damping * speed))


def test_kelvin_voigt_pad_stays_available_and_jumps_at_first_contact():
    with DropRig.from_config(overrides={**IDEAL, 'contact.model': 'kelvin_voigt'}) as r:
        sample = r.reset()
        for _ in range(500):
            sample = r.step('velocity', HOLD)
        assert sample.contact_force_world[2] == pytest.approx(r.leg.weight, rel=0.01)
        first = fall_until_contact(r)[-1]
    # PyBullet's spring-damper: the damper's c v appears in the very first contact step.
    assert first.contact_force_world[2] > 0.5 * r.sim.contact_damping * 1.4


def test_a_pad_too_stiff_for_the_time_step_is_refused_naming_the_key():
    with pytest.raises(ParameterValidationError, match=r"'contact.stiffness'.*physics.substeps >= 4"):
        DropRig.from_config(overrides={'contact.stiffness': 1e7})
    with DropRig.from_config(overrides={'contact.stiffness': 1e7, 'physics.substeps': 10}) as r:
        first = fall_until_contact(r)[-1]
        peak = max(r.step('velocity', HOLD).contact_force_world[2] for _ in range(30))
    # stiff, yet a bounded impact: below the rigid-leg spring peak v sqrt(k m) + W (~19.5 kN)
    assert 0.0 < max(first.contact_force_world[2], peak) < 1.4 * math.sqrt(1e7 * 19.0) + 186.4


def test_the_foot_effective_mass_behind_the_pad_damping_cap(rig):
    """DropRig._damping_rate_limit caps the pad's damping rate at m_eff / dt, m_eff the foot's vertical
    effective mass with the joints free (foot_contact.py). With the leg straight the foot's height moves
    only with the rail: the whole leg's mass; folded, the foot moves mostly with the shank, far less."""
    leg = rig.leg
    total = leg.hip_mass + leg.thigh_mass + leg.shank_mass
    straight = rig._foot_effective_mass(((0.5, 0.0), (0.0, 0.0), (0.0, 0.0)))
    assert straight == pytest.approx(total, rel=1e-6)
    touchdown = rig._foot_effective_mass(((0.5, 0.0), (-0.524, 0.0), (1.047, 0.0)))
    folded = rig._foot_effective_mass(((0.5, 0.0), (-1.2, 0.0), (2.5, 0.0)))
    assert leg.shank_mass / 3.0 < folded < touchdown < total
    # No cap where even the lightest mass at the foot could carry the damping (the default pad).
    assert rig._damping_rate_limit(((0.5, 0.0), (-0.524, 0.0), (1.047, 0.0)), 0.002) == math.inf
