"""leg_view_bag: a trial bag + /tf, /tf_static and /robot_description in one MCAP, read back by mcap_ros2."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

from leg_drop_trials.bag import TrialBag
from leg_view.bag_view import main, write_view
from leg_view.ros2_types import typestore

T = typestore().types
STEPS = 40


def _time(ns):
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def _joints(ns, rail, q1, q2):
    return T['sensor_msgs/msg/JointState'](
        header=T['std_msgs/msg/Header'](stamp=_time(ns), frame_id=''),
        name=['rail_joint', 'hip_joint', 'knee_joint'], position=np.array([rail, q1, q2]),
        velocity=np.zeros(3), effort=np.zeros(3))


def write_trial(path, thigh_length=None):
    parameters = {'leg': {'leg.thigh_length': thigh_length}} if thigh_length else {}
    bag = TrialBag(path, {'trial.strategy': 'none', 'trial.drop_height_m': '0.1',
                          'trial.parameters': json.dumps(parameters)})
    bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    bag.add_topic('/buffer_controller/phase', 'std_msgs/msg/String')
    for k in range(STEPS):
        ns = 5 * 10**9 + k * 1_000_000
        data = bag.serialize(_joints(ns, 0.7 - 0.001 * k, -0.5, 1.0 + 0.01 * k), 'sensor_msgs/msg/JointState')
        bag.write('/joint_states', ns + 100, data)
    bag.write('/buffer_controller/phase', 5 * 10**9,
              bag.serialize(T['std_msgs/msg/String'](data='FALLING'), 'std_msgs/msg/String'))
    bag.close()


def _read(path):
    messages = {}
    for message in read_ros2_messages(str(path)):
        messages.setdefault(message.channel.topic, []).append(message)
    return messages


def test_view_has_the_bag_and_the_moving_model(tmp_path):
    write_trial(tmp_path / 'trial')
    counts = write_view(tmp_path / 'trial', tmp_path / 'view.mcap', tf_period=0.0)
    messages = _read(tmp_path / 'view.mcap')
    assert len(messages['/joint_states']) == STEPS and len(messages['/buffer_controller/phase']) == 1
    assert counts['/tf'] == len(messages['/tf']) == STEPS
    for k, (joints, tf) in enumerate(zip(messages['/joint_states'], messages['/tf'])):
        assert joints.log_time_ns == tf.log_time_ns == 5 * 10**9 + k * 1_000_000 + 100
        transforms = {t.child_frame_id: t for t in tf.ros_msg.transforms}
        assert transforms['hip'].transform.translation.z == pytest.approx(0.7 - 0.001 * k)
        assert transforms['shank'].transform.rotation.y == pytest.approx(math.sin((1.0 + 0.01 * k) / 2))
        assert transforms['shank'].header.stamp.nanosec == k * 1_000_000
    assert {t.child_frame_id for t in messages['/tf_static'][0].ros_msg.transforms} == {
        'rail', 'foot', 'foot_load_cell'}
    assert '<link name="foot_load_cell"/>' in messages['/robot_description'][0].ros_msg.data


def test_the_trials_recorded_leg_is_used_and_tf_is_throttled(tmp_path):
    write_trial(tmp_path / 'trial', thigh_length=0.25)
    write_view(tmp_path / 'trial', tmp_path / 'view.mcap', tf_period=0.005)
    messages = _read(tmp_path / 'view.mcap')
    assert len(messages['/tf']) == STEPS // 5
    shank = next(t for t in messages['/tf'][0].ros_msg.transforms if t.child_frame_id == 'shank')
    assert shank.transform.translation.z == pytest.approx(-0.25)
    assert '<origin xyz="0 0 -0.25"' in messages['/robot_description'][0].ros_msg.data


def test_not_a_bag_is_refused(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    assert 'not a rosbag2 folder' in capsys.readouterr().err
