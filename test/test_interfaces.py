"""The interface table (leg_common.interfaces) is the one source of the topic names and types."""
from pathlib import Path

from leg_common import interfaces
from leg_common.interfaces import BY_NAME, TOPICS

DOCS = Path(__file__).resolve().parents[1] / 'docs' / 'interfaces.md'


def test_docs_interfaces_topic_table_is_the_generated_one():
    text = DOCS.read_text(encoding='utf-8')
    begin, end = '<!-- interface table: begin -->\n', '<!-- interface table: end -->'
    assert begin in text and end in text
    documented = text[text.index(begin) + len(begin):text.index(end)]
    assert documented == interfaces.markdown_table(), (
        'docs/interfaces.md differs from leg_common/interfaces.py: paste `python -m leg_common.interfaces`')


def test_node_names_resolve_to_the_contract_names_in_the_root_namespace():
    from rclpy.validate_full_topic_name import validate_full_topic_name

    for topic in TOPICS:
        validate_full_topic_name(topic.name)
        for node in topic.publishers + topic.subscribers:
            name = topic.node_name(node)
            resolved = name.replace('~', f'/{node}', 1) if name.startswith('~') else (
                name if name.startswith('/') else '/' + name)
            assert resolved == topic.name, (node, name)
    assert BY_NAME['/buffer_controller/phase'].node_name('buffer_controller') == '~/phase'
    assert BY_NAME['/foot_force'].node_name('buffer_controller') == 'foot_force'
    assert BY_NAME['/clock'].node_name('leg_sim_bridge') == '/clock'


def test_types_exist_and_the_recorder_and_diagnostics_use_the_table():
    from leg_common.diagnostics import DIAGNOSTICS_TOPIC
    from leg_drop_trials.topics import DEFAULT_TOPICS, METADATA_TOPIC, parse_topic_entries

    for topic in TOPICS:
        assert topic.message_type.__name__ == topic.type.rsplit('/', 1)[1]
    assert DIAGNOSTICS_TOPIC == interfaces.DIAGNOSTICS.name
    assert METADATA_TOPIC == interfaces.TRIAL_METADATA.name and METADATA_TOPIC not in DEFAULT_TOPICS
    assert parse_topic_entries(['*']) == {t.name: t.type for t in TOPICS if t.recorded}
    extra = parse_topic_entries(['*', '/extra pkg/Thing'])
    assert extra['/extra'] == 'pkg/msg/Thing' and len(extra) == len(DEFAULT_TOPICS) + 1
