"""Parameters of the can_motor_driver node and the can_motor_emulator (``config/can_motor.yaml``). Pure.

Per-motor values are arrays in ``joints.names`` order (config/leg.yaml: hip_joint, knee_joint).
"""
from __future__ import annotations

from dataclasses import dataclass

from leg_common.leg_config import JOINT_COUNT, LEG_PARAMS, LegConfig, leg_config
from leg_common.param_spec import ParameterValidationError, ParamSpec

from .joint_map import JointLimits, JointTransform
from .protocols import PROTOCOLS, mit
from .protocols.odrive import MAX_NODE_ID

NODE_NAME = 'can_motor_driver'
EMULATOR_NAME = 'can_motor_emulator'
CONFIG_FILES = ('leg.yaml', 'can_motor.yaml')
INTERFACES = ('socketcan', 'virtual', 'udp_multicast', 'pcan', 'kvaser', 'vector', 'ixxat', 'slcan',
              'gs_usb', 'socketcand', 'serial')
N = JOINT_COUNT

BUS_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('bus.interface', 'string', 'python-can interface (socketcan on the robot)', choices=INTERFACES),
    ParamSpec('bus.channel', 'string', 'python-can channel (can0; udp_multicast: an IPv4 group 239.x.y.z)'),
    ParamSpec('bus.bitrate', 'integer', 'CAN bitrate (ignored by virtual/udp_multicast)', 10000, 1000000,
              unit='bit/s'),
    ParamSpec('bus.port', 'integer', 'udp_multicast only: UDP port of the group', 1024, 65535),
    ParamSpec('bus.reopen_period', 'double', 'wait between attempts to reopen a failed bus', 0.05, 60.0,
              unit='s'),
    ParamSpec('bus.max_send_errors', 'integer', 'consecutive send failures before the bus is reopened', 1,
              1000),
)

MOTOR_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('motors.protocol', 'string_array', 'protocol per joint', choices=PROTOCOLS, length=N),
    ParamSpec('motors.motor_id', 'integer_array', 'CAN id (MIT) or node id (ODrive, 0..63) per joint', 0,
              0x7FF, length=N),
    ParamSpec('motors.master_id', 'integer_array', 'MIT: arbitration id the replies arrive on', 0, 0x7FF,
              length=N),
    ParamSpec('motors.reply_format', 'string_array', 'MIT reply layout per joint',
              choices=mit.REPLY_FORMATS, length=N),
    ParamSpec('motors.p_max', 'double_array', 'MIT position range +-P_MAX (motor side)', 0.1, 1000.0,
              length=N, unit='rad'),
    ParamSpec('motors.v_max', 'double_array', 'MIT velocity range +-V_MAX (motor side)', 0.1, 1000.0,
              length=N, unit='rad/s'),
    ParamSpec('motors.t_max', 'double_array', 'MIT torque range +-T_MAX (motor side)', 0.1, 10000.0,
              length=N, unit='N m'),
    ParamSpec('motors.kp_max', 'double_array', 'MIT kp range 0..KP_MAX', 0.1, 10000.0, length=N,
              unit='N m/rad'),
    ParamSpec('motors.kd_max', 'double_array', 'MIT kd range 0..KD_MAX', 0.01, 1000.0, length=N,
              unit='N m s/rad'),
    ParamSpec('motors.velocity_kd', 'double_array', 'MIT damping gain that tracks v_des (kp = 0)', 0.0,
              1000.0, length=N, unit='N m s/rad'),
    ParamSpec('motors.hold_kd', 'double_array', 'damping gain of the zero-velocity hold (watchdog)', 0.0,
              1000.0, length=N, unit='N m s/rad'),
    ParamSpec('motors.direction', 'integer_array', 'sign: +1 motor positive = joint positive, or -1', -1, 1,
              length=N),
    ParamSpec('motors.gear_ratio', 'double_array', 'motor turns per joint turn (after the motor gearbox)',
              0.01, 1000.0, length=N),
    ParamSpec('motors.zero_offset', 'double_array', 'motor position when the joint is at 0', -1000.0, 1000.0,
              length=N, unit='rad'),
    ParamSpec('motors.velocity_limit', 'double_array', 'joint speed command limit (also joints.velocity_limit)',
              0.01, 1000.0, length=N, unit='rad/s'),
    ParamSpec('motors.effort_limit', 'double_array', 'joint torque command limit (also joints.effort_limit)',
              0.01, 10000.0, length=N, unit='N m'),
)

DRIVER_PARAMS: tuple[ParamSpec, ...] = BUS_PARAMS + MOTOR_PARAMS + (
    ParamSpec('velocity_topic', 'string', 'velocity commands in (rad/s, joints.names order)'),
    ParamSpec('effort_topic', 'string', 'effort commands in (N m, joints.names order)'),
    ParamSpec('joint_state_topic', 'string', 'joint states out'),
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
)

EMULATOR_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('emulator.inertia', 'double_array', 'rotor + load inertia (motor side)', 1e-6, 100.0,
              length=N, unit='kg m^2'),
    ParamSpec('emulator.damping', 'double_array', 'viscous friction (motor side)', 0.0, 100.0, length=N,
              unit='N m s/rad'),
    ParamSpec('emulator.torque_limit', 'double_array', 'peak torque the motor can make', 0.01, 10000.0,
              length=N, unit='N m'),
    ParamSpec('emulator.firmware_timeout', 'double', "the firmware's own CAN timeout (0 = off): no frame "
              'for longer -> torque off', 0.0, 10.0, unit='s'),
    ParamSpec('emulator.step', 'double', 'motor model integration step', 1e-5, 0.01, unit='s'),
    ParamSpec('emulator.odrive_feedback_period', 'double', 'ODrive cyclic encoder/torque messages',
              0.0005, 1.0, unit='s'),
    ParamSpec('emulator.heartbeat_period', 'double', 'ODrive cyclic heartbeat', 0.001, 10.0, unit='s'),
    ParamSpec('emulator.temperature', 'double', 'reported temperature', -40.0, 200.0, unit='degC'),
)


@dataclass(frozen=True)
class BusConfig:
    interface: str
    channel: str
    bitrate: int
    reopen_period: float = 1.0
    max_send_errors: int = 3
    port: int = 43113


@dataclass(frozen=True)
class MotorSpec:
    joint: str
    protocol: str
    motor_id: int
    master_id: int
    reply_format: str
    ranges: mit.MitRanges
    velocity_kd: float
    hold_kd: float
    transform: JointTransform
    limits: JointLimits


def _bad(name: str, index: int, joint: str, why: str) -> ParameterValidationError:
    return ParameterValidationError(f"parameter '{name}'[{index}] ({joint}) is invalid: {why}")


def bus_config(p: dict) -> BusConfig:
    return BusConfig(p['bus.interface'], p['bus.channel'], p['bus.bitrate'], p['bus.reopen_period'],
                     p['bus.max_send_errors'], p['bus.port'])


def motor_specs(p: dict, leg: LegConfig) -> tuple[MotorSpec, ...]:
    """Per-joint motor specs from validated parameters, with the cross-parameter checks."""
    specs = []
    for i, joint in enumerate(leg.joint_names):
        protocol = p['motors.protocol'][i]
        motor_id = p['motors.motor_id'][i]
        master_id = p['motors.master_id'][i]
        direction = p['motors.direction'][i]
        if direction not in (1, -1):
            raise _bad('motors.direction', i, joint, f'{direction} (allowed: +1 or -1)')
        if protocol == 'odrive' and motor_id > MAX_NODE_ID:
            raise _bad('motors.motor_id', i, joint, f'ODrive node id {motor_id} (allowed: 0..{MAX_NODE_ID})')
        if protocol == 'mit':
            if motor_id == master_id:
                raise _bad('motors.master_id', i, joint, f'equals the motor id {motor_id}')
            if p['motors.reply_format'][i] == 'damiao' and motor_id > 0xF:
                raise _bad('motors.motor_id', i, joint, 'damiao replies carry only 4 id bits (allowed: 0..15)')
        kd_max = p['motors.kd_max'][i]
        for name in ('motors.velocity_kd', 'motors.hold_kd'):
            if p[name][i] > kd_max:
                raise _bad(name, i, joint, f'{p[name][i]} above motors.kd_max {kd_max}')
        ranges = mit.MitRanges.symmetric(p['motors.p_max'][i], p['motors.v_max'][i], p['motors.t_max'][i],
                                         p['motors.kp_max'][i], kd_max)
        limits = JointLimits(
            velocity=min(p['motors.velocity_limit'][i], float(leg.velocity_limit[i])),
            effort=min(p['motors.effort_limit'][i], float(leg.effort_limit[i])),
            position_min=float(leg.position_min[i]), position_max=float(leg.position_max[i]))
        specs.append(MotorSpec(
            joint=joint, protocol=protocol, motor_id=motor_id, master_id=master_id,
            reply_format=p['motors.reply_format'][i], ranges=ranges, velocity_kd=p['motors.velocity_kd'][i],
            hold_kd=p['motors.hold_kd'][i],
            transform=JointTransform(direction, p['motors.gear_ratio'][i], p['motors.zero_offset'][i]),
            limits=limits))
    keys = [(s.protocol, s.motor_id) for s in specs]
    for i, key in enumerate(keys):
        if key in keys[:i]:
            raise _bad('motors.motor_id', i, specs[i].joint, f'{key[1]} is used by two {key[0]} motors')
    return tuple(specs)


@dataclass(frozen=True)
class EmulatorConfig:
    inertia: tuple[float, ...]
    damping: tuple[float, ...]
    torque_limit: tuple[float, ...]
    firmware_timeout: float
    step: float
    odrive_feedback_period: float
    heartbeat_period: float
    temperature: float

    @classmethod
    def from_params(cls, p: dict) -> 'EmulatorConfig':
        return cls(tuple(p['emulator.inertia']), tuple(p['emulator.damping']),
                   tuple(p['emulator.torque_limit']), p['emulator.firmware_timeout'], p['emulator.step'],
                   p['emulator.odrive_feedback_period'], p['emulator.heartbeat_period'],
                   p['emulator.temperature'])


ALL_DRIVER_PARAMS = LEG_PARAMS + DRIVER_PARAMS


def load_driver(override_files=(), overrides: dict | None = None,
                specs: tuple[ParamSpec, ...] = ALL_DRIVER_PARAMS) -> tuple[dict, BusConfig, tuple[MotorSpec, ...]]:
    """Driver values as the node sees them (installed config/*.yaml, then params files, then overrides)."""
    from leg_common.config import load_config

    p = load_config(specs, NODE_NAME, CONFIG_FILES, override_files, overrides)
    return p, bus_config(p), motor_specs(p, leg_config(p))


def load_emulator(override_files=(), overrides: dict | None = None) -> EmulatorConfig:
    from leg_common.config import load_config

    return EmulatorConfig.from_params(load_config(EMULATOR_PARAMS, EMULATOR_NAME, CONFIG_FILES,
                                                  override_files, overrides))
