"""A listener on a python-can bus for tests and benchmarks: every frame seen, with its receive time.

What a bus analyser on the robot's CAN does (candump): the tests and benchmarks compare what the
drivers sent and what the emulators answered with it, never with the drivers' own counters.
"""
from __future__ import annotations

import threading
from typing import Callable

RECV_TIMEOUT = 0.05     # [s] how long the reader blocks before it looks at the stop flag


class BusTap:
    """Every frame on ``channel`` (a udp_multicast group) from a reader thread, kept as ``keep`` makes
    of it (the frame itself by default; None: not kept)."""

    def __init__(self, channel: str, port: int, keep: Callable | None = None, enlarge_buffer: bool = False):
        import can
        self.bus = can.Bus(interface='udp_multicast', channel=channel, port=port, fd=False)
        if enlarge_buffer:      # a benchmark's bursts: the kernel's default buffer drops frames
            from .bus import enlarge_receive_buffer
            enlarge_receive_buffer(self.bus)
        self._keep = keep
        self._kept: list = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            message = self.bus.recv(timeout=RECV_TIMEOUT)
            if message is None:
                continue
            item = message if self._keep is None else self._keep(message)
            if item is not None:
                with self._lock:
                    self._kept.append(item)

    def snapshot(self) -> list:
        """What was kept so far, in the order received."""
        with self._lock:
            return list(self._kept)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.bus.shutdown()
