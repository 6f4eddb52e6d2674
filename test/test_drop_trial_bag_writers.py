"""Who writes the bag: the sim bridge writing its own streams in-process (drop_trial's default) gives the
bag a recorder taking everything from DDS gives (``--recorder-only``), message for message, in lockstep.

In lockstep the recorder maps every message to the /clock last published before it was sent, which is the
step that produced it, so both bags must hold the same bridge messages with the same log times and bytes,
the same recorder topics, and the same figures. Read back with the independent mcap reader.

Run with the separate nodes (``--loop nodes``), where every loop message compared here is sent before
the command that lets the bridge step. leg_buffer_stack (the default loop) sends /foot_force after the
command, as both loops send ~/plan and ~/phase: its log time is then the step during which it was sent,
one step after its sample's whenever the bridge stepped first (its header stamp still names the sample),
and which of the two it is varies with the timing — seen as a one-step difference between two such bags.
The composed loop (``--loop composed``, lockstep's default: the bridge in leg_buffer_stack's process)
writes the loop's answers into the bridge's part bag itself; there the bridge cannot step before the
answer is out, so each lies at its sample's step: the same bag again, /foot_force and ~/plan included."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import yaml

BRIDGE_STREAMS = ('/clock', '/joint_states', '/imu', '/foot_load_cell/voltage', '/sim/foot_contact_wrench',
                  '/sim/hip_odometry')


def run_trial(tmp_path, name: str, *extra: str, loop: str = 'nodes'):
    from leg_common.processes import clean_shared_memory, ros_env
    from leg_common.testing import next_domain_id

    folder = tmp_path / name
    domain = next_domain_id()
    result = subprocess.run(
        ['drop_trial', '--strategies', 'velocity_planning', '--loop', loop, '--jobs', '1', '--duration', '0.5',
         '--domain-base', str(domain), '--output', str(folder), *extra],
        env=ros_env(domain, folder / 'ros_log'), capture_output=True, text=True, timeout=300)
    clean_shared_memory()
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    (run,) = folder.glob('*_drop_trial')
    (bag,) = [p for p in run.iterdir() if (p / 'metadata.yaml').is_file()]
    return run, bag


def read_messages(bag):
    """(metadata, {topic: [(log_time, publish_time, decoded)]}, log times in file order): mcap + mcap_ros2."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert len(info['relative_file_paths']) == 1, 'one MCAP per trial'
    by_topic: dict[str, list] = {}
    order = []
    with open(bag / info['relative_file_paths'][0], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            by_topic.setdefault(channel.topic, []).append((message.log_time, message.publish_time, decoded))
            order.append(message.log_time)
    return info, by_topic, order


def release_time(by_topic) -> int:
    """The release: the step at which the hip is lifted to the drop height (a jump of centimetres)."""
    odometry = by_topic['/sim/hip_odometry']
    for (_, _, before), (t, _, after) in zip(odometry, odometry[1:]):
        if after.pose.pose.position.z - before.pose.pose.position.z > 0.01:
            return t
    raise AssertionError('no release in the bag')


def after_release(by_topic, topic, values, steps=450):
    """[(log time - release [ns], publish time - release, values(message))] for the steps after the release."""
    release = release_time(by_topic)
    return [(t - release, p - release, values(m)) for t, p, m in by_topic[topic] if t >= release][:steps]


STREAM_VALUES = {
    '/clock': lambda m: (),
    '/joint_states': lambda m: (tuple(m.position), tuple(m.velocity), tuple(m.effort)),
    '/imu': lambda m: (m.linear_acceleration.z, m.angular_velocity.y),
    '/foot_load_cell/voltage': lambda m: m.vector.z,
    '/sim/foot_contact_wrench': lambda m: (m.wrench.force.x, m.wrench.force.z),
    '/sim/hip_odometry': lambda m: (m.pose.pose.position.z, m.twist.twist.linear.z),
}


def same_steps(mine, theirs) -> bool:
    """Identical times; values equal to 1e-9 (two runs stood for different times before the release,
    which leaves round-off differences of ~1e-15 in the solver's warm start)."""
    if [(t, p) for t, p, _ in mine] != [(t, p) for t, p, _ in theirs]:
        return False
    flat = [np.hstack([np.ravel(np.asarray(v, float)) for v in ((v,) if np.isscalar(v) else v)] or [0.0])
            for _, _, v in mine]
    other = [np.hstack([np.ravel(np.asarray(v, float)) for v in ((v,) if np.isscalar(v) else v)] or [0.0])
             for _, _, v in theirs]
    return all(np.allclose(a, b, rtol=1e-9, atol=1e-9) for a, b in zip(flat, other))


def test_bridge_written_bag_equals_recorder_written_bag(tmp_path):
    split_run, split_bag = run_trial(tmp_path, 'split')
    dds_run, dds_bag = run_trial(tmp_path, 'dds', '--recorder-only')
    split_info, split, split_order = read_messages(split_bag)
    dds_info, dds, _ = read_messages(dds_bag)

    assert split_order == sorted(split_order), 'the merged MCAP is in log-time order'
    assert sorted(split) == sorted(dds), 'the same topics'
    # The two runs released at different sim times (start-up is wall-clock paced); from the release on,
    # lockstep physics is deterministic: the same steps, times relative to the release, and values.
    for topic, values in STREAM_VALUES.items():
        mine, theirs = after_release(split, topic, values), after_release(dds, topic, values)
        assert len(mine) == 450, topic
        assert same_steps(mine, theirs), f'{topic}: the bridge wrote other messages or times than DDS carried'
    for topic in ('/foot_force', '/leg_velocity_controller/commands'):
        # The loop's answers, logged by the recorder at the step they answer.
        mine = after_release(split, topic, lambda m: tuple(getattr(m, 'data', ())) or m.wrench.force.z)
        theirs = after_release(dds, topic, lambda m: tuple(getattr(m, 'data', ())) or m.wrench.force.z)
        assert same_steps(mine, theirs), topic
    assert split_info['custom_data']['trial.strategy'] == 'velocity_planning'
    assert not list((split_run / 'logs').rglob('bridge_streams')), 'the part bag was merged and removed'

    def peak(run):
        return json.loads((run / 'summary.json').read_text())['trials'][0]['peak_force']
    assert peak(split_run) == pytest.approx(peak(dds_run), rel=1e-9)


def test_the_composed_loop_writes_its_answers_at_the_steps_a_recorder_gives_them(tmp_path):
    """With the bridge and the recorder in leg_buffer_stack's process the loop's outputs go into the
    bridge's part bag, at the sim time of the step they answer; the recorder takes none of them (its 1 kHz
    cost) and reads the composed nodes' parameters directly. The bag must be the bag the separate nodes and
    a recorder taking everything from DDS give, message for message."""
    composed_run, composed_bag = run_trial(tmp_path, 'composed', loop='composed')
    dds_run, dds_bag = run_trial(tmp_path, 'dds', '--recorder-only')
    _, composed, order = read_messages(composed_bag)
    _, dds, _ = read_messages(dds_bag)
    assert order == sorted(order), 'the merged MCAP is in log-time order'
    assert sorted(composed) == sorted(dds), 'the same topics'
    answers = {'/foot_force': lambda m: m.wrench.force.z, '/leg_velocity_controller/commands': lambda m: tuple(m.data)}
    for topic, values in {**STREAM_VALUES, **answers}.items():
        mine, theirs = after_release(composed, topic, values), after_release(dds, topic, values)
        assert len(mine) == 450, topic
        assert same_steps(mine, theirs), f'{topic}: the composed bag differs from the recorded one'
    for topic in ('/foot_force', '/buffer_controller/plan'):
        # Stamped with their sample's step, and logged at it: no step later, however the loop ran.
        stamps = [(t, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) for t, _, m in composed[topic]]
        assert stamps and all(t == stamp for t, stamp in stamps), topic
    info, _, _ = read_messages(composed_bag)
    captured = json.loads(info['custom_data']['trial.node_parameters'])
    for node in ('/leg_sim_bridge', '/buffer_controller', '/force_sensor_driver', '/leg_buffer_stack'):
        assert captured.get(node), (node, sorted(captured))      # read in-process, no service round trip
    assert captured['/buffer_controller']['strategy'] == 'velocity_planning'
    phases = [m.data for _, _, m in composed['/buffer_controller/phase']]
    assert phases[0] == 'IDLE' and 'BUFFERING' in phases, phases
    recorder_log, = composed_run.glob('logs/*/leg_buffer_stack.log')      # the recorder composed too
    subscribed = [line for line in recorder_log.read_text().splitlines() if '[trial_recorder]: subscribed /' in line]
    assert subscribed and not [line for line in subscribed if any(f'subscribed {t} ' in line for t in (
        *answers, '/buffer_controller/plan', '/buffer_controller/phase'))], subscribed

    def peak(run):
        return json.loads((run / 'summary.json').read_text())['trials'][0]['peak_force']
    assert peak(composed_run) == pytest.approx(peak(dds_run), rel=1e-9)
