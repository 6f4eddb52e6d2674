"""Voltage samples from an ADC board on a python-can bus, handed to a callback in the caller's thread.

A reader thread blocks on the bus and queues (volts, receipt time) pairs; ``wake()`` (a ROS guard
condition in the node) tells the executor to drain them, so all processing stays in the executor thread
without polling. The time is read by the reader thread the moment the frame arrives (``clock_ns``, the
node clock), so a sample keeps its own time however long the executor takes to drain it.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from typing import Callable

import can

from .can_adc import AdcFrameError, AdcFrameFormat


class CanVoltageSource:
    def __init__(self, bus: can.BusABC, frame_format: AdcFrameFormat, wake: Callable[[], None],
                 clock_ns: Callable[[], int] = time.time_ns):
        self._bus = bus
        self._clock_ns = clock_ns
        self._format = frame_format
        self._wake = wake
        self._queue: deque[tuple[float, int]] = deque()
        self.malformed_frames = 0
        self.bus_errors = 0
        self.last_error = ''
        self._running = True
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
            received_ns = self._clock_ns()
            if message is None or message.is_error_frame:
                self.bus_errors += message is not None
                continue
            if not self._format.matches(message.arbitration_id, message.is_extended_id):
                continue
            try:
                self._queue.append((self._format.decode(message.data), received_ns))
            except AdcFrameError as error:
                self.malformed_frames += 1
                self.last_error = str(error)
                continue
            self._wake()

    def drain(self) -> list[tuple[float, int]]:
        """The samples received since the last call, oldest first: (volts, receipt time [ns])."""
        samples = []
        while self._queue:
            samples.append(self._queue.popleft())
        return samples

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=1.0)
        self._bus.shutdown()
