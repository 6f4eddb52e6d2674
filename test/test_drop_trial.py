"""drop_trial end to end through every process (sim bridge, force sensor driver, buffer controller,
trial recorder): complete bags readable by an independent reader (mcap + mcap_ros2), velocity planning
below no buffer, report and figures written, and the in-process fast path within 2 % of the node set."""
from __future__ import annotations

import datetime as dt
import json
import subprocess

import numpy as np
import pytest
import yaml

STRATEGIES = ('none', 'velocity_planning')
STARTED = dt.datetime.now(dt.timezone.utc)


def is_commit_of_this_repo(revision: str) -> bool:
    """``git describe --always --dirty`` output (others may commit meanwhile: any commit of the repo)."""
    if subprocess.run(['git', 'rev-parse', '--git-dir'], capture_output=True).returncode != 0:
        return revision == 'unknown'           # run outside a git checkout
    commit = revision.removesuffix('-dirty')
    return subprocess.run(['git', 'cat-file', '-e', f'{commit}^{{commit}}'], capture_output=True).returncode == 0


@pytest.fixture(scope='module')
def node_run(tmp_path_factory):
    from leg_common.processes import clean_shared_memory, ros_env
    from leg_common.testing import next_domain_id

    folder = tmp_path_factory.mktemp('drop_trial')
    domain = next_domain_id()
    next_domain_id()   # the second parallel trial uses domain + 1
    env = ros_env(domain, folder / 'ros_log')
    # A controller value that leaves the physics alone but shows in the bag: start (and reset) in ARMED.
    params = folder / 'my_rig.yaml'
    params.write_text('buffer_controller:\n  ros__parameters:\n    start_phase: ARMED\n')
    result = subprocess.run(
        ['drop_trial', '--strategies', ','.join(STRATEGIES), '--jobs', '2', '--domain-base', str(domain),
         '--output', str(folder), '--params-file', str(params)], env=env, capture_output=True, text=True,
        timeout=300)
    clean_shared_memory()
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    runs = list(folder.glob('*_drop_trial'))
    assert len(runs) == 1
    return runs[0], result.stdout


def read_independently(bag_dir):
    """(metadata, {topic: [(log_time, publish_time, decoded)]}) with mcap + mcap_ros2, not rosbags."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    metadata = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    by_topic = {}
    with open(bag_dir / metadata['relative_file_paths'][0], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append((message.log_time, message.publish_time, decoded))
    return metadata, by_topic


def test_bags_complete_and_readable(node_run):
    run_dir, output = node_run
    bags = sorted(p for p in run_dir.iterdir() if (p / 'metadata.yaml').exists())
    assert [b.name.split('_', 1)[1] for b in bags] == sorted(f'{s}_100mm' for s in STRATEGIES)
    for bag in bags:
        metadata, by_topic = read_independently(bag)
        counts = {t['topic_metadata']['name']: t['message_count'] for t in metadata['topics_with_message_count']}
        for topic, count in counts.items():
            assert len(by_topic.get(topic, [])) == count, (bag.name, topic)
        assert metadata['message_count'] == sum(counts.values())
        custom = metadata['custom_data']
        strategy = bag.name.split('_', 1)[1].rsplit('_', 1)[0]
        assert custom['trial.strategy'] == strategy
        parameters = json.loads(custom['trial.parameters'])
        assert parameters['buffer_controller']['strategy'] == strategy
        assert parameters['leg']['leg.hip_mass'] == 8.0
        assert parameters['buffer_controller']['start_phase'] == 'ARMED'      # from the --params-file
        assert float(custom['trial.drop_height_m']) == 0.1
        assert is_commit_of_this_repo(custom['trial.git_revision']), custom['trial.git_revision']
        recorded = dt.datetime.fromisoformat(custom['trial.date_utc'])
        assert recorded.utcoffset() == dt.timedelta(0) and abs(recorded - STARTED) < dt.timedelta(minutes=10)
        # The latched metadata topic is in the bag too, with the same content as custom_data.
        (_, _, latched), = by_topic['/trial_recorder/metadata']
        assert json.loads(latched.data) == custom
        # Nothing lost during the trial: every sim step from the drop to the end is in the bag.
        for topic in ('/sim/foot_contact_wrench', '/joint_states', '/foot_force', '/imu', '/sim/hip_odometry'):
            stamps = np.array(sorted(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                                     for _, _, m in by_topic[topic]))
            assert len(stamps) > 1000, (bag.name, topic)
            steps = np.round(np.diff(stamps) / 0.001).astype(int)
            assert np.all(steps[-1000:] == 1), (bag.name, topic, np.unique(steps[-1000:]))
        phases = [m.data for _, _, m in by_topic['/buffer_controller/phase']]
        assert 'BUFFERING' in phases, phases
        # The params file reached the buffer_controller process: it started (and was reset) ARMED.
        assert phases[0] == 'ARMED' and 'IDLE' not in phases, phases
    assert 'nodes connected' in output and 'released at' in output   # progress was shown


def test_report_and_velocity_planning_below_no_buffer(node_run):
    run_dir, output = node_run
    summary = json.loads((run_dir / 'summary.json').read_text())
    peaks = {t['strategy']: t['peak_force'] for t in summary['trials']}
    assert set(peaks) == set(STRATEGIES)
    assert peaks['velocity_planning'] < peaks['none']
    velocity = next(t for t in summary['trials'] if t['strategy'] == 'velocity_planning')
    for key in ('peak_force_W', 'peak_force_vs_none', 'peak_hip_acceleration_g', 'peak_knee_torque',
                'hip_travel', 'knee_stroke', 'detection_latency_phase', 'lower_bound',
                'ratio_to_bound', 'com_travel', 'lower_bound_com'):
        assert velocity[key] is not None, key
    # The cubic stops with S'(T) = 3 m/s^2 and then holds: the leg rings on the pad for longer than the
    # 1 s recording, and the summary says so rather than inventing a settle time.
    assert velocity['settle_time'] is not None or any(
        'not settled' in note for note in velocity['notes']), velocity['notes']
    assert velocity['ratio_to_bound'] >= 1.0           # no strategy beats physics
    report = (run_dir / 'report.md').read_text()
    for figure in ('contact_force.png', 'knee_torque.png', 'hip_velocity.png', 'knee_velocity.png'):
        assert (run_dir / figure).stat().st_size > 10_000, figure
        assert f']({figure})' in report
    assert '0.671' in report and 'velocity_planning' in output   # paper's numbers, table printed


def test_inprocess_matches_node_set_within_two_percent(node_run):
    from leg_drop_trials.inprocess import run_trial

    run_dir, _ = node_run
    summary = json.loads((run_dir / 'summary.json').read_text())
    for trial in summary['trials']:
        fast = run_trial(trial['strategy'], trial['drop_height'])
        from leg_drop_trials.analysis import analyse
        peak = analyse(fast).peak_force
        assert abs(peak - trial['peak_force']) <= 0.02 * trial['peak_force'], (
            trial['strategy'], peak, trial['peak_force'])


def test_trial_report_on_the_bags(node_run, tmp_path):
    run_dir, _ = node_run
    bags = sorted(str(p) for p in run_dir.iterdir() if (p / 'metadata.yaml').exists())
    out = tmp_path / 'report'
    result = subprocess.run(['trial_report', *bags, '--output', str(out)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    again = json.loads((out / 'summary.json').read_text())
    original = json.loads((run_dir / 'summary.json').read_text())
    assert [t['peak_force'] for t in again['trials']] == [t['peak_force'] for t in original['trials']]
    assert (out / 'contact_force.png').exists()


def test_bad_params_file_stops_before_anything_starts(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    contact:\n      stiffness: -5.0\n')
    result = subprocess.run(['drop_trial', '--params-file', str(bad), '--output', str(tmp_path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "'contact.stiffness'" in result.stderr
    assert not list(tmp_path.glob('*_drop_trial'))


def test_sweep_in_process_peak_force_against_height_with_a_params_file(tmp_path):
    """--heights with several values: the in-process path, one figure of peak force against height, and
    the --params-file reaches the rig (the leg's weight in every trial)."""
    heavy = tmp_path / 'heavy_hip.yaml'
    heavy.write_text('/**:\n  ros__parameters:\n    leg:\n      hip_mass: 10.0\n')
    result = subprocess.run(['drop_trial', '--heights', '50,100', '--strategies', 'none,velocity_planning',
                             '--duration', '0.5', '--params-file', str(heavy), '--output', str(tmp_path)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    run_dir, = tmp_path.glob('*_drop_trial')
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['run']['mode'] == 'inprocess' and summary['run']['params_files'] == [str(heavy)]
    trials = {(t['strategy'], round(t['drop_height'] * 1000)): t for t in summary['trials']}
    assert set(trials) == {(s, h) for s in ('none', 'velocity_planning') for h in (50, 100)}
    for trial in trials.values():
        assert trial['weight'] == pytest.approx((10.0 + 8.0 + 3.0) * 9.81)   # hip 10 kg, not leg.yaml's 8
        assert trial['source'] == 'in-process'
    assert trials[('none', 100)]['peak_force'] > trials[('none', 50)]['peak_force']
    assert (run_dir / 'peak_force_vs_height.png').stat().st_size > 10_000
    report = (run_dir / 'report.md').read_text()
    assert '](peak_force_vs_height.png)' in report
    for height in (50, 100):                      # the per-trial figures, one set per height
        assert f'](contact_force_{height}mm.png)' in report
        assert (run_dir / f'contact_force_{height}mm.png').exists()
    assert not [p for p in run_dir.iterdir() if (p / 'metadata.yaml').exists()]   # no bags in-process


def test_refuses_to_overwrite_a_run_folder(tmp_path):
    """A run started in the same second as another one with the same --output does not write into it."""
    now = dt.datetime.now(dt.timezone.utc)
    taken = [tmp_path / f"{(now + dt.timedelta(seconds=s)).strftime('%Y%m%dT%H%M%SZ')}_drop_trial"
             for s in range(-2, 60)]
    for folder in taken:
        folder.mkdir()
    result = subprocess.run(['drop_trial', '--mode', 'inprocess', '--strategies', 'none', '--duration', '0.2',
                             '--output', str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and 'refusing to overwrite a run' in result.stderr, result.stderr
    assert sorted(tmp_path.iterdir()) == sorted(taken) and not any(any(f.iterdir()) for f in taken)
