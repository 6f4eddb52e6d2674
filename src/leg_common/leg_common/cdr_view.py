"""Read the few fields a hot loop needs straight from a sample's CDR bytes (no message object).

Taking a message with rclpy builds the whole Python message (an Imu is eleven objects and three
covariance arrays): on this machine that cost more than everything else a 1 kHz loop does. A raw take
(``take_pending(subscription, raw=True)``) plus these decoders gives light views with the attributes
the nodes' callbacks read (``header.stamp``, ``name``, ``position``, ``linear_acceleration.z``,
``vector.z``, ``clock``), so the callbacks themselves stay the one implementation. ``header.stamp`` and
``clock`` are real ``builtin_interfaces/Time`` (they are copied into outgoing messages). Little-endian
CDR (XCDR1) as Fast DDS writes it; alignment is counted from the end of the 4-byte encapsulation.
"""
from __future__ import annotations

import struct
from types import SimpleNamespace

from builtin_interfaces.msg import Time

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_F64x3 = struct.Struct('<3d')


class _Reader:
    __slots__ = ('data', 'at')

    def __init__(self, data: bytes):
        if data[1] != 1:
            raise ValueError('cdr_view reads little-endian CDR only')
        self.data = data
        self.at = 4

    def align(self, n: int) -> None:
        self.at += (-(self.at - 4)) % n

    def u32(self) -> int:
        self.align(4)
        value, = _U32.unpack_from(self.data, self.at)
        self.at += 4
        return value

    def stamp(self) -> Time:
        self.align(4)
        sec, nanosec = _STAMP.unpack_from(self.data, self.at)
        self.at += 8
        return Time(sec=sec, nanosec=nanosec)

    def string(self) -> str:
        n = self.u32()
        text = self.data[self.at:self.at + n - 1].decode()
        self.at += n
        return text

    def doubles(self, n: int) -> tuple:
        if n == 0:
            return ()       # no padding for an empty array: a DDS sample can end right here (an empty
                            # trailing effort read past the end; test/test_hot_loop.py)
        self.align(8)
        values = struct.unpack_from(f'<{n}d', self.data, self.at)
        self.at += 8 * n
        return values

    def double_sequence(self) -> tuple:
        return self.doubles(self.u32())

    def header(self) -> SimpleNamespace:
        stamp = self.stamp()
        return SimpleNamespace(stamp=stamp, frame_id=self.string())


def _vector(values) -> SimpleNamespace:
    return SimpleNamespace(x=values[0], y=values[1], z=values[2])


def clock(data: bytes):
    """rosgraph_msgs/Clock -> the real message (rclpy's TimeSource checks its type)."""
    from rosgraph_msgs.msg import Clock
    return Clock(clock=_Reader(data).stamp())


def joint_state(data: bytes) -> SimpleNamespace:
    r = _Reader(data)
    header = r.header()
    names = [r.string() for _ in range(r.u32())]
    return SimpleNamespace(header=header, name=names, position=r.double_sequence(),
                           velocity=r.double_sequence(), effort=r.double_sequence())


def imu(data: bytes) -> SimpleNamespace:
    r = _Reader(data)
    header = r.header()
    orientation = r.doubles(4)
    r.doubles(9)
    angular_velocity = r.doubles(3)
    r.doubles(9)
    linear_acceleration = r.doubles(3)
    return SimpleNamespace(header=header, orientation=orientation,
                           angular_velocity=_vector(angular_velocity),
                           linear_acceleration=_vector(linear_acceleration))


def vector3_stamped(data: bytes) -> SimpleNamespace:
    r = _Reader(data)
    header = r.header()
    return SimpleNamespace(header=header, vector=_vector(r.doubles(3)))


def float64_multi_array(data: bytes) -> SimpleNamespace:
    """std_msgs/Float64MultiArray (the joint commands) -> ``layout`` (dim labels, sizes, strides and
    data_offset) and ``data``."""
    r = _Reader(data)
    dims = []
    for _ in range(r.u32()):
        label = r.string()
        size, stride = r.u32(), r.u32()
        dims.append(SimpleNamespace(label=label, size=size, stride=stride))
    layout = SimpleNamespace(dim=dims, data_offset=r.u32())
    return SimpleNamespace(layout=layout, data=r.double_sequence())


DECODERS = {'rosgraph_msgs/msg/Clock': clock, 'sensor_msgs/msg/JointState': joint_state,
            'sensor_msgs/msg/Imu': imu, 'geometry_msgs/msg/Vector3Stamped': vector3_stamped,
            'std_msgs/msg/Float64MultiArray': float64_multi_array}


def stamp_ns(data: bytes | memoryview) -> int | None:
    """The leading Time (header.stamp, or Clock.clock) of a CDR message in ns; None if too short.

    Types whose first field is a std_msgs/Header (or /clock's Clock): their first 8 payload bytes
    after the 4-byte encapsulation header are int32 sec, uint32 nanosec. Either byte order.
    """
    if len(data) < 12:
        return None
    little = data[1] in (0x01, 0x03)   # CDR_LE / PL_CDR_LE encapsulation ids
    sec, nanosec = struct.unpack_from('<iI' if little else '>iI', data, 4)
    if nanosec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nanosec
