"""SROS2 access control generated from the interface table: one enclave per node, allowed exactly the
contract topics and services that node publishes, reads, serves or calls (plus the ROS plumbing every
rclpy node needs: /rosout, /parameter_events and its own parameter services).

``python -m leg_common.sros2 -o policy.xml`` writes an SROS2 policy (the ``ros2 security
create_permission`` input); scripts/sros2_keystore turns it into a signed keystore on a ROS 2 Jazzy
install whose Fast DDS has the security plugins (the PyPI wheels' Fast DDS has none: docs/reliability.md).
No rclpy here.
"""
from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field

ENCLAVE_ROOT = '/leg_buffer'
# Every rclpy node publishes its log and parameter events and serves its parameters.
PLUMBING_TOPICS_PUBLISH = ('/rosout', '/parameter_events')
PLUMBING_TOPICS_SUBSCRIBE = ('/parameter_events',)
PARAMETER_SERVICES = ('describe_parameters', 'get_parameter_types', 'get_parameters', 'get_type_description',
                      'list_parameters', 'set_parameters', 'set_parameters_atomically')

try:   # the project's interface table (topic name, type, publishers, subscribers)
    from .interfaces import TOPICS as _TOPICS
except ImportError:   # until it lands: the same rows, from docs/interfaces.md
    _TOPICS = None


@dataclass(frozen=True)
class TopicRule:
    name: str
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...]


_DRIVERS = ('leg_sim_bridge', 'can_motor_driver')
_VIEWERS = ('leg_foxglove',)   # reads every contract topic (optional live view)
_FALLBACK = (
    TopicRule('/foot_load_cell/voltage', ('leg_sim_bridge',), ('force_sensor_driver', 'trial_recorder')),
    TopicRule('/foot_force', ('force_sensor_driver',), ('buffer_controller', 'trial_recorder')),
    TopicRule('/joint_states', _DRIVERS, ('buffer_controller', 'trial_recorder', 'leg_state_publisher')),
    TopicRule('/imu', ('leg_sim_bridge',), ('buffer_controller', 'trial_recorder')),
    TopicRule('/leg_velocity_controller/commands', ('buffer_controller',), _DRIVERS + ('trial_recorder',)),
    TopicRule('/leg_effort_controller/commands', ('buffer_controller',), _DRIVERS + ('trial_recorder',)),
    TopicRule('/buffer_controller/phase', ('buffer_controller',), ('trial_recorder',)),
    TopicRule('/buffer_controller/plan', ('buffer_controller',), ('trial_recorder',)),
    TopicRule('/diagnostics', ('force_sensor_driver', 'buffer_controller', 'leg_sim_bridge', 'can_motor_driver',
                               'trial_recorder', 'leg_foxglove'), ('trial_recorder', 'drop_trial')),
    TopicRule('/clock', ('leg_sim_bridge',), ('force_sensor_driver', 'buffer_controller', 'trial_recorder',
                                              'drop_trial')),
    TopicRule('/sim/foot_contact_wrench', ('leg_sim_bridge',), ('trial_recorder',)),
    TopicRule('/sim/hip_odometry', ('leg_sim_bridge',), ('trial_recorder', 'leg_state_publisher')),
    TopicRule('/trial_recorder/metadata', ('trial_recorder',), ()),
)
# Services (std_srvs/Trigger): server node -> names; callers per service.
SERVICES: dict[str, tuple[str, ...]] = {
    'force_sensor_driver': ('/force_sensor_driver/tare',),
    'buffer_controller': ('/buffer_controller/arm', '/buffer_controller/reset'),
    'leg_sim_bridge': ('/leg_sim_bridge/drop', '/leg_sim_bridge/reset'),
    'can_motor_driver': ('/can_motor_driver/enable', '/can_motor_driver/disable', '/can_motor_driver/set_zero'),
}
SERVICE_CLIENTS: dict[str, tuple[str, ...]] = {
    'drop_trial': ('/leg_sim_bridge/drop', '/leg_sim_bridge/reset', '/buffer_controller/reset',
                   '/buffer_controller/arm', '/force_sensor_driver/tare'),
}
# Extra readers/writers beyond the table's nodes.
EXTRA_NODES = ('leg_foxglove', 'leg_state_publisher', 'drop_trial')


# Every node that runs on sim time reads /clock (rclpy's TimeSource), whatever the table lists.
CLOCK_READERS = ('force_sensor_driver', 'buffer_controller', 'trial_recorder', 'drop_trial', 'leg_foxglove')


def topic_rules() -> tuple[TopicRule, ...]:
    """The interface table as (topic, publishers, subscribers), the live view reading every topic."""
    if _TOPICS is not None:
        rows = [TopicRule(t.name, tuple(t.publishers), tuple(t.subscribers)) for t in _TOPICS]
    else:
        rows = list(_FALLBACK)
    out = []
    for row in rows:
        readers = row.subscribers + _VIEWERS + (CLOCK_READERS if row.name == '/clock' else ())
        out.append(TopicRule(row.name, row.publishers, tuple(dict.fromkeys(readers))))
    return tuple(out)


@dataclass
class EnclaveRules:
    node: str
    publish: set[str] = field(default_factory=set)
    subscribe: set[str] = field(default_factory=set)
    reply: set[str] = field(default_factory=set)      # services it serves
    request: set[str] = field(default_factory=set)    # services it calls


def enclave_rules() -> dict[str, EnclaveRules]:
    rules: dict[str, EnclaveRules] = {}

    def of(node: str) -> EnclaveRules:
        return rules.setdefault(node, EnclaveRules(node))
    for topic in topic_rules():
        for node in topic.publishers:
            of(node).publish.add(topic.name)
        for node in topic.subscribers:
            of(node).subscribe.add(topic.name)
    for node, names in SERVICES.items():
        of(node).reply.update(names)
    for node, names in SERVICE_CLIENTS.items():
        of(node).request.update(names)
    for node in EXTRA_NODES:
        of(node)
    return dict(sorted(rules.items()))


def _relative(name: str) -> str:
    return name.lstrip('/')


def policy_document(root: str = ENCLAVE_ROOT) -> ElementTree.ElementTree:
    """The SROS2 policy (format 0.2.0): one enclave per node, one profile in it."""
    policy = ElementTree.Element('policy', version='0.2.0')
    enclaves = ElementTree.SubElement(policy, 'enclaves')
    for node, rules in enclave_rules().items():
        enclave = ElementTree.SubElement(enclaves, 'enclave', path=f'{root}/{node}')
        profiles = ElementTree.SubElement(enclave, 'profiles')
        profile = ElementTree.SubElement(profiles, 'profile', ns='/', node=node)
        publish = sorted(rules.publish | set(PLUMBING_TOPICS_PUBLISH))
        subscribe = sorted(rules.subscribe | set(PLUMBING_TOPICS_SUBSCRIBE))
        for kind, names in (('publish', publish), ('subscribe', subscribe)):
            element = ElementTree.SubElement(profile, 'topics', **{kind: 'ALLOW'})
            for name in names:
                ElementTree.SubElement(element, 'topic').text = _relative(name)
        reply = sorted(rules.reply) + [f'{node}/{service}' for service in PARAMETER_SERVICES]
        services = ElementTree.SubElement(profile, 'services', reply='ALLOW')
        for name in reply:
            ElementTree.SubElement(services, 'service').text = _relative(name)
        if rules.request:
            services = ElementTree.SubElement(profile, 'services', request='ALLOW')
            for name in sorted(rules.request):
                ElementTree.SubElement(services, 'service').text = _relative(name)
    ElementTree.indent(policy)
    return ElementTree.ElementTree(policy)


def enclave_args(node: str, environ) -> list[str]:
    """``--ros-args --enclave <root>/<node>`` when security is on (ROS_SECURITY_ENABLE=true) and no
    enclave was chosen: the one setting that gives every node of the set its own enclave."""
    if str(environ.get('ROS_SECURITY_ENABLE', '')).lower() != 'true':
        return []
    if environ.get('ROS_SECURITY_ENCLAVE_OVERRIDE'):
        return []
    return ['--ros-args', '--enclave', f'{environ.get("LEG_SECURITY_ENCLAVE_ROOT", ENCLAVE_ROOT)}/{node}']


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m leg_common.sros2', description=__doc__.split('\n')[0])
    parser.add_argument('-o', '--output', help='policy file to write (default: stdout)')
    parser.add_argument('--enclaves', action='store_true', help='print the enclave paths, one a line')
    args = parser.parse_args(argv)
    if args.enclaves:
        print('\n'.join(f'{ENCLAVE_ROOT}/{node}' for node in enclave_rules()))
        return 0
    document = policy_document()
    if args.output:
        document.write(args.output, encoding='unicode', xml_declaration=True)
    else:
        document.write(sys.stdout, encoding='unicode', xml_declaration=True)
        print()
    return 0


if __name__ == '__main__':
    sys.exit(main())
