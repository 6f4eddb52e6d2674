"""What a landing did beyond its peak force (pure numpy): bounce, tangential load, torque, false triggers.

Every figure is measured from the touchdown (``analysis.touchdown``) on the trial's own series:

* ``airborne_time`` [s]: total time the foot is off the ground (normal force <= the contact threshold)
  between the touchdown and the end of the recording, and ``liftoff_count``, how often it left;
* ``peak_tangential_force`` [N]: max |Fx| of the ground-truth contact force (the foot skidding or
  the joints pushing it sideways);
* ``peak_hip_torque`` / ``peak_knee_torque`` split into ``_first_5ms`` (the spin-up at touchdown, where a
  velocity step into a stiff loop spikes) and ``_after_5ms``;
* ``hip_torque_impulse`` / ``knee_torque_impulse`` [N m s]: integral of |tau| from the touchdown over the
  buffer (``IMPULSE_WINDOW``), how hard the motor worked, not only how high it peaked;
* ``false_trigger`` / ``trigger_lead`` [s]: the controller entered BUFFERING before the real contact
  (a noisy load cell fired it in the air); the lead is how long before.
* ``longest_torque_burst`` [s] (given the actuators' peak torques): the longest unbroken stretch after
  the touchdown in which either joint is above ``BURST_FRACTION`` of its peak, and
  ``torque_burst_start`` [s after touchdown]: when it began. The spin-up saturates the drives on purpose;
  this says for how long, and how late it starts (the controller's first command acts only after the
  detection, the command period and the bus delay: 2-6 ms after the contact on the robustness set), which
  the fixed "after 5 ms" window alone cannot tell apart from a drive held at its limit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SPIN_UP_WINDOW = 0.005      # [s] after touchdown: the joints' spin-up transient
IMPULSE_WINDOW = 0.3        # [s] torque impulse over the buffer (the plans' T)
CONTACT_THRESHOLD = 1.0     # [N] the foot counts as on the ground above this (= analysis' touchdown)
BURST_FRACTION = 0.9        # of the actuator peak: the torque target's bound outside the spin-up


@dataclass
class LandingMetrics:
    airborne_time: float | None = None
    liftoff_count: int | None = None
    peak_tangential_force: float | None = None
    peak_hip_torque: float | None = None
    peak_hip_torque_first_5ms: float | None = None
    peak_hip_torque_after_5ms: float | None = None
    peak_knee_torque_first_5ms: float | None = None
    peak_knee_torque_after_5ms: float | None = None
    hip_torque_impulse: float | None = None
    knee_torque_impulse: float | None = None
    false_trigger: bool | None = None
    trigger_lead: float | None = None
    longest_torque_burst: float | None = None
    torque_burst_start: float | None = None


def _airborne(t: np.ndarray, normal: np.ndarray, td: float, threshold: float) -> tuple[float, int]:
    sel = t >= td
    t, off = t[sel], normal[sel] <= threshold
    if len(t) < 2:
        return 0.0, 0
    dt = np.diff(t)
    airborne = float(np.sum(dt[off[:-1]]))
    liftoffs = int(np.sum(off[1:] & ~off[:-1]))
    return airborne, liftoffs


def _window_peak(t: np.ndarray, v: np.ndarray, start: float, end: float) -> float | None:
    sel = (t >= start) & (t < end)
    return float(np.max(np.abs(v[sel]))) if np.any(sel) else None


def _impulse(t: np.ndarray, v: np.ndarray, start: float, end: float) -> float | None:
    sel = (t >= start) & (t <= end)
    if np.count_nonzero(sel) < 2:
        return None
    return float(np.trapezoid(np.abs(v[sel]), t[sel]))


def _longest_burst(t: np.ndarray, over: np.ndarray) -> tuple[float, float | None]:
    """Longest run of consecutive samples with ``over`` set: (its duration [s], its first time)."""
    if not np.any(over):
        return 0.0, None
    edges = np.diff(np.concatenate(([0], over.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)   # ends: one past the run
    period = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    # Rounded to the nanosecond: a run of five 1 ms samples is 5 ms, not 5.000000000000004 ms (a
    # difference of float sample times), so a count of bursts longer than 5 ms does not take it in.
    durations = np.round(t[ends - 1] - t[starts] + period, 9)
    k = int(np.argmax(durations))
    return float(durations[k]), float(t[starts[k]])


def landing_metrics(data, td: float | None, contact_tangential=None,
                    contact_threshold: float = CONTACT_THRESHOLD, peak_torque=None) -> LandingMetrics:
    """``data`` is an ``analysis.TrialData``; ``contact_tangential`` an optional Series of Fx [N]
    (ground truth); ``td`` the touchdown time (None: nothing after touchdown is measured);
    ``peak_torque`` the actuators' peak torques [hip, knee] (None: no burst figures)."""
    m = LandingMetrics()
    if td is None:
        return m
    f = data.contact_force
    if f is not None and len(f):
        m.airborne_time, m.liftoff_count = _airborne(f.t, f.v, td, contact_threshold)
    if contact_tangential is not None and len(contact_tangential):
        sel = contact_tangential.t >= td
        if np.any(sel):
            m.peak_tangential_force = float(np.max(np.abs(contact_tangential.v[sel])))
    tau = data.joint_effort
    if tau is not None and len(tau):
        split = td + SPIN_UP_WINDOW
        hip, knee = tau.v[:, 0], tau.v[:, 1]
        m.peak_hip_torque = _window_peak(tau.t, hip, td, np.inf)
        m.peak_hip_torque_first_5ms = _window_peak(tau.t, hip, td, split)
        m.peak_hip_torque_after_5ms = _window_peak(tau.t, hip, split, np.inf)
        m.peak_knee_torque_first_5ms = _window_peak(tau.t, knee, td, split)
        m.peak_knee_torque_after_5ms = _window_peak(tau.t, knee, split, np.inf)
        m.hip_torque_impulse = _impulse(tau.t, hip, td, td + IMPULSE_WINDOW)
        m.knee_torque_impulse = _impulse(tau.t, knee, td, td + IMPULSE_WINDOW)
        if peak_torque is not None:
            after = tau.t >= td
            over = np.any(np.abs(tau.v[after]) > BURST_FRACTION * np.asarray(peak_torque, float), axis=1)
            m.longest_torque_burst, start = _longest_burst(tau.t[after], over)
            m.torque_burst_start = None if start is None else round(start - td, 9)
    buffering = [t for t, name in data.phases if str(name) == 'BUFFERING']
    if buffering:
        start = float(buffering[0])
        m.false_trigger = start < td - 1e-9
        m.trigger_lead = max(0.0, td - start)
    elif data.phases:
        m.false_trigger = False
    return m
