"""The topic set a trial records by default (the interface contract, ../shared/interfaces.md)."""
from __future__ import annotations

# topic -> ROS 2 type string; the recorder records these unless its ``topics`` parameter says otherwise.
DEFAULT_TOPICS: dict[str, str] = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/foot_load_cell/voltage': 'geometry_msgs/msg/Vector3Stamped',
    '/foot_force': 'geometry_msgs/msg/WrenchStamped',
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/imu': 'sensor_msgs/msg/Imu',
    '/leg_velocity_controller/commands': 'std_msgs/msg/Float64MultiArray',
    '/leg_effort_controller/commands': 'std_msgs/msg/Float64MultiArray',
    '/buffer_controller/phase': 'std_msgs/msg/String',
    '/buffer_controller/plan': 'geometry_msgs/msg/TwistStamped',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/sim/foot_contact_wrench': 'geometry_msgs/msg/WrenchStamped',
    '/sim/hip_odometry': 'nav_msgs/msg/Odometry',
}

# The recorder's own latched topic with the trial metadata (JSON in std_msgs/String), also in the bag.
METADATA_TOPIC = '/trial_recorder/metadata'
METADATA_TYPE = 'std_msgs/msg/String'


def parse_topic_entry(entry: str) -> tuple[str, str | None]:
    """``'/foot_force geometry_msgs/msg/WrenchStamped'`` or ``'/foot_force'`` -> (topic, type or None).

    A type may be written ``pkg/Type`` or ``pkg/msg/Type``; without one the recorder takes it from the graph.
    """
    parts = entry.split()
    if not parts or len(parts) > 2 or not parts[0].startswith('/'):
        raise ValueError(f"topic entry {entry!r} must be '/topic' or '/topic pkg/msg/Type'")
    if len(parts) == 1:
        return parts[0], DEFAULT_TOPICS.get(parts[0])
    return parts[0], normalise_type(parts[1])


def normalise_type(type_name: str) -> str:
    pieces = type_name.split('/')
    if len(pieces) == 2:
        pieces = [pieces[0], 'msg', pieces[1]]
    if len(pieces) != 3 or not all(pieces):
        raise ValueError(f'message type {type_name!r} must be pkg/msg/Type')
    return '/'.join(pieces)
