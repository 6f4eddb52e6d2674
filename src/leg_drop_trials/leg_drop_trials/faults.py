"""Fault generators and safety metrics for the reliability tests and the fault-injection benchmark.

Pure Python (no rclpy): a ``Fault`` sits in a relay between two nodes and, once ``start(now)`` is
called, turns each incoming item (a voltage, a message) into the list of items to forward. The
metrics read the streams recorded around a fault: commands over the joint limits, the largest
command step, the time until the joints stand still.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

# Stages a fault is injected at: the load-cell voltage (bridge -> driver) or /foot_force
# (driver -> controller, where stamps exist: duplicates and reordering only make sense there).
VOLTAGE, FORCE = 'voltage', 'force'


@dataclass(frozen=True)
class FaultSpec:
    name: str
    stage: str                 # VOLTAGE or FORCE
    kind: str                  # replace | drop | duplicate | swap
    samples: int = 1           # how many incoming samples it affects (replace, duplicate, swap pairs)
    duration: float = 0.0      # [s] drop: how long nothing is forwarded
    value: float = math.nan    # replace: the value put in (NaN, inf, out of range)
    description: str = ''


# The load-cell faults the fault-injection tests use. The out-of-range burst is far beyond the ADC range (45 V): a
# broken amplifier, not a hard landing; the driver clamps it, the controller must not spike.
SENSOR_FAULTS: tuple[FaultSpec, ...] = (
    FaultSpec('nan', VOLTAGE, 'replace', samples=3, value=math.nan, description='3 NaN voltages'),
    FaultSpec('inf', VOLTAGE, 'replace', samples=3, value=math.inf, description='3 +inf voltages'),
    FaultSpec('out_of_range_burst', VOLTAGE, 'replace', samples=20, value=1.0e4,
              description='20 samples of 10 kV (ADC range -0.5..45 V)'),
    FaultSpec('dropout_20ms', VOLTAGE, 'drop', duration=0.020, description='no voltage for 20 ms'),
    FaultSpec('duplicated', FORCE, 'duplicate', samples=20,
              description='20 /foot_force messages delivered twice'),
    FaultSpec('out_of_order', FORCE, 'swap', samples=10,
              description='10 pairs of /foot_force messages swapped'),
)


def sensor_fault(name: str) -> FaultSpec:
    for spec in SENSOR_FAULTS:
        if spec.name == name:
            return spec
    raise KeyError(f'unknown fault {name!r} (known: {", ".join(s.name for s in SENSOR_FAULTS)})')


class Fault:
    """One fault in a relay. ``process(now, item, replace)`` -> items to forward, in order.

    ``replace(item, value)`` makes a copy of ``item`` carrying ``value`` (the relay knows the
    message type). Before ``start`` and after the fault is over, every item passes unchanged.
    """

    def __init__(self, spec: FaultSpec):
        self.spec = spec
        self.started_at: float | None = None
        self.ended_at: float | None = None
        self.affected = 0          # incoming items changed, dropped, duplicated or held back
        self.dropped = 0
        self._held: Any = None
        self._count = 0

    @property
    def active(self) -> bool:
        return self.started_at is not None and self.ended_at is None

    def start(self, now: float) -> None:
        if self.started_at is None:
            self.started_at = now

    def process(self, now: float, item: Any, replace: Callable[[Any, float], Any] | None = None) -> list:
        if not self.active:
            return [item]
        spec = self.spec
        if spec.kind == 'drop':
            if now - self.started_at < spec.duration:
                self.affected += 1
                self.dropped += 1
                return []
            self.ended_at = now
            return [item]
        self._count += 1
        if spec.kind != 'swap' and self._count >= spec.samples:
            self.ended_at = now
        self.affected += 1
        if spec.kind == 'replace':
            if replace is None:
                raise ValueError('a replace fault needs a replace function')
            return [replace(item, spec.value)]
        if spec.kind == 'duplicate':
            return [item, item]
        if spec.kind == 'swap':
            if self._held is None:
                self._held = item
                return []
            held, self._held = self._held, None
            if self._count >= 2 * spec.samples:
                self.ended_at = now
            return [item, held]
        raise ValueError(f'unknown fault kind {spec.kind!r}')


# -- metrics -----------------------------------------------------------------------------------
def commands_over_limits(commands: Sequence[Sequence[float]], limits: Sequence[float]) -> int:
    """Commands with a non-finite value or one beyond its joint's limit (must be 0)."""
    over = 0
    for values in commands:
        if len(values) != len(limits) or any(
                not math.isfinite(v) or abs(v) > limit + 1e-9 for v, limit in zip(values, limits)):
            over += 1
    return over


def max_command_step(commands: Sequence[Sequence[float]]) -> float:
    """Largest change of any joint's command between two consecutive commands."""
    step = 0.0
    for previous, present in zip(commands, commands[1:]):
        step = max(step, max(abs(a - b) for a, b in zip(previous, present)))
    return step


def standstill_time(times: Sequence[float], velocities: Sequence[Sequence[float]], after: float,
                    threshold: float, hold_samples: int = 5) -> float | None:
    """First time >= ``after`` from which every joint speed stays below ``threshold`` for
    ``hold_samples`` samples in a row (the joints have stopped), or None."""
    run_start, run = None, 0
    for t, v in zip(times, velocities):
        if t < after:
            continue
        if all(abs(x) < threshold for x in v):
            if run == 0:
                run_start = t
            run += 1
            if run >= hold_samples:
                return run_start
        else:
            run = 0
    return None


def missing(expected: Sequence, got: Sequence) -> int:
    """How many of ``expected`` are not in ``got`` (messages lost)."""
    have = set(got)
    return sum(1 for item in expected if item not in have)


def percentiles(values: Sequence[float], qs=(50, 99)) -> dict:
    """p50/p99/max of ``values`` (linear interpolation), empty dict for no values."""
    data = sorted(values)
    if not data:
        return {}
    out = {}
    for q in qs:
        position = (len(data) - 1) * q / 100.0
        low = int(math.floor(position))
        high = min(low + 1, len(data) - 1)
        out[f'p{q:g}'] = data[low] + (data[high] - data[low]) * (position - low)
    out['max'] = data[-1]
    out['n'] = len(data)
    return out
