"""The topic set a trial records by default: the interface table (``leg_common.interfaces``)."""
from __future__ import annotations

from leg_common.interfaces import RECORDED_TOPICS, TRIAL_METADATA

# topic -> ROS 2 type string; the recorder records these unless its ``topics`` parameter says otherwise.
DEFAULT_TOPICS: dict[str, str] = dict(RECORDED_TOPICS)
# In the ``topics`` parameter: every topic of DEFAULT_TOPICS (config/trial_recorder.yaml's default).
CONTRACT_ENTRY = '*'

# The recorder's own latched topic with the trial metadata (JSON in std_msgs/String), also in the bag.
METADATA_TOPIC = TRIAL_METADATA.name
METADATA_TYPE = TRIAL_METADATA.type


def parse_topic_entries(entries) -> dict[str, str | None]:
    """The ``topics`` parameter -> {topic: type or None}; ``'*'`` stands for every contract topic."""
    wanted: dict[str, str | None] = {}
    for entry in entries:
        if entry.strip() == CONTRACT_ENTRY:
            wanted.update(DEFAULT_TOPICS)
        else:
            topic, type_name = parse_topic_entry(entry)
            wanted[topic] = type_name
    return wanted


def parse_topic_entry(entry: str) -> tuple[str, str | None]:
    """``'/foot_force geometry_msgs/msg/WrenchStamped'`` or ``'/foot_force'`` -> (topic, type or None).

    A type may be written ``pkg/Type`` or ``pkg/msg/Type``; without one the recorder takes it from the
    contract, else from the graph.
    """
    parts = entry.split()
    if not parts or len(parts) > 2 or not parts[0].startswith('/'):
        raise ValueError(f"topic entry {entry!r} must be '/topic', '/topic pkg/msg/Type' or '*'")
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
