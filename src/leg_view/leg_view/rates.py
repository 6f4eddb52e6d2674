"""Message rates and message text for the topic tools (pure: no rclpy)."""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class RateFigures:
    count: int          # messages in the window
    rate: float         # [Hz] (count - 1) / (last - first)
    mean_period: float  # [s]
    min_period: float
    max_period: float
    std_period: float

    def line(self, topic: str) -> str:
        if self.count < 2:
            return f'{topic}: {self.count} message(s)'
        return (f'{topic}: {self.rate:.1f} Hz  period mean {self.mean_period * 1e3:.3f} ms  '
                f'min {self.min_period * 1e3:.3f}  max {self.max_period * 1e3:.3f}  '
                f'std {self.std_period * 1e3:.3f}  (n={self.count})')


class RateWindow:
    """Arrival times of the last ``window`` seconds (ros2 topic hz's figures)."""

    def __init__(self, window: float = 2.0):
        self.window = window
        self.total = 0
        self._times: deque[float] = deque()

    def add(self, now: float) -> None:
        self.total += 1
        self._times.append(now)
        while self._times and self._times[0] < now - self.window:
            self._times.popleft()

    def figures(self) -> RateFigures:
        times = list(self._times)
        if len(times) < 2:
            return RateFigures(len(times), 0.0, math.nan, math.nan, math.nan, math.nan)
        periods = [b - a for a, b in zip(times, times[1:])]
        mean = sum(periods) / len(periods)
        std = math.sqrt(sum((p - mean) ** 2 for p in periods) / len(periods))
        return RateFigures(len(times), 1.0 / mean if mean > 0 else math.inf, mean, min(periods),
                           max(periods), std)


def to_plain(message):
    """A ROS message (rclpy class) -> dicts, lists and numbers in field order."""
    fields = getattr(message, 'get_fields_and_field_types', None)
    if fields is not None:
        return {name: to_plain(getattr(message, name)) for name in fields()}
    if isinstance(message, (bytes, bytearray)):
        return list(message)
    if isinstance(message, (list, tuple)) or type(message).__name__ == 'ndarray' or hasattr(message, 'typecode'):
        return [to_plain(v) for v in message]
    return message


def format_message(value, field: str = '', indent: int = 0) -> str:
    """YAML-like text of ``to_plain`` output (what ``ros2 topic echo`` prints); ``field``: a dotted
    path (``wrench.force.z``) prints that part only."""
    for part in filter(None, field.split('.')):
        value = value[int(part)] if isinstance(value, list) else value[part]
    return _format(value, indent)


def _format(value, indent: int) -> str:
    pad = '  ' * indent
    if isinstance(value, dict):
        lines = []
        for key, item in value.items():
            if isinstance(item, dict) and item:
                lines.append(f'{pad}{key}:\n{_format(item, indent + 1)}')
            elif isinstance(item, list) and item and isinstance(item[0], dict):
                lines.append(f'{pad}{key}:')
                for element in item:
                    text = _format(element, indent + 2)
                    lines.append(f'{pad}- ' + text.lstrip())
            else:
                lines.append(f'{pad}{key}: {_scalar(item)}')
        return '\n'.join(lines)
    return pad + _scalar(value)


def _scalar(value) -> str:
    if isinstance(value, list):
        return '[' + ', '.join(_scalar(v) for v in value) + ']'
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, float):
        return repr(value)
    return str(value)
