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
