"""The interface table: every topic between the nodes, once (name, type, QoS, who publishes and reads).

docs/interfaces.md's topic table is generated from it (``python -m leg_common.interfaces``) and a test
checks the two agree; the nodes, the recorder's default topic set and the bag reader read it. No rclpy
here (the bag reader and the analysis use it without ROS).

Nodes create their endpoints with ``topic.node_name(node)``: a relative name (``foot_force``) or a
private one (``~/phase``), which resolves to the contract's absolute name in the root namespace and
follows a namespace or a remapping (``--ros-args -r foot_force:=/leg2/foot_force``) like any ROS
name. ``/clock`` and ``/diagnostics`` stay absolute, as ROS tools expect them.
"""
from __future__ import annotations

from dataclasses import dataclass

# QoS classes (leg_common.qos turns them into profiles): 'stream' = reliable keep-last 100 by default,
# best effort with a node's sensor_data_qos; 'latched' = reliable transient-local depth 1 (LATCHED_QOS);
# 'clock' = reliable keep-last 10; 'diagnostics' = reliable keep-last 100, never best effort.
QOS_CLASSES = ('stream', 'latched', 'clock', 'diagnostics')

# Node names (= executable names).
FORCE_SENSOR_DRIVER = 'force_sensor_driver'
BUFFER_CONTROLLER = 'buffer_controller'
LEG_SIM_BRIDGE = 'leg_sim_bridge'
CAN_MOTOR_DRIVER = 'can_motor_driver'
TRIAL_RECORDER = 'trial_recorder'
NODES = (FORCE_SENSOR_DRIVER, BUFFER_CONTROLLER, LEG_SIM_BRIDGE, CAN_MOTOR_DRIVER, TRIAL_RECORDER)
EVERY_NODE = NODES


@dataclass(frozen=True)
class Topic:
    name: str                          # absolute name on the wire (the contract)
    type: str                          # ROS 2 type string, pkg/msg/Type
    qos: str                           # one of QOS_CLASSES
    publishers: tuple[str, ...]        # nodes that publish it
    subscribers: tuple[str, ...]       # nodes that read it (users and tools aside)
    publisher_text: str                # for the docs: who publishes (robot side included)
    used_by_text: str                  # for the docs: who reads it
    notes: str
    recorded: bool = True              # in the recorder's default topic set

    def __post_init__(self):
        if self.qos not in QOS_CLASSES:
            raise ValueError(f'{self.name}: unknown QoS class {self.qos}')
        if not self.name.startswith('/'):
            raise ValueError(f'{self.name}: the contract name is absolute')

    def node_name(self, node: str) -> str:
        """The name ``node`` creates the endpoint with: private under its own namespace, else
        relative; absolute only for the ROS-wide /clock and /diagnostics."""
        if self.name in ABSOLUTE:
            return self.name
        prefix = f'/{node}/'
        if self.name.startswith(prefix):
            return '~/' + self.name[len(prefix):]
        return self.name[1:]

    @property
    def message_type(self):
        """The message class (imports the message package; not for the pure readers)."""
        import importlib

        package, _, kind = self.type.split('/')
        return getattr(importlib.import_module(f'{package}.msg'), kind)


ABSOLUTE = ('/clock', '/diagnostics')

_SIM_OR_ROBOT_JOINTS = 'sim bridge / can_motor_driver'

VOLTAGE = Topic(
    '/foot_load_cell/voltage', 'geometry_msgs/msg/Vector3Stamped', 'stream', (LEG_SIM_BRIDGE,), (FORCE_SENSOR_DRIVER,),
    'sim bridge (robot: ADC source inside the driver)', 'force_sensor_driver',
    'raw amplifier output, V, of the axial channel in `vector.z`; frame `foot_load_cell`; `header.stamp` = when '
    'the sample was measured (sim: its step)')
FOOT_FORCE = Topic(
    '/foot_force', 'geometry_msgs/msg/WrenchStamped', 'stream', (FORCE_SENSOR_DRIVER,),
    (BUFFER_CONTROLLER, TRIAL_RECORDER), 'force_sensor_driver', 'buffer_controller, recorder',
    'frame `foot_load_cell`; `force.z` = axial load along the shank, compression positive (F_r); one '
    'message per accepted voltage sample')
JOINT_STATES = Topic(
    '/joint_states', 'sensor_msgs/msg/JointState', 'stream', (LEG_SIM_BRIDGE, CAN_MOTOR_DRIVER),
    (BUFFER_CONTROLLER, TRIAL_RECORDER), _SIM_OR_ROBOT_JOINTS, 'buffer_controller, recorder',
    'position, velocity, effort for each joint')
IMU = Topic(
    '/imu', 'sensor_msgs/msg/Imu', 'stream', (LEG_SIM_BRIDGE,), (BUFFER_CONTROLLER, TRIAL_RECORDER),
    'sim bridge / robot IMU', 'buffer_controller (free-fall arming, touchdown speed), recorder',
    'frame `hip`; accelerometer convention (+9.81 on z at rest, ≈0 in free fall)')
VELOCITY_COMMANDS = Topic(
    '/leg_velocity_controller/commands', 'std_msgs/msg/Float64MultiArray', 'stream', (BUFFER_CONTROLLER,),
    (LEG_SIM_BRIDGE, CAN_MOTOR_DRIVER, TRIAL_RECORDER), 'buffer_controller', _SIM_OR_ROBOT_JOINTS,
    'rad/s for [hip_joint, knee_joint]; wrong length or non-finite is rejected with a warning')
EFFORT_COMMANDS = Topic(
    '/leg_effort_controller/commands', 'std_msgs/msg/Float64MultiArray', 'stream', (BUFFER_CONTROLLER,),
    (LEG_SIM_BRIDGE, CAN_MOTOR_DRIVER, TRIAL_RECORDER), 'buffer_controller (vmc)', _SIM_OR_ROBOT_JOINTS,
    'N·m, same order; the receiver\'s mode follows the topic last written')
PHASE = Topic(
    '/buffer_controller/phase', 'std_msgs/msg/String', 'latched', (BUFFER_CONTROLLER,), (TRIAL_RECORDER,),
    'buffer_controller', 'recorder, users', 'IDLE, ARMED, FALLING, BUFFERING, HOLD, FAULT; transient-local')
PLAN = Topic(
    '/buffer_controller/plan', 'geometry_msgs/msg/TwistStamped', 'stream', (BUFFER_CONTROLLER,),
    (TRIAL_RECORDER,), 'buffer_controller', 'recorder',
    'planned hip vertical velocity S(t) in `linear.z`')
DIAGNOSTICS = Topic(
    '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'diagnostics', EVERY_NODE, (TRIAL_RECORDER,),
    'every node', 'users', 'rates, rejected samples, stale inputs, bus errors; published on the steady clock')
CLOCK = Topic(
    '/clock', 'rosgraph_msgs/msg/Clock', 'clock', (LEG_SIM_BRIDGE,), (TRIAL_RECORDER,), 'sim bridge',
    'nodes with `use_sim_time`', 'published first in every step')
CONTACT_WRENCH = Topic(
    '/sim/foot_contact_wrench', 'geometry_msgs/msg/WrenchStamped', 'stream', (LEG_SIM_BRIDGE,),
    (TRIAL_RECORDER,), 'sim bridge', 'recorder, analysis', 'ground-truth contact force, frame `world`')
HIP_ODOMETRY = Topic(
    '/sim/hip_odometry', 'nav_msgs/msg/Odometry', 'stream', (LEG_SIM_BRIDGE,), (TRIAL_RECORDER,),
    'sim bridge', 'recorder, analysis', 'ground-truth hip height and vertical velocity')
BRIDGE_STATE = Topic(
    '/leg_sim_bridge/state', 'sensor_msgs/msg/TimeReference', 'latched', (LEG_SIM_BRIDGE,), (),
    'sim bridge', "drop_trial's supervisor, users",
    'the bridge\'s stepping state and last release, typed (see § Sim bridge state); reliable '
    'transient-local depth 10, published on every change', recorded=False)
TRIAL_METADATA = Topic(
    '/trial_recorder/metadata', 'std_msgs/msg/String', 'latched', (TRIAL_RECORDER,), (),
    'trial_recorder', 'users, bag readers',
    "trial metadata (JSON), transient-local (also in the bag's `custom_data`)", recorded=False)

# In the order of docs/interfaces.md.
TOPICS: tuple[Topic, ...] = (VOLTAGE, FOOT_FORCE, JOINT_STATES, IMU, VELOCITY_COMMANDS, EFFORT_COMMANDS,
                             PHASE, PLAN, DIAGNOSTICS, CLOCK, CONTACT_WRENCH, HIP_ODOMETRY, BRIDGE_STATE,
                             TRIAL_METADATA)
BY_NAME: dict[str, Topic] = {topic.name: topic for topic in TOPICS}

# What a trial records by default (the recorder's own metadata topic is written into the bag anyway).
RECORDED_TOPICS: dict[str, str] = {topic.name: topic.type for topic in TOPICS if topic.recorded}


def published_by(node: str) -> tuple[Topic, ...]:
    return tuple(topic for topic in TOPICS if node in topic.publishers)


def subscribed_by(node: str) -> tuple[Topic, ...]:
    return tuple(topic for topic in TOPICS if node in topic.subscribers)


def _short_type(type_name: str) -> str:
    package, _, kind = type_name.split('/')
    return f'{package}/{kind}'


def markdown_table() -> str:
    """The topic table of docs/interfaces.md."""
    rows = ['| topic | type | QoS | published by | used by | notes |', '|---|---|---|---|---|---|']
    for topic in TOPICS:
        rows.append(f'| `{topic.name}` | `{_short_type(topic.type)}` | {topic.qos} | {topic.publisher_text} '
                    f'| {topic.used_by_text} | {topic.notes} |')
    return '\n'.join(rows) + '\n'


if __name__ == '__main__':
    print(markdown_table(), end='')
