"""A simple motor for the emulator: inertia, viscous damping, the actuator's torque envelope, MIT kp/kd/v/t
tracking, and a velocity mode that integrates its own position reference (ODrive). Pure."""
from __future__ import annotations

import math
from dataclasses import dataclass

from leg_common.actuator import ActuatorSpec, VelocityReference


@dataclass
class MotorModel:
    inertia: float          # [kg m^2] motor side
    damping: float          # [N m s/rad] viscous friction
    torque_limit: float     # [N m] used when no ``actuator`` is given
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
    # The datasheet actuator (config/actuator.yaml): its torque-speed envelope limits the torque.
    actuator: ActuatorSpec | None = None
    # Velocity mode with the firmware's own integrator (ODrive): p_des follows the integral of v_des.
    reference: VelocityReference | None = None

    def set_target(self, kp: float = 0.0, kd: float = 0.0, p_des: float = 0.0, v_des: float = 0.0,
                   t_ff: float = 0.0) -> None:
        self.kp, self.kd, self.p_des, self.v_des, self.t_ff = kp, kd, p_des, v_des, t_ff
        self.reference = None

    def follow_velocity(self, kp: float, kd: float, v_des: float, t_ff: float = 0.0,
                        max_error: float = 0.0) -> None:
        """Velocity mode as a drive with a velocity-loop integrator runs it: p_des integrates v_des
        from the position where the mode began (kept within ``max_error`` of the position)."""
        if self.reference is None:
            self.reference = VelocityReference(max_error)
            self.reference.reset(self.position)
        self.kp, self.kd, self.v_des, self.t_ff = kp, kd, v_des, t_ff
        self.p_des = self.reference.position

    def release(self) -> None:
        """Torque off (rest mode, firmware timeout)."""
        self.active = False
        self.set_target()

    def _limit(self, tau: float) -> float:
        if self.actuator is not None:
            return self.actuator.clip(tau, self.velocity)
        return min(max(tau, -self.torque_limit), self.torque_limit)

    def advance(self, duration: float) -> None:
        """Integrate ``duration`` seconds in steps of at most ``step`` (semi-implicit Euler)."""
        if duration <= 0.0:
            return
        steps = max(1, math.ceil(duration / self.step))
        dt = duration / steps
        for _ in range(steps):
            if self.active:
                if self.reference is not None:
                    self.p_des = self.reference.advance(self.v_des, dt, self.position)
                tau = self._limit(self.kp * (self.p_des - self.position) + self.kd * (self.v_des - self.velocity)
                                  + self.t_ff)
            else:
                tau = 0.0
            self.torque = tau
            self.velocity += dt * (tau - self.damping * self.velocity) / self.inertia
            self.position += dt * self.velocity
