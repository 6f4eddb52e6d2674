"""Checks on incoming joint commands: only a well-formed command within the limits reaches the rig."""
from __future__ import annotations

import math
from collections import Counter
from typing import Sequence

import numpy as np

from leg_common.leg_config import JOINT_COUNT

WRONG_LENGTH, NOT_FINITE, ABOVE_LIMIT = 'wrong_length', 'not_finite', 'above_limit'


class CommandRejected(ValueError):
    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


class CommandValidator:
    """Velocity commands within ``velocity_limit`` [rad/s], effort within ``effort_limit`` [N m]."""

    def __init__(self, velocity_limit: np.ndarray, effort_limit: np.ndarray):
        self.limits = {'velocity': np.asarray(velocity_limit, float),
                       'effort': np.asarray(effort_limit, float)}
        self.accepted = 0
        self.rejected: Counter[str] = Counter()

    def check(self, mode: str, data: Sequence[float]) -> np.ndarray:
        """The command as an array, or CommandRejected (counted) naming what is wrong."""
        try:
            command = self._check(mode, data)
        except CommandRejected as error:
            self.rejected[error.reason] += 1
            raise
        self.accepted += 1
        return command

    def _check(self, mode: str, data: Sequence[float]) -> np.ndarray:
        unit = 'rad/s' if mode == 'velocity' else 'N m'
        if len(data) != JOINT_COUNT:
            raise CommandRejected(WRONG_LENGTH, f'{mode} command has {len(data)} values, '
                                  f'expected {JOINT_COUNT} [hip_joint, knee_joint]')
        if not all(math.isfinite(v) for v in data):
            raise CommandRejected(NOT_FINITE, f'{mode} command {list(data)} is not finite')
        command = np.array(data, dtype=float)
        limit = self.limits[mode]
        if np.any(np.abs(command) > limit):
            raise CommandRejected(ABOVE_LIMIT, f'{mode} command {command.tolist()} {unit} exceeds '
                                  f'the limit +/-{limit.tolist()} {unit}')
        return command

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())
