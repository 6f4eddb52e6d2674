"""Hip vertical velocity plan -> joint rates, with the foot pinned on the ground.

With the foot fixed, the foot position in the hip frame (Eq. 1) changes only because the hip moves:
x1 stays put (the hip slides on a vertical rail) and x2, the hip's height above the foot, changes at
the hip's vertical velocity S. So ẋ = [0, S] and the joint rates are q̇ = J⁻¹ ẋ.

Eq. 13 of the paper writes q̇ = Jᵀ S. Jᵀ maps a FORCE at the foot to joint TORQUES (Eq. 4); applied
to a velocity it gives m²/s, not rad/s, and it is not the inverse map (Jᵀ ≠ J⁻¹ except for an
orthonormal J), so the hip would not follow S. The mapping here is the velocity one.
"""
from __future__ import annotations

import numpy as np

from .kinematics import LegKinematics
from .profiles import HipProfile


class FootPinnedMapping:
    """Joint trajectory that moves the hip by a plan while the foot stays where it touched down."""

    def __init__(self, kinematics: LegKinematics, touchdown_position):
        self.kinematics = kinematics
        self.touchdown_position = np.array(touchdown_position, float)
        self.foot = kinematics.forward(self.touchdown_position)   # foot in the hip frame at touchdown
        self.knee_positive = bool(self.touchdown_position[1] >= 0.0)

    def pose(self, hip_displacement: float) -> np.ndarray:
        """Joint angles once the hip has moved ``hip_displacement`` (z up) from touchdown (Eq. 2)."""
        return self.kinematics.inverse((self.foot[0], self.foot[1] + hip_displacement),
                                       knee_positive=self.knee_positive)

    def hip_displacement(self, q) -> float:
        """Hip displacement from touchdown (z up) implied by joint angles ``q`` (Eq. 1)."""
        return float(self.kinematics.forward(q)[1] - self.foot[1])

    def joint_rates(self, q, hip_velocity: float) -> np.ndarray:
        """q̇ = J(q)⁻¹ [0, S]: the corrected Eq. 13."""
        return self.kinematics.joint_rates(q, (0.0, hip_velocity))

    def hip_velocity(self, q, joint_velocity) -> float:
        """Hip vertical velocity (z up) implied by joint rates with the foot pinned: (J q̇)_2."""
        return float(self.kinematics.jacobian(q)[1] @ np.asarray(joint_velocity, float))

    def planned_state(self, profile: HipProfile, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Planned joint angles and rates ``t`` seconds after touchdown."""
        q = self.pose(profile.displacement(t))
        return q, self.joint_rates(q, profile.velocity(t))


class CenterOfMassModel:
    """Height of the leg's centre of mass above the pinned foot as a function of the hip's
    displacement, tabulated once per touchdown (uniform links: thigh and shank masses at their
    midpoints, the hip block at the hip).

    With the foot pinned the CoM moves slower than the hip (for l1 = l2 with the foot under the
    hip, r = (m_h + 3/4 m_t + 1/4 m_s) / M times the hip height): the ground force sets the CoM's
    motion, the joint rates set the hip's, so the impact planner works on the CoM and maps back.
    """

    def __init__(self, mapping: FootPinnedMapping, hip_mass: float, thigh_mass: float,
                 shank_mass: float, max_descent: float, points: int = 33):
        self.mapping = mapping
        self.total_mass = hip_mass + thigh_mass + shank_mass
        self._masses = (hip_mass, thigh_mass, shank_mass)
        self.displacements = np.linspace(0.0, -max_descent, points)
        heights = np.array([self.height_of_pose(mapping.pose(d)) for d in self.displacements])
        self.rise = heights - heights[0]           # CoM displacement (<= 0) at each hip displacement
        if np.any(np.diff(self.rise) >= 0.0):
            raise ValueError('the centre of mass does not descend monotonically with the hip '
                             'over this stroke; the impact planner cannot map it')
        self._slopes = np.diff(self.rise) / np.diff(self.displacements)
        # Reversed (increasing) copies for np.interp; plain lists for the per-sample lookup.
        self._rise_increasing = self.rise[::-1]
        self._disp_increasing = self.displacements[::-1]
        self._rise_list = [float(r) for r in self.rise]
        self._disp_list = [float(d) for d in self.displacements]
        self._slope_list = [float(k) for k in self._slopes]

    def height_of_pose(self, q) -> float:
        """CoM height above the foot for joint angles ``q`` (Eq. 1 geometry)."""
        k = self.mapping.kinematics
        hip = float(k.forward(q)[1])                       # hip above the foot
        knee = k.l2 * float(np.cos(q[0] + q[1]))           # knee above the foot
        m_h, m_t, m_s = self._masses
        return (m_h * hip + m_t * 0.5 * (hip + knee) + m_s * 0.5 * knee) / self.total_mass

    @property
    def max_com_descent(self) -> float:
        return float(-self.rise[-1])

    def com_descent(self, hip_descent: float) -> float:
        """CoM descent (m, >= 0) for a hip descent (m, >= 0) relative to the foot."""
        return float(-np.interp(-hip_descent, self._disp_increasing, self._rise_increasing))

    def hip_displacement(self, com_displacement: float) -> tuple[float, float]:
        """(hip displacement, d(com)/d(hip)) for a CoM displacement (both z up, relative to the foot)."""
        rise, slopes = self._rise_list, self._slope_list
        if com_displacement >= 0.0:
            return 0.0, slopes[0]
        if com_displacement <= rise[-1]:
            return self._disp_list[-1], slopes[-1]
        # rise is decreasing: find the segment by bisection.
        low, high = 0, len(rise) - 1
        while high - low > 1:
            middle = (low + high) // 2
            if rise[middle] >= com_displacement:
                low = middle
            else:
                high = middle
        slope = slopes[low]
        return self._disp_list[low] + (com_displacement - rise[low]) / slope, slope
