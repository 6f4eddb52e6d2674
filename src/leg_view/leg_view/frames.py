"""The leg's TF tree from its joint states (pure: no rclpy), the frames of the generated URDF.

Tree (REP-105 style, z up; the leg moves in the world x-z plane and both joints turn about +y):

    world -> rail (static: the rail's foot, on the ground below the hip)
    rail -> hip (rail_joint: z = hip height above the ground)
    hip -> thigh (hip_joint: rotation q1 about +y)
    thigh -> shank (knee_joint: z = -l1, rotation q2 about +y)
    shank -> foot (static: z = -l2, the foot sphere's centre = the Eq. 1 foot point)
    shank -> foot_load_cell (static: the load cell at the top of the foot; its +z runs up the shank,
                             so the axial compression F_r of /foot_force is +force.z in this frame)

A joint angle q about +y turns a link hanging along -z to (-sin q, 0, -cos q): with x1 = -x and
x2 = -z the foot is at x1 = l1 sin q1 + l2 sin(q1 + q2), x2 = l1 cos q1 + l2 cos(q1 + q2) below
the hip, the paper's Eq. 1.

The moving and the foot's transforms are the shared leg model's link frames
(``leg_common.leg_model.LegGeometry.link_frames``, the URDF's chain); this module adds the rail
between the world and the hip and the load cell's frame, and splits fixed from moving joints.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from leg_common.leg_model import FOOT_FRAME, WORLD_FRAME, LegGeometry

WORLD, RAIL, HIP, THIGH, SHANK, FOOT, FOOT_LOAD_CELL = (
    'world', 'rail', 'hip', 'thigh', 'shank', 'foot', 'foot_load_cell')
RAIL_JOINT = 'rail_joint'
IDENTITY = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class FrameTransform:
    """Pose of ``child`` in ``parent``: translation [m] and unit quaternion (x, y, z, w)."""
    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float] = IDENTITY


def about_y(angle: float) -> tuple[float, float, float, float]:
    half = 0.5 * angle
    return (0.0, math.sin(half), 0.0, math.cos(half))


def _transform(frame) -> FrameTransform:
    """A leg-model link frame; its world -> hip becomes rail -> hip (the rail's foot is the world
    origin, so the translation is the same)."""
    parent = RAIL if frame.parent == WORLD_FRAME else frame.parent
    return FrameTransform(parent, frame.child, tuple(frame.translation), tuple(frame.rotation))


def static_transforms(geometry: LegGeometry, foot_radius: float) -> list[FrameTransform]:
    """The fixed joints (for /tf_static): world -> rail, shank -> foot, shank -> foot_load_cell."""
    (foot,) = [f for f in geometry.link_frames((0.0, 0.0)) if f.child == FOOT_FRAME]
    x, y, z = foot.translation
    return [FrameTransform(WORLD, RAIL, (0.0, 0.0, 0.0)), _transform(foot),
            FrameTransform(SHANK, FOOT_LOAD_CELL, (x, y, z + foot_radius))]


def link_transforms(geometry: LegGeometry, hip_height: float, hip_angle: float,
                    knee_angle: float) -> list[FrameTransform]:
    """The moving joints (for /tf): rail -> hip -> thigh -> shank (the leg model's link frames)."""
    return [_transform(f) for f in geometry.link_frames((hip_angle, knee_angle), hip_height)
            if f.child != FOOT_FRAME]


def hip_height_on_ground(geometry: LegGeometry, foot_radius: float, hip_angle: float,
                         knee_angle: float) -> float:
    """Hip height with the foot on the ground (Eq. 1's x2 + the foot radius): the rail's height when
    nothing measures it."""
    return float(geometry.forward((hip_angle, knee_angle))[1]) + foot_radius


class LegFrames:
    """Joint states (+ rail odometry) -> the moving transforms, for one leg's geometry."""

    def __init__(self, thigh_length: float, shank_length: float, foot_radius: float,
                 joint_names: tuple[str, str] = ('hip_joint', 'knee_joint')):
        self.thigh_length, self.shank_length, self.foot_radius = thigh_length, shank_length, foot_radius
        self.geometry = LegGeometry(thigh_length, shank_length)
        self.joint_names = tuple(joint_names)
        self.hip_height_source = 'none'

    @classmethod
    def from_config(cls, leg, sim) -> 'LegFrames':
        return cls(leg.thigh_length, leg.shank_length, sim.foot_radius, leg.joint_names)

    def static(self) -> list[FrameTransform]:
        return static_transforms(self.geometry, self.foot_radius)

    def moving(self, positions: Mapping[str, float],
               odometry_height: float | None = None) -> list[FrameTransform] | None:
        """Transforms for joint positions by name; None if an actuated joint is missing or not finite.

        Hip height: ``rail_joint`` of the joint states (the sim), else the rail odometry, else the
        height that puts the foot on the ground (a robot without a rail sensor).
        """
        try:
            q1, q2 = (float(positions[name]) for name in self.joint_names)
        except KeyError:
            return None
        if not (math.isfinite(q1) and math.isfinite(q2)):
            return None
        height = positions.get(RAIL_JOINT)
        if height is not None and math.isfinite(height):
            self.hip_height_source = RAIL_JOINT
        elif odometry_height is not None and math.isfinite(odometry_height):
            height, self.hip_height_source = odometry_height, 'odometry'
        else:
            height = hip_height_on_ground(self.geometry, self.foot_radius, q1, q2)
            self.hip_height_source = 'foot_on_ground'
        return link_transforms(self.geometry, float(height), q1, q2)


def compose(chain: list[FrameTransform], target: str, root: str = WORLD) -> tuple[tuple, tuple]:
    """Pose of ``target`` in ``root`` through ``chain`` (translation, quaternion): for tests and users."""
    by_child = {t.child: t for t in chain}
    path = []
    frame = target
    while frame != root:
        if frame not in by_child:
            raise KeyError(f'no transform to {frame!r} on the way to {root!r}')
        path.append(by_child[frame])
        frame = by_child[frame].parent
    position, rotation = (0.0, 0.0, 0.0), IDENTITY
    for step in reversed(path):
        position = _add(position, _rotate(rotation, step.translation))
        rotation = _multiply(rotation, step.rotation)
    return position, rotation


def _multiply(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def _rotate(q, v):
    x, y, z, w = _multiply(_multiply(q, (v[0], v[1], v[2], 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


class Throttle:
    """At most one event per ``period`` of message time (0 = every one); a jump back in time (a new
    trial, a reset sim clock) restarts it."""

    def __init__(self, period: float):
        self.period_ns = int(round(period * 1e9))
        self._last: int | None = None

    def due(self, stamp_ns: int) -> bool:
        if self._last is not None and self._last <= stamp_ns < self._last + self.period_ns:
            return False
        self._last = stamp_ns
        return True
