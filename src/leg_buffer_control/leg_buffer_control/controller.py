"""The buffer controller core: phases, detection, strategy and safety, on sample stamps (no rclpy).

API (the buffer_controller node and the in-process drop trials use exactly this)::

    from leg_common.config import load_config
    from leg_common.leg_config import leg_config
    from leg_buffer_control.parameters import (BUFFER_CONTROLLER_PARAMS, CONFIG_FILES, NODE_NAME,
                                               controller_config)
    from leg_buffer_control.controller import BufferController, Phase

    params = load_config(BUFFER_CONTROLLER_PARAMS, NODE_NAME, CONFIG_FILES, override_files)
    controller = BufferController(leg_config(params), controller_config(params))
    controller.arm()                      # or let a free fall on the IMU arm it; reset() -> start phase
    controller.on_imu(t, linear_acceleration)             # ndarray(3), accelerometer convention
    controller.on_joint_state(t, position, velocity, effort)   # ndarray(2) each, [hip, knee]
    command = controller.on_force(t, axial_force)         # -> ControlCommand, ONE per force sample
    command = controller.check_inputs(t)                  # from a timer: ControlCommand on a new FAULT, else None
    controller.reconfigure(controller_config(new_values))  # now if at a safe point, else at the next one

``config`` is the nested frozen configuration generated from the parameter spec
(``config.contact.force_threshold``, ``config.velocity_planning.duration``).

``t`` is the sample's stamp in seconds (sim time in simulation), never the wall clock, so a lockstep
run is deterministic. ``ControlCommand``: ``mode`` ('velocity' | 'effort'), ``values`` ndarray(2)
[hip, knee] already clamped to the joint limits, ``phase`` (a ``Phase``, a str), and
``planned_hip_velocity`` (S(t) in m/s, z up, or None). Phases: IDLE -> ARMED (arm()) -> FALLING
(free fall on the IMU; also straight from IDLE when ``arm_on_free_fall``) -> BUFFERING (touchdown,
reacting on the very force sample that triggers) -> HOLD; FAULT on stale or impossible input. A
FAULT from stale input (a dropout: the force or joint stream stopped for longer than ``input_timeout``)
clears by itself when both streams are fresh again (``recover_on_fresh_input``; the controller goes
back to the phase it was in, so a buffer interrupted by a short dropout resumes its plan at the
present time); any other FAULT stays until reset(). Outside BUFFERING the command is a zero-velocity
hold. Force samples whose stamp is not newer than the last accepted one (duplicated or out-of-order
delivery) are rejected and counted (``duplicate_force``, ``out_of_order_force``); so is a sample
stamped more than ``max_stamp_lead`` ahead of the receiver's clock (``future_force``; pass the clock as
``on_force(t, force, now)``), which never becomes the time base. When the source restarts (its stamps go
back and stay back: a sim bridge started again) the time base is resynchronised (``time_base_resyncs``,
``time_base_error`` says what happened, until arm() or reset()); a drop in flight then FAULTs, since its
plan and detectors ran on the old time. reset() forgets the time base (``leg_common.stamp_guard``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from leg_common.actuator import reflected_inertia
from leg_common.leg_config import LegConfig
from leg_common.param_spec import Config, ParameterValidationError
from leg_common.stamp_guard import (DUPLICATE, FUTURE, OUT_OF_ORDER, REJECTED, RESYNC_BACK, RESYNC_FORWARD,
                                    StampGuard)

from .contact import ContactDetector, FreeFallDetector, TouchdownSpeedEstimator
from .kinematics import LegKinematics, SingularPoseError
from .stamps import reached
from .strategies import (VELOCITY, HoldStrategy, ProfileStrategy, StoppingGuidanceStrategy, Strategy,
                         VirtualModelStrategy, cubic_profile, min_peak_force_profile,
                         sigmoid_profile)


class Phase(str, Enum):
    IDLE = 'IDLE'
    ARMED = 'ARMED'
    FALLING = 'FALLING'
    BUFFERING = 'BUFFERING'
    HOLD = 'HOLD'
    FAULT = 'FAULT'

    def __str__(self) -> str:
        return self.value


@dataclass
class ControlCommand:
    mode: str                             # 'velocity' (rad/s) or 'effort' (N m)
    values: np.ndarray                    # [hip, knee], clamped to the limits
    phase: Phase
    planned_hip_velocity: float | None = None


def make_strategy(leg: LegConfig, config: Config, kinematics: LegKinematics) -> Strategy:
    name = config.strategy
    if name == 'none':
        return HoldStrategy(config.none.duration)
    if name == 'velocity_planning':
        return _cubic_strategy(config, kinematics)
    if name == 'sigmoid':
        return ProfileStrategy(name, kinematics, sigmoid_profile(config.sigmoid.duration,
                                                                 config.sigmoid.steepness),
                               config.command_lead_time)
    if name == 'min_peak_force':
        plan = config.min_peak_force
        planner = min_peak_force_profile(
            kinematics, leg, plan.stroke, plan.contact_stiffness, plan.contact_damping,
            plan.end_ramp_time, plan.start_time_constant, config.joint_limit_margin,
            plan.hunt_crossley_damping)
        planner.estimate_samples = plan.estimate_stiffness_samples
        return ProfileStrategy(name, kinematics, planner, config.command_lead_time)
    if name == 'stopping_guidance':
        actuator = config.actuator
        reflected = tuple(reflected_inertia(j, n) for j, n in zip(
            np.broadcast_to(actuator.rotor_inertia, (2,)), np.broadcast_to(actuator.gear_ratio, (2,))))
        return StoppingGuidanceStrategy(kinematics, leg, config.stopping_guidance,
                                        actuator.peak_torque, actuator.velocity_kd,
                                        config.joint_limit_margin, config.command_lead_time,
                                        actuator.velocity_kp, reflected_inertia=reflected)
    if name == 'vmc':
        vmc = config.vmc
        supported = (leg.hip_mass + leg.thigh_mass) * leg.gravity if vmc.gravity_compensation else 0.0
        return VirtualModelStrategy(kinematics, vmc.stiffness, vmc.damping, vmc.duration, supported)
    raise ParameterValidationError(f"parameter 'strategy' = {name!r} is not a known strategy")


def _cubic_strategy(config: Config, kinematics: LegKinematics) -> ProfileStrategy:
    """The paper's cubic (Eq. 12) with its configured T and a_end: a strategy and the fallback."""
    cubic = config.velocity_planning
    return ProfileStrategy('velocity_planning', kinematics,
                           cubic_profile(cubic.duration, cubic.end_acceleration), config.command_lead_time)


_ZERO = (0.0, 0.0)
_ACTIVE = (Phase.ARMED, Phase.FALLING)
# Phases in which a new configuration may replace the running one: no plan is being followed and
# none is about to be resumed (a stale-input FAULT in BUFFERING or FALLING resumes it).
_SAFE = (Phase.IDLE, Phase.ARMED, Phase.HOLD, Phase.FAULT)
_IN_FLIGHT = (Phase.FALLING, Phase.BUFFERING)


class BufferController:
    """The phase machine around detection and a strategy. See the module docstring for the API."""

    def __init__(self, leg: LegConfig, config: Config):
        self.leg = leg
        self.kinematics = LegKinematics.from_leg(leg)
        self.pending_config: Config | None = None
        self._velocity_limit = tuple(float(v) for v in leg.velocity_limit)
        self._effort_limit = tuple(float(v) for v in leg.effort_limit)
        self._use(config)
        self.contact = ContactDetector(config.contact)
        self.free_fall = FreeFallDetector(config.free_fall)
        self.rejected = {'force': 0, 'joint_state': 0, 'imu': 0}
        self.force_stamps = StampGuard(config.max_stamp_lead)
        self.time_base_error = ''         # the last resync or future stamp, until arm() / reset()
        self.fault_recoveries = 0
        self.fallbacks = 0                # touchdowns buffered by the cubic because the plan failed
        self.rehearsals = 0               # rehearse_touchdown calls that ran
        self.rehearsals_skipped = 0       # ... and those skipped because the next sample was due
        self.rehearsal_error = ''         # the last unexpected error of one (the touchdown would meet it too)
        self.unaligned_force = 0          # force samples acted on without their step's pose (note_unaligned_force)
        self.drop_unaligned_force = 0
        self.fallback_reason = ''
        self.active_strategy: Strategy = self.strategy
        self._fault_recoverable = False
        self._phase_before_fault = Phase(config.start_phase)
        self.samples = {'force': 0, 'joint_state': 0, 'imu': 0}
        self.last_force_time: float | None = None
        self.force_interval: float | None = None    # between the last two accepted force samples
        self.last_joint_time: float | None = None
        self.last_imu_time: float | None = None
        # Latest accepted joint state, [hip, knee] tuples of floats (cheap to check and store).
        self.position: tuple[float, float] | None = None
        self.velocity: tuple[float, float] | None = None
        self.effort: tuple[float, float] | None = None
        self.fault_reason = ''
        self.hold_reason = ''
        self.touchdown_time: float | None = None
        self.touchdown_speed: float | None = None
        self.touchdown_speed_source = ''
        self._phase = Phase(config.start_phase)
        self._reset_trial()

    # -- configuration ---------------------------------------------------------------------------
    def _use(self, config: Config) -> None:
        """Everything derived from the configuration (the detectors keep their state)."""
        self.config = config
        if hasattr(self, 'force_stamps'):
            self.force_stamps.max_lead = config.max_stamp_lead
        self.strategy = make_strategy(self.leg, config, self.kinematics)
        # A second instance of the strategy, for ``rehearse_touchdown``: it shares nothing mutable
        # with the one that plans the drop (the leg model and the kinematics are immutable).
        self._rehearsal = make_strategy(self.leg, config, self.kinematics)
        touchdown = config.touchdown
        self.speed = TouchdownSpeedEstimator(self.leg.gravity, touchdown.drop_height,
                                             touchdown.min_speed, touchdown.max_speed)
        margin = config.joint_limit_margin
        self._low = tuple(float(v) + margin for v in self.leg.position_min)
        self._high = tuple(float(v) - margin for v in self.leg.position_max)

    @property
    def at_safe_point(self) -> bool:
        """No plan running or about to resume: a new configuration may replace the running one."""
        return self._phase in _SAFE and not (self._phase == Phase.FAULT
                                              and self._phase_before_fault in _IN_FLIGHT)

    def reconfigure(self, config: Config) -> bool:
        """Take ``config`` now if at a safe point (True), else at the next one (HOLD, FAULT, reset)."""
        self.pending_config = config
        return self._apply_pending()

    def _apply_pending(self) -> bool:
        if self.pending_config is None or not self.at_safe_point:
            return False
        config, self.pending_config = self.pending_config, None
        self._use(config)
        self.contact.settings = config.contact
        self.free_fall.settings = config.free_fall
        if self._phase == Phase.ARMED:
            self._prepare()                  # the new strategy's pose-only work
        return True

    # -- phase control -------------------------------------------------------------------------
    @property
    def phase(self) -> Phase:
        return self._phase

    def _set_phase(self, phase: Phase) -> None:
        if phase != self._phase:
            if self._phase == Phase.BUFFERING and phase == Phase.HOLD:
                self._drop_finished = True
            self._phase = phase
            if self.pending_config is not None:
                self._apply_pending()

    def _reset_trial(self) -> None:
        self.contact.reset()
        self.free_fall.reset()
        self.speed.reset()
        self.touchdown_time = None
        self.touchdown_speed = None
        self.touchdown_speed_source = ''
        self.hold_reason = ''
        # Force samples rejected from here (reset/arm, before a drop) to the end of BUFFERING: a drop
        # with any is not a valid trial (the detector or the plan missed a sample of it).
        self.drop_rejected_force = 0
        self.drop_rejected_last_time: float | None = None
        self.drop_unaligned_force = 0
        self._drop_finished = False
        # The drop's first buffer command and the stamp of the sample it answers (a touchdown from
        # ARMED or FALLING, not a FAULT resuming BUFFERING): a bag's analysis finds that command among
        # the fall's (the stopping guidance retracts in the fall, so "the first non-zero command after
        # the contact" may be a fall command) -- loop_timing's engage figure.
        self.buffer_start_sample_time: float | None = None
        self.first_buffer_command: tuple | None = None

    def arm(self) -> tuple[bool, str]:
        """IDLE or HOLD -> ARMED: trigger on the next touchdown. Refused in FAULT (reset first)."""
        if self._phase == Phase.FAULT:
            return False, f'in FAULT ({self.fault_reason}); call reset first'
        if self._phase in (Phase.BUFFERING, Phase.FALLING):
            return False, f'cannot arm while {self._phase.value}'
        self._reset_trial()
        self.time_base_error = ''
        self._set_phase(Phase.ARMED)
        self._prepare()
        return True, 'armed: waiting for touchdown'

    def _prepare(self) -> None:
        # Pose-only planning work, done before the touchdown sample (the joints hold while falling).
        if self.position is not None:
            for strategy in (self.strategy, self._rehearsal):
                try:
                    strategy.prepare(self.position)
                except ValueError:
                    pass                 # reported at touchdown, when the plan is needed

    def rehearse_touchdown(self, now: float | None = None) -> bool:
        """While FALLING: the touchdown's planning and first command, on the scratch instance of the
        strategy, from the present pose and fall speed; the result is thrown away. Called by the node
        after a falling sample's command went out, so the touchdown sample itself runs warm code and
        data: in a loop process the touchdown's path had not run for the whole fall (DDS, rclpy and the
        fall's own samples in between) and took about twice its warm time, on exactly the sample whose
        answer must make the next 1 kHz step (min_peak_force 367 -> 171 us in leg_buffer_stack;
        docs/architecture.md, "The touchdown rehearsed while falling"). Touches nothing the drop uses:
        every command is what it would be without it. ``now`` (the clock on the stamps' time base): the
        rehearsal is skipped once the next sample is due (``now`` a sample interval or more past the last
        one), so a loop that has fallen behind spends no time it does not have. True if it ran."""
        if self._phase != Phase.FALLING or self.position is None or self.last_force_time is None:
            return False
        t = self.last_force_time
        if now is not None and self.force_interval is not None and reached(now - t, self.force_interval):
            self.rehearsals_skipped += 1
            return False
        position = np.array(self.position)
        try:
            self._rehearsal.start(t, position, -self.speed.clamp(self.speed.speed_so_far))
            self._rehearsal.step(t, self.position, self.velocity)
        except (ValueError, SingularPoseError):
            pass                         # the real touchdown reports it (or falls back)
        except Exception as error:       # noqa: BLE001 - a rehearsal must never stop the drop it precedes
            self.rehearsal_error = f'{type(error).__name__}: {error}'
        self.rehearsals += 1
        return True

    def reset(self) -> tuple[bool, str]:
        """Back to the start phase (clears a FAULT; a still-stale input faults again)."""
        self._reset_trial()
        # A new time base from the next sample: a stream that restarted, or a last stamp from a
        # future, must not keep every following sample out.
        self.force_stamps.reset()
        self.last_force_time = None
        self.time_base_error = ''
        self.fault_reason = ''
        self._fault_recoverable = False
        self._phase_before_fault = Phase(self.config.start_phase)
        self._set_phase(Phase(self.config.start_phase))
        self._apply_pending()
        return True, f'reset to {self._phase.value}'

    def _fault(self, reason: str, recoverable: bool = False) -> None:
        if self._phase != Phase.FAULT:
            self._phase_before_fault = self._phase
        self.fault_reason = reason
        self._fault_recoverable = recoverable
        self._set_phase(Phase.FAULT)

    def _recover(self) -> None:
        # Both streams are fresh again after a dropout: back to where the controller was. A plan
        # is a function of time since touchdown and the present pose, so BUFFERING resumes at the
        # present point of the plan (or ends in HOLD if the plan ran out during the dropout).
        self.fault_recoveries += 1
        self.fault_reason = ''
        self._fault_recoverable = False
        self._set_phase(self._phase_before_fault)

    # -- inputs ----------------------------------------------------------------------------------
    def on_imu(self, t: float, linear_acceleration) -> None:
        acceleration = _finite_floats(linear_acceleration, 3)
        if acceleration is None or not math.isfinite(t):
            self.rejected['imu'] += 1
            return
        self.samples['imu'] += 1
        self.last_imu_time = t
        phase = self._phase
        if phase in _ACTIVE:
            self.contact.observe_imu(t, acceleration[2])
        if phase == Phase.BUFFERING:
            self.active_strategy.observe_imu(t, acceleration[2])
        if phase == Phase.FALLING:
            self.speed.update(t, acceleration[2])
        elif phase == Phase.ARMED or (phase == Phase.IDLE and self.config.arm_on_free_fall):
            if self.free_fall.update(t, acceleration):
                if phase == Phase.IDLE:
                    self.contact.reset()
                self.speed.start_fall(self.free_fall.fall_start)
                self.speed.update(t, acceleration[2])
                self._set_phase(Phase.FALLING)
                self._prepare()

    def on_joint_state(self, t: float, position, velocity, effort=()) -> None:
        q = _finite_floats(position, 2)
        qd = _finite_floats(velocity, 2)
        tau = _finite_floats(effort, 2) if len(effort) else (0.0, 0.0)
        if q is None or qd is None or tau is None or not math.isfinite(t):
            self.rejected['joint_state'] += 1
            return
        self.samples['joint_state'] += 1
        self.last_joint_time = t
        self.position, self.velocity, self.effort = q, qd, tau
        if self._phase in _ACTIVE:
            self.contact.observe_joints(t, qd)

    def on_force(self, t: float, axial_force: float, now: float | None = None) -> ControlCommand:
        """One command for one force sample (every phase). Reacts on the triggering sample itself.

        ``now``: the receiver's clock on the stamps' time base (None without one), to tell a sample
        from the future and a restarted source."""
        valid = math.isfinite(t) and isinstance(axial_force, (int, float)) and math.isfinite(axial_force)
        if valid:
            verdict = self.force_stamps.check(t, now)
            if verdict in REJECTED:
                # Duplicated delivery (same stamp), out of order (a swap, a replay) or from the
                # future: acting on it twice, backwards in time or adopting a wrong time base would
                # corrupt the detector's rate and every staleness check after it.
                valid = False
                if verdict == FUTURE:
                    ahead = t - now if now is not None and now > 0.0 else t - (self.last_force_time or 0.0)
                    self.time_base_error = (f'a foot force sample stamped {t:.3f} s, {ahead:.3f} s ahead of '
                                            f"{'the clock' if now else 'the stream'}, rejected "
                                            f'({self.future_force} so far)')
            elif verdict in (RESYNC_BACK, RESYNC_FORWARD):
                self._resync_time_base(t)
        if not valid:
            self.rejected['force'] += 1
            if not self._drop_finished:
                self.drop_rejected_force += 1
                self.drop_rejected_last_time = t
            # A bad sample is skipped, never acted on: keep following the plan, else hold.
            return self._command(t) if self._phase == Phase.BUFFERING else self._hold()
        self.samples['force'] += 1
        if self.last_force_time is not None:
            self.force_interval = t - self.last_force_time
        self.last_force_time = t
        if self._phase != Phase.FAULT and self._joints_stale(t):
            self._fault(f'joint states stale ({self._age(t, self.last_joint_time)})', recoverable=True)
        elif (self._phase == Phase.FAULT and self._fault_recoverable
              and self.config.recover_on_fresh_input and not self._joints_stale(t)):
            self._recover()
        phase = self._phase
        started = False
        if phase in _ACTIVE:
            if self.contact.update(t, float(axial_force)):
                # The plan runs from the first loaded sample, however long the confirmation took.
                self._start_buffering(self.contact.touchdown_time)
                started = self._phase == Phase.BUFFERING and self.first_buffer_command is None
        else:
            self.contact.in_contact = float(axial_force) >= self.config.contact.force_threshold
        if self._phase == Phase.BUFFERING:
            self.active_strategy.observe_force(t, float(axial_force))
            command = self._command(t)
            if started:
                self.buffer_start_sample_time = t
                self.first_buffer_command = (command.mode, tuple(float(v) for v in command.values))
            return command
        if self._phase == Phase.FALLING:
            return self._fall_command(t)
        return self._hold()

    def note_unaligned_force(self) -> None:
        """The node acted on a force sample before the joint states or IMU of its own step had come (it
        waited ``input_alignment_wait``): a lockstep drop with any is not the loop's answer to its steps."""
        self.unaligned_force += 1
        if not self._drop_finished:
            self.drop_unaligned_force += 1

    @property
    def duplicate_force(self) -> int:
        """Force samples stamped as the last accepted one."""
        return self.force_stamps.counts[DUPLICATE]

    @property
    def out_of_order_force(self) -> int:
        """Force samples older than the last accepted one (not a restart)."""
        return self.force_stamps.counts[OUT_OF_ORDER]

    @property
    def future_force(self) -> int:
        """Force samples too far ahead of the clock (or an unconfirmed jump forward)."""
        return self.force_stamps.counts[FUTURE]

    @property
    def time_base_resyncs(self) -> int:
        counts = self.force_stamps.counts
        return counts[RESYNC_BACK] + counts[RESYNC_FORWARD]

    def _resync_time_base(self, t: float) -> None:
        # Everything timed on the old base restarts on the new one: the other streams' last stamps
        # (so their staleness counts from now, not from an old time ahead of it) and the detectors'
        # windows. A drop in flight cannot go on: its plan and fall estimate ran on the old time.
        self.time_base_error = self.force_stamps.last_resync.describe('foot force')
        if self.last_joint_time is not None and self.last_joint_time > t:
            self.last_joint_time = t
        if self.last_imu_time is not None and self.last_imu_time > t:
            self.last_imu_time = t
        was = self._phase_before_fault if self._phase == Phase.FAULT else self._phase
        if was in _IN_FLIGHT:
            self._fault(f'{self.time_base_error} during {was.value}')      # until reset()
        else:
            self.contact.reset()
            self.free_fall.reset()
            self.speed.reset()

    def check_inputs(self, t: float) -> ControlCommand | None:
        """Staleness check from a timer; on a new FAULT returns the zero-velocity hold to publish."""
        if self._phase == Phase.FAULT:
            return None
        if self.last_force_time is not None and t - self.last_force_time > self.config.input_timeout:
            self._fault(f'foot force stale ({self._age(t, self.last_force_time)})', recoverable=True)
        elif self._joints_stale(t):
            self._fault(f'joint states stale ({self._age(t, self.last_joint_time)})', recoverable=True)
        else:
            return None
        return self._hold()

    # -- internals -------------------------------------------------------------------------------
    def _joints_stale(self, t: float) -> bool:
        return self.last_joint_time is not None and t - self.last_joint_time > self.config.input_timeout

    @staticmethod
    def _age(t: float, last: float | None) -> str:
        return 'never received' if last is None else f'{t - last:.3f} s old'

    def _start_buffering(self, t: float) -> None:
        if self.position is None:
            self._fault('touchdown before any joint state')
            return
        speed, source = self.speed.estimate(t) if self._phase == Phase.FALLING else (
            self.speed.fallback_estimate())
        self.touchdown_time, self.touchdown_speed, self.touchdown_speed_source = t, speed, source
        self.active_strategy = self.strategy
        self.fallback_reason = ''
        try:
            self.strategy.start(t, np.array(self.position), -speed)
        except (ValueError, SingularPoseError) as error:
            if self.config.plan_fallback != 'cubic' or self.strategy.name == 'velocity_planning':
                self._fault(f'cannot plan from the touchdown pose: {error}')
                return
            # A plan that cannot be made must still buffer: a rigid hold is the unbuffered peak.
            # The paper's cubic (Eq. 12) needs no pad model and no stroke solve.
            self.fallback_reason = f'{self.strategy.name}: {error}; buffering with the cubic (Eq. 12)'
            fallback = _cubic_strategy(self.config, self.kinematics)
            try:
                fallback.start(t, np.array(self.position), -speed)
            except (ValueError, SingularPoseError) as second:
                self._fault(f'cannot plan from the touchdown pose: {error}; the cubic neither: {second}')
                return
            self.active_strategy = fallback
            self.fallbacks += 1
        self._set_phase(Phase.BUFFERING)

    def _fall_command(self, t: float) -> ControlCommand:
        """While FALLING: the strategy's pre-contact rates (clamped; zero for a joint at its limit), else the hold."""
        if self.position is None or self.velocity is None:
            return self._hold()
        try:
            rates = self.strategy.fall_command(t, self.position, self.velocity, self.speed.speed_so_far)
        except (ValueError, SingularPoseError):
            rates = None
        if rates is None:
            return self._hold()
        values = []
        for i in range(2):
            value = float(rates[i]) if math.isfinite(rates[i]) else 0.0
            value = min(self._velocity_limit[i], max(-self._velocity_limit[i], value))
            q = self.position[i]
            if (value > 0.0 and q >= self._high[i]) or (value < 0.0 and q <= self._low[i]):
                return self._hold()
            values.append(value)
        return ControlCommand(VELOCITY, np.array(values), self._phase, None)

    def _hold(self) -> ControlCommand:
        return ControlCommand(VELOCITY, np.zeros(2), self._phase, None)

    def _command(self, t: float) -> ControlCommand:
        strategy = self.active_strategy
        try:
            step = strategy.step(t, self.position, self.velocity)
        except SingularPoseError as error:
            self.hold_reason = str(error)
            self._set_phase(Phase.HOLD)
            return self._hold()
        if step.done:
            self.hold_reason = 'strategy finished'
            self._set_phase(Phase.HOLD)
            return self._hold()
        mode = strategy.mode
        limit = self._velocity_limit if mode == VELOCITY else self._effort_limit
        q = self.position
        values = []
        for i in range(2):
            value = step.values[i]
            if not math.isfinite(value):
                value = 0.0
            value = min(limit[i], max(-limit[i], value))
            if (value > 0.0 and q[i] >= self._high[i]) or (value < 0.0 and q[i] <= self._low[i]):
                if mode == VELOCITY:
                    # With the foot pinned one joint cannot stop alone: end the buffer, hold both.
                    self.hold_reason = f'{self.leg.joint_names[i]} reached its limit'
                    self._set_phase(Phase.HOLD)
                    return self._hold()
                value = 0.0
            values.append(value)
        return ControlCommand(mode, np.array(values), Phase.BUFFERING, step.planned_hip_velocity)

    def status(self) -> dict:
        """Counters and state for diagnostics."""
        return {
            'phase': self._phase.value, 'strategy': self.config.strategy,
            'config_pending': self.pending_config is not None,
            'fault_reason': self.fault_reason, 'hold_reason': self.hold_reason,
            'touchdown_time': self.touchdown_time, 'touchdown_speed': self.touchdown_speed,
            'touchdown_speed_source': self.touchdown_speed_source,
            'rejected_force': self.rejected['force'], 'rejected_joint_state': self.rejected['joint_state'],
            'rejected_imu': self.rejected['imu'], 'duplicate_force': self.duplicate_force,
            'out_of_order_force': self.out_of_order_force, 'future_force': self.future_force,
            'time_base_resyncs': self.time_base_resyncs, 'time_base_error': self.time_base_error,
            'fault_recoveries': self.fault_recoveries,
            'plan_fallbacks': self.fallbacks, 'fallback_reason': self.fallback_reason,
            'touchdown_rehearsals': self.rehearsals, 'touchdown_rehearsals_skipped': self.rehearsals_skipped,
            'touchdown_rehearsal_error': self.rehearsal_error,
            'rejected_touchdowns': self.contact.rejected_candidates,
            'drop_rejected_force': self.drop_rejected_force,
            'drop_rejected_last_time': self.drop_rejected_last_time,
            'unaligned_force': self.unaligned_force, 'drop_unaligned_force': self.drop_unaligned_force,
            'buffer_start_sample_time': self.buffer_start_sample_time,
            'first_buffer_command': (None if self.first_buffer_command is None else
                                     ' '.join((self.first_buffer_command[0],
                                               *(repr(v) for v in self.first_buffer_command[1])))),
            'force_samples': self.samples['force'],
            'joint_state_samples': self.samples['joint_state'], 'imu_samples': self.samples['imu'],
        }


def rehearse_drop(leg: LegConfig, config: Config, stance_samples: int = 40) -> list[Phase]:
    """A synthetic drop (hanging, free fall, touchdown, stance) through a scratch controller built from
    ``leg`` and ``config``; returns the phases it went through. The node runs it once at start-up
    (``rehearse_at_start``): a process's first touchdown otherwise pays Python's and numpy's first-call
    costs (0.3-0.5 ms more in a fresh process on this machine) on exactly the sample whose answer must
    make the next 1 kHz step. Touches nothing of the real controller."""
    scratch = BufferController(leg, config)
    dt, g = 0.001, leg.gravity
    q = np.array(leg.touchdown_position, float)
    still = np.zeros(2)
    threshold = config.contact.force_threshold
    phases = [scratch.phase]
    t = 1.0

    def sample(acceleration: float, force: float, position) -> None:
        nonlocal t
        t += dt
        scratch.on_joint_state(t, position, still, still)
        scratch.on_imu(t, (0.0, 0.0, acceleration))
        command = scratch.on_force(t, force)
        if command.phase != phases[-1]:
            phases.append(command.phase)

    for _ in range(30):                        # hanging: 1 g, unloaded
        sample(g, 0.0, q)
    if scratch.phase in (Phase.IDLE, Phase.HOLD):
        scratch.arm()
    for _ in range(150):                       # free fall, ~0.11 m
        sample(0.0, 0.0, q)
    for _ in range(stance_samples):            # on the ground: the load and the deceleration
        sample(3.0 * g, 4.0 * threshold + leg.total_mass * g, q)
    return phases


def _finite_floats(values, length: int) -> tuple | None:
    """``values`` as a tuple of ``length`` finite floats, or None (wrong length, not numbers, NaN/inf)."""
    try:
        if len(values) != length:
            return None
        if type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1:
            out = tuple(values.tolist())            # in C: 0.2 against 1.2 µs element by element
        else:
            out = tuple(map(float, values))
    except (TypeError, ValueError):
        return None
    for v in out:
        if v - v != 0.0:          # NaN or infinite (faster than math.isfinite per element)
            return None
    return out
