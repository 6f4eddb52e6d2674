"""Health bookkeeping for diagnostics, without rclpy: rates, counters, staleness, status reports."""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

OK, WARN, ERROR, STALE = 0, 1, 2, 3


@dataclass
class StatusReport:
    """One diagnostic status: ``name`` is the component, ``values`` become key/value pairs."""
    name: str
    level: int
    message: str
    values: dict = field(default_factory=dict)


class RateMeter:
    """Event rate over a sliding window of ``window`` seconds, on whatever clock the caller passes."""

    def __init__(self, window: float = 1.0):
        self.window = window
        self._times: deque[float] = deque()
        self.total = 0

    def tick(self, now: float) -> None:
        self._times.append(now)
        self.total += 1
        self._trim(now)

    def rate(self, now: float) -> float:
        self._trim(now)
        return len(self._times) / self.window

    def _trim(self, now: float) -> None:
        while self._times and self._times[0] < now - self.window:
            self._times.popleft()


class Freshness:
    """When the last sample of a stream arrived; ``is_stale`` after ``timeout`` seconds without one."""

    def __init__(self, timeout: float):
        self.timeout = timeout
        self.last: float | None = None

    def mark(self, now: float) -> None:
        self.last = now

    def age(self, now: float) -> float | None:
        return None if self.last is None else now - self.last

    def is_stale(self, now: float) -> bool:
        age = self.age(now)
        return age is None or age > self.timeout
