"""The leg model: the paper's planar two-link leg (Tables 1-2, Eq. 1-5), pure Python + numpy (no rclpy).

One implementation of the leg's geometry and mass distribution for the controller, the sim and the
analysis: forward kinematics (Eq. 1), inverse kinematics (Eq. 2), the Jacobian (Eq. 5 prints its
transpose), the statics (Eq. 3, 4), the centre of mass and the link frames a TF publisher needs.

Frames:

* The paper's hip frame {x1, x2} (Eq. 1-5): fixed to the hip, x1 horizontal (backwards, against the
  direction of travel), x2 vertical and positive DOWNWARD, so the foot of a standing leg has x2 > 0 and
  x2 is the hip's height above the foot. q1 is the hip angle from the downward vertical, q2 the knee
  angle relative to the thigh; q = 0 is the leg hanging straight.
* The world (REP-103: x forward, z up) of the rig and the URDF: the leg moves in the x-z plane and both
  joints turn about +y, so a joint angle q turns a link hanging along -z to (-sin q, 0, -cos q). A hip
  frame point (x1, x2) is the world point (-x1, 0, hip_height - x2).

Scalar methods (``foot_point``, ``com_point``, ``foot_state``) take the angles as floats for the
per-sample paths and also accept numpy arrays (element-wise, for whole time series).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# The link frames of the URDF (leg_sim_bridge.urdf) in chain order; 'foot' is the centre of the foot
# sphere at the shank's tip.
WORLD_FRAME, HIP_FRAME, THIGH_FRAME, SHANK_FRAME, FOOT_FRAME = 'world', 'hip', 'thigh', 'shank', 'foot'


class UnreachableError(ValueError):
    """A foot position outside the leg's workspace (Eq. 2 has no real solution)."""


class SingularPoseError(ValueError):
    """A pose where the Jacobian cannot be inverted (knee straight or folded flat)."""


@dataclass(frozen=True)
class LinkFrame:
    """One transform of the chain: the child frame's origin and orientation in its parent frame
    (what a geometry_msgs/TransformStamped carries), world axes (x forward, z up)."""
    parent: str
    child: str
    translation: tuple[float, float, float]         # [m]
    rotation: tuple[float, float, float, float]     # unit quaternion (x, y, z, w)

    def as_matrix(self) -> np.ndarray:
        """The 4 x 4 homogeneous transform (child coordinates -> parent coordinates)."""
        x, y, z, w = self.rotation
        matrix = np.eye(4)
        matrix[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                          [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                          [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
        matrix[:3, 3] = self.translation
        return matrix


def _trig(q1, q2):
    """sin q1, cos q1, sin(q1 + q2), cos(q1 + q2): math for floats (fast per sample), numpy for arrays."""
    q12 = q1 + q2
    if isinstance(q12, np.ndarray):
        return np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
    return math.sin(q1), math.cos(q1), math.sin(q12), math.cos(q12)


def _about_y(angle: float) -> tuple[float, float, float, float]:
    half = 0.5 * float(angle)
    return (0.0, math.sin(half), 0.0, math.cos(half))


class LegGeometry:
    """The leg's lengths: Eq. 1-5 and the link frames (no masses; see ``LegModel``)."""

    def __init__(self, thigh_length: float, shank_length: float, singular_sine: float = 1e-3):
        if not (thigh_length > 0.0 and shank_length > 0.0):
            raise ValueError(f'link lengths must be positive, got thigh {thigh_length!r} m, '
                             f'shank {shank_length!r} m')
        self.l1 = float(thigh_length)
        self.l2 = float(shank_length)
        # |sin q2| below this counts as singular (det J = -l1 l2 sin q2).
        self.singular_sine = float(singular_sine)

    # -- points on the leg (Eq. 1) ------------------------------------------------------------------
    def _point(self, trig, along_thigh, along_shank):
        """Hip-frame point ``along_thigh`` of the way down the thigh plus ``along_shank`` of the way
        down the shank. Eq. 1 is (1, 1); the knee is (1, 0); a link's midpoint takes 0.5."""
        s1, c1, s12, c12 = trig
        return (along_thigh * self.l1 * s1 + along_shank * self.l2 * s12,
                along_thigh * self.l1 * c1 + along_shank * self.l2 * c12)

    def foot_point(self, q1, q2):
        """Eq. 1: foot (x1, x2) = (l1 sin q1 + l2 sin(q1 + q2), l1 cos q1 + l2 cos(q1 + q2))."""
        return self._point(_trig(q1, q2), 1.0, 1.0)

    def knee_point(self, q1, q2):
        """Knee (x1, x2) = l1 (sin q1, cos q1) in the hip frame."""
        return self._point(_trig(q1, q2), 1.0, 0.0)

    def forward(self, q) -> np.ndarray:
        """Eq. 1 as an array [x1, x2] of joint angles [q1, q2]."""
        return np.array(self.foot_point(float(q[0]), float(q[1])))

    def inverse(self, x, knee_positive: bool = True) -> np.ndarray:
        """Eq. 2: joint angles [q1, q2] that put the foot at [x1, x2].

        ``knee_positive`` picks the branch q2 >= 0 (the paper's, knee bending backwards) or q2 <= 0.
        Eq. 2's arctan(x1/x2) is written as atan2 so feet above the hip are handled too.
        Raises UnreachableError outside |l1 - l2| <= |x| <= l1 + l2.
        """
        x1, x2 = float(x[0]), float(x[1])
        angles = self.inverse_angles(x1, x2, knee_positive)
        if angles is None:
            r = math.hypot(x1, x2)
            raise UnreachableError(
                f'foot position ({x1:.4f}, {x2:.4f}) m is {r:.4f} m from the hip; the leg reaches '
                f'{abs(self.l1 - self.l2):.4f} .. {self.l1 + self.l2:.4f} m')
        return np.array(angles)

    def inverse_angles(self, x1: float, x2: float, knee_positive: bool = True):
        """Eq. 2 in floats: ``(q1, q2)``, or None where the foot is out of reach (see ``inverse``).
        Searches along a stroke call it many times on the touchdown sample (``available_stroke``,
        ``guidance_stroke``): there, with numpy arrays per pose, 40 solutions took 0.4-2 ms — a missed
        control step."""
        r2 = x1 * x1 + x2 * x2
        r = math.sqrt(r2)
        l1, l2 = self.l1, self.l2
        reach_max, reach_min = l1 + l2, abs(l1 - l2)
        tolerance = 1e-12 * reach_max
        if r > reach_max + tolerance or r < reach_min - tolerance or r == 0.0:
            return None
        cos_knee = (r2 - l1 ** 2 - l2 ** 2) / (2.0 * l1 * l2)
        cos_hip = (r2 + l1 ** 2 - l2 ** 2) / (2.0 * l1 * r)
        knee = math.acos(min(1.0, max(-1.0, cos_knee)))
        offset = math.acos(min(1.0, max(-1.0, cos_hip)))
        direction = math.atan2(x1, x2)
        if knee_positive:
            return direction - offset, knee
        return direction + offset, -knee

    # -- velocities (J = d[x1, x2]/d[q1, q2]) ---------------------------------------------------------
    def _jacobian_entries(self, trig):
        s1, c1, s12, c12 = trig
        return ((self.l1 * c1 + self.l2 * c12, self.l2 * c12),
                (-(self.l1 * s1 + self.l2 * s12), -self.l2 * s12))

    def jacobian_entries(self, q1, q2):
        """((J11, J12), (J21, J22)) for floats or element-wise for arrays of poses."""
        return self._jacobian_entries(_trig(q1, q2))

    def jacobian(self, q) -> np.ndarray:
        """J = d[x1, x2]/d[q1, q2]; the paper's Eq. 5 matrix is its transpose."""
        return np.array(self._jacobian_entries(_trig(float(q[0]), float(q[1]))))

    def jacobian_transpose(self, q) -> np.ndarray:
        """Eq. 5 as printed."""
        return self.jacobian(q).T

    def foot_state(self, q1, q2, rate1, rate2):
        """Foot (x1, x2) (Eq. 1) and its velocity relative to the hip (J q̇), from one evaluation of
        the angles' sines and cosines (the sim's pad model calls this every substep)."""
        trig = _trig(q1, q2)
        x1, x2 = self._point(trig, 1.0, 1.0)
        (a, b), (c, d) = self._jacobian_entries(trig)
        return x1, x2, a * rate1 + b * rate2, c * rate1 + d * rate2

    def check_invertible(self, q) -> None:
        if abs(math.sin(float(q[1]))) < self.singular_sine:
            raise SingularPoseError(
                f'knee angle {float(q[1]):.4f} rad is singular (straight or folded leg): '
                'no joint rates realise an arbitrary foot velocity')

    def joint_rates(self, q, foot_velocity) -> np.ndarray:
        """q̇ = J⁻¹ ẋ: joint rates that move the foot (relative to the hip) at ``foot_velocity``."""
        self.check_invertible(q)
        (a, b), (c, d) = self._jacobian_entries(_trig(float(q[0]), float(q[1])))
        det = a * d - b * c           # = -l1 l2 sin q2
        v1, v2 = float(foot_velocity[0]), float(foot_velocity[1])
        return np.array([(d * v1 - b * v2) / det, (-c * v1 + a * v2) / det])

    # -- statics (Eq. 3, 4) ---------------------------------------------------------------------------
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

    # -- link frames ----------------------------------------------------------------------------------
    def link_frames(self, q, hip_height: float = 0.0) -> tuple[LinkFrame, ...]:
        """world -> hip -> thigh -> shank -> foot for joint angles ``q`` and the hip ``hip_height``
        above the world origin (the rail position), as in the URDF: the hip block only translates,
        each joint turns its child about +y at its origin, the knee sits l1 below the hip along the
        thigh and the foot centre l2 below the knee along the shank."""
        return (
            LinkFrame(WORLD_FRAME, HIP_FRAME, (0.0, 0.0, float(hip_height)), (0.0, 0.0, 0.0, 1.0)),
            LinkFrame(HIP_FRAME, THIGH_FRAME, (0.0, 0.0, 0.0), _about_y(q[0])),
            LinkFrame(THIGH_FRAME, SHANK_FRAME, (0.0, 0.0, -self.l1), _about_y(q[1])),
            LinkFrame(SHANK_FRAME, FOOT_FRAME, (0.0, 0.0, -self.l2), (0.0, 0.0, 0.0, 1.0)),
        )


class LegModel(LegGeometry):
    """The whole leg: lengths l1, l2 [m] (Table 1) and the masses [kg] of the hip block, the thigh
    and the shank with its foot (Table 2). The links are uniform (each link's mass at its midpoint),
    the hip block's at the hip."""

    def __init__(self, thigh_length: float, shank_length: float, hip_mass: float, thigh_mass: float,
                 shank_mass: float, singular_sine: float = 1e-3):
        super().__init__(thigh_length, shank_length, singular_sine)
        masses = (hip_mass, thigh_mass, shank_mass)
        if not all(m >= 0.0 for m in masses) or not sum(masses) > 0.0:
            raise ValueError(f'link masses must be >= 0 with a positive total, got {masses!r} kg')
        self.hip_mass, self.thigh_mass, self.shank_mass = (float(m) for m in masses)
        self.total_mass = self.hip_mass + self.thigh_mass + self.shank_mass

    @classmethod
    def from_leg(cls, leg) -> 'LegModel':
        """From a ``leg_common.leg_config.LegConfig`` (the one place that couples the two)."""
        return cls(leg.thigh_length, leg.shank_length, leg.hip_mass, leg.thigh_mass, leg.shank_mass)

    def _com(self, trig):
        thigh = self._point(trig, 0.5, 0.0)
        shank = self._point(trig, 1.0, 0.5)
        m_t, m_s, total = self.thigh_mass, self.shank_mass, self.total_mass
        return ((m_t * thigh[0] + m_s * shank[0]) / total,
                (m_t * thigh[1] + m_s * shank[1]) / total)

    def com_point(self, q1, q2):
        """The leg's centre of mass (x1, x2) in the hip frame (x2: its depth below the hip)."""
        return self._com(_trig(q1, q2))

    def com_height_above_foot(self, q1, q2):
        """Height of the centre of mass above the foot (Eq. 1 geometry): foot depth less CoM depth."""
        trig = _trig(q1, q2)
        return self._point(trig, 1.0, 1.0)[1] - self._com(trig)[1]
