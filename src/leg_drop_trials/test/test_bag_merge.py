"""Joining a trial's part bags (the bridge's in-process streams + the recorder's) into one bag, read back
with the independent ``mcap`` reader."""
import json

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from leg_drop_trials.bag import TrialBag
from leg_drop_trials.bag_merge import MergeError, merge_part_bags

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
WRENCH = 'geometry_msgs/msg/WrenchStamped'
COMMANDS = 'std_msgs/msg/Float64MultiArray'
STEP = 1_000_000          # [ns] 1 kHz


def wrench(t_ns: int, z: float) -> bytes:
    return bytes(STORE.serialize_cdr(T[WRENCH](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
            sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id='world'),
        wrench=T['geometry_msgs/msg/Wrench'](force=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=z),
                                             torque=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0))),
        WRENCH))


def command(value: float) -> bytes:
    return bytes(STORE.serialize_cdr(T[COMMANDS](layout=T['std_msgs/msg/MultiArrayLayout'](
        dim=[], data_offset=0), data=np.array([value, -value])), COMMANDS))


def make_trial(tmp_path, steps=50):
    """A recorder bag (commands answering each step, logged at the step's time) and a bridge part bag."""
    trial, part = tmp_path / 'trial', tmp_path / 'logs' / 'bridge_streams'
    part.parent.mkdir()
    with TrialBag(trial, {'trial.strategy': 'none'}) as recorder:
        recorder.add_topic('/leg_velocity_controller/commands', COMMANDS)
        for k in range(steps):
            recorder.write('/leg_velocity_controller/commands', k * STEP, command(float(k)))
    with TrialBag(part, {'recorder.writer': 'leg_sim_bridge'}) as bridge:
        bridge.add_topic('/sim/foot_contact_wrench', WRENCH)
        for k in range(steps):
            bridge.write('/sim/foot_contact_wrench', k * STEP, wrench(k * STEP, 10.0 * k), k * STEP)
    return trial, part


def read_mcap(bag):
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert len(info['relative_file_paths']) == 1
    with open(bag / info['relative_file_paths'][0], 'rb') as stream:
        reader = make_reader(stream)
        return info, [(c.topic, m.log_time, m.publish_time, m.data)
                      for _, c, m in reader.iter_messages(log_time_order=False)]


def test_parts_become_one_bag_in_log_time_order(tmp_path):
    trial, part = make_trial(tmp_path)
    counts = merge_part_bags(trial, [part])
    assert counts == {'/leg_velocity_controller/commands': 50, '/sim/foot_contact_wrench': 50}
    assert not part.exists(), 'the part bag is gone once merged'
    assert not (tmp_path / '.merging').exists()
    info, messages = read_mcap(trial)
    # File order = log-time order, and within a step the sample before the command that answers it.
    assert [m[1] for m in messages] == sorted(m[1] for m in messages)
    assert [m[0] for m in messages[:4]] == ['/sim/foot_contact_wrench', '/leg_velocity_controller/commands'] * 2
    wrenches = [m for m in messages if m[0] == '/sim/foot_contact_wrench']
    assert [m[2] for m in wrenches] == [k * STEP for k in range(50)], 'publish time = the step stamp'
    assert wrenches[7][3] == wrench(7 * STEP, 70.0), 'payload bytes unchanged'
    assert info['message_count'] == 100
    assert info['custom_data'] == {'trial.strategy': 'none'}, "the recorder's trial metadata"
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/sim/foot_contact_wrench']['message_count'] == 50
    assert topics['/sim/foot_contact_wrench']['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    progress = json.loads((trial / 'recording.json').read_text())
    assert progress['complete'] is True and progress['messages_on_disk'] == 100


def test_refuses_an_incomplete_part_and_keeps_both(tmp_path):
    trial, part = make_trial(tmp_path)
    (part / 'metadata.yaml').unlink()       # the bridge was killed before it closed its part
    with pytest.raises(MergeError, match='not a complete bag'):
        merge_part_bags(trial, [part])
    assert (trial / 'metadata.yaml').is_file() and part.exists()
    _, messages = read_mcap(trial)
    assert len(messages) == 50


def test_refuses_a_topic_with_two_writers(tmp_path):
    trial, part = make_trial(tmp_path)
    other = tmp_path / 'other'
    with TrialBag(other) as bag:
        bag.add_topic('/leg_velocity_controller/commands', COMMANDS)
        bag.write('/leg_velocity_controller/commands', 0, command(1.0))
    with pytest.raises(MergeError, match='one writer'):
        merge_part_bags(trial, [other])
    _, messages = read_mcap(trial)
    assert len(messages) == 50, 'the trial bag is untouched'


def test_the_messages_handed_on_are_the_merged_bag_as_its_reader_reads_it(tmp_path):
    """drop_trial analyses a trial from the messages the merge wrote instead of reading the bag back: they
    must be what bag_reader reads from the merged bag, message for message and in its order, and give the
    same trial data."""
    from leg_drop_trials.bag_reader import bag_messages, read_trial_bag

    trial, part = make_trial(tmp_path)
    written: list = []
    merge_part_bags(trial, [part], written_messages=written)
    from_disk = [(topic, msgtype, log_time, bytes(raw)) for topic, msgtype, log_time, raw in bag_messages(trial)[0]]
    assert [(topic, msgtype, log_time, bytes(raw)) for topic, msgtype, log_time, raw in written] == from_disk
    assert len(written) == 100
    handed, read = read_trial_bag(trial, messages=written), read_trial_bag(trial)
    assert np.array_equal(handed.contact_force.t, read.contact_force.t)
    assert np.array_equal(handed.contact_force.v, read.contact_force.v)
    assert np.array_equal(handed.commands.v, read.commands.v)
