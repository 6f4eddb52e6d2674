"""Voltage samples from an ADC board on a python-can bus, handed to a callback in the caller's thread.

Two ways to read the bus:

- a reader thread (the standalone node, and any interface without a socket, e.g. ``virtual``) blocks on
  the bus and queues (volts, receipt time) pairs; ``wake()`` (a ROS guard condition in the node) tells
  the executor to drain them, so all processing stays in the executor thread without polling;
- ``polled=True`` on an interface with a socket (``POLLABLE``; leg_buffer_stack's one-thread loop): no
  thread; the caller waits on ``fileno()`` (select) and ``poll()`` reads what arrived. A second Python
  thread cost the loop the GIL on every frame (docs/architecture.md, bench/robot_path.py).

Either way the time is read the moment the frame is taken off the bus (``clock_ns``, the node clock),
so a sample keeps its own time however long the executor takes to handle it.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from typing import Callable

import can

from .can_adc import AdcFrameError, AdcFrameFormat

POLLABLE = ('socketcan', 'udp_multicast')     # python-can interfaces whose bus has a selectable fileno()


class CanVoltageSource:
    def __init__(self, bus: can.BusABC, frame_format: AdcFrameFormat, wake: Callable[[], None] | None,
                 clock_ns: Callable[[], int] = time.time_ns, polled: bool = False):
        self._bus = bus
        self._clock_ns = clock_ns
        self._format = frame_format
        self._wake = wake
        self._queue: deque[tuple[float, int]] = deque()
        self.malformed_frames = 0
        self.bus_errors = 0
        self.last_error = ''
        self._running = True
        self.polled = polled
        self._thread = None
        if not polled:
            self._thread = threading.Thread(target=self._read_loop, name='can_adc_reader', daemon=True)
            self._thread.start()

    def _read_loop(self) -> None:
        while self._running:
            try:
                message = self._bus.recv(timeout=0.1)
            except can.CanError as error:
                self.bus_errors += 1
                self.last_error = str(error)
                continue
            if self._take(message, self._clock_ns()):
                self._wake()

    def _take(self, message: can.Message | None, received_ns: int) -> bool:
        """Queue the sample of an ADC frame; False for anything else (counted when it is an error)."""
        if message is None or message.is_error_frame:
            self.bus_errors += message is not None
            return False
        if not self._format.matches(message.arbitration_id, message.is_extended_id):
            return False
        try:
            self._queue.append((self._format.decode(message.data), received_ns))
        except AdcFrameError as error:
            self.malformed_frames += 1
            self.last_error = str(error)
            return False
        return True

    def fileno(self) -> int:
        """The bus's file descriptor to wait on (polled mode)."""
        return self._bus.fileno()

    def poll(self) -> list[tuple[float, int]]:
        """Polled mode: read every frame already received (never blocks); their samples, oldest first."""
        while True:
            try:
                message = self._bus.recv(timeout=0.0)
            except can.CanError as error:
                self.bus_errors += 1
                self.last_error = str(error)
                break
            if message is None:
                break
            self._take(message, self._clock_ns())
        return self.drain()

    def drain(self) -> list[tuple[float, int]]:
        """The samples received since the last call, oldest first: (volts, receipt time [ns])."""
        samples = []
        while self._queue:
            samples.append(self._queue.popleft())
        return samples

    def close(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self._bus.shutdown()
