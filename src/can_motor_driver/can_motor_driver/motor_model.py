"""A simple motor for the emulator: inertia, viscous damping, torque limit, MIT kp/kd/v/t tracking. Pure."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class MotorModel:
    inertia: float          # [kg m^2] motor side
    damping: float          # [N m s/rad] viscous friction
    torque_limit: float     # [N m]
    step: float = 2e-4      # [s] integration step
    position: float = 0.0   # [rad]
    velocity: float = 0.0   # [rad/s]
    torque: float = 0.0     # [N m] the torque the motor makes (what it reports)
    # The impedance law tau = kp (p_des - p) + kd (v_des - v) + t_ff, active only when ``active``.
    active: bool = False
    kp: float = 0.0
    kd: float = 0.0
    p_des: float = 0.0
    v_des: float = 0.0
    t_ff: float = 0.0

    def set_target(self, kp: float = 0.0, kd: float = 0.0, p_des: float = 0.0, v_des: float = 0.0,
                   t_ff: float = 0.0) -> None:
        self.kp, self.kd, self.p_des, self.v_des, self.t_ff = kp, kd, p_des, v_des, t_ff

    def release(self) -> None:
        """Torque off (rest mode, firmware timeout)."""
        self.active = False
        self.set_target()

    def advance(self, duration: float) -> None:
        """Integrate ``duration`` seconds in steps of at most ``step`` (semi-implicit Euler)."""
        if duration <= 0.0:
            return
        steps = max(1, math.ceil(duration / self.step))
        dt = duration / steps
        for _ in range(steps):
            if self.active:
                tau = (self.kp * (self.p_des - self.position) + self.kd * (self.v_des - self.velocity)
                       + self.t_ff)
                tau = min(max(tau, -self.torque_limit), self.torque_limit)
            else:
                tau = 0.0
            self.torque = tau
            self.velocity += dt * (tau - self.damping * self.velocity) / self.inertia
            self.position += dt * self.velocity
