"""Touchdown detection that does not fire on load-cell noise: persistence and the cross-check with the
IMU deceleration or the joint motion (ContactDetector with ``confirmation``)."""
import os
import sys

import numpy as np
import pytest

from leg_buffer_control.contact import ContactDetector

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: reuse the helpers next door
from test_contact import ContactSettings  # noqa: E402

DT = 0.001
G = 9.81
MASS = 19.0
DEFAULT_NOISE = 0.2       # [N] the sim's load-cell noise (0.003 V through Eq. 14)


def drop_trace(n=400, contact_index=250, speed=1.4, stiffness=1e5, beta=0.7, load_noise=0.0,
               imu_noise=0.0, seed=0, contact=True):
    """Free fall, then (if ``contact``) a rigid 19 kg leg on a Hunt-Crossley pad: the load cell reads
    F, the hip IMU the specific force F / M (0 in free fall), the held joints barely move."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    force = np.zeros(n)
    v, delta = speed, 0.0
    for i in range(contact_index if contact else n, n):
        f = max(0.0, stiffness * delta * (1.0 + beta * v)) if delta > 0.0 else 0.0
        force[i] = f
        v += (G - f / MASS) * DT
        delta += v * DT
    imu = force / MASS + rng.normal(0.0, imu_noise, n)
    joints = np.zeros((n, 2)) + np.outer(force / 4000.0, [1.0, -1.0])   # a small deflection
    return t, force + rng.normal(0.0, load_noise, n), imu, joints


def run(detector, t, force, imu, joints=None):
    fired = []
    for i in range(len(t)):
        detector.observe_imu(t[i], imu[i])
        if joints is not None:
            detector.observe_joints(t[i], joints[i])
        if detector.update(t[i], force[i]):
            fired.append(i)
    return fired


def confirming(**kwargs):
    values = dict(confirmation='imu', persistence_time=0.001, debounce_samples=2)
    values.update(kwargs)
    return ContactDetector(ContactSettings(**values))


@pytest.mark.parametrize('seed', range(5))
def test_noise_bursts_at_10x_noise_over_a_free_fall_do_not_trigger(seed):
    rng = np.random.default_rng(100 + seed)
    t, force, imu, joints = drop_trace(contact=False, load_noise=10 * DEFAULT_NOISE, imu_noise=0.3,
                                       seed=seed)
    # Bursts: a few samples of a glitching load cell (EMI, a loose connector) far above the threshold.
    for start in rng.choice(np.arange(30, 380, 25), size=6, replace=False):
        length = int(rng.integers(1, 5))
        force[start:start + length] = rng.uniform(60.0, 400.0, length)
    plain = ContactDetector(ContactSettings(debounce_samples=2))
    assert run(plain, t, force, imu), 'the bursts must be able to fool the force threshold alone'
    detector = confirming()
    assert run(detector, t, force, imu, joints) == []
    assert detector.rejected_candidates >= 1


@pytest.mark.parametrize('seed', range(3))
def test_100x_noise_in_a_free_fall_does_not_trigger(seed):
    # sigma ~ 17 N: the level at which the bare threshold fired 110-136 ms before the contact.
    t, force, imu, _ = drop_trace(n=1000, contact=False, load_noise=85 * DEFAULT_NOISE, imu_noise=0.3,
                                  seed=seed)
    plain = ContactDetector(ContactSettings())          # the default: the level alone, no debounce
    assert run(plain, t, force, imu)
    detector = confirming(debounce_samples=1, persistence_time=0.0)   # the IMU check alone
    assert run(detector, t, force, imu) == [] and detector.rejected_candidates >= 1


@pytest.mark.parametrize('noise_factor', [1, 10, 85])
def test_a_real_touchdown_is_confirmed_within_a_few_ms_and_dated_to_its_first_loaded_sample(noise_factor):
    t, force, imu, joints = drop_trace(load_noise=noise_factor * DEFAULT_NOISE, imu_noise=0.3, seed=3)
    clean = drop_trace()[1]
    first_loaded = int(np.argmax(clean >= 40.0))
    detector = confirming()
    fired = run(detector, t, force, imu, joints)
    assert len(fired) == 1
    assert (fired[0] - 250) * DT <= 0.004                       # confirmed within 4 ms of contact
    assert abs(detector.touchdown_time - t[first_loaded]) <= 3 * DT


def test_joint_motion_confirms_when_the_imu_is_not_trusted():
    t, force, imu, joints = drop_trace(seed=4)
    flat_imu = np.zeros_like(imu)                               # e.g. the IMU saturated or missing
    assert run(confirming(), t, force, flat_imu, joints) == []
    detector = confirming(confirmation='imu_or_joints', joint_rate_change=0.02)
    assert len(run(detector, t, force, flat_imu, joints)) == 1


def test_a_burst_just_before_the_contact_does_not_hide_the_touchdown():
    t, force, imu, joints = drop_trace(seed=5)
    force[240:243] = 150.0          # glitch 10 ms before the contact, rejected
    detector = confirming()
    fired = run(detector, t, force, imu, joints)
    assert len(fired) == 1 and fired[0] > 250 and detector.rejected_candidates == 1


def test_without_confirmation_the_detector_is_unchanged():
    t, force, imu, _ = drop_trace(seed=6)
    detector = ContactDetector(ContactSettings())
    fired = run(detector, t, force, imu)
    assert fired == [int(np.argmax(force >= 40.0))] and detector.touchdown_time == t[fired[0]]
    assert detector.rejected_candidates == 0
