"""Planar two-link leg kinematics and statics of the paper (Eq. 1-5), in the paper's hip frame.

Frame {x1, x2} is fixed to the hip: x1 horizontal, x2 vertical and positive DOWNWARD, so the foot
of a standing leg has x2 > 0 and x2 is the hip's height above the foot. q1 is the hip angle from
the downward vertical, q2 the knee angle relative to the thigh (Eq. 1).
"""
from __future__ import annotations

import math

import numpy as np


class UnreachableError(ValueError):
    """A foot position outside the leg's workspace (Eq. 2 has no real solution)."""


class SingularPoseError(ValueError):
    """A pose where the Jacobian cannot be inverted (knee straight or folded flat)."""


class LegKinematics:
    """Eq. 1-5 for thigh length ``l1`` and shank length ``l2`` (metres)."""

    def __init__(self, thigh_length: float, shank_length: float, singular_sine: float = 1e-3):
        if thigh_length <= 0.0 or shank_length <= 0.0:
            raise ValueError('link lengths must be positive')
        self.l1 = float(thigh_length)
        self.l2 = float(shank_length)
        # |sin q2| below this counts as singular (det J = -l1 l2 sin q2).
        self.singular_sine = float(singular_sine)

    @classmethod
    def from_leg(cls, leg) -> 'LegKinematics':
        """From a ``leg_common.leg_config.LegConfig``."""
        return cls(leg.thigh_length, leg.shank_length)

    def forward(self, q) -> np.ndarray:
        """Eq. 1: foot position [x1, x2] of joint angles [q1, q2]."""
        q1, q2 = float(q[0]), float(q[1])
        q12 = q1 + q2
        return np.array([self.l1 * math.sin(q1) + self.l2 * math.sin(q12),
                         self.l1 * math.cos(q1) + self.l2 * math.cos(q12)])

    def inverse(self, x, knee_positive: bool = True) -> np.ndarray:
        """Eq. 2: joint angles [q1, q2] that put the foot at [x1, x2].

        ``knee_positive`` picks the branch q2 >= 0 (the paper's, knee bending backwards) or q2 <= 0.
        Eq. 2's arctan(x1/x2) is written as atan2 so feet above the hip are handled too.
        Raises UnreachableError outside |l1 - l2| <= |x| <= l1 + l2.
        """
        x1, x2 = float(x[0]), float(x[1])
        r2 = x1 * x1 + x2 * x2
        r = math.sqrt(r2)
        reach_max, reach_min = self.l1 + self.l2, abs(self.l1 - self.l2)
        tolerance = 1e-12 * reach_max
        if r > reach_max + tolerance or r < reach_min - tolerance or r == 0.0:
            raise UnreachableError(
                f'foot position ({x1:.4f}, {x2:.4f}) m is {r:.4f} m from the hip; the leg reaches '
                f'{reach_min:.4f} .. {reach_max:.4f} m')
        cos_knee = (r2 - self.l1 ** 2 - self.l2 ** 2) / (2.0 * self.l1 * self.l2)
        cos_hip = (r2 + self.l1 ** 2 - self.l2 ** 2) / (2.0 * self.l1 * r)
        knee = math.acos(min(1.0, max(-1.0, cos_knee)))
        offset = math.acos(min(1.0, max(-1.0, cos_hip)))
        direction = math.atan2(x1, x2)
        if knee_positive:
            return np.array([direction - offset, knee])
        return np.array([direction + offset, -knee])

    def jacobian(self, q) -> np.ndarray:
        """J = d[x1, x2]/d[q1, q2]; the paper's Eq. 5 matrix is its transpose."""
        q1, q2 = float(q[0]), float(q[1])
        q12 = q1 + q2
        c1, s1, c12, s12 = math.cos(q1), math.sin(q1), math.cos(q12), math.sin(q12)
        return np.array([[self.l1 * c1 + self.l2 * c12, self.l2 * c12],
                         [-(self.l1 * s1 + self.l2 * s12), -self.l2 * s12]])

    def jacobian_transpose(self, q) -> np.ndarray:
        """Eq. 5 as printed."""
        return self.jacobian(q).T

    def check_invertible(self, q) -> None:
        if abs(math.sin(float(q[1]))) < self.singular_sine:
            raise SingularPoseError(
                f'knee angle {float(q[1]):.4f} rad is singular (straight or folded leg): '
                'no joint rates realise an arbitrary foot velocity')

    def joint_rates(self, q, foot_velocity) -> np.ndarray:
        """q̇ = J⁻¹ ẋ: joint rates that move the foot (relative to the hip) at ``foot_velocity``."""
        self.check_invertible(q)
        q1, q2 = float(q[0]), float(q[1])
        q12 = q1 + q2
        c1, s1, c12, s12 = math.cos(q1), math.sin(q1), math.cos(q12), math.sin(q12)
        a, b = self.l1 * c1 + self.l2 * c12, self.l2 * c12
        c, d = -(self.l1 * s1 + self.l2 * s12), -self.l2 * s12
        det = a * d - b * c           # = -l1 l2 sin q2
        v1, v2 = float(foot_velocity[0]), float(foot_velocity[1])
        return np.array([(d * v1 - b * v2) / det, (-c * v1 + a * v2) / det])

    def shank_angle(self, q) -> float:
        """Angle of the shank from the downward vertical, q1 + q2 (positive: foot toward +x1)."""
        return float(q[0]) + float(q[1])

    def split_axial_force(self, q, axial_force: float) -> tuple[float, float]:
        """Eq. 3: (normal F_r', tangential F_r'') parts of the shank's axial load F_r.

        Eq. 3 writes the angle between the shank and the ground as q1; in the joint angles of Eq. 1
        that inclination is pi/2 - (q1 + q2), so F_r' = cos(q1 + q2) F_r and F_r'' = sin(q1 + q2) F_r.
        """
        inclination = math.pi / 2.0 - self.shank_angle(q)
        return (math.cos(math.pi / 2.0 - inclination) * axial_force,
                math.sin(math.pi / 2.0 - inclination) * axial_force)

    def foot_force_from_axial(self, q, axial_force: float) -> np.ndarray:
        """Force the foot applies to the ground, [x1, x2] components, for a compressive axial load.

        The load acts along the shank, from the knee toward the foot (x2 down: pushing down is +x2).
        """
        phi = self.shank_angle(q)
        return axial_force * np.array([math.sin(phi), math.cos(phi)])

    def joint_torques(self, q, foot_force) -> np.ndarray:
        """Eq. 4: τ = Jᵀ F, the joint torques with which the foot pushes on the ground with ``foot_force``.

        By virtual work τ·δq = F·δx; in a static stance the motors supply these torques.
        """
        return self.jacobian(q).T @ np.asarray(foot_force, float)
