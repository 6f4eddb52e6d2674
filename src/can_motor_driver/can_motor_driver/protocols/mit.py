"""MIT mini-cheetah CAN protocol (T-Motor AK, CubeMars MIT mode, Damiao MIT mode). Pure, no I/O.

Command (host -> motor, standard id = motor id, 8 bytes, big-endian bit fields)::

    byte  0        1        2        3         4        5        6         7
          p[15:8]  p[7:0]   v[11:4]  v[3:0]kp[11:8] kp[7:0] kd[11:4]  kd[3:0]t[11:8] t[7:0]

Each field is ``(x - min) * (2**bits - 1) / (max - min)`` truncated, x clamped to [min, max] first,
with the per-model ranges (P/V/T symmetric, KP 0..500, KD 0..5 by default).

Reply (motor -> host, standard id = master id) by ``reply_format``:

* ``cheetah`` (mini-cheetah firmware, 6 bytes): id, p[15:8], p[7:0], v[11:4], v[3:0]t[11:8], t[7:0];
* ``tmotor`` (T-Motor/CubeMars AK, 8 bytes): the same, then temperature (int8, degC) and error code;
* ``damiao`` (8 bytes): byte 0 = state << 4 | id[3:0], the same p/v/t, then MOS and rotor temperature (degC).

Special frames: ``FF FF FF FF FF FF FF FC`` enter motor mode, ``...FD`` exit, ``...FE`` set zero.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
SET_ZERO = bytes([0xFF] * 7 + [0xFE])
SPECIAL_FRAMES = {ENTER_MOTOR_MODE: 'enter', EXIT_MOTOR_MODE: 'exit', SET_ZERO: 'zero'}

REPLY_FORMATS = ('cheetah', 'tmotor', 'damiao')
REPLY_LENGTH = {'cheetah': 6, 'tmotor': 8, 'damiao': 8}

TMOTOR_ERRORS = {0: 'no error', 1: 'over temperature', 2: 'over current', 3: 'over voltage',
                 4: 'under voltage', 5: 'encoder fault', 6: 'phase current unbalance'}
# Damiao: the state nibble; 0 disabled, 1 enabled, 8.. faults.
DAMIAO_STATES = {0: 'disabled', 1: 'enabled', 8: 'over voltage', 9: 'under voltage', 0xA: 'over current',
                 0xB: 'MOS over temperature', 0xC: 'rotor over temperature', 0xD: 'communication lost',
                 0xE: 'overload'}


class MitCodecError(ValueError):
    """A frame that does not decode (wrong length, non-finite value)."""


@dataclass(frozen=True)
class MitRanges:
    """Per-model ranges of the fixed-point fields (position rad, velocity rad/s, torque N m)."""
    p_min: float
    p_max: float
    v_min: float
    v_max: float
    t_min: float
    t_max: float
    kp_min: float = 0.0
    kp_max: float = 500.0
    kd_min: float = 0.0
    kd_max: float = 5.0

    @classmethod
    def symmetric(cls, p_max: float, v_max: float, t_max: float, kp_max: float = 500.0,
                  kd_max: float = 5.0) -> 'MitRanges':
        return cls(-p_max, p_max, -v_max, v_max, -t_max, t_max, 0.0, kp_max, 0.0, kd_max)


# T-Motor AK80-9 (the test vectors): P +-12.5 rad, V +-50 rad/s, T +-18 N m.
AK80_9 = MitRanges.symmetric(12.5, 50.0, 18.0)


@dataclass(frozen=True)
class MitCommand:
    position: float = 0.0    # p_des [rad]
    velocity: float = 0.0    # v_des [rad/s]
    kp: float = 0.0          # [N m/rad]
    kd: float = 0.0          # [N m s/rad]
    torque: float = 0.0      # t_ff [N m]


@dataclass(frozen=True)
class MitReply:
    motor_id: int
    position: float          # [rad]
    velocity: float          # [rad/s]
    torque: float            # [N m]
    temperature: float | None = None   # [degC] (tmotor: driver; damiao: rotor)
    error: int | None = None           # tmotor: error code; damiao: state nibble
    mos_temperature: float | None = None   # [degC] damiao only


def float_to_uint(x: float, x_min: float, x_max: float, bits: int) -> int:
    """The firmware's float_to_uint: clamp, scale to 2**bits - 1 steps, truncate."""
    if not math.isfinite(x):
        raise MitCodecError(f'non-finite value {x!r}')
    x = min(max(x, x_min), x_max)
    top = (1 << bits) - 1
    return min(int((x - x_min) * top / (x_max - x_min)), top)


def uint_to_float(value: int, x_min: float, x_max: float, bits: int) -> float:
    return value * (x_max - x_min) / ((1 << bits) - 1) + x_min


def encode_command(command: MitCommand, ranges: MitRanges) -> bytes:
    r = ranges
    p = float_to_uint(command.position, r.p_min, r.p_max, 16)
    v = float_to_uint(command.velocity, r.v_min, r.v_max, 12)
    kp = float_to_uint(command.kp, r.kp_min, r.kp_max, 12)
    kd = float_to_uint(command.kd, r.kd_min, r.kd_max, 12)
    t = float_to_uint(command.torque, r.t_min, r.t_max, 12)
    return bytes((p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (kp >> 8), kp & 0xFF, kd >> 4,
                  ((kd & 0xF) << 4) | (t >> 8), t & 0xFF))


def decode_command(data: bytes, ranges: MitRanges) -> MitCommand:
    """Motor side (the emulator): 8 command bytes -> values."""
    if len(data) != 8:
        raise MitCodecError(f'MIT command needs 8 bytes, got {len(data)}')
    r = ranges
    p = (data[0] << 8) | data[1]
    v = (data[2] << 4) | (data[3] >> 4)
    kp = ((data[3] & 0xF) << 8) | data[4]
    kd = (data[5] << 4) | (data[6] >> 4)
    t = ((data[6] & 0xF) << 8) | data[7]
    return MitCommand(uint_to_float(p, r.p_min, r.p_max, 16), uint_to_float(v, r.v_min, r.v_max, 12),
                      uint_to_float(kp, r.kp_min, r.kp_max, 12), uint_to_float(kd, r.kd_min, r.kd_max, 12),
                      uint_to_float(t, r.t_min, r.t_max, 12))


def special_frame(data: bytes) -> str | None:
    """'enter', 'exit', 'zero' for the special frames, None for a command."""
    return SPECIAL_FRAMES.get(bytes(data))


def _temperature_byte(value: float | None, signed: bool) -> int:
    value = 0.0 if value is None or not math.isfinite(value) else value
    low, high = (-128, 127) if signed else (0, 255)
    return int(round(min(max(value, low), high))) & 0xFF


def encode_reply(reply: MitReply, ranges: MitRanges, reply_format: str = 'cheetah') -> bytes:
    """Motor side (the emulator): state -> reply bytes."""
    r = ranges
    p = float_to_uint(reply.position, r.p_min, r.p_max, 16)
    v = float_to_uint(reply.velocity, r.v_min, r.v_max, 12)
    t = float_to_uint(reply.torque, r.t_min, r.t_max, 12)
    if reply_format == 'damiao':
        head = (((reply.error or 0) & 0xF) << 4) | (reply.motor_id & 0xF)
    else:
        head = reply.motor_id & 0xFF
    body = bytes((head, p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (t >> 8), t & 0xFF))
    if reply_format == 'cheetah':
        return body
    if reply_format == 'tmotor':
        return body + bytes((_temperature_byte(reply.temperature, True), (reply.error or 0) & 0xFF))
    if reply_format == 'damiao':
        return body + bytes((_temperature_byte(reply.mos_temperature, False),
                             _temperature_byte(reply.temperature, False)))
    raise ValueError(f'unknown MIT reply format {reply_format!r} (one of {", ".join(REPLY_FORMATS)})')


def reply_motor_id(data: bytes, reply_format: str) -> int | None:
    """The motor id a reply carries (damiao: the low nibble only), None for a too-short frame."""
    if len(data) < REPLY_LENGTH.get(reply_format, 6):
        return None
    return data[0] & 0xF if reply_format == 'damiao' else data[0]


def decode_reply(data: bytes, ranges: MitRanges, reply_format: str = 'cheetah') -> MitReply:
    if reply_format not in REPLY_LENGTH:
        raise ValueError(f'unknown MIT reply format {reply_format!r}')
    if len(data) < REPLY_LENGTH[reply_format]:
        raise MitCodecError(
            f'MIT {reply_format} reply needs {REPLY_LENGTH[reply_format]} bytes, got {len(data)}')
    r = ranges
    p = (data[1] << 8) | data[2]
    v = (data[3] << 4) | (data[4] >> 4)
    t = ((data[4] & 0xF) << 8) | data[5]
    position = uint_to_float(p, r.p_min, r.p_max, 16)
    velocity = uint_to_float(v, r.v_min, r.v_max, 12)
    torque = uint_to_float(t, r.t_min, r.t_max, 12)
    if reply_format == 'cheetah':
        return MitReply(data[0], position, velocity, torque)
    if reply_format == 'tmotor':
        temperature = data[6] - 256 if data[6] > 127 else data[6]
        return MitReply(data[0], position, velocity, torque, float(temperature), data[7])
    return MitReply(data[0] & 0xF, position, velocity, torque, float(data[7]), data[0] >> 4,
                    float(data[6]))


def quantum(ranges: MitRanges) -> dict[str, float]:
    """One step of each field (the resolution a round trip keeps)."""
    r = ranges
    return {'position': (r.p_max - r.p_min) / 65535, 'velocity': (r.v_max - r.v_min) / 4095,
            'kp': (r.kp_max - r.kp_min) / 4095, 'kd': (r.kd_max - r.kd_min) / 4095,
            'torque': (r.t_max - r.t_min) / 4095}
