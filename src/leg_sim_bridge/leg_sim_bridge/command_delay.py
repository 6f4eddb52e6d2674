"""Command latency between the controller and the motors, in whole physics steps (pure, no rclpy).

Each command handed to the rig at step k reaches the motors at step k + d, with d fixed or drawn per
command from a histogram (e.g. one measured on the robot's bus). A CAN bus delivers in order, so a
command never overtakes an earlier one: its arrival is max(k + d, the previous arrival). Until the next
command arrives the motors keep the last one that did. The draws come from a generator seeded at every
``reset``, so a trial's latencies repeat exactly with its seed.
"""
from __future__ import annotations

from collections import deque
from typing import Any, Sequence

import numpy as np


class CommandDelay:
    def __init__(self, steps: Sequence[int] = (0,), weights: Sequence[float] | None = None,
                 seed: int = 0):
        steps = [int(s) for s in steps]
        if not steps or min(steps) < 0:
            raise ValueError(f'delay steps must be a non-empty list of integers >= 0, got {steps!r}')
        if weights is None or len(weights) == 0:
            weights = [1.0] * len(steps)
        weights = np.asarray(weights, float)
        if len(weights) != len(steps) or not np.all(np.isfinite(weights)) or np.any(weights < 0.0) \
                or weights.sum() <= 0.0:
            raise ValueError(f'delay weights must be {len(steps)} finite numbers >= 0 with a positive '
                             f'sum, got {list(weights)!r}')
        self.steps = np.array(steps)
        self.probabilities = weights / weights.sum()
        self.seed = int(seed)
        self.fixed = len(set(steps)) == 1
        self.reset()

    @property
    def max_steps(self) -> int:
        return int(self.steps.max())

    def reset(self, initial: Any = None) -> None:
        """Forget what is in flight; the motors hold ``initial`` until the first command arrives."""
        self._rng = np.random.default_rng(self.seed)
        self._in_flight: deque = deque()
        self._last_arrival = -1
        self._current = initial

    def draw(self) -> int:
        if self.fixed:
            return int(self.steps[0])
        return int(self._rng.choice(self.steps, p=self.probabilities))

    def push(self, step: int, command: Any) -> Any:
        """Hand ``command`` over at ``step``; returns what the motors apply in that step."""
        arrival = max(step + self.draw(), self._last_arrival)
        self._last_arrival = arrival
        self._in_flight.append((arrival, command))
        return self.at(step)

    def at(self, step: int) -> Any:
        """What the motors apply at ``step`` (the newest command arrived by then)."""
        while self._in_flight and self._in_flight[0][0] <= step:
            self._current = self._in_flight.popleft()[1]
        return self._current
