"""trial_report on a bag as the robot records it: no /sim ground truth, no /clock, wall-clock stamps, no
trial metadata (e.g. ``ros2 bag record``), a joint left out of /joint_states while its motor was silent."""
import json
import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from leg_drop_trials.bag import TrialBag
from leg_drop_trials.report_cli import main as trial_report

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
EPOCH = 1_797_000_000          # [s] wall-clock stamps, as on the robot
DT = 0.001
TOUCHDOWN = 0.300              # [s] after the start of the recording
PEAK = 700.0                   # [N]
MASS, G = 19.0, 9.81           # config/leg.yaml (the bag carries no parameters)


def stamp(t):
    ns = int(round((EPOCH + t) * 1e9))
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def header(t):
    return T['std_msgs/msg/Header'](stamp=stamp(t), frame_id='')


def vector(x=0.0, y=0.0, z=0.0):
    return T['geometry_msgs/msg/Vector3'](x=x, y=y, z=z)


def load(t):
    """Standing (W), lifted and released at 0.1 s, touchdown at 0.3 s: a 20 ms ramp to PEAK, back to W."""
    if t < 0.1:
        return MASS * G
    if t < TOUCHDOWN:
        return 0.0
    s = t - TOUCHDOWN
    if s < 0.02:
        return PEAK * (s + DT) / 0.02
    if s < 0.04:
        return PEAK - (PEAK - MASS * G) * (s - 0.02) / 0.02
    return MASS * G


def knee(t):
    return 1.0 + (0.0 if t < TOUCHDOWN else 0.4 * min(1.0, (t - TOUCHDOWN) / 0.2))


def write_robot_bag(path):
    bag = TrialBag(path, {})   # no trial.* custom_data: another recorder
    for topic, msgtype in (('/foot_force', 'geometry_msgs/msg/WrenchStamped'),
                           ('/joint_states', 'sensor_msgs/msg/JointState'), ('/imu', 'sensor_msgs/msg/Imu'),
                           ('/buffer_controller/phase', 'std_msgs/msg/String'),
                           ('/leg_velocity_controller/commands', 'std_msgs/msg/Float64MultiArray')):
        bag.add_topic(topic, msgtype)
    covariance = np.zeros(9)
    phases = {0: 'IDLE', 150: 'FALLING', int(TOUCHDOWN / DT) + 1: 'BUFFERING'}
    for i in range(800):
        t = i * DT
        log = int(round((EPOCH + t + 0.0004) * 1e9))      # received 0.4 ms after the stamp
        bag.write('/foot_force', log, STORE.serialize_cdr(T['geometry_msgs/msg/WrenchStamped'](
            header=header(t), wrench=T['geometry_msgs/msg/Wrench'](force=vector(z=load(t)), torque=vector())),
            'geometry_msgs/msg/WrenchStamped'))
        q1, q2 = -0.5 * knee(t), knee(t)
        silent_knee = 500 <= i < 510                      # the knee motor missed replies: hip only
        names = ['hip_joint'] if silent_knee else ['hip_joint', 'knee_joint']
        bag.write('/joint_states', log, STORE.serialize_cdr(T['sensor_msgs/msg/JointState'](
            header=header(t), name=names, position=np.array([q1, q2][:len(names)]),
            velocity=np.zeros(len(names)), effort=np.array([0.0, 0.1 * load(t)][:len(names)])),
            'sensor_msgs/msg/JointState'))
        bag.write('/imu', log, STORE.serialize_cdr(T['sensor_msgs/msg/Imu'](
            header=header(t), orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=covariance, angular_velocity=vector(),
            angular_velocity_covariance=covariance,
            linear_acceleration=vector(z=load(t) / MASS if t < 0.1 or t >= TOUCHDOWN else 0.0),
            linear_acceleration_covariance=covariance), 'sensor_msgs/msg/Imu'))
        rate = 2.0 if TOUCHDOWN + 0.001 <= t < TOUCHDOWN + 0.2 else 0.0
        bag.write('/leg_velocity_controller/commands', log + 100_000, STORE.serialize_cdr(
            T['std_msgs/msg/Float64MultiArray'](layout=T['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                                                data=np.array([-rate / 2.0, rate])),
            'std_msgs/msg/Float64MultiArray'))
        if i in phases:
            bag.write('/buffer_controller/phase', log + 100_000, STORE.serialize_cdr(
                T['std_msgs/msg/String'](data=phases[i]), 'std_msgs/msg/String'))
    bag.close()


def test_trial_report_on_a_robot_bag(tmp_path, capsys):
    bag = tmp_path / 'rosbag2_2026_12_14-10_00_00'
    write_robot_bag(bag)
    out = tmp_path / 'report'
    trial_report([str(bag), '--drop-height', '0.1', '--output', str(out)])
    assert 'peak F [N]' in capsys.readouterr().out          # the table is printed
    trial = json.loads((out / 'summary.json').read_text())['trials'][0]
    assert trial['strategy'] == 'unknown' and trial['drop_height'] == 0.1
    assert 'load cell' in trial['force_source']             # no ground truth on the robot
    assert trial['peak_force'] == pytest.approx(PEAK)
    assert trial['weight'] == pytest.approx(MASS * G)        # the leg from the installed leg.yaml
    # Touchdown from /foot_force after the flight (not the standing start), in the robot's stamps.
    assert trial['touchdown_time'] - EPOCH == pytest.approx(TOUCHDOWN, abs=1e-5)
    assert trial['touchdown_speed'] == pytest.approx(math.sqrt(2 * G * 0.1))
    assert trial['touchdown_speed_source'].startswith('sqrt(2 g h)')
    assert trial['hip_travel_source'] == 'joint angles (Eq. 1)'
    # Eq. 1 with the knee bent 0.4 rad further and the hip at -q2/2 (foot under the hip).
    def height(q2):
        return 0.3 * math.cos(-q2 / 2) + 0.3 * math.cos(q2 / 2)
    assert trial['hip_travel'] == pytest.approx(height(1.0) - height(1.4), abs=1e-3)
    assert trial['knee_stroke'] == pytest.approx(0.4, abs=1e-3)
    assert trial['peak_knee_torque'] == pytest.approx(0.1 * PEAK)
    assert trial['detection_latency_phase'] == pytest.approx(0.0014, abs=1e-3)
    assert trial['lower_bound'] is not None and trial['ratio_to_bound'] > 1.0
    report = (out / 'report.md').read_text()
    for figure in ('contact_force.png', 'knee_torque.png', 'hip_velocity.png', 'knee_velocity.png'):
        assert (out / figure).stat().st_size > 5000 and f']({figure})' in report


def test_trial_report_refuses_an_empty_folder_saying_what_is_missing(tmp_path, capsys):
    crashed = tmp_path / 'killed'
    crashed.mkdir()
    with pytest.raises(SystemExit) as stop:
        trial_report([str(crashed), '--output', str(tmp_path / 'report')])
    assert stop.value.code == 1
    error = capsys.readouterr().err
    # Not "try trial_bag_recover": there is nothing to recover.
    assert 'an empty folder: no metadata.yaml and no .mcap file' in error and 'trial_bag_recover' not in error
    assert not (tmp_path / 'report').exists()
