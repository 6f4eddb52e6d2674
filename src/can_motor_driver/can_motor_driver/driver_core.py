"""The driver core: commands -> frames, frames -> joint states, watchdog and health. Pure (no rclpy, no bus).

The node calls it from one thread (the executor) with a monotonic ``now`` and sends the frames it returns.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from leg_common.health import ERROR, OK, WARN, Freshness, RateMeter, StatusReport

from .frames import Frame
from .joint_map import CommandRejected, check_command, clamp, limit_velocity
from .motors import Feedback, MitLink, OdriveLink, make_link
from .parameters import MotorSpec

CAN_ERR_BUSOFF = 0x40   # SocketCAN error class bit in the error frame's id (linux/can/error.h)

VELOCITY, EFFORT, HOLD, IDLE = 'velocity', 'effort', 'hold', 'idle'


@dataclass
class MotorState:
    spec: MotorSpec
    link: MitLink | OdriveLink
    freshness: Freshness
    replies: RateMeter = field(default_factory=RateMeter)
    sent: RateMeter = field(default_factory=RateMeter)
    position: float | None = None      # joint side [rad]
    velocity: float | None = None      # [rad/s]
    effort: float | None = None        # [N m]
    temperature: float | None = None   # [degC]
    fault: str = ''
    decode_errors: int = 0
    was_stale: bool = True
    updated: bool = False              # new state since the last joint-state publish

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
            self.fault = feedback.fault
        if feedback.is_state:
            self.freshness.mark(now)
            self.replies.tick(now)
            self.updated = True


@dataclass
class JointStateSample:
    names: list[str]
    position: list[float]
    velocity: list[float]
    effort: list[float]


class DriverCore:
    def __init__(self, specs: Sequence[MotorSpec], command_timeout: float = 0.05,
                 keepalive_period: float = 0.01, reply_timeout: float = 0.1):
        self.motors = [MotorState(s, make_link(s), Freshness(reply_timeout)) for s in specs]
        self.command_timeout = command_timeout
        self.keepalive_period = keepalive_period
        self.enabled = False
        self.mode = IDLE
        self.last_command: float | None = None
        self.last_keepalive = -float('inf')
        self.timed_out = False
        self.commands = RateMeter()
        self.accepted = 0
        self.rejected = 0
        self.clamped = 0
        self.ignored_disabled = 0
        self.watchdog_trips = 0
        self.last_rejection = ''
        self.unknown_replies = 0
        self.foreign_frames = 0
        self.error_frames = 0
        self.bus_off_frames = 0
        self._mit: dict[int, dict[int, MotorState]] = {}
        self._odrive: dict[int, MotorState] = {}
        for motor in self.motors:
            if motor.spec.protocol == 'mit':
                self._mit.setdefault(motor.spec.master_id, {})[motor.spec.motor_id] = motor
            else:
                self._odrive[motor.spec.motor_id] = motor

    @property
    def joint_names(self) -> list[str]:
        return [m.spec.joint for m in self.motors]

    def _sent(self, motor: MotorState, frames: list[Frame], now: float) -> list[Frame]:
        for _ in frames:
            motor.sent.tick(now)
        return frames

    # ---- requests -------------------------------------------------------------------------------
    def enable(self, now: float) -> list[Frame]:
        """Enter motor mode; the motors hold (zero velocity, damping) until the first command."""
        self.enabled = True
        self.mode = HOLD
        self.last_command = None
        self.timed_out = False
        frames = []
        for m in self.motors:
            frames += self._sent(m, m.link.enable() + m.link.hold(), now)
        self.last_keepalive = now
        return frames

    def disable(self, now: float) -> list[Frame]:
        """Leave motor mode on every motor (sent whatever the state, so it is also the shutdown path)."""
        self.enabled = False
        self.mode = IDLE
        self.timed_out = False
        frames = []
        for m in self.motors:
            frames += self._sent(m, m.link.disable(), now)
        return frames

    def set_zero(self, now: float) -> list[Frame]:
        """Make the present position the motors' zero; refused in motor mode (the joint would jump)."""
        if self.enabled:
            raise CommandRejected('set zero refused in motor mode: call ~/disable first')
        frames = []
        for m in self.motors:
            frames += self._sent(m, m.link.set_zero(), now)
        return frames

    # ---- commands -------------------------------------------------------------------------------
    def command(self, kind: str, values: Sequence[float], now: float) -> list[Frame]:
        """A velocity (rad/s) or effort (N m) command for every joint -> frames; CommandRejected if bad."""
        try:
            joint_values = check_command(values, len(self.motors), kind)
        except CommandRejected as error:
            self.rejected += 1
            self.last_rejection = str(error)
            raise
        if not self.enabled:
            self.ignored_disabled += 1
            return []
        self.accepted += 1
        self.commands.tick(now)
        self.last_command = now
        self.timed_out = False
        self.mode = kind
        frames = []
        for motor, value in zip(self.motors, joint_values):
            spec = motor.spec
            if kind == VELOCITY:
                position = motor.position if not motor.freshness.is_stale(now) else None
                value, clamped = limit_velocity(value, position, spec.limits)
                target, motor_clamped = clamp(spec.transform.motor_velocity(value), spec.ranges.v_max)
                link_frames = motor.link.velocity(target)
            else:
                value, clamped = clamp(value, spec.limits.effort)
                target, motor_clamped = clamp(spec.transform.motor_torque(value), spec.ranges.t_max)
                link_frames = motor.link.effort(target)
            self.clamped += int(clamped or motor_clamped)
            frames += self._sent(motor, link_frames, now)
        return frames

    def tick(self, now: float) -> list[Frame]:
        """Watchdog: no command for ``command_timeout`` -> zero-velocity damping hold; keepalive frames."""
        frames: list[Frame] = []
        if self.enabled:
            silent = self.last_command is None or now - self.last_command > self.command_timeout
            if silent and self.mode != HOLD:
                self.mode = HOLD
                self.timed_out = True
                self.watchdog_trips += 1
                self.last_keepalive = -float('inf')
            if self.mode == HOLD and now - self.last_keepalive >= self.keepalive_period:
                for m in self.motors:
                    frames += self._sent(m, m.link.hold(), now)
                self.last_keepalive = now
        elif now - self.last_keepalive >= self.keepalive_period:
            for m in self.motors:
                frames += self._sent(m, m.link.poll(), now)
            self.last_keepalive = now
        for m in self.motors:
            stale = m.freshness.is_stale(now)
            if stale and not m.was_stale:
                m.updated = True     # publish once more so the joint visibly drops out
            m.was_stale = stale
        return frames

    # ---- replies --------------------------------------------------------------------------------
    def on_frame(self, frame: Frame, now: float) -> str | None:
        """One received frame; returns 'state' (a joint updated), 'bus_off', or None."""
        if frame.is_error_frame:
            self.error_frames += 1
            if frame.arbitration_id & CAN_ERR_BUSOFF:
                self.bus_off_frames += 1
                return 'bus_off'
            return None
        motor = None
        by_id = self._mit.get(frame.arbitration_id)
        if by_id is not None and not frame.is_remote_frame:
            some = next(iter(by_id.values()))
            motor_id = some.link.reply_id(frame)
            motor = by_id.get(motor_id) if motor_id is not None else None
            if motor is None:
                self.unknown_replies += 1
                return None
        elif not frame.is_extended_id and not frame.is_remote_frame:
            motor = self._odrive.get((frame.arbitration_id >> 5) & 0x3F)
            if motor is not None and motor.link.is_command_echo(frame):
                return None
        if motor is None:
            self.foreign_frames += 1   # other devices, and our own commands echoed by udp_multicast
            return None
        try:
            feedback = motor.link.parse(frame)
        except ValueError:
            motor.decode_errors += 1
            return None
        if feedback is None:
            return None
        motor.apply(feedback, now)
        return 'state' if feedback.is_state else None

    # ---- outputs --------------------------------------------------------------------------------
    def complete_update(self, now: float) -> bool:
        """Every fresh motor has new state since the last publish (publish right away)."""
        fresh = [m for m in self.motors if not m.freshness.is_stale(now)]
        return bool(fresh) and all(m.updated for m in fresh)

    def pending_update(self) -> bool:
        return any(m.updated for m in self.motors)

    def joint_state(self, now: float) -> JointStateSample | None:
        """Fresh joints only: a motor without a recent reply is left out (never reported as fresh)."""
        sample = JointStateSample([], [], [], [])
        for m in self.motors:
            m.updated = False
            if m.freshness.is_stale(now) or m.position is None:
                continue
            sample.names.append(m.spec.joint)
            sample.position.append(m.position)
            sample.velocity.append(m.velocity if m.velocity is not None else 0.0)
            sample.effort.append(m.effort if m.effort is not None else 0.0)
        return sample if sample.names else None

    def reports(self, now: float) -> list[StatusReport]:
        age = None if self.last_command is None else now - self.last_command
        values = {'enabled': self.enabled, 'mode': self.mode, 'command_rate': self.commands.rate(now),
                  'command_age': 'none' if age is None else round(age, 4), 'accepted': self.accepted,
                  'rejected': self.rejected, 'clamped': self.clamped, 'ignored_disabled': self.ignored_disabled,
                  'watchdog_trips': self.watchdog_trips, 'last_rejection': self.last_rejection or 'none',
                  'unknown_replies': self.unknown_replies, 'error_frames': self.error_frames,
                  'bus_off_frames': self.bus_off_frames, 'foreign_frames': self.foreign_frames}
        if self.timed_out:
            level, message = WARN, (f'no command for more than {self.command_timeout * 1e3:.0f} ms: '
                                    'holding (zero velocity, damping)')
        elif not self.enabled:
            level, message = OK, 'disabled (not in motor mode); call ~/enable'
        elif self.mode == HOLD:
            level, message = OK, 'enabled, holding until the first command'
        else:
            level, message = OK, f'enabled, {self.mode} commands'
        if self.unknown_replies and level == OK:
            level, message = WARN, message + f'; {self.unknown_replies} replies from unknown motor ids'
        reports = [StatusReport('commands', level, message, values)]
        for m in self.motors:
            reply_age = m.freshness.age(now)
            mvalues = {'protocol': m.spec.protocol, 'motor_id': m.spec.motor_id,
                       'reply_rate': m.replies.rate(now), 'frame_rate': m.sent.rate(now),
                       'reply_age': 'none' if reply_age is None else round(reply_age, 4),
                       'replies': m.replies.total, 'frames_sent': m.sent.total,
                       'temperature': 'unknown' if m.temperature is None else m.temperature,
                       'fault': m.fault or 'none', 'decode_errors': m.decode_errors}
            if m.freshness.is_stale(now):
                level, message = ERROR, (f'no reply from motor {m.spec.motor_id} for more than '
                                         f'{m.freshness.timeout * 1e3:.0f} ms: joint not reported')
            elif m.fault:
                level, message = ERROR, f'motor fault: {m.fault}'
            else:
                level, message = OK, 'replying'
            reports.append(StatusReport(f'{m.spec.joint} motor', level, message, mvalues))
        return reports
