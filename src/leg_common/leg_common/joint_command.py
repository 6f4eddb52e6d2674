"""The joint-command contract shared by the sim bridge and the CAN motor driver. Pure (no rclpy, no numpy).

A velocity [rad/s] or effort [N m] command is one value per joint in ``joints.names`` order. What a
motor driver does with it, on the sim and on the robot alike:

* wrong length or a non-finite value -> ``CommandRejected`` (counted by reason); nothing is applied and
  the previous command stays in force (the driver's watchdog decides what happens next);
* a value beyond the joint's limit -> clamped to +-limit (counted), the rest of the command applied.
"""
from __future__ import annotations

import math
from collections import Counter
from typing import Sequence

VELOCITY, EFFORT = 'velocity', 'effort'
MODES = (VELOCITY, EFFORT)
UNITS = {VELOCITY: 'rad/s', EFFORT: 'N m'}
WRONG_LENGTH, NOT_FINITE, UNKNOWN_MODE = 'wrong_length', 'not_finite', 'unknown_mode'


class CommandRejected(ValueError):
    """A command message that must not reach the joints; ``reason`` is one of the counted reasons."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


def clamp(value: float, limit: float) -> tuple[float, bool]:
    """value limited to [-limit, limit]; True when it had to be clamped."""
    if value > limit:
        return limit, True
    if value < -limit:
        return -limit, True
    return value, False


class JointCommandLimiter:
    """Checks, clamps and counts joint commands against per-joint velocity and effort limits."""

    def __init__(self, joint_names: Sequence[str], velocity_limit: Sequence[float],
                 effort_limit: Sequence[float]):
        self.joint_names = tuple(joint_names)
        self.limits = {VELOCITY: tuple(float(v) for v in velocity_limit),
                       EFFORT: tuple(float(v) for v in effort_limit)}
        for mode, limits in self.limits.items():
            if len(limits) != len(self.joint_names):
                raise ValueError(f'{len(limits)} {mode} limits for {len(self.joint_names)} joints')
            if not all(limit > 0.0 for limit in limits):
                raise ValueError(f'{mode} limits must be positive, got {limits}')
        self.accepted = 0                  # applied (clamped ones included)
        self.clamped = 0                   # applied after clamping at least one value
        self.rejected: Counter[str] = Counter()
        self.last_rejection = ''

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def apply(self, mode: str, values: Sequence[float]) -> tuple[float, ...]:
        """The command to apply (clamped), or CommandRejected (counted) naming what is wrong."""
        try:
            command, clamped = self._limit(mode, values)
        except CommandRejected as error:
            self.rejected[error.reason] += 1
            self.last_rejection = str(error)
            raise
        self.accepted += 1
        self.clamped += int(clamped)
        return command

    def _limit(self, mode: str, values: Sequence[float]) -> tuple[tuple[float, ...], bool]:
        limits = self.limits.get(mode)
        if limits is None:
            raise CommandRejected(UNKNOWN_MODE, f'unknown command mode {mode!r} (allowed: {", ".join(MODES)})')
        if len(values) != len(limits):
            raise CommandRejected(WRONG_LENGTH, f'{mode} command has {len(values)} values, expected '
                                  f'{len(limits)} [{", ".join(self.joint_names)}]')
        command = [float(v) for v in values]
        if not all(math.isfinite(v) for v in command):
            raise CommandRejected(NOT_FINITE, f'{mode} command {command} {UNITS[mode]} is not finite')
        any_clamped = False
        for i, limit in enumerate(limits):
            command[i], clamped = clamp(command[i], limit)
            any_clamped |= clamped
        return tuple(command), any_clamped

    def counts(self) -> dict:
        """Diagnostic values: accepted, clamped, rejected (total and per reason), the last rejection."""
        return {'accepted': self.accepted, 'clamped': self.clamped, 'rejected': self.rejected_total,
                **{f'rejected_{reason}': self.rejected[reason] for reason in (WRONG_LENGTH, NOT_FINITE)},
                'last_rejection': self.last_rejection or 'none'}
