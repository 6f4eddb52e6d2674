"""Real-time hygiene for one Python process (no rclpy): scheduling, memory, CPU and the collector.

Each is an option of ``leg_buffer_stack`` (and the priority of ``trial_recorder``), measured in
bench/stack_realtime.py:

* ``set_fifo_priority`` - SCHED_FIFO for every thread of the process (executor, DDS, bus reader), so
  ordinary load cannot delay the loop; needs CAP_SYS_NICE (root here);
* ``lock_memory`` - mlockall(MCL_CURRENT | MCL_FUTURE): no page fault on a page swapped or not yet
  touched in the middle of a sample; needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK;
* ``set_affinity`` - every thread on the given CPUs (a core kept for the loop);
* ``CollectorGate`` - gc.freeze() after start-up (the start-up objects are never scanned again) and
  the cyclic collector off while the leg falls and buffers, on again in HOLD (a generation-2 pass over
  rclpy's and numpy's objects takes milliseconds).

Every function returns None when applied, else the reason it was not (the caller reports it).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
from typing import Iterable

MCL_CURRENT, MCL_FUTURE = 1, 2


def _threads() -> list[int]:
    return [int(task) for task in os.listdir('/proc/self/task')]


def set_fifo_priority(priority: int, except_main_thread: bool = False) -> str | None:
    """SCHED_FIFO ``priority`` for every thread of this process (``except_main_thread``: the DDS threads
    only, so messages are taken off the wire at once while the Python work stays at normal priority);
    None if done, else the reason."""
    main = os.getpid()
    try:
        for task in _threads():
            if except_main_thread and task == main:
                continue
            os.sched_setscheduler(task, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as error:
        return str(error)
    return None


def set_affinity(cpus: Iterable[int]) -> str | None:
    cpus = set(cpus)
    try:
        for task in _threads():
            os.sched_setaffinity(task, cpus)
    except (OSError, AttributeError, ValueError) as error:
        return str(error)
    return None


def lock_memory() -> str | None:
    libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        return f'mlockall: {os.strerror(ctypes.get_errno())}'
    return None


class CollectorGate:
    """Counts collections per phase; with ``hold`` the collector is off in ``critical`` phases."""

    def __init__(self, critical: Iterable[str], hold: bool):
        self.critical = frozenset(critical)
        self.hold = hold
        self.collections = 0
        self.collections_critical = 0       # collections that ran while falling / buffering
        self._in_critical = False
        gc.callbacks.append(self._on_collection)

    def freeze(self) -> None:
        gc.collect()
        gc.freeze()

    def update(self, phase: str) -> None:
        critical = phase in self.critical
        if critical == self._in_critical:
            return
        self._in_critical = critical
        if self.hold:
            if critical:
                gc.disable()
            else:
                gc.enable()

    def _on_collection(self, stage: str, info: dict) -> None:
        if stage == 'start':
            self.collections += 1
            if self._in_critical:
                self.collections_critical += 1

    def close(self) -> None:
        if self._on_collection in gc.callbacks:
            gc.callbacks.remove(self._on_collection)
        gc.enable()


class LatencyRing:
    """The last ``size`` durations [ns] in a preallocated buffer (nothing allocated per sample)."""

    def __init__(self, size: int = 10000):
        import array
        self._values = array.array('q', bytes(8 * size))
        self._size = size
        self.count = 0

    def add(self, nanoseconds: int) -> None:
        self._values[self.count % self._size] = nanoseconds
        self.count += 1

    def values(self) -> list[int]:
        n = min(self.count, self._size)
        return list(self._values[:n])

    def quantiles(self, *qs: float) -> list[int]:
        """The ``qs`` quantiles (nearest lower rank) and nothing allocated per sample; numpy's partition,
        as sorting 10,000 Python ints in a diagnostics turn held the loop for milliseconds."""
        import numpy as np
        n = min(self.count, self._size)
        if n == 0:
            return []
        values = np.frombuffer(self._values, dtype=np.int64, count=n)
        ranks = [int(q * (n - 1)) for q in qs]
        return [int(v) for v in np.partition(values, ranks)[ranks]]
