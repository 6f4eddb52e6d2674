"""A geared joint actuator from its datasheet, driven the way the MIT protocol drives it (pure, no rclpy).

One model for the sim and the robot: ``ActuatorSpec`` holds the datasheet figures of one joint's
actuator (config/actuator.yaml, read by leg_sim_bridge and can_motor_driver), ``MitActuator`` applies the
firmware's law to them:

    tau_cmd   = kp (p_des - p) + kd (v_des - v) + t_ff          (MIT impedance law)
    tau_motor = clip(tau_cmd, -envelope(v), +envelope(v))       (current limit and back-EMF)
    tau_joint = tau_motor - J_r a - friction(v)                 (reflected rotor inertia, gear friction)

Velocity mode is what a real drive does with a velocity command, not a bare damper: kd tracks v_des
and a position term holds the integral of the command, p_des = p_ref, with ``VelocityReference``
(ODrive's velocity-loop integrator; an MIT host sends p_des = its integrated command with kp). With
kp = 0 a zero-velocity hold would only damp, and a loaded joint would sink at tau_load / kd. The joints
stay velocity-planned (the paper's Eq. 11-13): the position term only removes that drift, and its
error is bounded so that kp x error never exceeds the peak torque (no wind-up).

All figures are on the joint (output) side: the MIT frame's torque, speed and gains are output-side, and
the rotor's inertia is reflected through the gear as J_r = J_rotor N^2.

The torque-speed envelope: the full peak torque up to ``corner_speed``, then falling linearly to zero at
``no_load_speed`` (the back-EMF reaches the bus voltage) - but only while the motor drives the joint
(torque and speed of the same sign). Braking a joint that the load drives backwards (a landing) the
back-EMF helps the current, and the peak torque is available at any speed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FRICTION_SMOOTHING_SPEED = 0.01   # [rad/s] Coulomb friction ramps in over this speed (no chatter at rest)


def reflected_inertia(rotor_inertia: float, gear_ratio: float) -> float:
    """[kg m^2] A rotor's inertia as the joint feels it through the gear: J_rotor N^2."""
    return float(rotor_inertia) * float(gear_ratio) ** 2


@dataclass(frozen=True)
class ActuatorSpec:
    """One joint's actuator, output side, SI units."""
    name: str                      # e.g. 'RobStride RS04'
    gear_ratio: float              # motor turns per joint turn (the actuator's own gear x any external stage)
    peak_torque: float             # [N m] current-limited peak
    continuous_torque: float       # [N m] rated (thermal), reported against, not enforced over one trial
    no_load_speed: float           # [rad/s] at the rated bus voltage
    corner_speed: float            # [rad/s] the peak torque is available up to this speed (motoring)
    rotor_inertia: float           # [kg m^2] rotor, motor side
    coulomb_friction: float        # [N m] gear + bearing friction, output side
    viscous_friction: float        # [N m s/rad] output side
    velocity_kd: float             # [N m s/rad] the MIT kd of velocity mode
    velocity_kp: float = 0.0       # [N m/rad] the MIT kp on the integrated velocity command (0: damping only)

    def __post_init__(self):
        for field_name in ('gear_ratio', 'peak_torque', 'no_load_speed'):
            value = getattr(self, field_name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'actuator {field_name} must be a finite number > 0, got {value!r}')
        for field_name in ('continuous_torque', 'corner_speed', 'rotor_inertia', 'coulomb_friction',
                           'viscous_friction', 'velocity_kd', 'velocity_kp'):
            value = getattr(self, field_name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'actuator {field_name} must be a finite number >= 0, got {value!r}')
        if self.corner_speed > self.no_load_speed:
            raise ValueError(f'actuator corner_speed {self.corner_speed!r} must not exceed '
                             f'no_load_speed {self.no_load_speed!r}')
        if self.continuous_torque > self.peak_torque:
            raise ValueError(f'actuator continuous_torque {self.continuous_torque!r} must not exceed '
                             f'peak_torque {self.peak_torque!r}')

    @property
    def position_error_limit(self) -> float:
        """[rad] the most the velocity reference may lead or lag the joint: kp x this = the peak torque."""
        return self.peak_torque / self.velocity_kp if self.velocity_kp > 0.0 else 0.0

    @property
    def reflected_inertia(self) -> float:
        """[kg m^2] the rotor's inertia as the joint feels it: J_rotor N^2."""
        return reflected_inertia(self.rotor_inertia, self.gear_ratio)

    def available_torque(self, torque_sign: float, speed: float) -> float:
        """[N m] >= 0: the most torque of sign ``torque_sign`` the motor makes at joint ``speed``."""
        if torque_sign * speed <= 0.0:           # braking (or at rest): current-limited only
            return self.peak_torque
        s = abs(speed)
        if s <= self.corner_speed:
            return self.peak_torque
        if s >= self.no_load_speed:
            return 0.0
        return self.peak_torque * (self.no_load_speed - s) / (self.no_load_speed - self.corner_speed)

    def clip(self, torque: float, speed: float) -> float:
        """The commanded torque limited by the envelope at this speed."""
        limit = self.available_torque(1.0 if torque >= 0.0 else -1.0, speed)
        return min(max(torque, -limit), limit)

    def friction(self, speed: float) -> float:
        """[N m] the friction torque opposing ``speed`` (Coulomb, smoothed at rest, + viscous)."""
        return (self.coulomb_friction * math.tanh(speed / FRICTION_SMOOTHING_SPEED)
                + self.viscous_friction * speed)


@dataclass(frozen=True)
class ActuatorTorque:
    motor: float      # [N m] what the motor makes (and reports: the MIT reply's torque from its current)
    joint: float      # [N m] what reaches the joint: motor - reflected inertia x acceleration - friction
    saturated: bool   # the envelope cut the commanded torque


class VelocityReference:
    """The position a velocity-commanded drive holds: the integral of the commanded velocity, started
    at the measured position (on enable and on every change of mode) and kept within ``max_error`` of
    the measured position, so kp (p_ref - p) stays within the torque limit and cannot wind up while
    the joint is held back (a landing, a stop)."""

    def __init__(self, max_error: float):
        if not (math.isfinite(max_error) and max_error >= 0.0):
            raise ValueError(f'max_error must be a finite number >= 0, got {max_error!r}')
        self.max_error = max_error
        self.position: float | None = None     # None: starts at the next measured position

    def reset(self, measured: float | None = None) -> None:
        self.position = measured

    def advance(self, velocity: float, dt: float, measured: float) -> float:
        """Move the reference on by ``velocity`` x ``dt`` [rad/s, s]; returns it, clamped around
        ``measured`` [rad]."""
        start = measured if self.position is None else self.position
        reference = start + velocity * dt
        self.position = min(max(reference, measured - self.max_error), measured + self.max_error)
        return self.position


class MitActuator:
    """The MIT firmware law on one ``ActuatorSpec``: velocity mode (kd = ``velocity_kd`` on the speed
    error, kp = ``velocity_kp`` on the integrated command) or torque mode (kp = kd = 0, t_ff = the
    effort command). Stateful (the velocity reference): one per joint, ``reset`` when the joint is
    placed."""

    def __init__(self, spec: ActuatorSpec):
        self.spec = spec
        self.reference = VelocityReference(spec.position_error_limit)
        self._mode: str | None = None

    def reset(self, position: float | None = None) -> None:
        """The joint was placed (or the drive enabled): the reference starts at ``position``."""
        self.reference.reset(position)
        self._mode = None

    def commanded_torque(self, mode: str, command: float, speed: float, position: float | None = None,
                         dt: float = 0.0) -> float:
        """The law's torque before the envelope; ``position`` [rad] and ``dt`` [s] (the loop's period)
        feed the velocity reference (without a position: damping only)."""
        if mode == 'velocity':
            torque = self.spec.velocity_kd * (command - speed)
            if self.spec.velocity_kp > 0.0 and position is not None:
                if self._mode != 'velocity':
                    self.reference.reset(position)
                torque += self.spec.velocity_kp * (self.reference.advance(command, dt, position) - position)
            self._mode = mode
            return torque
        if mode == 'effort':
            self._mode = mode
            return command
        raise ValueError(f"mode must be 'velocity' or 'effort', got {mode!r}")

    def torque(self, mode: str, command: float, speed: float, acceleration: float = 0.0,
               position: float | None = None, dt: float = 0.0) -> ActuatorTorque:
        """Torques for a ``command`` (rad/s or N m) at joint ``speed`` [rad/s]; ``acceleration``
        [rad/s^2] is the joint's (the rotor's reflected inertia resists it); ``position`` and ``dt``
        as in ``commanded_torque``."""
        wanted = self.commanded_torque(mode, command, speed, position, dt)
        motor = self.spec.clip(wanted, speed)
        joint = motor - self.spec.reflected_inertia * acceleration - self.spec.friction(speed)
        return ActuatorTorque(motor, joint, abs(motor) < abs(wanted) - 1e-12)


def actuator_specs_from_params(p: dict, joints: int = 2) -> tuple[ActuatorSpec, ...]:
    """One ``ActuatorSpec`` per joint from validated ``actuator.*`` parameters (arrays in joints order)."""
    def column(key):
        values = p[f'actuator.{key}']
        if len(values) != joints:
            raise ValueError(f"parameter 'actuator.{key}' needs {joints} values (one per joint), "
                             f'got {len(values)}')
        return [float(v) for v in values]
    columns = {key: column(key) for key in (
        'gear_ratio', 'peak_torque', 'continuous_torque', 'no_load_speed', 'corner_speed',
        'rotor_inertia', 'coulomb_friction', 'viscous_friction', 'velocity_kd', 'velocity_kp')}
    return tuple(ActuatorSpec(name=p['actuator.name'], **{k: v[i] for k, v in columns.items()})
                 for i in range(joints))


def envelope_curve(spec: ActuatorSpec, speeds: np.ndarray) -> np.ndarray:
    """Motoring torque limit over ``speeds`` [rad/s] (for figures)."""
    return np.array([spec.available_torque(1.0, float(s)) for s in np.abs(speeds)])


def _actuator_params():
    from .param_spec import ParamSpec

    def per_joint(key, description, low, high, unit):
        return ParamSpec(f'actuator.{key}', 'double_array', description + ' [hip, knee]', low, high,
                         length=2, unit=unit)
    return (
        ParamSpec('actuator.name', 'string', 'the actuator the figures are of (datasheet name)',
                  field='actuator_name'),
        per_joint('gear_ratio', 'motor turns per joint turn', 1.0, 1000.0, ''),
        per_joint('peak_torque', 'current-limited peak torque, output side', 0.1, 10000.0, 'N m'),
        per_joint('continuous_torque', 'rated (thermal) torque, output side', 0.0, 10000.0, 'N m'),
        per_joint('no_load_speed', 'joint speed at which the motoring torque reaches zero', 0.1, 1000.0,
                  'rad/s'),
        per_joint('corner_speed', 'joint speed up to which the peak torque is available', 0.0, 1000.0,
                  'rad/s'),
        per_joint('rotor_inertia', 'rotor inertia, motor side (reflected: x gear_ratio^2)', 0.0, 1.0,
                  'kg m^2'),
        per_joint('coulomb_friction', 'gear and bearing Coulomb friction, output side', 0.0, 100.0, 'N m'),
        per_joint('viscous_friction', 'viscous friction, output side', 0.0, 100.0, 'N m s/rad'),
        per_joint('velocity_kd', 'MIT kd of velocity mode: tau = kp (p_ref - p) + kd (v_des - v)', 0.0,
                  5000.0, 'N m s/rad'),
        per_joint('velocity_kp', 'MIT kp of velocity mode on p_ref, the integrated velocity command '
                  '(0: damping only, a loaded joint sinks)', 0.0, 100000.0, 'N m/rad'),
        ParamSpec('actuator.bus_delay', 'double',
                  'command exchange on the bus and the firmware picking it up', 0.0, 0.1, unit='s'),
        per_joint('mit.p_max', 'MIT frame position range +/-', 0.1, 1000.0, 'rad'),
        per_joint('mit.v_max', 'MIT frame velocity range +/-', 0.1, 1000.0, 'rad/s'),
        per_joint('mit.t_max', 'MIT frame torque range +/-', 0.1, 10000.0, 'N m'),
        per_joint('mit.kp_max', 'MIT frame kp range [0, max]', 0.1, 100000.0, 'N m/rad'),
        per_joint('mit.kd_max', 'MIT frame kd range [0, max]', 0.1, 10000.0, 'N m s/rad'),
    )


# The datasheet figures every node reads from config/actuator.yaml (/** section): the sim's actuator
# law and the CAN driver's MIT ranges and velocity gain.
ACTUATOR_PARAMS = _actuator_params()
