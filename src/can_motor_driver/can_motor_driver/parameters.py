"""Parameters of the can_motor_driver node and the can_motor_emulator (``config/can_motor.yaml``). Pure.

Per-motor values are arrays in ``joints.names`` order (config/leg.yaml: hip_joint, knee_joint). What the
motors are - MIT frame ranges, peak torque, the velocity-mode gains - is the one actuator definition
the sim also runs (config/actuator.yaml, ``leg_common.actuator.ACTUATOR_PARAMS``); can_motor.yaml holds
only the bus, the wiring (ids, direction, offsets) and the driver's own safety.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from leg_common.actuator import ACTUATOR_PARAMS, ActuatorSpec, actuator_specs_from_params
from leg_common.leg_config import JOINT_COUNT, LEG_PARAMS, LegConfig, leg_config
from leg_common.param_spec import ParameterSet, ParameterValidationError, ParamSpec, less_than, not_greater

from .joint_map import JointLimits, JointTransform
from .motors import LINKS, PROTOCOLS, make_link
from .protocols import mit

NODE_NAME = 'can_motor_driver'
EMULATOR_NAME = 'can_motor_emulator'
CONFIG_FILES = ('leg.yaml', 'actuator.yaml', 'can_motor.yaml')
INTERFACES = ('socketcan', 'virtual', 'udp_multicast', 'pcan', 'kvaser', 'vector', 'ixxat', 'slcan',
              'gs_usb', 'socketcand', 'serial')
N = JOINT_COUNT

BUS_PARAMS = ParameterSet((
    ParamSpec('bus.interface', 'string', 'python-can interface (socketcan on the robot)', choices=INTERFACES),
    ParamSpec('bus.channel', 'string', 'python-can channel (can0; udp_multicast: an IPv4 group 239.x.y.z)'),
    ParamSpec('bus.bitrate', 'integer', 'CAN bitrate (ignored by virtual/udp_multicast)', 10000, 1000000,
              unit='bit/s'),
    ParamSpec('bus.port', 'integer', 'udp_multicast only: UDP port of the group', 1024, 65535),
    ParamSpec('bus.reopen_period', 'double', 'first wait before reopening a failed bus (keep it below '
              'safety.firmware_timeout: SocketCAN restart-ms is typically 0.1 s)', 0.005, 60.0, unit='s'),
    ParamSpec('bus.reopen_max_period', 'double', 'the wait doubles after each failed reopen, up to this',
              0.005, 600.0, unit='s'),
    ParamSpec('bus.max_send_errors', 'integer', 'consecutive send failures before the bus is reopened', 1,
              1000),
    ParamSpec('bus.error_window', 'double', 'bus errors (error frames, bus-off, send errors, reopens, '
              'unknown replies) warn while any happened within this window', 0.1, 3600.0, unit='s'),
), validators=(
    not_greater('bus.reopen_period', 'bus.reopen_max_period'),
))

MOTOR_PARAMS = ParameterSet((
    ParamSpec('motors.protocol', 'string_array', 'protocol per joint', choices=PROTOCOLS, length=N),
    ParamSpec('motors.motor_id', 'integer_array', 'CAN id (MIT) or node id (ODrive, 0..63) per joint', 0,
              0x7FF, length=N),
    ParamSpec('motors.master_id', 'integer_array', 'MIT: arbitration id the replies arrive on', 0, 0x7FF,
              length=N),
    ParamSpec('motors.reply_format', 'string_array', 'MIT reply layout per joint',
              choices=mit.REPLY_FORMATS, length=N),
    ParamSpec('motors.direction', 'integer_array', 'sign: +1 motor positive = joint positive, or -1', -1, 1,
              length=N),
    ParamSpec('motors.gear_ratio', 'double_array', 'motor turns per joint turn (after the motor gearbox)',
              0.01, 1000.0, length=N),
    ParamSpec('motors.zero_offset', 'double_array', 'motor position when the joint is at 0', -1000.0, 1000.0,
              length=N, unit='rad'),
    ParamSpec('motors.velocity_limit', 'double_array', 'joint speed command limit (also joints.velocity_limit)',
              0.01, 1000.0, length=N, unit='rad/s'),
))
# The motors themselves (MIT ranges, peak torque, velocity-mode gains): config/actuator.yaml.
ACTUATOR_SET = ParameterSet(ACTUATOR_PARAMS)

SAFETY_PARAMS = ParameterSet((
    ParamSpec('safety.firmware_timeout', 'double', 'the CAN timeout set on the motors (Damiao CAN timeout, '
              'ODrive watchdog): no reply for longer = the motor has left motor mode', 0.005, 10.0, unit='s'),
    ParamSpec('safety.braking_zone', 'double', 'soft stop: motion towards a position limit ramps down to 0 '
              'over this distance before it (every tick, from the latest reply)', 0.0, 1.0, unit='rad'),
    ParamSpec('safety.fault_policy', 'string', 'a motor faulted or out of motor mode unasked: hold_others '
              '(every joint damped, commands ignored) or disable_all (every motor leaves motor mode)',
              choices=('hold_others', 'disable_all')),
    ParamSpec('safety.enable_timeout', 'double', '~/enable waits this long for every motor to reply inside '
              'its limits without a fault, else it refuses and leaves motor mode', 0.01, 5.0, unit='s'),
    ParamSpec('safety.shutdown_damping', 'double', 'on SIGINT/SIGTERM: zero-velocity damping this long, then '
              'exit motor mode (0: exit at once, the leg drops)', 0.0, 10.0, unit='s'),
))

# Topic names come from the interface table (leg_common.interfaces), remappable; not parameters.
_DRIVER_OWN_PARAMS = ParameterSet((
    ParamSpec('sensor_data_qos', 'bool', 'best-effort sensor-data QoS on commands in / joint states out'),
    ParamSpec('command_timeout', 'double', 'no command for longer -> zero-velocity damping hold + WARN',
              0.005, 5.0, unit='s'),
    ParamSpec('watchdog_period', 'double', 'how often the command timeout is checked', 0.001, 0.1, unit='s'),
    ParamSpec('keepalive_period', 'double', 'hold/poll frames while no command arrives (keeps replies '
              'coming and the firmware timeout fed)', 0.001, 1.0, unit='s'),
    ParamSpec('reply_timeout', 'double', 'no reply from a motor for longer -> ERROR, joint not reported',
              0.002, 10.0, unit='s'),
    ParamSpec('joint_state_period', 'double', 'latest states published at least this often', 0.001, 1.0,
              unit='s'),
    ParamSpec('enable_on_start', 'bool', 'enter motor mode at start-up (false: call ~/enable)'),
    ParamSpec('realtime_priority', 'integer', 'SCHED_FIFO priority of every driver thread (0 = normal '
              'scheduling; needs CAP_SYS_NICE / rtprio limits)', 0, 99),
    ParamSpec('diagnostics_period', 'double', '/diagnostics period', 0.05, 60.0, unit='s'),
))
_DRIVER_SETS = BUS_PARAMS + MOTOR_PARAMS + ACTUATOR_SET + SAFETY_PARAMS + _DRIVER_OWN_PARAMS
DRIVER_PARAMS = ParameterSet(_DRIVER_SETS.params, _DRIVER_SETS.validators + (
    # Every period the motors' CAN timeout depends on is below it (or the motors time out in normal operation).
    less_than('keepalive_period', 'safety.firmware_timeout', 'or the motors time out in normal operation'),
    less_than('watchdog_period', 'safety.firmware_timeout', 'or the motors time out in normal operation'),
    less_than('bus.reopen_period', 'safety.firmware_timeout', 'or the motors time out in normal operation'),
))

EMULATOR_PARAMS = ParameterSet((
    ParamSpec('emulator.inertia', 'double_array', 'rotor + load inertia (motor side)', 1e-6, 100.0,
              length=N, unit='kg m^2'),
    ParamSpec('emulator.damping', 'double_array', 'viscous friction (motor side)', 0.0, 100.0, length=N,
              unit='N m s/rad'),
    ParamSpec('emulator.start_position', 'double_array', 'joint position the emulated motors start at',
              -100.0, 100.0, length=N, unit='rad'),
    ParamSpec('emulator.firmware_timeout', 'double', "the firmware's own CAN timeout (0 = off): no frame "
              'for longer -> torque off', 0.0, 10.0, unit='s'),
    ParamSpec('emulator.step', 'double', 'motor model integration step', 1e-5, 0.01, unit='s'),
    ParamSpec('emulator.odrive_feedback_period', 'double', 'ODrive cyclic encoder/torque messages',
              0.0005, 1.0, unit='s'),
    ParamSpec('emulator.heartbeat_period', 'double', 'ODrive cyclic heartbeat', 0.001, 10.0, unit='s'),
    ParamSpec('emulator.temperature', 'double', 'reported temperature', -40.0, 200.0, unit='degC'),
))


@dataclass(frozen=True)
class BusConfig:
    interface: str
    channel: str
    bitrate: int
    reopen_period: float = 0.02
    max_send_errors: int = 3
    port: int = 43113
    reopen_max_period: float = 1.0
    error_window: float = 5.0


@dataclass(frozen=True)
class SafetyConfig:
    """What the driver core needs to keep the motors safe (defaults = config/can_motor.yaml)."""
    command_timeout: float = 0.05
    keepalive_period: float = 0.01
    reply_timeout: float = 0.1
    tick_period: float = 0.005          # watchdog_period: how often the core's tick runs
    firmware_timeout: float = 0.1
    braking_zone: float = 0.1
    fault_policy: str = 'hold_others'
    enable_timeout: float = 0.2
    shutdown_damping: float = 0.3
    error_window: float = 5.0

    def replace(self, **changes) -> 'SafetyConfig':
        return dataclasses.replace(self, **changes) if changes else self


def safety_config(p: dict) -> SafetyConfig:
    """From resolved values (the rules between the periods and the CAN timeout are DRIVER_PARAMS' own)."""
    config = SafetyConfig(p['command_timeout'], p['keepalive_period'], p['reply_timeout'], p['watchdog_period'],
                          p['safety.firmware_timeout'], p['safety.braking_zone'], p['safety.fault_policy'],
                          p['safety.enable_timeout'], p['safety.shutdown_damping'], p['bus.error_window'])
    return config


@dataclass(frozen=True)
class MotorSpec:
    joint: str
    protocol: str
    motor_id: int
    master_id: int
    reply_format: str
    ranges: mit.MitRanges          # the MIT frame's (actuator.mit.*)
    actuator: ActuatorSpec         # the datasheet actuator: peak torque, envelope, velocity_kd / velocity_kp
    transform: JointTransform
    limits: JointLimits

    @property
    def velocity_kd(self) -> float:
        return self.actuator.velocity_kd

    @property
    def velocity_kp(self) -> float:
        return self.actuator.velocity_kp


def _bad(name: str, index: int, joint: str, why: str) -> ParameterValidationError:
    return ParameterValidationError(f"parameter '{name}'[{index}] ({joint}) is invalid: {why}")


def bus_config(p: dict) -> BusConfig:
    return BusConfig(p['bus.interface'], p['bus.channel'], p['bus.bitrate'], p['bus.reopen_period'],
                     p['bus.max_send_errors'], p['bus.port'], p['bus.reopen_max_period'], p['bus.error_window'])


def motor_specs(p: dict, leg: LegConfig) -> tuple[MotorSpec, ...]:
    """Per-joint motor specs from validated parameters, with the cross-parameter checks (each protocol's
    own through its link's ``problems``; between motors: unique ids, no reply mistaken for another's)."""
    specs = []
    try:
        actuators = actuator_specs_from_params(p, len(leg.joint_names))
    except ValueError as error:        # e.g. a corner speed above the no-load speed
        raise ParameterValidationError(f'actuator: {error}') from None
    for i, joint in enumerate(leg.joint_names):
        try:
            transform = JointTransform(p['motors.direction'][i], p['motors.gear_ratio'][i],
                                       p['motors.zero_offset'][i])
        except ValueError as error:
            raise _bad('motors.direction', i, joint, f'{error} (allowed: +1 or -1)') from None
        ranges = mit.MitRanges.symmetric(p['actuator.mit.p_max'][i], p['actuator.mit.v_max'][i],
                                         p['actuator.mit.t_max'][i], p['actuator.mit.kp_max'][i],
                                         p['actuator.mit.kd_max'][i])
        limits = JointLimits(
            velocity=min(p['motors.velocity_limit'][i], float(leg.velocity_limit[i])),
            effort=min(actuators[i].peak_torque, float(leg.effort_limit[i])),
            position_min=float(leg.position_min[i]), position_max=float(leg.position_max[i]))
        spec = MotorSpec(
            joint=joint, protocol=p['motors.protocol'][i], motor_id=p['motors.motor_id'][i],
            master_id=p['motors.master_id'][i], reply_format=p['motors.reply_format'][i], ranges=ranges,
            actuator=actuators[i], transform=transform, limits=limits)
        for name, why in LINKS[spec.protocol].problems(spec):
            raise _bad(name, i, joint, why)
        specs.append(spec)
    keys = [(s.protocol, s.motor_id) for s in specs]
    for i, key in enumerate(keys):
        if key in keys[:i]:
            raise _bad('motors.motor_id', i, specs[i].joint, f'{key[1]} is used by two {key[0]} motors')
    links = [make_link(s) for s in specs]
    for i, link in enumerate(links):
        for j, other in enumerate(links):
            if i != j and link.echo_ids() & other.reply_ids():
                raise _bad('motors.motor_id', i, specs[i].joint, f'its commands use an id that '
                           f'{specs[j].joint} replies on ({sorted(link.echo_ids() & other.reply_ids())})')
            if i < j and _replies_collide(specs[i], specs[j]):
                raise _bad('motors.reply_format', j, specs[j].joint, f'its replies on master id '
                           f'{specs[j].master_id} cannot be told from those of {specs[i].joint} '
                           f'({specs[i].reply_format} #{specs[i].motor_id}): change an id or a master id')
    return tuple(specs)


def _replies_collide(a: MotorSpec, b: MotorSpec) -> bool:
    """Two MIT motors on one master id whose replies (same length, same byte 0) cannot be told apart."""
    if a.protocol != 'mit' or b.protocol != 'mit' or a.master_id != b.master_id:
        return False
    if a.reply_format == b.reply_format or mit.REPLY_LENGTH[a.reply_format] != mit.REPLY_LENGTH[b.reply_format]:
        return False     # same format: the ids differ (checked above); other lengths: told apart by length
    # tmotor byte 0 = id, damiao byte 0 = state << 4 | id[3:0]: equal whenever the low nibbles are.
    return (a.motor_id & 0xF) == (b.motor_id & 0xF)


@dataclass(frozen=True)
class EmulatorConfig:
    inertia: tuple[float, ...]
    damping: tuple[float, ...]
    firmware_timeout: float
    step: float
    odrive_feedback_period: float
    heartbeat_period: float
    temperature: float
    start_position: tuple[float, ...]



ALL_DRIVER_PARAMS = LEG_PARAMS + DRIVER_PARAMS


def load_driver(override_files=(), overrides: dict | None = None,
                specs: ParameterSet = ALL_DRIVER_PARAMS) -> tuple[dict, BusConfig, tuple[MotorSpec, ...]]:
    """Driver values as the node sees them (installed config/*.yaml, then params files, then overrides)."""
    from leg_common.config import load_config

    p = load_config(specs, NODE_NAME, CONFIG_FILES, override_files, overrides)
    return p, bus_config(p), motor_specs(p, leg_config(p))


def load_emulator(override_files=(), overrides: dict | None = None) -> EmulatorConfig:
    from leg_common.config import load_config

    return emulator_config(load_config(EMULATOR_PARAMS, EMULATOR_NAME, CONFIG_FILES, override_files, overrides))


def emulator_config(values: dict) -> EmulatorConfig:
    """The emulator's frozen config from resolved values (fields by the spec's names)."""
    return EMULATOR_PARAMS.view(EMULATOR_PARAMS.resolve(values), EmulatorConfig)
