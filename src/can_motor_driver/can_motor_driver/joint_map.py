"""Joint space <-> motor space (direction, gear ratio, zero offset) and command limits. Pure.

Motor values are on the motor's output shaft as the protocol reports them (rad, rad/s, N m):
    q_joint   = direction * (q_motor - zero_offset) / gear_ratio
    dq_joint  = direction * dq_motor / gear_ratio
    tau_joint = direction * tau_motor * gear_ratio
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence


class CommandRejected(ValueError):
    """A command message that must not reach the motors (wrong length, non-finite value)."""


@dataclass(frozen=True)
class JointTransform:
    direction: int = 1          # +1 or -1: motor positive = joint positive (REP-103, Eq. 1 angles)?
    gear_ratio: float = 1.0     # motor turns per joint turn (after the motor's own gearbox)
    zero_offset: float = 0.0    # motor position [rad] when the joint is at 0

    def __post_init__(self):
        if self.direction not in (1, -1):
            raise ValueError(f'direction must be +1 or -1, got {self.direction}')
        if not self.gear_ratio > 0.0:
            raise ValueError(f'gear ratio must be positive, got {self.gear_ratio}')

    def joint_position(self, motor_position: float) -> float:
        return self.direction * (motor_position - self.zero_offset) / self.gear_ratio

    def joint_velocity(self, motor_velocity: float) -> float:
        return self.direction * motor_velocity / self.gear_ratio

    def joint_effort(self, motor_torque: float) -> float:
        return self.direction * motor_torque * self.gear_ratio

    def motor_position(self, joint_position: float) -> float:
        return self.direction * joint_position * self.gear_ratio + self.zero_offset

    def motor_velocity(self, joint_velocity: float) -> float:
        return self.direction * joint_velocity * self.gear_ratio

    def motor_torque(self, joint_effort: float) -> float:
        return self.direction * joint_effort / self.gear_ratio


@dataclass(frozen=True)
class JointLimits:
    velocity: float                 # |dq| [rad/s]
    effort: float                   # |tau| [N m]
    position_min: float = -math.inf  # [rad]
    position_max: float = math.inf


def check_command(values: Sequence[float], joint_count: int, what: str) -> list[float]:
    """The command as floats, or CommandRejected naming what is wrong."""
    if len(values) != joint_count:
        raise CommandRejected(f'{what} command has {len(values)} values, expected {joint_count} '
                              '(one per joint, joints.names order)')
    out = [float(v) for v in values]
    bad = [i for i, v in enumerate(out) if not math.isfinite(v)]
    if bad:
        raise CommandRejected(f'{what} command has non-finite values at index {bad}: {out}')
    return out


def clamp(value: float, limit: float) -> tuple[float, bool]:
    """value limited to [-limit, limit]; True when it had to be clamped."""
    if value > limit:
        return limit, True
    if value < -limit:
        return -limit, True
    return value, False


def limit_velocity(velocity: float, position: float | None, limits: JointLimits) -> tuple[float, bool]:
    """Clamp to the speed limit and stop motion further past a position limit (the joint's soft stop)."""
    velocity, clamped = clamp(velocity, limits.velocity)
    if position is not None:
        if position >= limits.position_max and velocity > 0.0:
            return 0.0, True
        if position <= limits.position_min and velocity < 0.0:
            return 0.0, True
    return velocity, clamped
