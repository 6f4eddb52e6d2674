"""The driver core: commands -> frames, frames -> joint states, watchdog, soft stops, motor-mode tracking,
latched faults and health reports. Pure (no rclpy, no bus).

The node calls it with a monotonic ``now`` (commands, ticks and services from the executor, frames from
the bus reader thread, under one lock) and sends the frames it returns. Protocol details live behind
``motors.MotorLink``; this module never looks inside a frame itself.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from leg_common.actuator import VelocityReference
from leg_common.health import ERROR, OK, WARN, Freshness, RateMeter, StatusReport
from leg_common.joint_command import VELOCITY, CommandRejected, JointCommandLimiter, clamp

from .frames import Frame
from .joint_map import soft_stop
from .motors import Feedback, MotorLink, make_link
from .parameters import MotorSpec, SafetyConfig

CAN_ERR_BUSOFF = 0x40   # SocketCAN error class bit in the error frame's id (linux/can/error.h)

HOLD, IDLE = 'hold', 'idle'
HOLD_OTHERS, DISABLE_ALL = 'hold_others', 'disable_all'
FAULT_POLICIES = (HOLD_OTHERS, DISABLE_ALL)
HELD = (HOLD, 0.0)      # what a motor was last sent: (kind, joint value)


@dataclass
class MotorState:
    spec: MotorSpec
    link: MotorLink
    freshness: Freshness
    replies: RateMeter = field(default_factory=RateMeter)
    sent: RateMeter = field(default_factory=RateMeter)
    position: float | None = None      # joint side [rad]
    velocity: float | None = None      # [rad/s]
    effort: float | None = None        # [N m]
    temperature: float | None = None   # [degC]
    fault: str = ''                    # as the last reply said
    latched_fault: str = ''            # the first fault since the last clear (kept until ~/clear_faults)
    faults: int = 0                    # fault replies counted (a fault that persists counts once)
    decode_errors: int = 0
    last_decode_error: str = ''
    in_motor_mode: bool = False        # what the driver believes, from what it sent and what the bus told
    mode_confirmed: bool = False       # a reply since the last enable (and, if the motor says, "enabled")
    mode_lost: str = ''                # why the motor is believed out of motor mode without being asked
    mode_losses: int = 0
    last_sent: tuple = HELD
    last_heard: float | None = None    # any frame of this motor, decodable or not (it is alive)
    was_stale: bool = True
    updated: bool = False              # new state since the last joint-state publish
    updated_at: float = 0.0            # when ``updated`` was set (the oldest unpublished news)
    # The velocity mode's position reference (joint side): the integral of the commanded velocity,
    # restarted at the measured position whenever what the motor is told changes kind (enable, hold,
    # velocity, effort); sent as the MIT p_des with kp (leg_common.actuator.VelocityReference).
    reference: VelocityReference | None = None
    reference_kind: str | None = None
    reference_time: float = 0.0

    def __post_init__(self):
        self.reference = VelocityReference(self.spec.actuator.position_error_limit)

    def reference_position(self, kind: str, velocity: float, now: float) -> float | None:
        """The motor-side p_des for a ``velocity`` [rad/s, joint side] command of ``kind`` at ``now``,
        None when the link does not take one or the joint's position is unknown (damping only).
        The firmware holds p_des until the next frame: at the controller's 1 kHz the staircase lags
        the reference by v_des x 0.5 ms on average (kp x 5 mrad at 10 rad/s), which kd's v_des covers."""
        if not self.link.holds_position or self.position is None:
            self.reference_kind = None
            return None
        if kind != self.reference_kind:
            self.reference.reset(self.position)
            self.reference_kind, self.reference_time = kind, now
        reference = self.reference.advance(velocity, max(0.0, now - self.reference_time), self.position)
        self.reference_time = now
        return self.spec.transform.motor_position(reference)

    @property
    def healthy(self) -> bool:
        return not (self.latched_fault or self.mode_lost)

    def apply(self, feedback: Feedback, now: float) -> None:
        t = self.spec.transform
        if feedback.position is not None:
            self.position = t.joint_position(feedback.position)
        if feedback.velocity is not None:
            self.velocity = t.joint_velocity(feedback.velocity)
        if feedback.effort is not None:
            self.effort = t.joint_effort(feedback.effort)
        if feedback.temperature is not None:
            self.temperature = feedback.temperature
        if feedback.fault is not None:
            if feedback.fault and feedback.fault != self.fault:
                self.faults += 1
            if feedback.fault and not self.latched_fault:
                self.latched_fault = feedback.fault
            self.fault = feedback.fault
        if feedback.is_state:
            self.freshness.mark(now)
            self.replies.tick(now)
            self.mark_updated(now)

    def mark_updated(self, now: float) -> None:
        if not self.updated:
            self.updated, self.updated_at = True, now


@dataclass
class JointStateSample:
    names: list[str]
    position: list[float]
    velocity: list[float]
    effort: list[float]


class DriverCore:
    def __init__(self, specs: Sequence[MotorSpec], safety: SafetyConfig | None = None, **overrides):
        self.safety = safety = (safety or SafetyConfig()).replace(**overrides)
        self.motors = [MotorState(s, make_link(s), Freshness(safety.reply_timeout)) for s in specs]
        self.limiter = JointCommandLimiter([s.joint for s in specs], [s.limits.velocity for s in specs],
                                           [s.limits.effort for s in specs])
        self.enabled = False
        self.mode = IDLE
        self.last_command: float | None = None
        self.last_keepalive = -float('inf')
        self.enabled_at: float | None = None
        self._targets: tuple[float, ...] = ()
        self.timed_out = False
        self.commands = RateMeter()
        self.ignored_disabled = 0
        self.ignored_fault = 0
        self.soft_stops = 0
        self.watchdog_trips = 0
        self.unknown_replies = 0
        self.foreign_frames = 0
        self.error_frames = 0
        self.bus_off_frames = 0
        self.recent_errors = RateMeter(safety.error_window)     # error frames + unknown replies
        self._by_reply_id: dict[int, list[MotorState]] = {}
        for motor in self.motors:
            for reply_id in motor.link.reply_ids():
                self._by_reply_id.setdefault(reply_id, []).append(motor)
        self.echo_ids = frozenset().union(*(m.link.echo_ids() for m in self.motors))

    @property
    def joint_names(self) -> list[str]:
        return [m.spec.joint for m in self.motors]

    @property
    def keepalive_period(self) -> float:
        return self.safety.keepalive_period

    @property
    def command_timeout(self) -> float:
        return self.safety.command_timeout

    @property
    def accepted(self) -> int:
        return self.limiter.accepted

    @property
    def rejected(self) -> int:
        return self.limiter.rejected_total

    @property
    def clamped(self) -> int:
        return self.limiter.clamped

    @property
    def last_rejection(self) -> str:
        return self.limiter.last_rejection

    @property
    def faulted(self) -> list[MotorState]:
        return [m for m in self.motors if not m.healthy]

    def _sent(self, motor: MotorState, frames: list[Frame], now: float) -> list[Frame]:
        for _ in frames:
            motor.sent.tick(now)
        return frames

    def _hold(self, motor: MotorState, now: float) -> list[Frame]:
        """Zero velocity: the position where the hold began (a fresh reply's), else damping only."""
        motor.last_sent = HELD
        position = None if motor.freshness.is_stale(now) else motor.reference_position(HOLD, 0.0, now)
        if position is None:
            motor.reference_kind = None
        return self._sent(motor, motor.link.hold(position), now)

    # ---- requests -------------------------------------------------------------------------------
    def enable(self, now: float) -> list[Frame]:
        """Enter motor mode; the motors hold (zero velocity, damping) until the first command. The node
        then checks ``enable_problem`` until it is '' or ``safety.enable_timeout`` has passed."""
        self.enabled = True
        self.mode = HOLD
        self.last_command = None
        self.timed_out = False
        self.enabled_at = now
        frames = []
        for m in self.motors:
            # An enable is the request to try again: latched faults are forgotten, and a fault the motor
            # still reports (ODrive: after its Clear_Errors) refuses the enable in ``enable_problem``.
            m.in_motor_mode, m.mode_confirmed, m.mode_lost, m.latched_fault = True, False, '', ''
            m.reference_kind = None        # the hold starts at the measured position
            frames += self._sent(m, m.link.enable(), now) + self._hold(m, now)
        self.last_keepalive = now
        return frames

    def enable_problem(self, now: float) -> str:
        """Why the last enable is not (yet) verified, '' once every motor replied after it, reports no fault,
        says it is in motor mode (where its protocol tells) and stands inside its position limits."""
        problems = []
        for m in self.motors:
            limits = m.spec.limits
            if m.freshness.last is None or self.enabled_at is None or m.freshness.last < self.enabled_at:
                problems.append(f'{m.spec.joint}: no reply from motor {m.spec.motor_id}')
            elif m.fault:
                problems.append(f'{m.spec.joint}: motor fault {m.fault}')
            elif m.link.reports_mode and not m.mode_confirmed:
                problems.append(f'{m.spec.joint}: motor does not report motor mode')
            elif m.position is None or not limits.position_min <= m.position <= limits.position_max:
                problems.append(f'{m.spec.joint}: position {m.position:.3f} rad outside the limits '
                                f'[{limits.position_min:g}, {limits.position_max:g}]')
        if not problems:
            for m in self.motors:    # a fault reported during the enable and cleared since (ODrive)
                m.latched_fault = ''
        return '; '.join(problems)

    def disable(self, now: float) -> list[Frame]:
        """Leave motor mode on every motor (sent whatever the state, so it is also the shutdown path)."""
        self.enabled = False
        self.mode = IDLE
        self.timed_out = False
        frames = []
        for m in self.motors:
            m.in_motor_mode = m.mode_confirmed = False
            m.mode_lost = ''
            m.last_sent = HELD
            m.reference_kind = None
            frames += self._sent(m, m.link.disable(), now)
        return frames

    def hold_all(self, now: float) -> list[Frame]:
        """Zero velocity with damping on every motor (the shutdown's damping phase): commands stop here."""
        self.mode = HOLD
        self.last_keepalive = now
        frames = []
        for m in self.motors:
            frames += self._hold(m, now)
        return frames

    def set_zero(self, now: float) -> list[Frame]:
        """Make the present position the motors' zero; refused in motor mode (the joint would jump)."""
        if self.enabled:
            raise CommandRejected('set_zero', 'set zero refused in motor mode: call ~/disable first')
        frames = []
        for m in self.motors:
            frames += self._sent(m, m.link.set_zero(), now)
        return frames

    def clear_faults(self, now: float) -> str:
        """Forget latched faults (a fault the motors still report latches again with the next reply)."""
        cleared = [f'{m.spec.joint} ({m.latched_fault})' for m in self.motors if m.latched_fault]
        for m in self.motors:
            m.latched_fault = ''
        return ', '.join(cleared)

    # ---- commands -------------------------------------------------------------------------------
    def _decide(self, motor: MotorState, kind: str, value: float, now: float) -> tuple:
        """What one motor gets for a joint-side ``value``: the soft stop from its latest reply; a motor
        without a fresh state is held, never driven."""
        if motor.freshness.is_stale(now) or motor.position is None:
            return HELD
        # Where the joint will be when the next tick can act again: the last reply moved on by its
        # velocity (replies come every 1-10 ms; at 20 rad/s that is up to 0.2 rad).
        ahead = now - motor.freshness.last + self.safety.tick_period
        position = motor.position + (motor.velocity or 0.0) * ahead
        limited = soft_stop(kind, value, position, motor.spec.limits, self.safety.braking_zone)
        return HELD if limited is None else (kind, limited)

    def _frames_for(self, motor: MotorState, decision: tuple, now: float) -> list[Frame]:
        if decision == HELD:
            return self._hold(motor, now)
        kind, value = decision
        spec = motor.spec
        if kind == VELOCITY:
            target, _ = clamp(spec.transform.motor_velocity(value), motor.link.velocity_range)
            position = motor.reference_position(VELOCITY, spec.transform.joint_velocity(target), now)
            frames = motor.link.velocity(target, position)
        else:
            target, _ = clamp(spec.transform.motor_torque(value), motor.link.torque_range)
            motor.reference_kind = None
            frames = motor.link.effort(target)
        motor.last_sent = decision
        return self._sent(motor, frames, now)

    def command(self, kind: str, values: Sequence[float], now: float) -> list[Frame]:
        """A velocity (rad/s) or effort (N m) command for every joint -> frames; CommandRejected if bad."""
        joint_values = self.limiter.apply(kind, values)
        if not self.enabled:
            self.ignored_disabled += 1
            return []
        if self.faulted:
            self.ignored_fault += 1
            return []
        self.commands.tick(now)
        self.last_command = now
        self.timed_out = False
        self.mode = kind
        self._targets = joint_values
        self.last_keepalive = now
        frames = []
        for motor, value in zip(self.motors, joint_values):
            frames += self._frames_for(motor, self._decide(motor, kind, value, now), now)
        return frames

    def _keepalive_due(self, now: float) -> bool:
        # Due half a tick early: on a tick_period timer a strict ">= keepalive_period" test fires one tick
        # late whenever the timer runs a little early (15 ms instead of 10 on a 5 ms timer).
        return now - self.last_keepalive >= self.safety.keepalive_period - 0.5 * self.safety.tick_period

    def _track_mode(self, motor: MotorState, now: float) -> None:
        if not motor.in_motor_mode or self.enabled_at is None:
            return
        since = max(motor.last_heard if motor.last_heard is not None else -float('inf'), self.enabled_at)
        if now - since > self.safety.firmware_timeout:
            self._lose_mode(motor, f'no reply for {(now - since) * 1e3:.0f} ms, longer than the firmware CAN '
                                   f'timeout {self.safety.firmware_timeout * 1e3:.0f} ms', now)

    def _lose_mode(self, motor: MotorState, why: str, now: float) -> None:
        motor.in_motor_mode = motor.mode_confirmed = False
        motor.mode_lost = why
        motor.mode_losses += 1
        motor.mark_updated(now)

    def tick(self, now: float) -> list[Frame]:
        """Every ``tick_period``: motor-mode tracking, the fault policy, the watchdog hold, the soft stop
        from the latest replies, keepalive/poll frames."""
        frames: list[Frame] = []
        for m in self.motors:
            self._track_mode(m, now)
        if self.enabled and self.faulted and self.safety.fault_policy == DISABLE_ALL:
            return self.disable(now)
        if self.enabled:
            silent = self.last_command is None or now - self.last_command > self.safety.command_timeout
            if (silent or self.faulted) and self.mode != HOLD:
                self.mode = HOLD
                self.timed_out = silent
                self.watchdog_trips += int(silent)
                self.last_keepalive = -float('inf')
            if self.mode == HOLD:
                if self._keepalive_due(now):
                    for m in self.motors:
                        frames += self._hold(m, now)
                    self.last_keepalive = now
            else:
                # Between two commands: the soft stop from the latest replies, and the last command
                # repeated every keepalive period (MIT motors reply only to frames, and their CAN
                # timeout must be fed while the watchdog waits).
                keepalive = self._keepalive_due(now)
                for motor, value in zip(self.motors, self._targets):
                    decision = self._decide(motor, self.mode, value, now)
                    if decision != motor.last_sent:
                        self.soft_stops += 1
                        frames += self._frames_for(motor, decision, now)
                    elif keepalive:
                        frames += self._frames_for(motor, decision, now)
                if keepalive:
                    self.last_keepalive = now
        elif self._keepalive_due(now):
            for m in self.motors:
                frames += self._sent(m, m.link.poll(), now)
            self.last_keepalive = now
        for m in self.motors:
            stale = m.freshness.is_stale(now)
            if stale and not m.was_stale:
                m.mark_updated(now)  # publish once more so the joint visibly drops out
            m.was_stale = stale
        return frames

    # ---- replies --------------------------------------------------------------------------------
    def on_frame(self, frame: Frame, now: float) -> str | None:
        """One received frame; returns 'state' (a joint updated), 'bus_off', or None."""
        if frame.is_error_frame:
            self.error_frames += 1
            self.recent_errors.tick(now)
            if frame.arbitration_id & CAN_ERR_BUSOFF:
                self.bus_off_frames += 1
                return 'bus_off'
            return None
        candidates = self._by_reply_id.get(frame.arbitration_id)
        if candidates is None or frame.is_extended_id or frame.is_remote_frame:
            self.foreign_frames += 1   # other devices, and our own commands echoed by udp_multicast
            return None
        motor = next((m for m in candidates if m.link.claims(frame)), None)
        if motor is None:
            self.unknown_replies += 1  # on a reply id of ours, but no configured motor's reply
            self.recent_errors.tick(now)
            return None
        self._track_mode(motor, now)   # the gap that just ended
        motor.last_heard = now
        try:
            feedback = motor.link.parse(frame)
        except ValueError as error:
            motor.decode_errors += 1
            motor.last_decode_error = str(error)
            self.recent_errors.tick(now)
            return None
        if feedback is None:
            return None
        motor.apply(feedback, now)
        if motor.in_motor_mode:
            if feedback.enabled is False and motor.mode_confirmed:
                self._lose_mode(motor, 'the motor reports it left motor mode', now)
            elif (feedback.enabled or (feedback.is_state and not motor.link.reports_mode)) and \
                    self.enabled_at is not None and now >= self.enabled_at:
                motor.mode_confirmed = True
        return 'state' if feedback.is_state else None

    # ---- outputs --------------------------------------------------------------------------------
    def _reported(self, motor: MotorState, now: float) -> bool:
        """In /joint_states: fresh, and not faulted nor limp without being asked (the controller, which
        requires every joint, then stops trusting the leg)."""
        return not motor.freshness.is_stale(now) and motor.position is not None and motor.healthy

    def complete_update(self, now: float) -> bool:
        """Every healthy motor has new state since the last publish (publish right away). Not only the
        fresh ones: after the driver stalled past ``reply_timeout`` (a loaded machine)
        every motor looks stale until its queued reply is read, so counting the fresh ones published the
        first motor's reply alone, a joint_states without the other joint, just before the complete one
        (also at start-up, before the second motor's first reply: leg_buffer_stack's controller rejected
        it and went to FAULT). A motor that really went silent leaves the publish to the period
        (``pending_update``), which reports the fresh joints only."""
        expected = [m for m in self.motors if m.healthy]
        return bool(expected) and all(m.updated for m in expected)

    def pending_update(self, now: float, grace: float) -> bool:
        """The periodic publish: every healthy motor has news (as ``complete_update``), or some news has
        waited ``grace`` for the rest. Not any news at once: after a stall the other motors' replies are
        queued right behind the first one read, and a period that fell between them published that
        joint alone (a joint_states without the knee, seen under load; the controller rejects it). A
        motor that really went silent is left out once the grace has passed."""
        return self.complete_update(now) or any(m.updated and now - m.updated_at >= grace for m in self.motors)

    def joint_state(self, now: float) -> JointStateSample | None:
        """Fresh, healthy joints only: a motor without a recent reply, faulted or out of motor mode
        unasked is left out (never reported as fine)."""
        sample = JointStateSample([], [], [], [])
        for m in self.motors:
            m.updated = False
            if not self._reported(m, now):
                continue
            sample.names.append(m.spec.joint)
            sample.position.append(m.position)
            sample.velocity.append(m.velocity if m.velocity is not None else 0.0)
            sample.effort.append(m.effort if m.effort is not None else 0.0)
        return sample if sample.names else None

    def reports(self, now: float) -> list[StatusReport]:
        age = None if self.last_command is None else now - self.last_command
        values = {'enabled': self.enabled, 'mode': self.mode, 'command_rate': self.commands.rate(now),
                  'command_age': 'none' if age is None else round(age, 4), **self.limiter.counts(),
                  'ignored_disabled': self.ignored_disabled, 'ignored_fault': self.ignored_fault,
                  'soft_stop_frames': self.soft_stops, 'watchdog_trips': self.watchdog_trips,
                  'unknown_replies': self.unknown_replies, 'error_frames': self.error_frames,
                  'bus_off_frames': self.bus_off_frames, 'foreign_frames': self.foreign_frames,
                  'recent_errors_per_s': self.recent_errors.rate(now), 'fault_policy': self.safety.fault_policy}
        faulted = self.faulted
        if faulted and (self.enabled or any(m.latched_fault for m in faulted)):
            held = 'every motor out of motor mode' if self.safety.fault_policy == DISABLE_ALL else \
                'every joint held (zero velocity, damping)'
            level, message = ERROR, (f'{", ".join(m.spec.joint for m in faulted)} faulted or out of motor '
                                     f'mode: commands ignored, {held}; ~/clear_faults then ~/enable')
        elif self.timed_out:
            level, message = WARN, (f'no command for more than {self.safety.command_timeout * 1e3:.0f} ms: '
                                    'holding (zero velocity, damping)')
        elif not self.enabled:
            level, message = OK, 'disabled (not in motor mode); call ~/enable'
        elif self.mode == HOLD:
            level, message = OK, 'enabled, holding until the first command'
        else:
            level, message = OK, f'enabled, {self.mode} commands'
        recent = self.recent_errors.rate(now) * self.safety.error_window
        if recent and level == OK:
            level, message = WARN, message + (f'; {recent:.0f} error frames, undecodable replies or replies '
                                              f'from unknown motor ids in the last {self.safety.error_window:g} s')
        reports = [StatusReport('commands', level, message, values)]
        for m in self.motors:
            reply_age = m.freshness.age(now)
            mvalues = {'protocol': m.spec.protocol, 'motor_id': m.spec.motor_id,
                       'reply_rate': m.replies.rate(now), 'frame_rate': m.sent.rate(now),
                       'reply_age': 'none' if reply_age is None else round(reply_age, 4),
                       'replies': m.replies.total, 'frames_sent': m.sent.total,
                       'temperature': 'unknown' if m.temperature is None else m.temperature,
                       'fault': m.fault or 'none', 'latched_fault': m.latched_fault or 'none',
                       'faults': m.faults, 'in_motor_mode': m.in_motor_mode, 'mode_losses': m.mode_losses,
                       'decode_errors': m.decode_errors, 'last_decode_error': m.last_decode_error or 'none'}
            if m.mode_lost:
                level, message = ERROR, f'out of motor mode: {m.mode_lost}; call ~/enable'
            elif m.freshness.is_stale(now):
                level, message = ERROR, (f'no valid reply from motor {m.spec.motor_id} for more than '
                                         f'{m.freshness.timeout * 1e3:.0f} ms: joint not reported'
                                         + (f' (last decode error: {m.last_decode_error})'
                                            if m.last_decode_error else ''))
            elif m.latched_fault:
                level, message = ERROR, (f'motor fault (latched): {m.latched_fault}'
                                         + ('' if m.fault else ', no longer reported') + '; ~/clear_faults')
            elif m.in_motor_mode:
                level, message = OK, 'in motor mode, replying'
            else:
                level, message = OK, 'replying (not in motor mode)'
            reports.append(StatusReport(f'{m.spec.joint} motor', level, message, mvalues))
        return reports
