"""The pad stiffness estimate from the first contact samples converges on synthetic contact traces of
known stiffness (a rigid leg on a Hunt-Crossley pad, sampled at 1 kHz with an unknown contact instant)."""
import numpy as np
import pytest

from leg_buffer_control.pad_estimate import PadStiffnessEstimator

G = 9.81
MASS = 19.0


def contact_trace(stiffness, beta=0.7, speed=1.4, offset=0.37e-3, n=12, noise=0.0, seed=0, dt=1e-3):
    """Samples at i dt of a contact that started ``offset`` before sample 0 (fine integration)."""
    rng = np.random.default_rng(seed)
    fine = 1e-6
    v, delta, t, samples = speed, 0.0, -offset, []
    next_sample = 0.0
    while len(samples) < n:
        f = stiffness * delta * (1.0 + beta * v)
        if t >= next_sample - 1e-12:
            samples.append((next_sample, f + rng.normal(0.0, noise)))
            next_sample += dt
        v += (G - f / MASS) * fine
        delta += v * fine
        t += fine
    return samples


@pytest.mark.parametrize('stiffness', [3.3e4, 1e5, 3e5])
@pytest.mark.parametrize('offset', [0.05e-3, 0.5e-3, 0.95e-3])
def test_estimate_converges_on_the_true_stiffness(stiffness, offset):
    samples = contact_trace(stiffness, offset=offset, n=8)
    errors = []
    for used in (3, 4, 6, 8):
        estimator = PadStiffnessEstimator(1.4, MASS, G, hunt_crossley_damping=0.7)
        for t, f in samples[:used]:
            estimator.add(t, f)
        errors.append(abs(estimator.estimate() / stiffness - 1.0))
    assert errors[-1] < 0.05                 # within 5 % after 8 samples
    assert errors[0] < 0.25                  # and usable after the first three


def test_estimate_tolerates_10x_load_cell_noise():
    for stiffness in (3.3e4, 3e5):
        samples = contact_trace(stiffness, noise=2.0, n=6, seed=1)
        estimator = PadStiffnessEstimator(1.4, MASS, G, hunt_crossley_damping=0.7)
        for t, f in samples:
            estimator.add(t, f)
        assert estimator.estimate() == pytest.approx(stiffness, rel=0.15)


def test_no_estimate_before_two_loaded_samples():
    estimator = PadStiffnessEstimator(1.4, MASS, G)
    assert estimator.estimate() is None
    estimator.add(0.0, 0.0)
    estimator.add(0.001, 60.0)
    assert estimator.estimate() is None
    with pytest.raises(ValueError):
        PadStiffnessEstimator(0.0, MASS, G)
