"""The figures of merit on synthetic trials whose answers are known in closed form."""
import math

import numpy as np
import pytest

from leg_drop_trials.analysis import (Series, TrialData, analyse, butter_lowpass_zero_phase,
                                      compare_to_none, touchdown)

DT = 0.001
MASS, G = 19.0, 9.81
W = MASS * G


def synthetic(strategy='x', peak=900.0, standing_first=True, travel=0.1, speed=1.4):
    """Standing, released at 0.1 s, touchdown at 0.2 s; force: a triangle to ``peak`` over 20 ms then W."""
    t = np.arange(0.0, 1.0, DT)
    force = np.zeros_like(t)
    if standing_first:
        force[t < 0.1] = W
    td = 0.2
    rise = (t >= td) & (t < td + 0.02)
    force[rise] = peak * (t[rise] - td + DT) / 0.02
    fall = (t >= td + 0.02) & (t < td + 0.04)
    force[fall] = peak - (peak - W) * (t[fall] - td - 0.02) / 0.02
    force[t >= td + 0.04] = W
    z = np.where(t < td, 0.6 - speed * (t - td), 0.6 - travel * np.clip((t - td) / 0.1, 0, 1))
    vz = np.where(t < td, -speed, 0.0)
    q = np.zeros((len(t), 2))
    q[:, 1] = np.where(t >= td, 0.5 * np.clip((t - td) / 0.1, 0, 1), 0.0)
    qd = np.gradient(q, DT, axis=0)
    tau = np.zeros((len(t), 2))
    tau[:, 1] = force * 0.1
    imu = np.where((t > 0.1) & (t < td), 0.0, force / MASS)
    commands = np.zeros((len(t), 2))
    commands[t >= td + 0.002, 1] = 3.0
    return TrialData(strategy=strategy, drop_height=0.1, mass=MASS, gravity=G, thigh_length=0.3,
                     shank_length=0.3, contact_force=Series(t, force), axial_force=Series(t, force),
                     joint_position=Series(t, q), joint_velocity=Series(t, qd), joint_effort=Series(t, tau),
                     imu_acceleration_z=Series(t, imu), hip_height=Series(t, z), hip_velocity=Series(t, vz),
                     phases=[(0.0, 'IDLE'), (0.15, 'FALLING'), (td + 0.001, 'BUFFERING')],
                     commands=Series(t, commands))


def test_touchdown_is_after_a_flight_not_the_standing_start():
    data = synthetic()
    td, source = touchdown(data)
    assert td == pytest.approx(0.2) and 'ground truth' in source
    data.contact_force = None      # robot bag: the load cell with its threshold
    td, source = touchdown(data)
    assert source.startswith('load cell') and 0.2 <= td <= 0.21


def test_peaks_travel_bound_and_latencies():
    m = analyse(synthetic(peak=900.0, travel=0.1, speed=1.4))
    assert m.peak_force == pytest.approx(900.0)
    assert m.peak_force_W == pytest.approx(900.0 / W)
    assert m.peak_force_time == pytest.approx(0.0195, abs=0.001)
    assert m.touchdown_speed == pytest.approx(1.4)
    assert m.hip_travel == pytest.approx(0.1, abs=1e-3)
    bound = W + MASS * 1.4 ** 2 / (2 * m.hip_travel)
    assert m.lower_bound == pytest.approx(bound)
    assert m.ratio_to_bound == pytest.approx(900.0 / bound)
    assert m.peak_force_after_transient < 900.0       # the first 30 ms excluded
    assert m.detection_latency_phase == pytest.approx(0.001)
    assert m.detection_latency_command == pytest.approx(0.002)
    assert m.knee_stroke == pytest.approx(0.5)
    assert m.peak_knee_torque == pytest.approx(90.0)
    assert m.settle_time == pytest.approx(0.04, abs=0.002)
    assert m.peak_hip_acceleration_g < 900.0 / W        # the 100 Hz filter takes the edge off
    assert m.peak_hip_acceleration_g > 0.5 * 900.0 / W


def test_travel_from_joint_angles_without_ground_truth():
    data = synthetic()
    data.hip_height = None
    m = analyse(data)
    q1, q2 = 0.0, 0.5
    expected = 0.6 - (0.3 * math.cos(q1) + 0.3 * math.cos(q1 + q2))
    assert m.hip_travel == pytest.approx(expected, rel=1e-3) and m.hip_travel_source.startswith('joint')


def test_compare_to_none_by_height():
    none, planned, other_height = synthetic('none', 1800.0), synthetic('velocity_planning', 900.0), \
        synthetic('velocity_planning', 700.0)
    other_height.drop_height = 0.2
    metrics = [analyse(d) for d in (none, planned, other_height)]
    compare_to_none(metrics)
    assert metrics[1].peak_force_vs_none == pytest.approx(0.5)
    assert metrics[2].peak_force_vs_none is None


def test_no_touchdown_is_reported_not_raised():
    data = synthetic()
    data.contact_force = Series([0.0, 0.1], [0.0, 0.0])
    m = analyse(data)
    assert m.peak_force is None and m.notes


def test_butterworth_keeps_dc_and_removes_high_frequency():
    t = np.arange(0, 1, DT)
    slow = np.full_like(t, 9.81)
    fast = np.sin(2 * np.pi * 400 * t)
    y, fc = butter_lowpass_zero_phase(t, slow + fast, 100.0)
    assert fc == 100.0
    assert np.allclose(y[50:-50], 9.81, atol=0.15)


@pytest.mark.parametrize('cutoff', [30.0, 100.0, 400.0])
def test_butterworth_is_scipys_butter_and_sosfiltfilt(cutoff):
    """The filter written out for its one section gives what scipy.signal gives (butter(2, output='sos'),
    sosfiltfilt with constant padding), on a noisy accelerometer-like trace and on short ones."""
    import scipy.signal

    fs = 1000.0
    rng = np.random.default_rng(7)
    for n in (8, 11, 1500):
        t = np.arange(n) / fs
        x = 9.81 + 30.0 * np.exp(-((t - 0.4 * t[-1]) / 0.01) ** 2) + rng.normal(0.0, 0.5, n)
        y, fc = butter_lowpass_zero_phase(t, x, cutoff)
        sections = scipy.signal.butter(2, fc, btype='lowpass', output='sos', fs=fs)
        expected = scipy.signal.sosfiltfilt(sections, x, padtype='constant', padlen=min(9, n - 1))
        np.testing.assert_allclose(y, expected, rtol=1e-12, atol=1e-12 * np.abs(x).max())


@pytest.mark.parametrize('frequency', [50.0, 100.0, 200.0])
def test_butterworth_is_second_order_at_the_cutoff_and_zero_phase(frequency):
    # Run forward and backward, a 2nd-order Butterworth (bilinear, prewarped at fc) passes a sine with
    # the SQUARED magnitude 1 / (1 + (tan(pi f / fs) / tan(pi fc / fs))^4) and no phase shift.
    fs, fc = 1000.0, 100.0
    t = np.arange(0, 2, 1 / fs)
    x = np.sin(2 * np.pi * frequency * t)
    y, _ = butter_lowpass_zero_phase(t, x, fc)
    ratio = (math.tan(math.pi * frequency / fs) / math.tan(math.pi * fc / fs)) ** 4
    middle = slice(300, -300)
    np.testing.assert_allclose(y[middle], x[middle] / (1.0 + ratio), atol=1e-6)


def test_com_bound_uses_the_centre_of_mass_travel_and_is_looser_than_the_hip_one():
    # Foot pinned under the hip at the paper's touchdown pose (q1 = -30°, q2 = 60°), the hip lowered
    # 0.1 m by folding the leg (Eq. 2); the CoM moves less than the hip: by the link masses.
    l1 = l2 = 0.3
    masses = (8.0, 8.0, 3.0)

    def pose(height):            # foot right under the hip, symmetric links: q1 = -q2 / 2
        q2 = 2.0 * math.acos(height / (2 * l1))
        return -q2 / 2.0, q2

    def com_below_hip(q1, q2):
        c1, c12 = math.cos(q1), math.cos(q1 + q2)
        return (masses[1] * l1 / 2 * c1 + masses[2] * (l1 * c1 + l2 / 2 * c12)) / sum(masses)

    data = synthetic(travel=0.1)
    z = data.hip_height.v
    start = 2 * l1 * math.cos(math.pi / 6)              # hip height above the foot at touchdown
    # joint angles follow the hip height above the pinned foot after touchdown, held before it
    heights = np.where(data.hip_height.t >= 0.2, start - (0.6 - z), start)
    q = np.array([pose(h) for h in heights])
    data.joint_position = Series(data.hip_height.t, q)
    data.link_masses = masses
    m = analyse(data)
    expected = 0.1 - com_below_hip(*pose(start)) + com_below_hip(*pose(start - 0.1))
    assert m.hip_travel == pytest.approx(0.1, abs=1e-6)
    assert m.com_travel == pytest.approx(expected, rel=1e-6)
    assert m.com_travel == pytest.approx(0.1 * (8 + 6 + 0.75) / 19, rel=1e-3)   # linear for l1 = l2
    assert m.lower_bound_com == pytest.approx(W + MASS * 1.4 ** 2 / (2 * expected), rel=1e-6)
    assert m.lower_bound_com > m.lower_bound
    assert m.ratio_to_com_bound_after_transient == pytest.approx(
        m.peak_force_after_transient / m.lower_bound_com, rel=1e-9)
    data.link_masses = None              # unknown masses: no CoM figures, nothing invented
    assert analyse(data).com_travel is None
