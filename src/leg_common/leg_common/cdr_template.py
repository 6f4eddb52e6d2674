"""Publish a fixed-layout message as pre-serialised CDR: serialise once, patch the changing fields.

rclpy converts a Python message to C and serialises it on every ``publish``: for the sim bridge's six
1 kHz topics that costs more than the physics (Odometry 0.22 ms, Imu 0.12 ms on this machine under
load; the same bytes through ``publish(bytes)``: 0.02 ms). A message whose strings and array lengths
never change has a fixed CDR layout, so ``CdrTemplate`` serialises it once with sentinel values in the
fields that change, finds each sentinel's offset, and per sample packs the new values into a copy of
those bytes. The result is byte-for-byte what rclpy would have serialised (tested).
"""
from __future__ import annotations

import re
import struct
from typing import Iterable

_INDEX = re.compile(r'^(\w+)\[(\d+)\]$')
FORMATS = {'float64': 'd', 'int32': 'i', 'uint32': 'I'}


def _resolve(message, path: str):
    """(object, attribute or index) of the field at ``path`` ('header.stamp.sec', 'position[2]')."""
    parts = path.split('.')
    target = message
    for part in parts[:-1]:
        target = getattr(target, part)
    last = parts[-1]
    match = _INDEX.match(last)
    if match:
        return getattr(target, match.group(1)), int(match.group(2))
    return target, last


def _set(message, path: str, value) -> None:
    target, key = _resolve(message, path)
    if isinstance(key, int):
        target[key] = value
    else:
        setattr(target, key, value)


def _sentinel(code: str, k: int, attempt: int):
    if code == 'd':
        return -7.3512896541e-211 * (1.0 + 0.0137 * k + 0.731 * attempt)
    return 0x5A3C0000 + 0x101 * k + 0x1F0 * attempt if code == 'I' else 0x3A5C0000 + 0x101 * k + 0x1F0 * attempt


class CdrTemplate:
    def __init__(self, message, fields: Iterable[tuple[str, str]]):
        """``message``: every constant field already set (frame ids, array lengths, covariances);
        ``fields``: (path, 'float64' | 'int32' | 'uint32') of the values ``fill`` sets, in that order."""
        from rclpy.serialization import serialize_message

        fields = [(path, FORMATS[kind]) for path, kind in fields]
        for attempt in range(5):
            values = [_sentinel(code, k, attempt) for k, (_, code) in enumerate(fields)]
            for (path, _), value in zip(fields, values):
                _set(message, path, value)
            data = serialize_message(message)
            if data[1] != 1:
                raise ValueError('CdrTemplate expects little-endian CDR')
            offsets = []
            for (path, code), value in zip(fields, values):
                packed = struct.pack('<' + code, value)
                at = data.find(packed, 4)
                if at < 0 or data.find(packed, at + 1) >= 0:
                    break
                offsets.append(at)
            else:
                break
        else:
            raise ValueError(f'CdrTemplate: cannot locate the fields {[p for p, _ in fields]} unambiguously')
        self._buffer = bytearray(data)
        self._fields = [(struct.Struct('<' + code), at) for (_, code), at in zip(fields, offsets)]

    def fill(self, *values) -> bytes:
        """The serialised message with ``values`` in the template's fields (in their order)."""
        buffer = self._buffer
        for (packer, at), value in zip(self._fields, values):
            packer.pack_into(buffer, at, value)
        return bytes(buffer)


STAMP_FIELDS = (('header.stamp.sec', 'int32'), ('header.stamp.nanosec', 'uint32'))
