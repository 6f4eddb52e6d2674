"""Terrain table and command delay on their own (no PyBullet)."""
from __future__ import annotations

import numpy as np
import pytest

from leg_sim_bridge.command_delay import CommandDelay
from leg_sim_bridge.terrain import TERRAINS, draw_terrain, terrain_contact, terrain_names


def test_every_named_terrain_has_its_nominal_inside_its_range_and_softer_grounds_are_softer():
    assert set(terrain_names()) == {'concrete', 'wood', 'rubber_mat', 'grass_over_soil', 'forest_soil'}
    k = {name: terrain_contact(name).stiffness for name in terrain_names()}
    assert k['concrete'] >= k['wood'] > k['rubber_mat'] > k['grass_over_soil'] > k['forest_soil']
    beta = {name: terrain_contact(name).hunt_crossley_damping for name in terrain_names()}
    assert beta['forest_soil'] > beta['concrete']          # soil hardly rebounds


def test_concrete_is_the_rigs_former_default_pad():
    c = terrain_contact('concrete')
    assert c.as_overrides() == {'contact.stiffness': 1e5, 'contact.hunt_crossley_damping': 0.7,
                                'contact.lateral_friction': 0.8}


def test_random_terrain_is_reproducible_with_its_seed_and_stays_in_range():
    draws = [draw_terrain(np.random.default_rng(7)) for _ in range(2)]
    assert draws[0] == draws[1]
    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(200):
        c = draw_terrain(rng, ('grass_over_soil', 'forest_soil'))
        t = TERRAINS[c.name]
        seen.add(c.name)
        assert t.stiffness.low <= c.stiffness <= t.stiffness.high
        assert t.lateral_friction.low <= c.lateral_friction <= t.lateral_friction.high
    assert seen == {'grass_over_soil', 'forest_soil'}


def test_unknown_terrain_is_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match="unknown terrain 'ice'.*concrete"):
        terrain_contact('ice')
    with pytest.raises(ValueError, match='ice'):
        draw_terrain(np.random.default_rng(0), ['concrete', 'ice'])


def test_fixed_delay_shifts_every_command_by_its_steps_and_holds_before():
    d = CommandDelay([2])
    d.reset('hold')
    applied = [d.push(k, f'c{k}') for k in range(5)]
    assert applied == ['hold', 'hold', 'c0', 'c1', 'c2']


def test_zero_delay_applies_each_command_at_once():
    d = CommandDelay([0])
    d.reset()
    assert [d.push(k, k) for k in range(4)] == [0, 1, 2, 3]


def test_drawn_delays_are_seeded_in_order_and_follow_the_histogram():
    def run(seed):
        d = CommandDelay([0, 1, 3], [0.5, 0.3, 0.2], seed=seed)
        d.reset(-1)
        return [d.push(k, k) for k in range(2000)]
    a, b = run(5), run(5)
    assert a == b and a != run(6)
    assert all(x <= y for x, y in zip(a, a[1:]))           # never out of order (CAN is FIFO)
    lag = np.array([k - v for k, v in enumerate(a) if v >= 0])
    assert lag.max() <= 3 and 0.3 < np.mean(lag == 0) < 0.7


@pytest.mark.parametrize('steps, weights', [([], None), ([-1], None), ([1, 2], [1.0]),
                                            ([1, 2], [0.0, 0.0])])
def test_bad_delay_specs_are_refused(steps, weights):
    with pytest.raises(ValueError, match='delay'):
        CommandDelay(steps, weights)
