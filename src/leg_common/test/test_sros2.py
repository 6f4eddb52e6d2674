"""The SROS2 policy covers exactly the contract (docs/interfaces.md) and gives each node only its part."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path


from leg_common.sros2 import (ENCLAVE_ROOT, PARAMETER_SERVICES, PLUMBING_TOPICS_PUBLISH,
                              PLUMBING_TOPICS_SUBSCRIBE, enclave_args, main)

DOCS = Path(__file__).resolve().parents[3] / 'docs' / 'interfaces.md'
PLUMBING = set(PLUMBING_TOPICS_PUBLISH) | set(PLUMBING_TOPICS_SUBSCRIBE)
COMMAND_TOPICS = {'/leg_velocity_controller/commands', '/leg_effort_controller/commands'}


def _section(title: str) -> str:
    text = DOCS.read_text(encoding='utf-8')
    return text.split(f'## {title}')[1].split('\n## ')[0]


def documented_topics() -> set[str]:
    return set(re.findall(r'^\| `(/[^`]+)` \|', _section('Topics'), re.MULTILINE))


def documented_services() -> set[str]:
    names = set()
    for cell in re.findall(r'^\| ((?:`/[^`]+`(?:, )?)+) \|', _section('Services'), re.MULTILINE):
        names |= set(re.findall(r'`(/[^`]+)`', cell))
    return names


def _policy(tmp_path) -> dict[str, dict[str, set[str]]]:
    path = tmp_path / 'policy.xml'
    assert main(['-o', str(path)]) == 0
    enclaves = {}
    for enclave in ElementTree.parse(path).getroot().iter('enclave'):
        (profile,) = enclave.iter('profile')
        assert profile.get('ns') == '/' and enclave.get('path') == f'{ENCLAVE_ROOT}/{profile.get("node")}'
        rules = {'publish': set(), 'subscribe': set(), 'reply': set(), 'request': set()}
        for group in profile:
            (kind,) = [k for k in rules if group.get(k) == 'ALLOW']
            rules[kind] |= {'/' + item.text for item in group}
        enclaves[profile.get('node')] = rules
    return enclaves


def test_topics_are_exactly_the_contract(tmp_path):
    enclaves = _policy(tmp_path)
    contract = documented_topics()
    assert len(contract) >= 13
    allowed = set().union(*(r['publish'] | r['subscribe'] for r in enclaves.values())) - PLUMBING
    assert allowed == contract
    published = set().union(*(r['publish'] for r in enclaves.values())) - PLUMBING
    assert published == contract, 'every contract topic has a writer, and no other topic has one'


def test_only_the_controller_may_command_the_joints(tmp_path):
    enclaves = _policy(tmp_path)
    writers = {node for node, rules in enclaves.items() if rules['publish'] & COMMAND_TOPICS}
    assert writers == {'buffer_controller'}
    readers = {node for node, rules in enclaves.items() if COMMAND_TOPICS <= rules['subscribe']}
    assert {'leg_sim_bridge', 'can_motor_driver'} <= readers
    assert not enclaves['leg_foxglove']['publish'] - PLUMBING - {'/diagnostics'}, 'the viewer only reads'
    assert 'force_sensor_driver' not in {n for n, r in enclaves.items() if '/joint_states' in r['publish']}


def test_services_are_exactly_the_contract(tmp_path):
    enclaves = _policy(tmp_path)
    served = set()
    for node, rules in enclaves.items():
        own = {f'/{node}/{service}' for service in PARAMETER_SERVICES}
        assert own <= rules['reply']
        served |= rules['reply'] - own
        assert all(name.startswith(f'/{node}/') for name in rules['reply']), node
    assert served == documented_services()
    assert enclaves['drop_trial']['request'] <= served


def test_every_node_gets_its_enclave_only_when_security_is_on():
    assert enclave_args('buffer_controller', {}) == []
    assert enclave_args('buffer_controller', {'ROS_SECURITY_ENABLE': 'false'}) == []
    on = {'ROS_SECURITY_ENABLE': 'true'}
    assert enclave_args('buffer_controller', on) == ['--ros-args', '--enclave', '/leg_buffer/buffer_controller']
    assert enclave_args('x', {**on, 'ROS_SECURITY_ENCLAVE_OVERRIDE': '/mine'}) == []
    assert enclave_args('x', {**on, 'LEG_SECURITY_ENCLAVE_ROOT': '/robot2'})[-1] == '/robot2/x'


