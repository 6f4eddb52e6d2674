"""The Hunt-Crossley foot pad on its own: force law, no jump at first contact, no pull, friction."""
from __future__ import annotations

import math

import pytest

from leg_sim_bridge.foot_contact import HuntCrossleyFoot

K, BETA, MU = 1e5, 0.4, 0.8


def pad(k_t=1e5, c_t=0.0):
    return HuntCrossleyFoot(K, BETA, MU, k_t, c_t)


def test_no_force_in_the_air_and_hunt_crossley_law_in_contact():
    foot = pad()
    assert not foot.force(0.0, 0.001, 0.0, -1.4).in_contact
    contact = foot.force(0.0, -0.002, 0.0, -1.0)       # 2 mm deep, compressing at 1 m/s
    assert contact.normal == pytest.approx(K * 0.002 * (1.0 + BETA * 1.0))
    assert contact.penetration == pytest.approx(0.002)


def test_force_starts_from_zero_at_first_contact_even_at_speed():
    # A Kelvin-Voigt pad would push c v at once; this one grows with the compression.
    foot = pad()
    forces = [foot.force(0.0, -depth, 0.0, -3.0).normal for depth in (1e-6, 1e-4, 1e-3)]
    assert forces[0] < 0.5 and forces[0] < forces[1] < forces[2]


def test_the_pad_never_pulls_on_a_fast_rebound():
    foot = pad()
    contact = foot.force(0.0, -0.001, 0.0, 1.0 / BETA + 1.0)   # 1 + beta vz < 0
    assert contact.normal == 0.0 and not contact.in_contact


def test_stick_spring_then_coulomb_slide_moves_the_anchor():
    foot = pad(k_t=1e5)
    foot.force(0.010, -0.002, 0.0, 0.0)                  # touches at x = 10 mm: the anchor
    stick = foot.force(0.0101, -0.002, 0.0, 0.0)         # 0.1 mm along: 10 N < mu F_n = 160 N
    assert stick.tangential == pytest.approx(-10.0)
    slide = foot.force(0.015, -0.002, 0.0, 0.0)          # 5 mm: 500 N > 160 N -> slides
    assert slide.tangential == pytest.approx(-MU * K * 0.002)
    assert foot.anchor == pytest.approx(0.015 - MU * K * 0.002 / 1e5)
    assert foot.force(0.0, 0.001, 0.0, 0.0).normal == 0.0 and foot.anchor is None  # lift-off


@pytest.mark.parametrize('name, args', [('stiffness', (0.0, BETA, MU, 1e5, 0.0)),
                                        ('damping', (K, -1.0, MU, 1e5, 0.0)),
                                        ('tangential_damping', (K, BETA, MU, 1e5, float('nan')))])
def test_bad_values_are_refused_by_name(name, args):
    with pytest.raises(ValueError, match=name):
        HuntCrossleyFoot(*args)


def test_the_damping_rate_is_capped_and_the_law_is_unchanged_below_the_cap():
    foot = pad()                                   # k beta delta = 80 N s/m at 2 mm
    assert foot.damping_rate(0.002) == pytest.approx(80.0) and foot.damping_rate(-0.001) == 0.0
    assert foot.force(0.0, -0.002, 0.0, -1.0, 50.0).normal == pytest.approx(K * 0.002 + 50.0 * 1.0)
    assert foot.force(0.0, -0.001, 0.0, -1.0, 50.0).normal == K * 0.001 * (1.0 + BETA * 1.0)   # 40 < 50


def _settle(limit, mass=0.8, k=12210.0, beta=4.34, load=440.0, dt=1e-3, steps=300):
    """A mass on the pad under a constant load, stepped explicitly as the rig steps it (the force from the
    state at the step's start): the last 100 normal forces."""
    foot = HuntCrossleyFoot(k, beta, 0.7, 1e5, 0.0)
    z, v, forces = -load / k, -0.05, []
    for _ in range(steps):
        normal = foot.force(0.0, z, 0.0, v, limit).normal
        v += (normal - load) / mass * dt
        z += v * dt
        forces.append(normal)
    return forces[-100:]


def test_soft_soil_under_load_settles_with_the_cap_where_the_explicit_damper_chatters():
    """Forest soil (β 4.3 s/m) under 440 N: c_n = β F ≈ 1.9 kN s/m, c_n dt / m = 2.4 for 0.8 kg at 1 kHz.
    Uncapped the force alternates between zero and twice the load from one step to the next (the
    period-2 cycle the robustness set counted as airborne time); capped at m / dt it carries the load."""
    chatter = _settle(math.inf)
    assert sum(f == 0.0 for f in chatter) > 20 and max(chatter) > 1.8 * 440.0
    settled = _settle(0.8 / 1e-3)
    assert min(settled) == pytest.approx(440.0, rel=1e-3) and max(settled) == pytest.approx(440.0, rel=1e-3)
