"""Named ground types for the rig's Hunt-Crossley foot pad (pure Python, no rclpy).

Each terrain gives the contact law of ``foot_contact.HuntCrossleyFoot`` its three numbers for the rubber
foot on that ground - stiffness k (foot pad in series with the ground under it), Hunt-Crossley damping
beta and Coulomb friction mu - as a nominal value and a plausible range. The figures and where each one
comes from are in docs/leg_sim_bridge.md ("Terrain"); the hard grounds are the foot pad itself (the
ground is 100-1000 x stiffer), the soft ones are dominated by the ground.

``terrain_contact(name)`` is the nominal contact; ``draw_terrain(rng, names)`` picks a terrain and draws
every value uniformly in its range, so a trial's ground is random but reproducible from its seed.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class Span:
    nominal: float
    low: float
    high: float

    def __post_init__(self):
        if not self.low <= self.nominal <= self.high:
            raise ValueError(f'nominal {self.nominal!r} outside [{self.low!r}, {self.high!r}]')

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class Terrain:
    name: str
    stiffness: Span                # [N/m] pad + ground in series
    hunt_crossley_damping: Span    # [s/m]
    lateral_friction: Span         # [-]
    description: str = ''


@dataclass(frozen=True)
class TerrainContact:
    """The values one trial's pad uses (the sim's contact.stiffness, .hunt_crossley_damping,
    .lateral_friction)."""
    name: str
    stiffness: float
    hunt_crossley_damping: float
    lateral_friction: float

    def as_overrides(self) -> dict:
        return {'contact.stiffness': self.stiffness,
                'contact.hunt_crossley_damping': self.hunt_crossley_damping,
                'contact.lateral_friction': self.lateral_friction}


TERRAINS: dict[str, Terrain] = {t.name: t for t in (
    Terrain('concrete', Span(1.0e5, 0.95e5, 1.0e5), Span(0.7, 0.5, 0.9), Span(0.8, 0.6, 0.85),
            'rubber foot on dry concrete: the pad alone (concrete ~33 GPa is rigid beside it)'),
    Terrain('wood', Span(0.97e5, 0.9e5, 1.0e5), Span(0.8, 0.6, 1.0), Span(0.6, 0.5, 0.7),
            'rubber foot on a wooden floor or log: the pad, wood across the grain ~0.5-1 GPa'),
    Terrain('rubber_mat', Span(6.5e4, 4.5e4, 8.0e4), Span(1.0, 0.8, 1.5), Span(1.0, 0.9, 1.2),
            'a 15 mm rubber mat (~4 MPa) in series with the pad; rubber on rubber'),
    Terrain('grass_over_soil', Span(3.0e4, 1.5e4, 5.0e4), Span(2.0, 1.0, 3.0), Span(0.45, 0.35, 0.6),
            'turf on topsoil: the ground sets k (~6 mm static sinkage), mostly plastic, slippery'),
    Terrain('forest_soil', Span(1.5e4, 0.5e4, 3.0e4), Span(3.0, 2.0, 5.0), Span(0.6, 0.5, 0.8),
            'litter and humus over loam: soft (~12 mm static sinkage), nearly no rebound'),
)}


def terrain_names() -> tuple[str, ...]:
    return tuple(TERRAINS)


def _terrain(name: str) -> Terrain:
    try:
        return TERRAINS[name]
    except KeyError:
        raise ValueError(f"unknown terrain {name!r}; known: {', '.join(TERRAINS)}") from None


def terrain_contact(name: str) -> TerrainContact:
    """The nominal contact of a named terrain."""
    t = _terrain(name)
    return TerrainContact(t.name, t.stiffness.nominal, t.hunt_crossley_damping.nominal,
                          t.lateral_friction.nominal)


def draw_terrain(rng: np.random.Generator, names: Sequence[str] | None = None) -> TerrainContact:
    """A terrain picked uniformly from ``names`` (default: all), each value uniform in its range."""
    names = tuple(names) if names else terrain_names()
    for name in names:
        _terrain(name)
    t = TERRAINS[names[int(rng.integers(len(names)))]]
    return TerrainContact(t.name, t.stiffness.draw(rng), t.hunt_crossley_damping.draw(rng),
                          t.lateral_friction.draw(rng))
