"""trial_recorder as a real process: every message published reaches the bag, through SIGINT, SIGTERM
and (with trial_bag_recover) SIGKILL; the bag is read back with an independent reader (mcap + mcap_ros2)."""
from __future__ import annotations

import json
import signal
import subprocess
import time

import pytest
import yaml

from leg_common.testing import wait_until

N = 300   # messages per topic


def read_with_mcap(bag_dir):
    """Every message of the bag's MCAP, decoded by mcap_ros2 (not rosbags): [(topic, log, publish, msg)]."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    files = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['relative_file_paths']
    out = []
    with open(bag_dir / files[0], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            out.append((channel.topic, message.log_time, message.publish_time, decoded))
    return out


def make_publishers(context):
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, String

    node = rclpy.create_node('recorder_test_publisher', context=context)
    deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=N + 10,
                      reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publishers = {
        '/clock': (node.create_publisher(Clock, '/clock', deep), Clock),
        '/foot_force': (node.create_publisher(WrenchStamped, '/foot_force', deep), WrenchStamped),
        '/joint_states': (node.create_publisher(JointState, '/joint_states', deep), JointState),
        '/leg_velocity_controller/commands': (
            node.create_publisher(Float64MultiArray, '/leg_velocity_controller/commands', deep),
            Float64MultiArray),
    }
    phase = node.create_publisher(String, '/buffer_controller/phase', latched)
    phase.publish(String(data='IDLE'))   # before the recorder exists: arrives through transient local
    return node, publishers, phase


def publish_trial(publishers):
    """N messages per topic, /clock first each step as the sim bridge does; returns the clock values."""
    from builtin_interfaces.msg import Time

    clock_values = []
    for i in range(N):
        stamp = Time(sec=1 + i // 1000, nanosec=(i % 1000) * 1_000_000)
        clock_values.append(stamp.sec * 10**9 + stamp.nanosec)
        for topic, (publisher, msg_type) in publishers.items():
            message = msg_type()
            if topic == '/clock':
                message.clock = stamp
            elif topic == '/foot_force':
                message.header.stamp = stamp
                message.wrench.force.z = float(i)
            elif topic == '/joint_states':
                message.header.stamp = stamp
                message.name = ['hip_joint', 'knee_joint']
                message.position = [float(i), -float(i)]
            else:
                message.data = [float(i), 0.5]
            publisher.publish(message)
    return clock_values


def wait_subscribed(node, publishers, phase, recorder):
    every = [p for p, _ in publishers.values()] + [phase]
    # The recorder's own raw subscriptions (under use_sim_time its clock also subscribes to /clock,
    # which alone would satisfy a subscription count).
    logged = [f'subscribed {topic} ' for topic in list(publishers) + ['/buffer_controller/phase']]
    assert wait_until(lambda: (all(p.get_subscription_count() > 0 for p in every)
                               and all(line in recorder.output() for line in logged))
                      or recorder.poll() is not None, timeout=30.0), recorder.output()
    assert recorder.poll() is None, recorder.output()


def check_bag(bag_dir, clock_values, sim_time):
    messages = read_with_mcap(bag_dir)
    by_topic = {}
    for topic, log_time, publish_time, decoded in messages:
        by_topic.setdefault(topic, []).append((log_time, publish_time, decoded))
    for topic in ('/clock', '/foot_force', '/joint_states', '/leg_velocity_controller/commands'):
        assert len(by_topic.get(topic, [])) == N, (topic, len(by_topic.get(topic, [])))
    assert [m.data for _, _, m in by_topic['/buffer_controller/phase']] == ['IDLE']
    forces = sorted(m.wrench.force.z for _, _, m in by_topic['/foot_force'])
    assert forces == [float(i) for i in range(N)]
    # publish_time = header stamp for stamped types
    for _, publish_time, m in by_topic['/foot_force']:
        assert publish_time == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
    if sim_time:   # receive time is the sim time at arrival: one of the published clock values
        valid = set(clock_values)
        off = [log for log, _, _ in by_topic['/leg_velocity_controller/commands'] if log not in valid]
        assert not off, (len(off), off[:5], min(valid), max(valid))
    metadata = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count'] for t in metadata['topics_with_message_count']}
    assert counts['/foot_force'] == N
    hashes = {t['topic_metadata']['name']: t['topic_metadata']['type_description_hash']
              for t in metadata['topics_with_message_count']}
    assert hashes['/foot_force'].startswith('RIHS01_')
    assert metadata['custom_data']['trial.strategy'] == 'velocity_planning'
    assert json.loads(metadata['custom_data']['trial.parameters']) == {'rig': {'mass': 19.0}}
    return by_topic


@pytest.mark.parametrize('stop_signal,sim_time', [(signal.SIGINT, False), (signal.SIGTERM, True)])
def test_signal_leaves_a_complete_bag(start_node, ros_context, tmp_path, stop_signal, sim_time):
    meta = tmp_path / 'meta.json'
    meta.write_text(json.dumps({'rig': {'mass': 19.0}}))
    recorder = start_node('trial_recorder', '--ros-args', '-p', f'output_dir:={tmp_path / "trials"}',
                          '-p', 'trial.strategy:=velocity_planning', '-p', 'trial.drop_height:=0.1',
                          '-p', f'trial.metadata_file:={meta}', '-p', f'use_sim_time:={str(sim_time).lower()}')
    node, publishers, phase = make_publishers(ros_context)
    wait_subscribed(node, publishers, phase, recorder)
    clock_values = publish_trial(publishers)
    for publisher, _ in publishers.values():
        assert publisher.wait_for_all_acked()   # every message is in the recorder's DDS queue
    recorder.send(stop_signal)                  # at once: most are not written yet
    assert recorder.wait(timeout=60) == 0, recorder.output()
    bags = list((tmp_path / 'trials').iterdir())
    assert len(bags) == 1 and bags[0].name.endswith('_velocity_planning_100mm'), bags
    check_bag(bags[0], clock_values, sim_time)
    node.destroy_node()


def test_sim_time_recorder_subscribes_to_publishers_that_appear_before_the_first_clock(
        start_node, ros_context, tmp_path):
    """Under use_sim_time no /clock runs until the sim starts: discovery must not wait for sim time."""
    meta = tmp_path / 'meta.json'
    meta.write_text(json.dumps({'rig': {'mass': 19.0}}))
    recorder = start_node('trial_recorder', '--ros-args', '-p', f'output_dir:={tmp_path / "trials"}',
                          '-p', 'trial.strategy:=velocity_planning', '-p', f'trial.metadata_file:={meta}',
                          '-p', 'use_sim_time:=true')
    assert wait_until(lambda: 'recording' in recorder.output() or recorder.poll() is not None, 30.0)
    time.sleep(1.0)                       # its start-up discovery is over: nobody published yet
    node, publishers, phase = make_publishers(ros_context)
    wait_subscribed(node, publishers, phase, recorder)
    clock_values = publish_trial(publishers)
    for publisher, _ in publishers.values():
        assert publisher.wait_for_all_acked()
    recorder.send(signal.SIGINT)
    assert recorder.wait(timeout=60) == 0, recorder.output()
    bag, = (tmp_path / 'trials').iterdir()
    check_bag(bag, clock_values, sim_time=True)
    node.destroy_node()


def test_sim_time_messages_wait_for_a_late_clock_and_are_written_once_it_stops(
        start_node, ros_context, tmp_path):
    """Under use_sim_time a message is stamped with the sim time of its moment: a checkpoint must not
    write it with no /clock known yet (it would get 0), and must write it once the clock has stopped."""
    from builtin_interfaces.msg import Time

    bag_dir = tmp_path / 'late_clock'
    recorder = start_node('trial_recorder', '--ros-args', '-p', f'bag_path:={bag_dir}',
                          '-p', 'use_sim_time:=true', '-p', 'checkpoint_period:=0.1')
    node, publishers, phase = make_publishers(ros_context)
    wait_subscribed(node, publishers, phase, recorder)
    command, command_type = publishers['/leg_velocity_controller/commands']
    clock, clock_type = publishers['/clock']
    progress = bag_dir / 'recording.json'

    def on_disk(topic):
        return json.loads(progress.read_text())['messages_per_topic'].get(topic, 0) if progress.exists() else 0

    command.publish(command_type(data=[1.0, 2.0]))        # before any /clock
    assert command.wait_for_all_acked()
    time.sleep(1.5)                                        # many checkpoints: it must stay pending
    assert on_disk('/leg_velocity_controller/commands') == 0
    clock.publish(clock_type(clock=Time(sec=7, nanosec=0)))
    command.publish(command_type(data=[3.0, 4.0]))        # after the last /clock: the clock then stops
    assert clock.wait_for_all_acked() and command.wait_for_all_acked()
    assert wait_until(lambda: on_disk('/leg_velocity_controller/commands') == 2, timeout=20.0), \
        recorder.output()                                 # written without a later /clock
    recorder.send(signal.SIGINT)
    assert recorder.wait(timeout=60) == 0, recorder.output()
    logs = [(log, list(m.data)) for topic, log, _, m in read_with_mcap(bag_dir)
            if topic == '/leg_velocity_controller/commands']
    assert logs == [(7 * 10**9, [1.0, 2.0]), (7 * 10**9, [3.0, 4.0])], logs
    node.destroy_node()


def test_sigkill_then_recover(start_node, node_env, ros_context, tmp_path):
    meta = tmp_path / 'meta.json'
    meta.write_text(json.dumps({'rig': {'mass': 19.0}}))
    bag_dir = tmp_path / 'killed_trial'
    recorder = start_node('trial_recorder', '--ros-args', '-p', f'bag_path:={bag_dir}',
                          '-p', 'trial.strategy:=velocity_planning', '-p', f'trial.metadata_file:={meta}',
                          '-p', 'checkpoint_period:=0.1')
    node, publishers, phase = make_publishers(ros_context)
    wait_subscribed(node, publishers, phase, recorder)
    clock_values = publish_trial(publishers)
    for publisher, _ in publishers.values():
        assert publisher.wait_for_all_acked()
    progress = bag_dir / 'recording.json'
    # wait for a checkpoint that holds everything, then kill without a chance to close the bag
    def checkpoint_holds_everything():
        if not progress.exists():
            return False
        counts = json.loads(progress.read_text())['messages_per_topic']
        return all(counts.get(topic) == N for topic in publishers)

    assert wait_until(checkpoint_holds_everything, timeout=30.0), recorder.output()
    recorder.send(signal.SIGKILL)
    recorder.wait(timeout=10)
    assert not (bag_dir / 'metadata.yaml').exists()
    result = subprocess.run(['trial_bag_recover', str(bag_dir)], capture_output=True, text=True,
                            timeout=60, env=node_env)
    assert result.returncode == 0, result.stderr
    assert f'/foot_force: {N}' in result.stdout and '0 of them could not be read back' in result.stdout
    check_bag(bag_dir, clock_values, sim_time=False)
    node.destroy_node()


def test_refuses_to_overwrite(start_node, tmp_path):
    existing = tmp_path / 'trial'
    existing.mkdir()
    recorder = start_node('trial_recorder', '--ros-args', '-p', f'bag_path:={existing}')
    assert recorder.wait(timeout=30) == 2
    assert "parameter 'bag_path'" in recorder.output() and 'refusing to overwrite' in recorder.output()
    assert list(existing.iterdir()) == []
