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

from leg_common.leg_model import LegModel


class FootPinnedMapping:
    """Joint trajectory that moves the hip by a plan while the foot stays where it touched down."""

    def __init__(self, model: LegModel, touchdown_position):
        self.model = model
        self.touchdown_position = np.array(touchdown_position, float)
        self.foot = model.forward(self.touchdown_position)   # foot in the hip frame at touchdown
        self.knee_positive = bool(self.touchdown_position[1] >= 0.0)

    def pose(self, hip_displacement: float) -> np.ndarray:
        """Joint angles once the hip has moved ``hip_displacement`` (z up) from touchdown (Eq. 2)."""
        return self.model.inverse((self.foot[0], self.foot[1] + hip_displacement),
                                  knee_positive=self.knee_positive)

    def joint_rates(self, q, hip_velocity: float) -> np.ndarray:
        """q̇ = J(q)⁻¹ [0, S]: the corrected Eq. 13."""
        return self.model.joint_rates(q, (0.0, hip_velocity))


class CenterOfMassModel:
    """Height of the leg's centre of mass above the pinned foot as a function of the hip's
    displacement, tabulated once per touchdown (``LegModel.com_height_above_foot`` of the poses
    that Eq. 2 gives for each hip displacement).

    With the foot pinned the CoM moves slower than the hip (for l1 = l2 with the foot under the
    hip, r = (m_h + 3/4 m_t + 1/4 m_s) / M times the hip height): the ground force sets the CoM's
    motion, the joint rates set the hip's, so the impact planner works on the CoM and maps back.
    """

    def __init__(self, mapping: FootPinnedMapping, max_descent: float, points: int = 33):
        self.mapping = mapping
        model = mapping.model
        self.total_mass = model.total_mass
        self.displacements = np.linspace(0.0, -max_descent, points)
        heights = np.array([model.com_height_above_foot(*mapping.pose(d)) for d in self.displacements])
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
