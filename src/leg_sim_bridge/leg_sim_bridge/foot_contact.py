"""Foot-ground contact force of the rubber foot pad (pure Python, stepped by the rig).

Normal force: Hunt-Crossley, F_n = k δ (1 + β δ̇) for a pad compression δ > 0 (0 otherwise, and never
pulling: F_n >= 0). Unlike a linear spring-damper (Kelvin-Voigt, F = k δ + c δ̇, PyBullet's own soft
contact) the dissipative term grows with the compression, so the force starts from ZERO at first
contact instead of jumping to c·v in the first instant: a Kelvin-Voigt pad hands every strategy the
same c·v spike before any controller can act (1033 N of a 1660 N unbuffered peak with c = 1000 N s/m
at 1.4 m/s), which is a property of the model, not of rubber (Hunt & Crossley 1975; Gilardi & Sharf
2002). β sets the energy lost in an impact: the coefficient of restitution is about
e ≈ 1 - (2/3) β v at impact speed v (so β = 0.7 s/m gives e ≈ 0.35 at 1.4 m/s with the joints held).

Tangential force: a stick spring-damper anchored where the foot touched, F_t = -k_t (x - x_a) - c_t ẋ,
capped at the Coulomb limit μ F_n; beyond it the foot slides and the anchor follows.

Explicit in time (the rig evaluates it from the state at the start of each physics step): stable
for k dt² / m_eff < 4 and c_t dt / m_eff < 2 with the smallest effective mass at the foot (about
1 kg for the free shank), i.e. up to ~1e6 N/m at 1 kHz — and for the normal damping too, whose rate
c_n = k β δ = β F_spring grows with the load: c_n dt / m_eff < 2. Soft soil breaks that one in the stand
after a stop: β 4.3 s/m under ~440 N gives c_n ≈ 1.9 kN s/m, c_n dt / m_eff ≈ 1.9 at 1 kHz, and the
contact force alternates between zero and a load from one step to the next (a period-2 cycle of the
integration, counted as airborne time: the robustness set's scenario 97). Hence ``damping_rate_limit``
of ``force``: the rig caps c_n at m_eff / dt (m_eff the foot's effective mass along the normal with the
joints free, from the rig's mass matrix; dt the substep), the most damping an explicit step can apply
without reversing the foot's normal motion within the step — where a damper that strong would in fact
stop that motion within the step, which the cap then does. Below the cap the law is unchanged (the
default pad's impact: c_n ≈ 0.35 kN s/m against m_eff / dt ≈ 3 kN s/m at 1 kHz).
"""
from __future__ import annotations

import math
from typing import NamedTuple


class ContactForce(NamedTuple):
    """Ground on foot, world axes (x forward, z up) [N]; ``penetration`` [m] > 0 when touching.
    (A NamedTuple: one is made every physics step, and it is 4x cheaper than a dataclass.)"""
    tangential: float
    normal: float
    penetration: float

    @property
    def in_contact(self) -> bool:
        return self.normal > 0.0


NO_CONTACT = ContactForce(0.0, 0.0, 0.0)


class HuntCrossleyFoot:
    """Pad contact with a flat ground at z = 0; keeps the friction anchor between calls."""

    def __init__(self, stiffness: float, damping: float, friction: float,
                 tangential_stiffness: float, tangential_damping: float):
        for name, value, low in (('stiffness', stiffness, 1e-9), ('damping', damping, 0.0),
                                 ('friction', friction, 0.0),
                                 ('tangential_stiffness', tangential_stiffness, 1e-9),
                                 ('tangential_damping', tangential_damping, 0.0)):
            if not (math.isfinite(value) and value >= low):
                raise ValueError(f'{name} must be a finite number >= {low:g}, got {value!r}')
        self.k, self.beta, self.mu = stiffness, damping, friction
        self.k_t, self.c_t = tangential_stiffness, tangential_damping
        self.anchor: float | None = None

    def reset(self, anchor: float | None = None) -> None:
        """Forget the friction anchor (a drop), or pin it (standing at ``anchor``)."""
        self.anchor = anchor

    def damping_rate(self, penetration: float) -> float:
        """[N s/m] c_n = k β δ, the normal force's rate in the compression speed."""
        return self.k * penetration * self.beta if penetration > 0.0 else 0.0

    def force(self, x: float, z: float, vx: float, vz: float,
              damping_rate_limit: float = math.inf) -> ContactForce:
        """Force for the pad's lowest point at (x, z) moving at (vx, vz); updates the anchor.
        ``damping_rate_limit`` [N s/m]: the most c_n this step may apply (the module docstring)."""
        penetration = -z
        if penetration <= 0.0:
            self.anchor = None
            return NO_CONTACT
        if self.k * penetration * self.beta > damping_rate_limit:
            normal = self.k * penetration + damping_rate_limit * -vz
        else:
            normal = self.k * penetration * (1.0 + self.beta * -vz)
        if normal <= 0.0:            # fast rebound: the pad lets go rather than pull
            self.anchor = None
            return ContactForce(0.0, 0.0, penetration)
        if self.anchor is None:
            self.anchor = x
        tangential = -self.k_t * (x - self.anchor) - self.c_t * vx
        limit = self.mu * normal
        if abs(tangential) > limit:
            tangential = math.copysign(limit, tangential)
            # Sliding: move the anchor so the spring alone sits at the friction limit.
            self.anchor = x + tangential / self.k_t
        return ContactForce(tangential, normal, penetration)
