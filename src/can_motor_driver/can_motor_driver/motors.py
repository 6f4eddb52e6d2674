"""Motor links: one class per CAN protocol behind one small interface, and the registry of them. Pure.

A link knows, for one motor, what to send (enable, velocity, effort, hold, poll, disable, set zero) and
which received frames are its own (``claims``) and what they say (``parse``). The driver core only ever
talks to this interface, so a new protocol is a codec in ``protocols/`` plus a link registered in
``LINKS`` (which also feeds the ``motors.protocol`` parameter choices).

Values here are motor side (rad, rad/s, N m); ``joint_map`` converts to joint space.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from .frames import Frame
from .protocols import mit, odrive

if TYPE_CHECKING:
    from .parameters import MotorSpec

TURN = odrive.TURN


@dataclass
class Feedback:
    """What one frame told about a motor; None = not in this frame (ODrive splits it over frames)."""
    position: float | None = None
    velocity: float | None = None
    effort: float | None = None
    temperature: float | None = None
    fault: str | None = None        # '' = reported healthy, text = fault, None = not reported
    enabled: bool | None = None     # in motor mode as the motor reports it; None = the frame does not say
    is_state: bool = False          # carries position/velocity: counts as a reply for freshness


class MotorLink(Protocol):
    spec: MotorSpec
    velocity_range: float     # |motor velocity| the command encoding can carry [rad/s] (inf: no range)
    torque_range: float       # |motor torque| likewise [N m]
    reports_mode: bool        # replies say whether the motor is in motor mode
    holds_position: bool      # a velocity command carries the integrated reference the host keeps (MIT
    #                           with kp > 0); False: the firmware integrates itself (ODrive) or no kp

    def reply_ids(self) -> frozenset[int]: ...      # arbitration ids its replies arrive on (an index)
    def echo_ids(self) -> frozenset[int]: ...       # arbitration ids of the commands sent to it
    def claims(self, frame: Frame) -> bool: ...     # this frame is this motor's reply
    def parse(self, frame: Frame) -> Feedback | None: ...   # ValueError when it does not decode
    def enable(self) -> list[Frame]: ...
    def disable(self) -> list[Frame]: ...
    def set_zero(self) -> list[Frame]: ...
    def velocity(self, velocity: float, position: float | None = None) -> list[Frame]: ...
    def effort(self, torque: float) -> list[Frame]: ...
    def hold(self, position: float | None = None) -> list[Frame]: ...
    def poll(self) -> list[Frame]: ...


def _standard_data_frame(frame: Frame) -> bool:
    return not (frame.is_extended_id or frame.is_remote_frame or frame.is_error_frame)


class MitLink:
    """MIT mini-cheetah: one command frame per cycle, the motor answers each frame with its state."""

    reports_mode = False   # cheetah / tmotor replies carry no mode bit (damiao: see __init__)

    def __init__(self, spec: MotorSpec):
        self.spec = spec
        self.velocity_range = spec.ranges.v_max
        self.torque_range = spec.ranges.t_max
        self.reports_mode = spec.reply_format == 'damiao'
        self.holds_position = spec.velocity_kp > 0.0
        self._reply_length = mit.REPLY_LENGTH[spec.reply_format]

    @staticmethod
    def problems(spec: MotorSpec) -> list[tuple[str, str]]:
        """(parameter, why) for values this protocol cannot work with."""
        found = []
        if spec.motor_id == spec.master_id:
            found.append(('motors.master_id', f'equals the motor id {spec.motor_id}'))
        if spec.reply_format == 'damiao' and spec.motor_id > 0xF:
            found.append(('motors.motor_id', 'damiao replies carry only 4 id bits (allowed: 0..15)'))
        if spec.velocity_kd > spec.ranges.kd_max:
            found.append(('actuator.velocity_kd', f'{spec.velocity_kd} above actuator.mit.kd_max '
                                                  f'{spec.ranges.kd_max}'))
        if spec.velocity_kp > spec.ranges.kp_max:
            found.append(('actuator.velocity_kp', f'{spec.velocity_kp} above actuator.mit.kp_max '
                                                  f'{spec.ranges.kp_max}'))
        return found

    def _frame(self, data: bytes) -> list[Frame]:
        return [Frame(self.spec.motor_id, data)]

    def _command(self, velocity: float = 0.0, kd: float = 0.0, torque: float = 0.0, position: float = 0.0,
                 kp: float = 0.0) -> list[Frame]:
        return self._frame(mit.encode_command(mit.MitCommand(position, velocity, kp, kd, torque),
                                              self.spec.ranges))

    def reply_ids(self) -> frozenset[int]:
        return frozenset((self.spec.master_id,))

    def echo_ids(self) -> frozenset[int]:
        return frozenset((self.spec.motor_id,))

    def claims(self, frame: Frame) -> bool:
        return (frame.arbitration_id == self.spec.master_id and _standard_data_frame(frame)
                and len(frame.data) == self._reply_length
                and mit.reply_motor_id(frame.data, self.spec.reply_format) == self.spec.motor_id)

    def enable(self) -> list[Frame]:
        return self._frame(mit.ENTER_MOTOR_MODE)

    def disable(self) -> list[Frame]:
        return self._frame(mit.EXIT_MOTOR_MODE)

    def set_zero(self) -> list[Frame]:
        return self._frame(mit.SET_ZERO)

    def velocity(self, velocity: float, position: float | None = None) -> list[Frame]:
        """The MIT velocity mode of the actuator law: kd on ``velocity``, and kp on ``position`` (the
        host's integrated reference, motor side) when given; without one, damping only."""
        if position is None or not self.holds_position:
            return self._command(velocity=velocity, kd=self.spec.velocity_kd)
        return self._command(velocity=velocity, kd=self.spec.velocity_kd, position=position,
                             kp=self.spec.velocity_kp)

    def effort(self, torque: float) -> list[Frame]:
        return self._command(torque=torque)

    def hold(self, position: float | None = None) -> list[Frame]:
        return self.velocity(0.0, position)

    def poll(self) -> list[Frame]:
        # Outside motor mode the firmware ignores the command but still answers with its state.
        return self._command()

    def parse(self, frame: Frame) -> Feedback:
        reply = mit.decode_reply(frame.data, self.spec.ranges, self.spec.reply_format)
        fault = enabled = None
        if self.spec.reply_format == 'tmotor':
            fault = '' if reply.error == 0 else mit.TMOTOR_ERRORS.get(reply.error, f'error {reply.error}')
        elif self.spec.reply_format == 'damiao':
            fault = '' if reply.error in (0, 1) else mit.DAMIAO_STATES.get(reply.error, f'state {reply.error}')
            enabled = reply.error == 1 if reply.error in (0, 1) else None
        return Feedback(reply.position, reply.velocity, reply.torque, reply.temperature, fault, enabled, True)


ODRIVE_COMMANDS = (odrive.SET_AXIS_STATE, odrive.SET_CONTROLLER_MODE, odrive.SET_INPUT_VEL, odrive.SET_INPUT_TORQUE,
                   odrive.SET_ABSOLUTE_POSITION, odrive.CLEAR_ERRORS)
ODRIVE_CYCLIC = (odrive.HEARTBEAT, odrive.GET_ENCODER_ESTIMATES, odrive.GET_TORQUES, odrive.GET_TEMPERATURE)


class OdriveLink:
    """ODrive CANSimple: Set_Input_Vel / Set_Input_Torque in the matching controller mode; the state arrives
    in the ODrive's cyclic messages (encoder estimates, torques, temperature, heartbeat)."""

    velocity_range = math.inf   # f32 payloads: no encoding range (the joint limits apply)
    torque_range = math.inf
    reports_mode = True         # the heartbeat's axis_state
    holds_position = False      # its velocity loop's own integrator holds the position

    def __init__(self, spec: MotorSpec):
        self.spec = spec
        self.control_mode: int | None = None

    @staticmethod
    def problems(spec: MotorSpec) -> list[tuple[str, str]]:
        if spec.motor_id > odrive.MAX_NODE_ID:
            return [('motors.motor_id', f'ODrive node id {spec.motor_id} (allowed: 0..{odrive.MAX_NODE_ID})')]
        return []

    def _frame(self, cmd: int, data: bytes, remote: bool = False) -> Frame:
        return Frame(odrive.arbitration_id(self.spec.motor_id, cmd), data, is_remote_frame=remote)

    def _mode(self, control_mode: int) -> list[Frame]:
        if self.control_mode == control_mode:
            return []
        self.control_mode = control_mode
        return [self._frame(odrive.SET_CONTROLLER_MODE, odrive.encode_set_controller_mode(control_mode))]

    def reply_ids(self) -> frozenset[int]:
        return frozenset(odrive.arbitration_id(self.spec.motor_id, cmd) for cmd in ODRIVE_CYCLIC)

    def echo_ids(self) -> frozenset[int]:
        return frozenset(odrive.arbitration_id(self.spec.motor_id, cmd) for cmd in ODRIVE_COMMANDS)

    def claims(self, frame: Frame) -> bool:
        return _standard_data_frame(frame) and frame.arbitration_id in self.reply_ids()

    def enable(self) -> list[Frame]:
        self.control_mode = None
        return [self._frame(odrive.CLEAR_ERRORS, bytes(1))] + self._mode(odrive.CONTROL_MODE_VELOCITY) + [
            self._frame(odrive.SET_INPUT_VEL, odrive.encode_set_input_vel(0.0, 0.0)),
            self._frame(odrive.SET_AXIS_STATE, odrive.encode_set_axis_state(
                odrive.AXIS_STATE_CLOSED_LOOP_CONTROL))]

    def disable(self) -> list[Frame]:
        return [self._frame(odrive.SET_AXIS_STATE, odrive.encode_set_axis_state(odrive.AXIS_STATE_IDLE))]

    def set_zero(self) -> list[Frame]:
        return [self._frame(odrive.SET_ABSOLUTE_POSITION, odrive.encode_set_absolute_position(0.0))]

    def velocity(self, velocity: float, position: float | None = None) -> list[Frame]:
        return self._mode(odrive.CONTROL_MODE_VELOCITY) + [
            self._frame(odrive.SET_INPUT_VEL, odrive.encode_set_input_vel(velocity / TURN, 0.0))]

    def effort(self, torque: float) -> list[Frame]:
        return self._mode(odrive.CONTROL_MODE_TORQUE) + [
            self._frame(odrive.SET_INPUT_TORQUE, odrive.encode_set_input_torque(torque))]

    def hold(self, position: float | None = None) -> list[Frame]:
        return self.velocity(0.0)

    def poll(self) -> list[Frame]:
        return []   # the ODrive sends its state cyclically

    def parse(self, frame: Frame) -> Feedback | None:
        _, cmd = odrive.split_id(frame.arbitration_id)
        if cmd == odrive.GET_ENCODER_ESTIMATES:
            position, velocity = odrive.decode_pair(frame.data)
            if not (math.isfinite(position) and math.isfinite(velocity)):
                raise ValueError(f'non-finite encoder estimate ({position}, {velocity})')
            return Feedback(position=position * TURN, velocity=velocity * TURN, is_state=True)
        if cmd == odrive.GET_TORQUES:
            effort = odrive.decode_pair(frame.data)[1]
            if not math.isfinite(effort):
                raise ValueError(f'non-finite torque estimate {effort}')
            return Feedback(effort=effort)
        if cmd == odrive.GET_TEMPERATURE:
            temperature = odrive.decode_pair(frame.data)[1]
            return Feedback(temperature=temperature if math.isfinite(temperature) else None)
        if cmd == odrive.HEARTBEAT:
            beat = odrive.decode_heartbeat(frame.data)
            return Feedback(fault='' if beat.axis_error == 0 else f'axis error {beat.axis_error:#x}',
                            enabled=beat.axis_state == odrive.AXIS_STATE_CLOSED_LOOP_CONTROL)
        return None


LINKS: dict[str, type] = {'mit': MitLink, 'odrive': OdriveLink}
PROTOCOLS = tuple(LINKS)


def make_link(spec: MotorSpec) -> MotorLink:
    return LINKS[spec.protocol](spec)
