"""The foot pad's stiffness from the first contact samples, so the planner need not be told it.

At touchdown the foot arrives at the estimated speed |v_r| and, while the joints are still at rest
(the min_peak_force plan starts them from rest), the whole leg of mass M is stopped by the pad alone:

    M dv/dt = M g - F,   v(t_c) = |v_r|,   δ(t) = ∫_{t_c}^t v dt,   F = k δ (1 + β δ̇)   (Hunt-Crossley)

(v, δ positive downward). The contact instant t_c lies between two samples; in the first
milliseconds F rises linearly, F ≈ k (1 + β |v_r|) |v_r| (t - t_c), so a straight-line fit of the
first loaded samples gives t_c as its zero crossing. From there δ and δ̇ are integrated from the
measured force (trapezoid), and k is the least-squares gain of F on x = δ (1 + β δ̇):
k = Σ F x / Σ x². β is the pad's Hunt-Crossley damping the plan also uses (a ratio of order 1 s/m;
the estimate of k is insensitive to it within the first millimetres, where β δ̇ ≈ β |v_r|).
"""
from __future__ import annotations

import math

import numpy as np


class PadStiffnessEstimator:
    """Feed (t, F) samples from the touchdown on; ``estimate()`` is k [N/m] or None."""

    def __init__(self, touchdown_speed: float, mass: float, gravity: float,
                 hunt_crossley_damping: float = 0.0, min_force: float = 5.0):
        if not touchdown_speed > 0.0 or not mass > 0.0:
            raise ValueError('touchdown speed and mass must be positive')
        self.speed, self.mass, self.gravity = float(touchdown_speed), float(mass), float(gravity)
        self.beta = float(hunt_crossley_damping)
        self.min_force = float(min_force)
        self.t: list[float] = []
        self.force: list[float] = []

    def add(self, t: float, force: float) -> None:
        if math.isfinite(t) and math.isfinite(force) and (not self.t or t > self.t[-1]):
            self.t.append(float(t))
            self.force.append(float(force))

    @property
    def loaded_samples(self) -> int:
        return sum(1 for f in self.force if f >= self.min_force)

    def contact_time(self) -> float | None:
        """t_c: zero crossing of the line through the first loaded samples (at least two)."""
        t = np.asarray(self.t)
        f = np.asarray(self.force)
        loaded = f >= self.min_force
        if loaded.sum() < 2:
            return None
        first = int(np.argmax(loaded))
        t_fit, f_fit = t[first:first + 3], f[first:first + 3]
        slope, intercept = np.polyfit(t_fit, f_fit, 1)
        if not slope > 0.0:
            return None
        return float(min(-intercept / slope, t[first]))

    def estimate(self) -> float | None:
        t_c = self.contact_time()
        if t_c is None:
            return None
        t = np.concatenate(([t_c], [ti for ti in self.t if ti > t_c]))
        f = np.concatenate(([0.0], [fi for ti, fi in zip(self.t, self.force) if ti > t_c]))
        dt = np.diff(t)
        deceleration = f / self.mass - self.gravity
        v = self.speed - np.concatenate(([0.0], np.cumsum(0.5 * (deceleration[1:] + deceleration[:-1]) * dt)))
        delta = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)))
        x = delta * (1.0 + self.beta * np.maximum(v, 0.0))
        use = (delta > 0.0) & (f > 0.0)
        if use.sum() < 2:
            return None
        k = float(np.dot(f[use], x[use]) / np.dot(x[use], x[use]))
        return k if k > 0.0 and math.isfinite(k) else None
