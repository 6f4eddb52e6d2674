"""The Hunt-Crossley foot pad on its own: force law, no jump at first contact, no pull, friction."""
from __future__ import annotations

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
