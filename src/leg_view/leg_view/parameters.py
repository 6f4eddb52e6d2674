"""Parameters of the leg_view nodes (values in config/leg_view.yaml), without rclpy."""
from __future__ import annotations

from leg_common.param_spec import ParamSpec

CONFIG_FILES = ('leg.yaml', 'leg_view.yaml')
FOXGLOVE_NODE = 'leg_foxglove'
STATE_PUBLISHER_NODE = 'leg_state_publisher'

# State published transient-local by its node (the controller's phase, the trial metadata): subscribed
# the same way so a viewer that starts late still gets it.
LATCHED_TOPICS = frozenset({'/buffer_controller/phase', '/trial_recorder/metadata'})

COMMON_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('tf_period', 'double', 'message time between two /tf messages (0 = one per joint state)',
              0.0, 10.0, unit='s'),
    ParamSpec('rig_params_file', 'string',
              "params file of the rig for the URDF ('' = the installed config/leg.yaml + sim.yaml)"),
)
FOXGLOVE_PARAMS: tuple[ParamSpec, ...] = COMMON_PARAMS + (
    ParamSpec('host', 'string', 'address the WebSocket server binds to'),
    ParamSpec('port', 'integer', 'WebSocket port (0 = any free port, printed at start-up)', 0, 65535),
    ParamSpec('topics', 'string_array', "forwarded topics, each '/topic pkg/msg/Type'"),
)


def parse_topics(entries) -> list[tuple[str, str]]:
    """``['/foot_force geometry_msgs/msg/WrenchStamped', ...]`` -> [(topic, type)].

    ``'*'`` stands for the interface table's topics a trial records (leg_common.interfaces) and the
    recorder's metadata; /clock is not forwarded as a channel (it is the view's time base)."""
    from leg_common import interfaces
    from leg_common.param_spec import ParameterValidationError
    topics = []
    for entry in entries:
        if entry.strip() == '*':
            topics.extend((t.name, t.type) for t in interfaces.TOPICS
                          if (t.recorded or t is interfaces.TRIAL_METADATA) and t is not interfaces.CLOCK)
            continue
        parts = entry.split()
        pieces = parts[1].split('/') if len(parts) == 2 else []
        if len(parts) != 2 or not parts[0].startswith('/') or len(pieces) != 3 or pieces[1] != 'msg':
            raise ParameterValidationError(
                f"parameter 'topics': entry {entry!r} must be '/topic pkg/msg/Type'")
        topics.append((parts[0], parts[1]))
    return topics
