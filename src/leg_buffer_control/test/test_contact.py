import math

import numpy as np
import pytest

from leg_common.config import load_config

from leg_buffer_control.contact import ContactDetector, FreeFallDetector, TouchdownSpeedEstimator
from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS, CONFIG_FILES, NODE_NAME, controller_config

DT = 0.001


def _group(group, names, args, kwargs):
    overrides = {f'{group}.{name}': value for name, value in zip(names, args)}
    overrides.update({f'{group}.{name}': value for name, value in kwargs.items()})
    values = load_config(BUFFER_CONTROLLER_PARAMS, NODE_NAME, CONFIG_FILES, (), overrides)
    return getattr(controller_config(values), group)


def ContactSettings(*args, **kwargs):
    """The controller's ``config.contact`` group with these values (checked by the spec)."""
    return _group('contact', ('force_threshold', 'release_threshold', 'debounce_samples'), args, kwargs)


def FreeFallSettings(*args, **kwargs):
    """The controller's ``config.free_fall`` group with these values (checked by the spec)."""
    return _group('free_fall', ('acceleration_threshold', 'min_duration'), args, kwargs)


def noisy_touchdown(seed, touchdown_index=300, n=800, noise=2.0, bounce=False):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    force = rng.normal(0.0, noise, n)
    k = np.arange(n) - touchdown_index
    impact = np.where(k >= 0, 400.0 * (1 - np.exp(-k / 3.0)), 0.0)
    if bounce:
        # Unload completely for 20 samples, then land again.
        impact[touchdown_index + 30: touchdown_index + 50] = 0.0
    return t, force + impact


def first_crossing(force, threshold):
    return int(np.argmax(force >= threshold))


@pytest.mark.parametrize('seed', range(10))
def test_no_false_trigger_on_noise(seed):
    rng = np.random.default_rng(seed)
    detector = ContactDetector(ContactSettings(force_threshold=40.0, release_threshold=15.0,
                                               debounce_samples=1, force_rate_threshold=20000.0,
                                               force_rate_min_force=10.0))
    # 10 s of sensor noise (sigma 3 N, ~13 sigma below the threshold) and slow drift.
    for i in range(10000):
        f = rng.normal(0.0, 3.0) + 5.0 * math.sin(i * 1e-3)
        assert not detector.update(i * DT, f)


@pytest.mark.parametrize('debounce', [1, 2])
@pytest.mark.parametrize('seed', range(5))
def test_detection_within_one_sample_of_the_crossing(seed, debounce):
    t, force = noisy_touchdown(seed)
    detector = ContactDetector(ContactSettings(40.0, 15.0, debounce))
    hits = [i for i in range(len(t)) if detector.update(t[i], force[i])]
    assert len(hits) == 1
    crossing = first_crossing(force, 40.0)
    assert crossing <= hits[0] <= crossing + 1
    assert hits[0] - crossing == debounce - 1
    assert detector.touchdown_time == t[hits[0]]


def test_no_retrigger_on_bounce_until_reset():
    t, force = noisy_touchdown(1, bounce=True)
    detector = ContactDetector(ContactSettings(40.0, 15.0, 1))
    hits = [i for i in range(len(t)) if detector.update(t[i], force[i])]
    assert len(hits) == 1
    states = []
    detector.reset()
    # A leg already loaded when armed does not trigger until it has been unloaded.
    for i, f in enumerate([200.0] * 10 + [0.0] * 5 + [200.0] * 3):
        states.append(detector.update(i * DT, f))
    assert states.index(True) == 15 and sum(states) == 1


def test_force_rate_trigger_fires_before_the_level():
    detector = ContactDetector(ContactSettings(100.0, 15.0, 1, force_rate_threshold=5e4,
                                               force_rate_min_force=20.0))
    samples = [0.0, 0.0, 0.5, 30.0, 90.0, 150.0]
    hits = [i for i, f in enumerate(samples) if detector.update(i * DT, f)]
    # 0.5 -> 30 N is 29 500 N/s (below 5e4); 30 -> 90 N is 60 000 N/s above 20 N: sample 4, before
    # the level (100 N) is crossed at sample 5.
    assert hits == [4]


def imu_fall_trace(fall_start=0.2, contact=0.343, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(int(0.5 / DT)) * DT
    a = np.where((t >= fall_start) & (t < contact), 0.0, 9.81) + rng.normal(0.0, noise, len(t))
    return t, a


def test_free_fall_arms_after_min_duration_and_ignores_short_dips():
    detector = FreeFallDetector(FreeFallSettings(acceleration_threshold=3.0, min_duration=0.03))
    # A 20 ms dip (a bump, a step) does not arm.
    for i in range(100):
        az = 0.5 if 20 <= i < 40 else 9.81
        assert not detector.update(i * DT, (0.0, 0.0, az))
    t, a = imu_fall_trace(noise=0.3, seed=2)
    detector.reset()
    fired = [t[i] for i in range(len(t)) if detector.update(t[i], (0.0, 0.0, a[i]))]
    assert len(fired) == 1
    assert fired[0] == pytest.approx(0.2 + 0.03, abs=1.5 * DT)
    assert detector.fall_start == pytest.approx(0.2, abs=DT / 2)


def _confirming_sample(stamps) -> int:
    detector = FreeFallDetector(FreeFallSettings(acceleration_threshold=3.0, min_duration=0.03))
    return next(k for k, t in enumerate(stamps) if detector.update(t, (0.0, 0.0, 0.0)))


def test_free_fall_is_confirmed_on_the_same_sample_whatever_the_time_base():
    """The same fall stamped from accumulated sim time (the in-process path) and from a message's integer
    nanoseconds after a release at another time (the node set): confirmed on the same sample. Compared
    without a tolerance, 0.442 - 0.412 = 0.02999999999999997 < 0.03 confirmed it a sample later, and
    stopping_guidance's lockstep peak moved from 396.6 to 397.6 N with the release time."""
    accumulated, t = [], 0.0
    for _ in range(60):
        accumulated.append(t)
        t += DT
    assert _confirming_sample(accumulated) == 30
    for release_ns in (412_000_000, 289_000_000, 690_000_000, 1_234_000_000):
        stamps = [(release_ns + k * 1_000_000) // 10**9 + ((release_ns + k * 1_000_000) % 10**9) * 1e-9
                  for k in range(60)]
        assert _confirming_sample(stamps) == 30, release_ns


@pytest.mark.parametrize('height', [0.05, 0.1, 0.3])
def test_touchdown_speed_from_fall_time_and_drop_height_fallback(height):
    g = 9.81
    fall_time = math.sqrt(2 * height / g)
    estimator = TouchdownSpeedEstimator(g, drop_height=height, min_speed=0.05, max_speed=10.0)
    speed, source = estimator.estimate(1.0)
    assert source == 'drop_height' and speed == pytest.approx(math.sqrt(2 * g * height))
    t, a = imu_fall_trace(0.2, 0.2 + fall_time)
    detector = FreeFallDetector(FreeFallSettings(3.0, 0.02))
    touchdown = None
    for ti, ai in zip(t, a):
        if detector.confirmed:
            estimator.update(ti, ai)
        elif detector.update(ti, (0.0, 0.0, ai)):
            estimator.start_fall(detector.fall_start)
            estimator.update(ti, ai)
        if ti >= 0.2 + fall_time:
            touchdown = ti
            break
    speed, source = estimator.estimate(touchdown)
    assert source == 'imu'
    assert speed == pytest.approx(math.sqrt(2 * g * height), abs=g * 1.5 * DT)
    # A braked fall (the specific force reads 2 m/s² instead of 0) lands slower.
    braked = TouchdownSpeedEstimator(g, height, 0.05, 10.0)
    braked.start_fall(0.0)
    for i in range(1, 101):
        braked.update(i * DT, 2.0)
    # (the first interval counts from the detected fall start, assumed a clean free fall)
    assert braked.estimate(0.1)[0] == pytest.approx((g - 2.0) * 0.1, abs=g * DT)
    assert TouchdownSpeedEstimator(g, 5.0, 0.05, 3.0).estimate(0.0)[0] == 3.0
