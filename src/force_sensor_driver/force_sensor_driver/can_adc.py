"""Decode a load-cell sample from an ADC board's CAN frame (pure; the bus itself is python-can's).

The board sends one sample per frame: a raw integer or float32 at ``byte_offset`` in the data field,
voltage = raw * scale + voltage_offset.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

DATA_TYPES = {'int16': 'h', 'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'float32': 'f'}
BYTE_ORDERS = {'little': '<', 'big': '>'}
MAX_STANDARD_ID = 0x7FF
MAX_EXTENDED_ID = 0x1FFFFFFF


class AdcFrameError(ValueError):
    """A frame that does not carry a sample in the configured layout."""


@dataclass(frozen=True)
class AdcFrameFormat:
    frame_id: int
    extended_id: bool
    byte_offset: int
    data_type: str
    byte_order: str
    scale: float
    voltage_offset: float

    def __post_init__(self):
        limit = MAX_EXTENDED_ID if self.extended_id else MAX_STANDARD_ID
        if not 0 <= self.frame_id <= limit:
            raise ValueError(f'frame id 0x{self.frame_id:X} outside 0..0x{limit:X}')
        if self.data_type not in DATA_TYPES or self.byte_order not in BYTE_ORDERS:
            raise ValueError(f'unknown data type {self.data_type!r} or byte order {self.byte_order!r}')
        if not 0 <= self.byte_offset <= 8 - self.size:
            raise ValueError(f'a {self.data_type} at byte {self.byte_offset} does not fit in 8 bytes')

    @property
    def size(self) -> int:
        return struct.calcsize(DATA_TYPES[self.data_type])

    @property
    def _struct(self) -> struct.Struct:
        return struct.Struct(BYTE_ORDERS[self.byte_order] + DATA_TYPES[self.data_type])

    def matches(self, arbitration_id: int, is_extended_id: bool) -> bool:
        return arbitration_id == self.frame_id and is_extended_id == self.extended_id

    def decode(self, data: bytes) -> float:
        """Voltage carried by ``data`` (may be non-finite for float32; the sensor core rejects it)."""
        end = self.byte_offset + self.size
        if len(data) < end:
            raise AdcFrameError(f'frame has {len(data)} data bytes, the sample needs {end}')
        (raw,) = self._struct.unpack_from(bytes(data), self.byte_offset)
        return raw * self.scale + self.voltage_offset

    def encode(self, volts: float) -> bytes:
        """Frame data for ``volts`` (for tests and emulated boards)."""
        raw = (volts - self.voltage_offset) / self.scale
        if self.data_type != 'float32':
            raw = int(round(raw))
        data = bytearray(self.byte_offset + self.size)
        self._struct.pack_into(data, self.byte_offset, raw)
        return bytes(data)
