"""Driver-side protocol adapters: what to send for enable/velocity/effort/hold, how to read the replies. Pure.

Values here are motor side (rad, rad/s, N m); ``joint_map`` converts to joint space.
"""
from __future__ import annotations

from dataclasses import dataclass

from .frames import Frame
from .parameters import MotorSpec
from .protocols import mit, odrive

TURN = odrive.TURN


@dataclass
class Feedback:
    """What one frame told about a motor; None = not in this frame (ODrive splits it over frames)."""
    position: float | None = None
    velocity: float | None = None
    effort: float | None = None
    temperature: float | None = None
    fault: str | None = None        # '' = reported healthy, text = fault, None = not reported
    is_state: bool = False           # carries position/velocity: counts as a reply for freshness


class MitLink:
    """MIT mini-cheetah: one command frame per cycle, the motor answers each frame with its state."""

    def __init__(self, spec: MotorSpec):
        self.spec = spec

    def _frame(self, data: bytes) -> list[Frame]:
        return [Frame(self.spec.motor_id, data)]

    def _command(self, velocity: float = 0.0, kd: float = 0.0, torque: float = 0.0) -> list[Frame]:
        return self._frame(mit.encode_command(mit.MitCommand(0.0, velocity, 0.0, kd, torque), self.spec.ranges))

    def enable(self) -> list[Frame]:
        return self._frame(mit.ENTER_MOTOR_MODE)

    def disable(self) -> list[Frame]:
        return self._frame(mit.EXIT_MOTOR_MODE)

    def set_zero(self) -> list[Frame]:
        return self._frame(mit.SET_ZERO)

    def velocity(self, velocity: float) -> list[Frame]:
        return self._command(velocity=velocity, kd=self.spec.velocity_kd)

    def effort(self, torque: float) -> list[Frame]:
        return self._command(torque=torque)

    def hold(self) -> list[Frame]:
        return self._command(kd=self.spec.hold_kd)

    def poll(self) -> list[Frame]:
        # Outside motor mode the firmware ignores the command but still answers with its state.
        return self._command()

    def is_command_echo(self, frame: Frame) -> bool:
        return frame.arbitration_id == self.spec.motor_id

    def reply_id(self, frame: Frame) -> int | None:
        """The motor id of a reply on this motor's master id, None for another arbitration id."""
        if frame.arbitration_id != self.spec.master_id or frame.is_remote_frame:
            return None
        return mit.reply_motor_id(frame.data, self.spec.reply_format)

    def parse(self, frame: Frame) -> Feedback:
        reply = mit.decode_reply(frame.data, self.spec.ranges, self.spec.reply_format)
        fault = None
        if self.spec.reply_format == 'tmotor':
            fault = '' if reply.error == 0 else mit.TMOTOR_ERRORS.get(reply.error, f'error {reply.error}')
        elif self.spec.reply_format == 'damiao':
            fault = '' if reply.error in (0, 1) else mit.DAMIAO_STATES.get(reply.error, f'state {reply.error}')
        return Feedback(reply.position, reply.velocity, reply.torque, reply.temperature, fault, True)


class OdriveLink:
    """ODrive CANSimple: Set_Input_Vel / Set_Input_Torque in the matching controller mode; the state arrives
    in the ODrive's cyclic messages (encoder estimates, torques, temperature, heartbeat)."""

    def __init__(self, spec: MotorSpec):
        self.spec = spec
        self.control_mode: int | None = None

    def _frame(self, cmd: int, data: bytes, remote: bool = False) -> Frame:
        return Frame(odrive.arbitration_id(self.spec.motor_id, cmd), data, is_remote_frame=remote)

    def _mode(self, control_mode: int) -> list[Frame]:
        if self.control_mode == control_mode:
            return []
        self.control_mode = control_mode
        return [self._frame(odrive.SET_CONTROLLER_MODE, odrive.encode_set_controller_mode(control_mode))]

    def enable(self) -> list[Frame]:
        self.control_mode = None
        return self._mode(odrive.CONTROL_MODE_VELOCITY) + [
            self._frame(odrive.SET_INPUT_VEL, odrive.encode_set_input_vel(0.0, 0.0)),
            self._frame(odrive.SET_AXIS_STATE, odrive.encode_set_axis_state(
                odrive.AXIS_STATE_CLOSED_LOOP_CONTROL))]

    def disable(self) -> list[Frame]:
        return [self._frame(odrive.SET_AXIS_STATE, odrive.encode_set_axis_state(odrive.AXIS_STATE_IDLE))]

    def set_zero(self) -> list[Frame]:
        return [self._frame(odrive.SET_ABSOLUTE_POSITION, odrive.encode_set_absolute_position(0.0))]

    def velocity(self, velocity: float) -> list[Frame]:
        return self._mode(odrive.CONTROL_MODE_VELOCITY) + [
            self._frame(odrive.SET_INPUT_VEL, odrive.encode_set_input_vel(velocity / TURN, 0.0))]

    def effort(self, torque: float) -> list[Frame]:
        return self._mode(odrive.CONTROL_MODE_TORQUE) + [
            self._frame(odrive.SET_INPUT_TORQUE, odrive.encode_set_input_torque(torque))]

    def hold(self) -> list[Frame]:
        return self.velocity(0.0)

    def poll(self) -> list[Frame]:
        return []   # the ODrive sends its state cyclically

    def is_command_echo(self, frame: Frame) -> bool:
        node, cmd = odrive.split_id(frame.arbitration_id)
        return node == self.spec.motor_id and cmd in (
            odrive.SET_AXIS_STATE, odrive.SET_CONTROLLER_MODE, odrive.SET_INPUT_VEL, odrive.SET_INPUT_TORQUE,
            odrive.SET_ABSOLUTE_POSITION)

    def owns(self, frame: Frame) -> bool:
        return (not frame.is_remote_frame and not frame.is_extended_id
                and odrive.split_id(frame.arbitration_id)[0] == self.spec.motor_id
                and frame.arbitration_id <= 0x7FF)

    def parse(self, frame: Frame) -> Feedback | None:
        _, cmd = odrive.split_id(frame.arbitration_id)
        if cmd == odrive.GET_ENCODER_ESTIMATES:
            position, velocity = odrive.decode_pair(frame.data)
            return Feedback(position=position * TURN, velocity=velocity * TURN, is_state=True)
        if cmd == odrive.GET_TORQUES:
            return Feedback(effort=odrive.decode_pair(frame.data)[1])
        if cmd == odrive.GET_TEMPERATURE:
            return Feedback(temperature=odrive.decode_pair(frame.data)[1])
        if cmd == odrive.HEARTBEAT:
            beat = odrive.decode_heartbeat(frame.data)
            return Feedback(fault='' if beat.axis_error == 0 else f'axis error {beat.axis_error:#x}')
        return None


def make_link(spec: MotorSpec) -> MitLink | OdriveLink:
    return MitLink(spec) if spec.protocol == 'mit' else OdriveLink(spec)
