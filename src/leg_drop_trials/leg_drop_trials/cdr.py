"""Read the few fields the recorder needs straight from CDR bytes (no deserialisation)."""
from __future__ import annotations

import struct

# Types whose first field is a std_msgs/Header (or that start with a builtin_interfaces/Time, /clock):
# their first 8 payload bytes after the 4-byte encapsulation header are int32 sec, uint32 nanosec.


def stamp_ns(data: bytes | memoryview) -> int | None:
    """The leading Time (header.stamp, or Clock.clock) of a CDR message in ns; None if too short."""
    if len(data) < 12:
        return None
    little = data[1] in (0x01, 0x03)   # CDR_LE / PL_CDR_LE encapsulation ids
    sec, nanosec = struct.unpack_from('<iI' if little else '>iI', data, 4)
    if nanosec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nanosec
