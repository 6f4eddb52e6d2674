"""A CAN frame as the pure cores see it (python-can's Message only at the bus edge)."""
from __future__ import annotations

from typing import NamedTuple


class Frame(NamedTuple):
    arbitration_id: int
    data: bytes = b''
    is_extended_id: bool = False
    is_remote_frame: bool = False
    is_error_frame: bool = False

    def hex(self) -> str:
        return f'{self.arbitration_id:03x}#{self.data.hex(" ")}'
