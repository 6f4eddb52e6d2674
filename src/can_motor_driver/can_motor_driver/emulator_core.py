"""The configured motors as the bus sees them (both protocols), with fault injection. Pure (no bus I/O).

MIT: enter/exit motor mode and set zero frames, a command -> the impedance law, every frame on the
motor's id is answered with a reply on the master id (also outside motor mode, as the firmware does).
ODrive: Set_Axis_State / Set_Controller_Mode / Set_Input_Vel / Set_Input_Torque / Set_Absolute_Position;
the state goes out cyclically (encoder estimates, torques, temperature, heartbeat).
Both: the firmware's CAN timeout releases the motor when no frame arrives for ``firmware_timeout``.
Faults: ``silent`` (no replies at all), ``unknown_id`` (replies carry another motor id), ``fault`` (the
protocol's fault flag in every reply, or in the next one only), ``nan`` (ODrive: non-finite encoder
estimates), error frames, and (in ``emulator.py``) a bus-off that keeps the bus down for a while and
29-bit frames on a reply id.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

from .frames import Frame
from .motor_model import MotorModel
from .parameters import EmulatorConfig, MotorSpec
from .protocols import mit, odrive

TURN = odrive.TURN
CAN_ERR_CRTL = 0x04     # SocketCAN error class: controller problem
CAN_ERR_BUSOFF = 0x40   # bus off
DAMIAO_FAULT_STATE = 0xA      # over current
ODRIVE_AXIS_ERROR = 0x40      # an axis error bit (the value is only shown)


@dataclass
class EmulatedMotor:
    spec: MotorSpec
    model: MotorModel
    temperature: float
    firmware_timeout: float
    silent: bool = False
    unknown_id: bool = False
    fault_code: int = 0            # reported in every reply until cleared (tmotor error / damiao state / ODrive)
    fault_once: int = 0            # reported in the next reply only
    nan_estimates: bool = False    # ODrive: encoder estimates are NaN
    enabled: bool = False          # MIT motor mode / ODrive closed loop
    control_mode: int = odrive.CONTROL_MODE_VELOCITY
    last_frame: float | None = None
    time: float = 0.0              # the model's own clock (advanced lazily, when the motor is touched)
    timeouts: int = 0
    commands: int = 0
    replies: int = 0
    zeroed: int = 0
    mode_changes: list = field(default_factory=list)   # (time, 'enter'/'exit'/'zero'/'timeout')

    def owns(self, frame: Frame) -> bool:
        if frame.is_error_frame or frame.is_extended_id:
            return False
        if self.spec.protocol == 'mit':
            return frame.arbitration_id == self.spec.motor_id
        node, cmd = odrive.split_id(frame.arbitration_id)
        return node == self.spec.motor_id and cmd in (
            odrive.SET_AXIS_STATE, odrive.SET_CONTROLLER_MODE, odrive.SET_INPUT_VEL, odrive.SET_INPUT_TORQUE,
            odrive.SET_ABSOLUTE_POSITION, odrive.GET_ENCODER_ESTIMATES, odrive.GET_TORQUES,
            odrive.GET_TEMPERATURE, odrive.HEARTBEAT, odrive.CLEAR_ERRORS)

    def advance_to(self, now: float) -> None:
        if now > self.time:
            self.model.advance(now - self.time)
            self.time = now

    def _event(self, now: float, what: str) -> None:
        self.mode_changes.append((now, what))

    # ---- MIT ---------------------------------------------------------------------------------------
    def _take_fault(self) -> int:
        code, self.fault_once = self.fault_once or self.fault_code, 0
        return code

    def _mit_reply(self) -> Frame:
        motor_id = self.spec.motor_id
        if self.unknown_id:
            motor_id = (motor_id + 7) & (0xF if self.spec.reply_format == 'damiao' else 0xFF)
        fault = self._take_fault()
        if self.spec.reply_format == 'damiao':
            error = DAMIAO_FAULT_STATE if fault else (1 if self.enabled else 0)
        else:
            error = fault
        reply = mit.MitReply(motor_id, self.model.position, self.model.velocity, self.model.torque,
                             temperature=self.temperature, error=error, mos_temperature=self.temperature)
        return Frame(self.spec.master_id, mit.encode_reply(reply, self.spec.ranges, self.spec.reply_format))

    def _handle_mit(self, frame: Frame, now: float) -> list[Frame]:
        special = mit.special_frame(frame.data)
        if special == 'enter':
            self.enabled = True
            self.model.active = True
            self.model.set_target()
            self._event(now, 'enter')
        elif special == 'exit':
            self.enabled = False
            self.model.release()
            self._event(now, 'exit')
        elif special == 'zero':
            self.model.position = 0.0
            self.zeroed += 1
            self._event(now, 'zero')
        elif len(frame.data) == 8 and self.enabled:
            c = mit.decode_command(frame.data, self.spec.ranges)
            self.model.set_target(c.kp, c.kd, c.position, c.velocity, c.torque)
            self.commands += 1
        return [self._mit_reply()]

    # ---- ODrive ------------------------------------------------------------------------------------
    def _handle_odrive(self, frame: Frame, now: float) -> list[Frame]:
        _, cmd = odrive.split_id(frame.arbitration_id)
        if frame.is_remote_frame:      # a Get_* request: answer it
            return self._odrive_state(cmd)
        try:
            if cmd == odrive.SET_AXIS_STATE:
                state = odrive.decode_u32(frame.data)
                self.enabled = state == odrive.AXIS_STATE_CLOSED_LOOP_CONTROL
                self.model.active = self.enabled
                if not self.enabled:
                    self.model.release()
                self._event(now, 'enter' if self.enabled else 'exit')
            elif cmd == odrive.SET_CONTROLLER_MODE:
                self.control_mode = odrive.decode_controller_mode(frame.data)[0]
            elif cmd == odrive.SET_INPUT_VEL and self.enabled:
                velocity, torque_ff = odrive.decode_pair(frame.data)
                if self.control_mode == odrive.CONTROL_MODE_VELOCITY:
                    # The ODrive's velocity loop: its gain and its integrator, modelled by the actuator's
                    # velocity-mode law (kd on the speed error, kp on the integrated command).
                    self.model.follow_velocity(self.spec.velocity_kp, self.spec.velocity_kd, velocity * TURN,
                                               torque_ff, self.spec.actuator.position_error_limit)
                    self.commands += 1
            elif cmd == odrive.SET_INPUT_TORQUE and self.enabled:
                if self.control_mode == odrive.CONTROL_MODE_TORQUE:
                    self.model.set_target(t_ff=odrive.decode_float(frame.data))
                    self.commands += 1
            elif cmd == odrive.CLEAR_ERRORS:
                self.fault_code = self.fault_once = 0
            elif cmd == odrive.SET_ABSOLUTE_POSITION:
                self.model.position = odrive.decode_float(frame.data) * TURN
                self.zeroed += 1
                self._event(now, 'zero')
        except odrive.OdriveCodecError:
            pass
        return []

    def _odrive_state(self, cmd: int) -> list[Frame]:
        node = self.spec.motor_id
        if self.unknown_id:
            node = (node + 7) & odrive.MAX_NODE_ID
        m = self.model
        if cmd == odrive.GET_ENCODER_ESTIMATES:
            data = odrive.encode_pair(*((math.nan, math.nan) if self.nan_estimates else
                                        (m.position / TURN, m.velocity / TURN)))
        elif cmd == odrive.GET_TORQUES:
            data = odrive.encode_pair(m.t_ff, m.torque)
        elif cmd == odrive.GET_TEMPERATURE:
            data = odrive.encode_pair(self.temperature, self.temperature)
        elif cmd == odrive.HEARTBEAT:
            state = odrive.AXIS_STATE_CLOSED_LOOP_CONTROL if self.enabled else odrive.AXIS_STATE_IDLE
            data = odrive.encode_heartbeat(odrive.Heartbeat(ODRIVE_AXIS_ERROR if self._take_fault() else 0, state))
        else:
            return []
        return [Frame(odrive.arbitration_id(node, cmd), data)]

    def cyclic(self, heartbeat: bool) -> list[Frame]:
        """ODrive cyclic messages (MIT motors only answer frames)."""
        if self.spec.protocol != 'odrive' or self.silent:
            return []
        frames = self._odrive_state(odrive.GET_ENCODER_ESTIMATES) + self._odrive_state(odrive.GET_TORQUES)
        if heartbeat:
            frames += self._odrive_state(odrive.HEARTBEAT) + self._odrive_state(odrive.GET_TEMPERATURE)
        self.replies += len(frames)
        return frames

    # ---- both --------------------------------------------------------------------------------------
    def handle(self, frame: Frame, now: float) -> list[Frame]:
        self.last_frame = now
        replies = self._handle_mit(frame, now) if self.spec.protocol == 'mit' else \
            self._handle_odrive(frame, now)
        if self.silent:
            return []
        self.replies += len(replies)
        return replies

    def check_timeout(self, now: float) -> None:
        """The firmware's CAN timeout: no frame for ``firmware_timeout`` -> torque off, leave motor mode."""
        if (self.firmware_timeout > 0.0 and self.enabled and self.last_frame is not None
                and now - self.last_frame > self.firmware_timeout):
            self.enabled = False
            self.model.release()
            self.timeouts += 1
            self._event(now, 'timeout')


class EmulatorCore:
    """All configured motors; ``handle`` a received frame, ``tick`` for time passing."""

    def __init__(self, specs: Sequence[MotorSpec], config: EmulatorConfig, start: float = 0.0):
        self.config = config
        self.motors = [
            EmulatedMotor(s, MotorModel(config.inertia[i], config.damping[i], s.actuator.peak_torque,
                                        config.step, position=s.transform.motor_position(config.start_position[i]),
                                        actuator=s.actuator),
                          config.temperature, config.firmware_timeout)
            for i, s in enumerate(specs)]
        for m in self.motors:
            m.time = start
        self.now = start
        self._next_feedback = start
        self._next_heartbeat = start
        self.error_frames_sent = 0
        self.ignored = 0
        self._has_odrive = any(s.protocol == 'odrive' for s in specs)

    def motor(self, joint: str) -> EmulatedMotor:
        for m in self.motors:
            if m.spec.joint == joint:
                return m
        raise KeyError(f'no motor for joint {joint!r} (joints: {", ".join(m.spec.joint for m in self.motors)})')

    def advance(self, now: float) -> None:
        for m in self.motors:
            m.advance_to(now)
            m.check_timeout(now)
        self.now = max(self.now, now)

    def handle(self, frame: Frame, now: float) -> list[Frame]:
        """A frame from the bus; only the motor it is for is advanced (the others catch up when touched)."""
        for m in self.motors:
            if m.owns(frame):
                m.check_timeout(now)
                m.advance_to(now)
                return m.handle(frame, now)
        self.ignored += 1
        return []

    def next_event(self) -> float:
        """When ``tick`` next has cyclic frames to send (never for MIT-only buses)."""
        return min(self._next_feedback, self._next_heartbeat) if self._has_odrive else float('inf')

    def tick(self, now: float) -> list[Frame]:
        """The firmware timeouts; the ODrive cyclic messages that are due."""
        for m in self.motors:
            m.check_timeout(now)
        frames: list[Frame] = []
        if self._has_odrive and now >= self._next_feedback:
            self.advance(now)
            heartbeat = now >= self._next_heartbeat
            for m in self.motors:
                frames += m.cyclic(heartbeat)
            self._next_feedback = max(self._next_feedback + self.config.odrive_feedback_period, now)
            if heartbeat:
                self._next_heartbeat = max(self._next_heartbeat + self.config.heartbeat_period, now)
        return frames

    def extended_reply(self, joint: str, position: float) -> Frame:
        """A 29-bit frame on an MIT motor's master id carrying what would be its reply at ``position``
        (another device's extended id that happens to be numerically equal): it must not be decoded."""
        m = self.motor(joint)
        reply = mit.MitReply(m.spec.motor_id, position, 0.0, 0.0, temperature=self.config.temperature,
                             error=1 if m.spec.reply_format == 'damiao' else 0)
        return Frame(m.spec.master_id, mit.encode_reply(reply, m.spec.ranges, m.spec.reply_format),
                     is_extended_id=True)

    def error_frame(self, kind: str = 'controller') -> Frame:
        """A SocketCAN-style error frame: 'controller' (error passive/warning) or 'bus-off'."""
        self.error_frames_sent += 1
        if kind == 'bus-off':
            return Frame(CAN_ERR_BUSOFF, bytes(8), is_error_frame=True)
        return Frame(CAN_ERR_CRTL, bytes((0, 0x04, 0, 0, 0, 0, 0, 0)), is_error_frame=True)

    def control(self, line: str) -> str:
        """Fault injection from a text command: 'silent JOINT|all', 'resume JOINT|all',
        'unknown-id JOINT|all', 'known-id JOINT|all', 'fault JOINT|all [CODE]' (in every reply until
        'clear'), 'fault-once JOINT|all [CODE]' (the next reply), 'clear JOINT|all', 'nan JOINT|all'
        (ODrive estimates; 'resume' ends it too), 'status', 'events'. Returns a one-line answer."""
        words = line.split()
        if not words:
            return ''
        verb, target = words[0], (words[1] if len(words) > 1 else 'all')
        code = int(words[2]) if len(words) > 2 else 2      # tmotor 2: over current
        if verb == 'events':
            return 'events ' + ' '.join(f'{m.spec.joint}:' + ','.join(f'{what}@{t:.6f}' for t, what in m.mode_changes)
                                        for m in self.motors)
        if verb == 'status':
            return ' '.join(f'{m.spec.joint}:enabled={int(m.enabled)},silent={int(m.silent)},'
                            f'unknown_id={int(m.unknown_id)},commands={m.commands},replies={m.replies},'
                            f'timeouts={m.timeouts},zeroed={m.zeroed},fault={m.fault_code},'
                            f'position={m.model.position:.4f},'
                            f'velocity={m.model.velocity:.4f}' for m in self.motors)
        motors = self.motors if target == 'all' else [self.motor(target)]
        for m in motors:
            if verb == 'silent':
                m.silent = True
            elif verb == 'resume':
                m.silent = m.nan_estimates = False
            elif verb == 'fault':
                m.fault_code = code
            elif verb == 'fault-once':
                m.fault_once = code
            elif verb == 'clear':
                m.fault_code = m.fault_once = 0
            elif verb == 'nan':
                m.nan_estimates = True
            elif verb == 'unknown-id':
                m.unknown_id = True
            elif verb == 'known-id':
                m.unknown_id = False
            else:
                raise ValueError(f'unknown emulator command {verb!r}')
        return f'ok {verb} {target}'
