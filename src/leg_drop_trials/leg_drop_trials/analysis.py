"""Figures of merit of one drop trial from its time series (pure numpy, no ROS).

Everything is measured from touchdown: the first ground-truth contact force sample above
``contact_threshold`` (sim), or, on a real robot without ground truth, the first load-cell sample above
``measured_threshold``. Times are the bag's (sim time in simulation).

The physical lower bound on the peak contact force for a given hip travel ``d`` (energy balance of the
whole leg of mass ``m`` arriving at ``v``): the ground must remove ``m v^2 / 2`` plus the work of gravity
over ``d``, ``integral (F - W) dz = m v^2 / 2``, so ``max F >= W + m v^2 / (2 d)``; a constant force at
exactly that value is the ideal a planner can approach.

With ``d`` the HIP travel (the figure the report tabulates) this is stricter than physics: the
shank stays on the ground and the thigh moves half as far, so the leg's centre of mass (CoM) travels less
than the hip. The momentum/work balance of the CoM, ``integral (F - W) dz_cm = m v^2 / 2``, gives the true
lower bound ``W + m v^2 / (2 d_cm)`` with the CoM travel ``d_cm`` (from the link masses and Eq. 1); a peak
force below it is impossible, so its ratio is >= 1 and says how close a strategy comes to the physical ideal.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from leg_buffer_control.profiles import constant_deceleration_bound, ground_compliant_bound
from leg_common.leg_model import LegGeometry, LegModel

HIP_ACCEL_CUTOFF_HZ = 100.0      # low-pass of the IMU before its peak is taken (stated in the report)
TRANSIENT_WINDOW = 0.03          # [s] after touchdown: the foot/shank impact, excluded from the
                                 # "after the touchdown transient" peak
KNEE_MOVING = 0.5                # [rad/s] knee speed that counts as the buffer having started
SETTLE_BAND = 0.10               # settled: the contact force stays within +/- 10 % W of its final value


@dataclass
class Series:
    t: np.ndarray
    v: np.ndarray

    def __post_init__(self):
        self.t = np.asarray(self.t, float)
        self.v = np.asarray(self.v, float)
        order = np.argsort(self.t, kind='stable')
        self.t, self.v = self.t[order], self.v[order]

    def __len__(self):
        return len(self.t)


@dataclass
class TrialData:
    """One trial's time series; optional ones are None (a robot bag has no ground truth)."""
    strategy: str
    drop_height: float | None
    mass: float                          # [kg] whole leg
    gravity: float                       # [m/s^2]
    thigh_length: float
    shank_length: float
    contact_force: Series | None = None  # ground-truth normal force (world z) [N]
    axial_force: Series | None = None    # /foot_force F_r [N]
    joint_position: Series | None = None  # (n, 2)
    joint_velocity: Series | None = None
    joint_effort: Series | None = None
    imu_acceleration_z: Series | None = None   # specific force [m/s^2], +g at rest
    hip_height: Series | None = None     # ground truth [m]
    hip_velocity: Series | None = None   # ground truth vertical velocity [m/s], z up
    plan: Series | None = None           # planned hip velocity S(t) [m/s], z up
    phases: list = field(default_factory=list)     # [(t, name)]
    commands: Series | None = None       # (n, 2) command values
    command_modes: list = field(default_factory=list)
    source: str = ''
    metadata: dict = field(default_factory=dict)
    link_masses: tuple[float, float, float] | None = None   # [kg] hip, thigh, shank (CoM travel)
    contact_tangential: Series | None = None   # ground-truth tangential force (world x) [N]
    # What reading the bag found wrong with the trial: short tags ('truncated', 'recovered',
    # 'free-running') and one sentence each, carried into the metrics, the table and the report.
    flags: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    @property
    def weight(self) -> float:
        return self.mass * self.gravity


@dataclass
class TrialMetrics:
    strategy: str
    drop_height: float | None
    force_source: str
    touchdown_time: float | None
    touchdown_speed: float | None        # [m/s] downward, at touchdown
    touchdown_speed_source: str
    peak_force: float | None             # [N]
    peak_force_W: float | None           # x leg weight
    peak_force_vs_none: float | None = None     # x the no-buffer trial of the same height and rig
    peak_force_after_transient: float | None = None   # [N] after TRANSIENT_WINDOW
    peak_force_time: float | None = None        # [s] after touchdown
    peak_hip_acceleration_g: float | None = None
    peak_knee_torque: float | None = None       # [N m], |tau2|
    peak_knee_torque_vs_none: float | None = None
    hip_travel: float | None = None             # [m] touchdown -> lowest hip
    hip_travel_source: str = ''
    knee_stroke: float | None = None            # [rad] max knee flexion after touchdown
    settle_time: float | None = None            # [s] after touchdown
    detection_latency_phase: float | None = None    # [s] touchdown -> BUFFERING
    detection_latency_command: float | None = None  # [s] touchdown -> first non-hold command
    actuation_latency: float | None = None      # [s] touchdown -> the knee moves (> KNEE_MOVING)
    lower_bound: float | None = None            # [N] W + m v^2 / (2 d)
    ratio_to_bound: float | None = None
    ratio_to_bound_after_transient: float | None = None
    com_travel: float | None = None             # [m] touchdown -> lowest CoM (link masses, Eq. 1)
    lower_bound_com: float | None = None        # [N] W + m v^2 / (2 d_cm): the physical lower bound
    ratio_to_com_bound_after_transient: float | None = None
    ratio_to_com_bound: float | None = None     # whole-trial peak / the CoM bound: >= 1 (physics)
    # what the landing did beyond its peak (landing_metrics.py)
    airborne_time: float | None = None          # [s] foot off the ground after touchdown
    liftoff_count: int | None = None
    peak_tangential_force: float | None = None  # [N] max |Fx|
    peak_hip_torque: float | None = None        # [N m]
    peak_hip_torque_first_5ms: float | None = None
    peak_hip_torque_after_5ms: float | None = None
    peak_knee_torque_first_5ms: float | None = None
    peak_knee_torque_after_5ms: float | None = None
    hip_torque_impulse: float | None = None     # [N m s] integral |tau| over the buffer
    knee_torque_impulse: float | None = None
    false_trigger: bool | None = None           # BUFFERING began before the real contact
    trigger_lead: float | None = None           # [s] how long before
    weight: float = 0.0
    notes: list = field(default_factory=list)
    flags: list = field(default_factory=list)   # TrialData.flags: the bag or the trial is not whole

    def as_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


def butter_lowpass_zero_phase(t: np.ndarray, x: np.ndarray, cutoff_hz: float) -> tuple[np.ndarray, float]:
    """2nd-order Butterworth low-pass run forward and backward (zero phase); returns (y, cutoff used).

    The cutoff is capped at 0.4 x the sample rate; fewer than 8 samples are returned unfiltered. The
    ends are padded with the first and last sample: a recording starts and ends with the leg at rest
    or in free fall, where the accelerometer reads a constant.
    """
    x = np.asarray(x, float)
    if len(x) < 8:
        return x.copy(), 0.0
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        return x.copy(), 0.0
    fs = 1.0 / dt
    fc = min(cutoff_hz, 0.4 * fs)
    b, a = butter2_lowpass(fc, fs)
    padding = min(9, len(x) - 1)      # scipy's sosfiltfilt default for one section, shortened to fit
    padded = np.concatenate([np.full(padding, x[0]), x, np.full(padding, x[-1])])
    zi = steady_state(b, a)
    forward = biquad(b, a, padded, zi * padded[0])
    backward = biquad(b, a, forward[::-1], zi * forward[-1])[::-1]
    return backward[padding:len(backward) - padding], fc


# What scipy.signal.butter(2, ..., output='sos') and sosfiltfilt(padtype='constant') compute, written out
# for the one section: importing scipy.signal cost 1.3 CPU-s in every process that analyses a bag
# (drop_trial, trial_report, leg_drop; 2026-12-25), for a filter of three lines.
# test_analysis.py checks it against scipy to 1e-12.
def butter2_lowpass(cutoff_hz: float, fs: float) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """2nd-order Butterworth low-pass by the bilinear transform, the cutoff pre-warped:
    ``(b0, b1, b2), (a1, a2)`` of H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)."""
    k = math.tan(math.pi * cutoff_hz / fs)
    norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    b0 = k * k * norm
    return (b0, 2.0 * b0, b0), (2.0 * (k * k - 1.0) * norm, (1.0 - math.sqrt(2.0) * k + k * k) * norm)


def steady_state(b, a) -> np.ndarray:
    """The transposed direct form II state of a section at rest under a unit input (scipy's
    lfilter_zi): the filter starts as if the first sample had always been there."""
    gain = sum(b) / (1.0 + a[0] + a[1])
    z2 = b[2] - a[1] * gain
    return np.array([b[1] - a[0] * gain + z2, z2])


def biquad(b, a, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """One section, transposed direct form II (scipy's sosfilt), from state ``zi``."""
    b0, b1, b2 = b
    a1, a2 = a
    z1, z2 = float(zi[0]), float(zi[1])
    y = np.empty(len(x))
    for i, xi in enumerate(x.tolist()):
        yi = b0 * xi + z1
        z1 = b1 * xi - a1 * yi + z2
        z2 = b2 * xi - a2 * yi
        y[i] = yi
    return y


MIN_FLIGHT = 0.02   # [s] unloaded at least this long before a touchdown (a free fall, not a glitch)


def _first_crossing(series: Series, threshold: float, min_flight: float = MIN_FLIGHT) -> float | None:
    """First rising crossing of ``threshold`` after at least ``min_flight`` below it (a recording may
    start with the leg standing, before the drop lifts it: that contact is not the touchdown)."""
    above = series.v > threshold
    flight_start = None
    for i in range(len(above)):
        if not above[i]:
            if flight_start is None:
                flight_start = series.t[i]
        else:
            if flight_start is not None and series.t[i] - flight_start >= min_flight:
                return float(series.t[i])
            flight_start = None
    return None


def _value_at(series: Series, t: float) -> np.ndarray:
    index = int(np.searchsorted(series.t, t, side='right')) - 1
    return series.v[max(index, 0)]


def touchdown(data: TrialData, contact_threshold: float = 1.0,
              measured_threshold: float | None = None) -> tuple[float | None, str]:
    if data.contact_force is not None and len(data.contact_force):
        return _first_crossing(data.contact_force, contact_threshold), 'ground truth contact force'
    if data.axial_force is not None and len(data.axial_force):
        threshold = measured_threshold if measured_threshold is not None else max(10.0, 0.05 * data.weight)
        return _first_crossing(data.axial_force, threshold), 'load cell /foot_force'
    return None, 'none'


def _after(series: Series | None, td: float) -> np.ndarray | None:
    """Mask of the samples at or after touchdown, or None when there are none (or no series)."""
    if series is None or not len(series):
        return None
    selected = series.t >= td
    return selected if np.any(selected) else None


def force_series(data: TrialData) -> tuple[Series | None, str]:
    """The contact force the figures use (ground truth, else the load cell) and where it comes from."""
    if data.contact_force is not None and len(data.contact_force):
        return data.contact_force, 'ground truth /sim/foot_contact_wrench (normal, world z)'
    if data.axial_force is not None:
        return data.axial_force, 'load cell /foot_force (F_r)'
    return None, 'none'


def peak_force(force: Series, td: float, transient_window: float = TRANSIENT_WINDOW
               ) -> tuple[float, float, float | None]:
    """(peak force, its time after touchdown, the peak after the touchdown transient or None)."""
    after = force.t >= td
    i_peak = int(np.argmax(np.where(after, force.v, -np.inf)))
    late = force.t >= td + transient_window
    after_transient = float(np.max(force.v[late])) if np.any(late) else None
    return float(force.v[i_peak]), float(force.t[i_peak] - td), after_transient


def touchdown_speed(data: TrialData, td: float) -> tuple[float | None, str]:
    """Downward speed at touchdown: ground truth, else free fall from the drop height."""
    if data.hip_velocity is not None and len(data.hip_velocity):
        return float(-_value_at(data.hip_velocity, td - 1e-9)), 'ground truth hip velocity'  # last in flight
    if data.drop_height:
        return math.sqrt(2.0 * data.gravity * data.drop_height), 'sqrt(2 g h) from the drop height'
    return None, ''


def hip_travel(data: TrialData, td: float) -> tuple[float | None, str]:
    """Touchdown -> lowest hip: ground-truth hip height, else Eq. 1 (x2 = hip above the standing foot)."""
    if data.hip_height is not None and len(data.hip_height):
        z = data.hip_height
        selected = _after(z, td)
        if selected is None:
            return None, ''
        return float(_value_at(z, td) - np.min(z.v[selected])), 'ground truth hip height'
    q = data.joint_position
    selected = _after(q, td)
    if selected is None:
        return None, ''
    x2 = LegGeometry(data.thigh_length, data.shank_length).foot_point(q.v[:, 0], q.v[:, 1])[1]
    at_touchdown = x2[max(int(np.searchsorted(q.t, td)) - 1, 0)]
    return float(at_touchdown - np.min(x2[selected])), 'joint angles (Eq. 1)'


def knee_stroke(data: TrialData, td: float) -> float | None:
    """Largest knee flexion after touchdown [rad]."""
    q = data.joint_position
    selected = _after(q, td)
    return None if selected is None else float(np.max(q.v[selected, 1]) - _value_at(q, td)[1])


def peak_knee_torque(data: TrialData, td: float) -> float | None:
    """Largest |tau2| after touchdown [N m]."""
    tau = data.joint_effort
    selected = _after(tau, td)
    return None if selected is None else float(np.max(np.abs(tau.v[selected, 1])))


def peak_hip_acceleration_g(data: TrialData, td: float,
                            cutoff_hz: float = HIP_ACCEL_CUTOFF_HZ) -> float | None:
    """Peak of the low-passed accelerometer (specific force) after touchdown, in g."""
    imu = data.imu_acceleration_z
    if imu is None or len(imu) < 2:
        return None
    selected = _after(imu, td)
    if selected is None:
        return None
    filtered, _ = butter_lowpass_zero_phase(imu.t, imu.v, cutoff_hz)
    return float(np.max(filtered[selected]) / data.gravity)


def settle_time(force: Series, td: float, weight: float) -> tuple[float | None, str | None]:
    """(Last time the force is outside its final value +/- SETTLE_BAND W, a note when there is none);
    the final value is the mean of the last 50 ms."""
    tail = force.t >= force.t[-1] - 0.05
    final = float(np.mean(force.v[tail]))
    outside = (force.t >= td) & (np.abs(force.v - final) > SETTLE_BAND * weight)
    if force.t[-1] - td < 0.1:
        return None, 'trial too short after touchdown for a settle time'
    if not np.any(outside):
        return 0.0, None
    last_out = int(np.flatnonzero(outside)[-1])
    if last_out + 1 < len(force.t) and force.t[-1] - force.t[last_out] >= 0.05:
        return float(force.t[last_out + 1] - td), None
    return None, 'contact force had not settled by the end of the recording'


def detection_latency_phase(data: TrialData, td: float) -> float | None:
    """Touchdown -> the controller's BUFFERING phase."""
    for t, name in data.phases:
        if t >= td - 1e-9 and str(name) == 'BUFFERING':
            return float(t - td)
    return None


def detection_latency_command(data: TrialData, td: float) -> float | None:
    """Touchdown -> the first command that is not the hold before touchdown."""
    c = data.commands
    if c is None or not len(c):
        return None
    before = c.t < td
    hold = c.v[before][-1] if np.any(before) else np.zeros(c.v.shape[1])
    changed = np.flatnonzero((c.t >= td) & np.any(np.abs(c.v - hold) > 1e-9, axis=1))
    return float(c.t[changed[0]] - td) if len(changed) else None


def actuation_latency(data: TrialData, td: float) -> float | None:
    """Touchdown -> the knee moves faster than KNEE_MOVING."""
    qd = data.joint_velocity
    if qd is None or not len(qd):
        return None
    moving = np.flatnonzero((qd.t >= td) & (np.abs(qd.v[:, 1]) > KNEE_MOVING))
    return float(qd.t[moving[0]] - td) if len(moving) else None


def com_travel(data: TrialData, td: float) -> float | None:
    """Descent of the leg's centre of mass after touchdown: the hip height (ground truth, else x2 of
    Eq. 1 above the pinned foot) less the CoM's depth below the hip (``LegModel.com_point``)."""
    q = data.joint_position
    if data.link_masses is None or q is None or not len(q):
        return None
    model = LegModel(data.thigh_length, data.shank_length, *data.link_masses)
    q1, q2 = q.v[:, 0], q.v[:, 1]
    if data.hip_height is not None and len(data.hip_height):
        hip = np.interp(q.t, data.hip_height.t, data.hip_height.v)
        com = hip - model.com_point(q1, q2)[1]
    else:                        # above the foot, which stays on the ground after touchdown
        com = model.com_height_above_foot(q1, q2)
    selected = _after(q, td)
    if selected is None:
        return None
    return float(np.interp(td, q.t, com) - np.min(com[selected]))


def stopping_bound(data: TrialData, speed: float | None, travel: float | None) -> float | None:
    """W + m v^2 / (2 d): the smallest peak force that stops the leg from ``speed`` within ``travel``."""
    if speed is None or not travel or travel <= 1e-4:
        return None
    return constant_deceleration_bound(data.mass, data.gravity, speed, travel)


def landing_floor(data: TrialData, td: float, position_min, position_max,
                  ground_stiffness: float) -> float | None:
    """The peak ground force no planner can go below in this landing (``ground_compliant_bound``):
    the CoM's speed at touchdown (the hip's, ground truth, less what the joints move the CoM relative
    to the hip: a retracting leg lands with its CoM slower than its hip), the CoM travel the joints
    allow from the touchdown pose with the foot where it landed (to the joint limits themselves, no
    margin), and the ground's own sinking F/k. Link inertia, torque limits and command delays only
    raise the real figure, so a target below it is out of any design's reach."""
    from leg_buffer_control.guidance import com_velocity
    from leg_buffer_control.joint_mapping import FootPinnedMapping
    from leg_buffer_control.strategies import available_stroke

    q, qd = data.joint_position, data.joint_velocity
    hip_speed, _ = touchdown_speed(data, td)
    if data.link_masses is None or q is None or not len(q) or not hip_speed:
        return None
    model = LegModel(data.thigh_length, data.shank_length, *data.link_masses)
    q0 = np.asarray(_value_at(q, td - 1e-9), float)            # the last sample in flight
    rates = np.asarray(_value_at(qd, td - 1e-9), float) if qd is not None and len(qd) else np.zeros(2)
    speed = -com_velocity(model, q0, rates, -hip_speed)
    if speed <= 0.0:
        return None
    descent = available_stroke(model, q0, position_min, position_max, 0.0)
    if descent <= 0.0:
        return None
    deepest = FootPinnedMapping(model, q0).pose(-descent)
    travel = float(model.com_height_above_foot(*q0) - model.com_height_above_foot(*deepest))
    if travel <= 1e-4:
        return None
    return ground_compliant_bound(data.mass, data.gravity, speed, travel, ground_stiffness)


def _ratio(value: float | None, bound: float | None) -> float | None:
    return None if value is None or bound is None else value / bound


def analyse(data: TrialData, transient_window: float = TRANSIENT_WINDOW,
            accel_cutoff_hz: float = HIP_ACCEL_CUTOFF_HZ) -> TrialMetrics:
    """Every figure of merit of one trial (see the module docstring)."""
    W = data.weight
    td, _ = touchdown(data)
    force, force_source = force_series(data)
    m = TrialMetrics(strategy=data.strategy, drop_height=data.drop_height, force_source=force_source,
                     touchdown_time=td, touchdown_speed=None, touchdown_speed_source='',
                     peak_force=None, peak_force_W=None, weight=W,
                     flags=list(data.flags), notes=list(data.warnings))
    if td is None or force is None:
        m.notes.append('no touchdown found (no contact force above the threshold)')
        return m
    m.peak_force, m.peak_force_time, m.peak_force_after_transient = peak_force(force, td, transient_window)
    m.peak_force_W = m.peak_force / W
    m.touchdown_speed, m.touchdown_speed_source = touchdown_speed(data, td)
    m.hip_travel, m.hip_travel_source = hip_travel(data, td)
    m.knee_stroke = knee_stroke(data, td)
    m.peak_knee_torque = peak_knee_torque(data, td)
    m.peak_hip_acceleration_g = peak_hip_acceleration_g(data, td, accel_cutoff_hz)
    m.settle_time, note = settle_time(force, td, W)
    if note:
        m.notes.append(note)
    m.detection_latency_phase = detection_latency_phase(data, td)
    m.detection_latency_command = detection_latency_command(data, td)
    m.actuation_latency = actuation_latency(data, td)
    m.lower_bound = stopping_bound(data, m.touchdown_speed, m.hip_travel)
    m.ratio_to_bound = _ratio(m.peak_force, m.lower_bound)
    m.ratio_to_bound_after_transient = _ratio(m.peak_force_after_transient, m.lower_bound)
    m.com_travel = com_travel(data, td)
    m.lower_bound_com = stopping_bound(data, m.touchdown_speed, m.com_travel)
    m.ratio_to_com_bound = _ratio(m.peak_force, m.lower_bound_com)
    m.ratio_to_com_bound_after_transient = _ratio(m.peak_force_after_transient, m.lower_bound_com)
    from .landing_metrics import landing_metrics
    for key, value in vars(landing_metrics(data, td, data.contact_tangential)).items():
        setattr(m, key, value)
    if m.false_trigger:
        m.notes.append(f'FALSE TRIGGER: the buffer started {m.trigger_lead * 1000:.0f} ms before the '
                       'foot touched the ground')
    return m


def compare_to_none(metrics: list[TrialMetrics], rig_keys: list[str] | None = None) -> None:
    """Fill ``*_vs_none`` from the no-buffer trial of the same drop height (and rig key, if given)."""
    rig_keys = rig_keys or [''] * len(metrics)
    reference = {}
    for m, key in zip(metrics, rig_keys):
        if m.strategy == 'none':
            reference[(_height_key(m.drop_height), key)] = m
    for m, key in zip(metrics, rig_keys):
        ref = reference.get((_height_key(m.drop_height), key))
        if ref is None:
            continue
        if ref.peak_force and m.peak_force is not None:
            m.peak_force_vs_none = m.peak_force / ref.peak_force
        if ref.peak_knee_torque and m.peak_knee_torque is not None:
            m.peak_knee_torque_vs_none = m.peak_knee_torque / ref.peak_knee_torque


def _height_key(height):
    return None if height is None else round(height * 1000.0)


def aligned(series: Series | None, td: float | None, before: float = 0.05, after: float = 0.5):
    """(t - td, v) within [-before, after] of touchdown, for the figures."""
    if series is None or td is None or not len(series):
        return np.array([]), np.array([])
    sel = (series.t >= td - before) & (series.t <= td + after)
    return series.t[sel] - td, series.v[sel]
