"""ODrive CANSimple protocol. Pure, no I/O.

Arbitration id = ``node_id << 5 | cmd_id`` (11-bit standard id, node 0..63); payloads little-endian.
Units are the ODrive's: turns, turns/s, N m.

| cmd | name | payload |
|---|---|---|
| 0x01 | Heartbeat (cyclic, motor -> host) | u32 axis_error, u8 axis_state, u8 procedure_result, u8 trajectory_done |
| 0x07 | Set_Axis_State | u32 requested state (1 idle, 8 closed loop) |
| 0x09 | Get_Encoder_Estimates (cyclic) | f32 position [turn], f32 velocity [turn/s] |
| 0x0B | Set_Controller_Mode | u32 control mode (1 torque, 2 velocity), u32 input mode (1 passthrough) |
| 0x0D | Set_Input_Vel | f32 velocity [turn/s], f32 torque feed-forward [N m] |
| 0x0E | Set_Input_Torque | f32 torque [N m] |
| 0x15 | Get_Temperature (cyclic) | f32 FET, f32 motor [degC] |
| 0x19 | Set_Absolute_Position | f32 position [turn] (set zero = 0) |
| 0x1C | Get_Torques (cyclic) | f32 torque target, f32 torque estimate [N m] |
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

HEARTBEAT = 0x01
ESTOP = 0x02
GET_ERROR = 0x03
SET_AXIS_STATE = 0x07
GET_ENCODER_ESTIMATES = 0x09
SET_CONTROLLER_MODE = 0x0B
SET_INPUT_VEL = 0x0D
SET_INPUT_TORQUE = 0x0E
GET_TEMPERATURE = 0x15
CLEAR_ERRORS = 0x18
SET_ABSOLUTE_POSITION = 0x19
GET_TORQUES = 0x1C

AXIS_STATE_IDLE = 1
AXIS_STATE_CLOSED_LOOP_CONTROL = 8
CONTROL_MODE_TORQUE = 1
CONTROL_MODE_VELOCITY = 2
INPUT_MODE_PASSTHROUGH = 1

MAX_NODE_ID = 0x3F


class OdriveCodecError(ValueError):
    """A frame that does not decode (wrong length, bad id, non-finite value)."""


def arbitration_id(node_id: int, cmd_id: int) -> int:
    if not 0 <= node_id <= MAX_NODE_ID:
        raise OdriveCodecError(f'ODrive node id {node_id} outside 0..{MAX_NODE_ID}')
    if not 0 <= cmd_id <= 0x1F:
        raise OdriveCodecError(f'ODrive command id {cmd_id:#x} outside 0..0x1f')
    return (node_id << 5) | cmd_id


def split_id(arbitration: int) -> tuple[int, int]:
    """(node_id, cmd_id) of an arbitration id."""
    return (arbitration >> 5) & MAX_NODE_ID, arbitration & 0x1F


def _finite(*values: float) -> None:
    for value in values:
        if not math.isfinite(value):
            raise OdriveCodecError(f'non-finite value {value!r}')


def encode_set_input_vel(velocity: float, torque_ff: float = 0.0) -> bytes:
    _finite(velocity, torque_ff)
    return struct.pack('<ff', velocity, torque_ff)


def encode_set_input_torque(torque: float) -> bytes:
    _finite(torque)
    return struct.pack('<f', torque)


def encode_set_axis_state(state: int) -> bytes:
    return struct.pack('<I', state)


def encode_set_controller_mode(control_mode: int, input_mode: int = INPUT_MODE_PASSTHROUGH) -> bytes:
    return struct.pack('<II', control_mode, input_mode)


def encode_set_absolute_position(position: float) -> bytes:
    _finite(position)
    return struct.pack('<f', position)


@dataclass(frozen=True)
class Heartbeat:
    axis_error: int
    axis_state: int
    procedure_result: int = 0
    trajectory_done: int = 0


def encode_heartbeat(heartbeat: Heartbeat) -> bytes:
    return struct.pack('<IBBBx', heartbeat.axis_error, heartbeat.axis_state, heartbeat.procedure_result,
                       heartbeat.trajectory_done)


def decode_heartbeat(data: bytes) -> Heartbeat:
    if len(data) < 7:
        raise OdriveCodecError(f'Heartbeat needs 7 bytes, got {len(data)}')
    return Heartbeat(*struct.unpack_from('<IBBB', data))


def encode_pair(first: float, second: float) -> bytes:
    """Get_Encoder_Estimates / Get_Torques / Get_Temperature / Set_Input_Vel: two f32."""
    return struct.pack('<ff', first, second)


def decode_pair(data: bytes) -> tuple[float, float]:
    if len(data) < 8:
        raise OdriveCodecError(f'expected 8 bytes (two float32), got {len(data)}')
    return struct.unpack_from('<ff', data)


def decode_float(data: bytes) -> float:
    if len(data) < 4:
        raise OdriveCodecError(f'expected 4 bytes (float32), got {len(data)}')
    return struct.unpack_from('<f', data)[0]


def decode_u32(data: bytes) -> int:
    if len(data) < 4:
        raise OdriveCodecError(f'expected 4 bytes (uint32), got {len(data)}')
    return struct.unpack_from('<I', data)[0]


def decode_controller_mode(data: bytes) -> tuple[int, int]:
    if len(data) < 8:
        raise OdriveCodecError(f'Set_Controller_Mode needs 8 bytes, got {len(data)}')
    return struct.unpack_from('<II', data)


TURN = 2.0 * math.pi   # rad per ODrive turn
