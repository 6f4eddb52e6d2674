"""Joint space <-> motor space (direction, gear ratio, zero offset), joint limits and the soft stop. Pure.

Motor values are on the motor's output shaft as the protocol reports them (rad, rad/s, N m):
    q_joint   = direction * (q_motor - zero_offset) / gear_ratio
    dq_joint  = direction * dq_motor / gear_ratio
    tau_joint = direction * tau_motor * gear_ratio
"""
from __future__ import annotations

import math
from dataclasses import dataclass

DIRECTIONS = (1, -1)


@dataclass(frozen=True)
class JointTransform:
    direction: int = 1          # +1 or -1: motor positive = joint positive (REP-103, Eq. 1 angles)?
    gear_ratio: float = 1.0     # motor turns per joint turn (after the motor's own gearbox)
    zero_offset: float = 0.0    # motor position [rad] when the joint is at 0

    def __post_init__(self):
        if self.direction not in DIRECTIONS:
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


def soft_stop(kind: str, value: float, position: float, limits: JointLimits,
              braking_zone: float) -> float | None:
    """The joint's soft stop, applied from the latest measured ``position`` on every command and tick.

    Motion towards the nearer limit is allowed at full value up to ``braking_zone`` before it, then
    ramps down linearly to zero at the limit: a velocity to at most ``velocity_limit * distance /
    braking_zone``, an effort scaled by ``distance / braking_zone``. Past the limit a velocity further
    out becomes 0 and an effort further out None (the caller holds the joint: zero velocity, damping).
    Motion back inside is never limited."""
    if value > 0.0:
        room = limits.position_max - position
    elif value < 0.0:
        room = position - limits.position_min
    else:
        return value
    if room <= 0.0:
        return 0.0 if kind == 'velocity' else None
    if room >= braking_zone:
        return value
    scale = room / braking_zone
    if kind == 'velocity':
        return math.copysign(min(abs(value), limits.velocity * scale), value)
    return value * scale
