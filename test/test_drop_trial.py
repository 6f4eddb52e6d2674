"""drop_trial end to end through every process (sim bridge, force sensor driver, buffer controller,
trial recorder): complete bags readable by an independent reader (mcap + mcap_ros2), velocity planning
below no buffer, report and figures written, and the in-process fast path within 2 % of the node set."""
from __future__ import annotations

import datetime as dt
import json
import os
import signal
import subprocess

import numpy as np
import pytest
import yaml

STRATEGIES = ('none', 'velocity_planning')
# The default rig's peak contact force through the node processes [N] (README, the default run's
# baseline) and how far one run may be from it; the paper's force ratio target (bench, Fig. 17).
DEFAULT_RIG_PEAKS = {'none': 1472.0, 'velocity_planning': 504.0}
PEAK_TOLERANCE = 0.02
PAPER_FORCE_RATIO = 0.671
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
        ['drop_trial', '--strategies', ','.join(STRATEGIES), '--loop', 'nodes', '--jobs', '2',
         '--domain-base', str(domain), '--output', str(folder), '--params-file', str(params)],
        env=env, capture_output=True, text=True,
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


SIM_TOPICS = ('/sim/foot_contact_wrench', '/joint_states', '/foot_force', '/imu', '/sim/hip_odometry')
SIM_STEP = 0.001          # [s] the bridge's physics step (config/sim.yaml physics.time_step)
TRIAL_DURATION = 1.0      # [s] drop_trial records this long after the release (its --duration default)
MAX_HIP_STEP = 0.005      # [m] per sim step: 5 m/s, more than 3 x the 1.39 m/s of a 100 mm drop


def stamp_of(message) -> float:
    return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9


def assert_one_complete_rig(name, by_topic):
    """What one rig publishes, every step once, from the release to the end of the trial: checked on
    the recorded messages against the physics (the step, the trial's duration, one body's motion), not
    against the bag's own metadata: two rigs on one domain, a gap or a duplicate all fail here."""
    hip_stamps = np.array([stamp_of(m) for _, _, m in by_topic['/sim/hip_odometry']])
    hip = np.array([m.pose.pose.position.z for _, _, m in by_topic['/sim/hip_odometry']])
    order = np.argsort(hip_stamps, kind='stable')
    jumps = np.flatnonzero(np.abs(np.diff(hip[order])) > MAX_HIP_STEP)
    # one body: the hip moves no faster than physics allows, but once, when the rig is placed at the
    # drop height for the release
    assert len(jumps) == 1, (name, 'hip jumps at', hip_stamps[order][jumps][:5])
    release = hip_stamps[order][jumps[0] + 1]
    for topic in SIM_TOPICS:
        stamps = np.array(sorted(stamp_of(m) for _, _, m in by_topic[topic]))
        stamps = stamps[stamps >= release - 1e-9]
        steps = np.round(np.diff(stamps) / SIM_STEP).astype(int)
        assert np.all(steps == 1), (name, topic, 'steps of', dict(zip(*np.unique(steps, return_counts=True))))
        assert stamps[0] - release < 1.5 * SIM_STEP, (name, topic, 'starts late', stamps[0], release)
        assert stamps[-1] - release >= TRIAL_DURATION - 1.5 * SIM_STEP, (name, topic, 'ends early', stamps[-1])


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
        # Nothing lost, nothing doubled, one rig: every sim step from before the drop to the end.
        assert_one_complete_rig(bag.name, by_topic)
        phases = [m.data for _, _, m in by_topic['/buffer_controller/phase']]
        assert 'BUFFERING' in phases, phases
        # The params file reached the buffer_controller process: it started (and was reset) ARMED.
        assert phases[0] == 'ARMED' and 'IDLE' not in phases, phases
    assert 'nodes connected' in output and 'released at' in output   # progress was shown
    assert_clean_node_logs(run_dir)


def test_the_bag_check_catches_two_rigs_in_one_bag(node_run):
    """The check above can fail: the two trials' messages merged into one stream, as two rigs on one
    domain recorded them (the cross-talk of two runs at once), are refused."""
    run_dir, _ = node_run
    bags = sorted(p for p in run_dir.iterdir() if (p / 'metadata.yaml').exists())
    merged = {}
    for bag in bags:
        for topic, messages in read_independently(bag)[1].items():
            merged.setdefault(topic, []).extend(messages)
    for messages in merged.values():
        messages.sort(key=lambda item: item[0])             # by log time, as a recorder would write them
    with pytest.raises(AssertionError):
        assert_one_complete_rig('two rigs', merged)
    # and one sample lost from an otherwise complete bag
    _, by_topic = read_independently(bags[0])
    del by_topic['/imu'][len(by_topic['/imu']) // 2]
    with pytest.raises(AssertionError, match='steps of'):
        assert_one_complete_rig(bags[0].name, by_topic)


def test_report_and_velocity_planning_below_no_buffer(node_run):
    run_dir, output = node_run
    summary = json.loads((run_dir / 'summary.json').read_text())
    peaks = {t['strategy']: t['peak_force'] for t in summary['trials']}
    assert set(peaks) == set(STRATEGIES)
    # The README's claim for the default rig (datasheet actuator with the velocity mode's position term,
    # lockstep, node processes): none 1472.0 N, velocity_planning 504.0 N, 0.342 x; the paper's bench
    # target is <= 0.671 x.
    for strategy, expected in DEFAULT_RIG_PEAKS.items():
        assert peaks[strategy] == pytest.approx(expected, rel=PEAK_TOLERANCE), (strategy, peaks)
    ratio = peaks['velocity_planning'] / peaks['none']
    assert ratio <= PAPER_FORCE_RATIO, ratio
    assert ratio == pytest.approx(DEFAULT_RIG_PEAKS['velocity_planning'] / DEFAULT_RIG_PEAKS['none'],
                                  abs=0.01), ratio
    velocity = next(t for t in summary['trials'] if t['strategy'] == 'velocity_planning')
    for key in ('peak_force_W', 'peak_force_vs_none', 'peak_hip_acceleration_g', 'peak_knee_torque',
                'hip_travel', 'knee_stroke', 'detection_latency_phase', 'lower_bound',
                'ratio_to_bound', 'com_travel', 'lower_bound_com'):
        assert velocity[key] is not None, key
    # A settle time and the "not settled" note exclude each other, and which one a trial gets is known:
    # both settle within the 1 s recording (the held leg on its pad; after the cubic the velocity mode's
    # position term holds the knee, where with kp = 0 it crept to its limit and never settled).
    trials = {t['strategy']: t for t in summary['trials']}
    for trial in trials.values():
        not_settled = any('not settled' in note for note in trial['notes'])
        assert (trial['settle_time'] is None) == not_settled, (trial['strategy'], trial['settle_time'], trial['notes'])
    for strategy in STRATEGIES:
        assert trials[strategy]['settle_time'] is not None, trials[strategy]
        assert 0.0 < trials[strategy]['settle_time'] < TRIAL_DURATION, trials[strategy]
    assert velocity['ratio_to_bound'] >= 1.0           # no strategy beats physics
    report = (run_dir / 'report.md').read_text()
    for figure in ('contact_force.png', 'knee_torque.png', 'hip_velocity.png', 'knee_velocity.png'):
        assert (run_dir / figure).stat().st_size > 10_000, figure
        assert f']({figure})' in report
    assert '0.671' in report and 'velocity_planning' in output   # paper's numbers, table printed


def test_inprocess_matches_node_set(node_run):
    """Lockstep through the node processes is the in-process loop: the same samples, the same commands on
    the same steps, so the same peak to round-off. (Before the bridge took the release as a sample of
    its own the node set lagged a step at the release: 1.7 % on the cubic, inside the 2 % this test
    allowed then, and 9.6 % on stopping_guidance on a 3 x stiffer pad.)"""
    from leg_drop_trials.analysis import analyse
    from leg_drop_trials.inprocess import run_trial

    run_dir, _ = node_run
    summary = json.loads((run_dir / 'summary.json').read_text())
    for trial in summary['trials']:
        peak = analyse(run_trial(trial['strategy'], trial['drop_height'])).peak_force
        assert peak == pytest.approx(trial['peak_force'], rel=1e-9), (trial['strategy'], peak, trial['peak_force'])


@pytest.mark.parametrize('loop', [None, 'stack'])
def test_the_lockstep_loops_give_the_in_process_peak(loop, tmp_path, run_env):
    """drop_trial's lockstep default (``None``: ``composed``, the loop and the sim bridge in one
    leg_buffer_stack process) and ``--loop stack`` (the loop in one process, the bridge in another) give
    the separate nodes' commands step for step (test/test_leg_buffer_stack.py), so the in-process peak to
    round-off, as node_run's separate nodes do (test_inprocess_matches_node_set). With
    stopping_guidance too: its peak had moved to 397.6 N against 396.6 N when the leg was released at
    another sim time (the free-fall window compared on stamps without a tolerance, so confirmed a sample
    later in some trials: leg_buffer_control.stamps)."""
    from leg_drop_trials.analysis import analyse, touchdown
    from leg_drop_trials.inprocess import run_trial

    domain, env = run_env
    result = subprocess.run(['drop_trial', '--strategies', 'velocity_planning,stopping_guidance', '--jobs', '2',
                             '--domain-base', str(domain), '--output', str(tmp_path),
                             *(['--loop', loop] if loop else [])],
                            env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    run_dir, = tmp_path.glob('*_drop_trial')
    logs = {p.name for p in run_dir.glob('logs/*/*.log')}
    assert 'leg_buffer_stack.log' in logs, logs
    assert not logs & {'force_sensor_driver.log', 'buffer_controller.log'}, logs
    assert ('leg_sim_bridge.log' in logs) == ('trial_recorder.log' in logs) == (loop == 'stack'), logs
    text = ''.join(log.read_text() for log in run_dir.glob('logs/*/leg_buffer_stack.log'))
    assert ('<-> leg_sim_bridge (lockstep), trial_recorder' in text) == (loop is None), text[-3000:]
    assert 'is not used by' not in text, text[-3000:]        # every -p reached a node that reads it
    summary = json.loads((run_dir / 'summary.json').read_text())
    trials = summary['trials']
    assert sorted(t['strategy'] for t in trials) == ['stopping_guidance', 'velocity_planning']
    for trial in trials:
        data = run_trial(trial['strategy'], trial['drop_height'])
        peak = analyse(data).peak_force
        assert trial['peak_force'] == pytest.approx(peak, rel=1e-9), (trial['strategy'], trial['peak_force'], peak)
    # The buffer's first command, found among the fall's (stopping_guidance retracts in the fall: the
    # first non-zero command after the contact had been a retraction command, engaged "at 0 ms" whatever
    # the buffer did): answered in its trigger sample's step, that sample the first at or above the
    # force threshold (buffer_controller.yaml: 40 N), here the contact's second.
    loop = {entry['trial'].split()[0]: entry for entry in summary['loop']}
    guidance = loop['stopping_guidance']
    data = run_trial('stopping_guidance', 0.1)
    td, _ = touchdown(data)
    force = data.axial_force
    trigger = force.t[(force.t >= td - 1e-9) & (force.v >= 40.0)][0]
    assert round((trigger - td) / 0.001) == 1          # what makes the check able to fail
    assert guidance['answer_steps'] == 0 and guidance['engage_steps'] == 1, guidance


def test_trial_report_on_the_bags(node_run, tmp_path):
    """trial_report's peaks against the bags read by another reader (mcap + mcap_ros2) and the plain
    definition: the largest normal contact force on /sim/foot_contact_wrench."""
    run_dir, _ = node_run
    bags = sorted(p for p in run_dir.iterdir() if (p / 'metadata.yaml').exists())
    out = tmp_path / 'report'
    result = subprocess.run(['trial_report', *map(str, bags), '--output', str(out)], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    reported = {t['strategy']: t for t in json.loads((out / 'summary.json').read_text())['trials']}
    independent = {}
    for bag in bags:
        metadata, by_topic = read_independently(bag)
        strategy = metadata['custom_data']['trial.strategy']
        independent[strategy] = max(m.wrench.force.z for _, _, m in by_topic['/sim/foot_contact_wrench'])
    assert set(reported) == set(independent) == set(STRATEGIES)
    for strategy, peak in independent.items():
        assert reported[strategy]['peak_force'] == pytest.approx(peak, rel=1e-9), strategy
    assert reported['velocity_planning']['peak_force_vs_none'] == pytest.approx(
        independent['velocity_planning'] / independent['none'], rel=1e-9)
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


# --- runs that stop, share a machine, or get bad arguments ---------------------------------------
class Run:
    """drop_trial as a process, its output collected line by line (a thread: waits never block)."""

    def __init__(self, args, env, folder):
        import threading

        self.folder = folder
        self.process = subprocess.Popen(['drop_trial', *args, '--output', str(folder)], env=env, text=True,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.append(line)

    @property
    def output(self) -> str:
        return ''.join(self.lines)

    def wait_for(self, predicate, timeout: float) -> None:
        import time
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(predicate(line) for line in list(self.lines)):
                return
            if self.process.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f'not seen in time; output:\n{self.output[-4000:]}')

    def finish(self, timeout: float) -> int:
        code = self.process.wait(timeout=timeout)
        self._reader.join(timeout=5)
        return code


def processes_of(folder) -> list[str]:
    """Live processes started for a run under ``folder`` (their ROS_LOG_DIR lies in it)."""
    import os
    found = []
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            environ = open(f'/proc/{pid}/environ', 'rb').read().split(b'\0')
            state = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()[0]
            cmdline = open(f'/proc/{pid}/cmdline', 'rb').read().replace(b'\0', b' ').decode()
        except OSError:
            continue
        if state != 'Z' and any(e.startswith(b'ROS_LOG_DIR=' + str(folder).encode()) for e in environ):
            found.append(f'{pid} {cmdline}')
    return found


@pytest.fixture
def run_env(tmp_path):
    from leg_common.processes import ros_env
    from leg_common.testing import next_domain_id

    domain = next_domain_id()
    return domain, ros_env(domain, tmp_path / 'ros_log')


def test_sigterm_stops_the_run_at_once_reports_the_finished_trials_and_leaves_nothing(tmp_path, run_env):
    domain, env = run_env
    run = Run(['--strategies', 'none,velocity_planning,vmc', '--jobs', '1', '--duration', '0.3',
               '--domain-base', str(domain)], env, tmp_path)
    run.wait_for(lambda line: '[2/3' in line and 'dropped' in line, 240)
    run.process.send_signal(signal.SIGTERM)
    assert run.finish(timeout=60) == 143, run.output[-3000:]
    run_dir, = tmp_path.glob('*_drop_trial')
    assert not processes_of(run_dir), processes_of(run_dir)          # no node outlived the run
    assert '1 queued trials cancelled' in run.output, run.output[-3000:]
    assert '[3/3 vmc 100 mm] cancelled' in run.output and '[3/3 vmc 100 mm] starting' not in run.output
    summary = json.loads((run_dir / 'summary.json').read_text())      # report of the finished trial
    assert [t['strategy'] for t in summary['trials']] == ['none']
    assert summary['run']['finished'] == 1 and summary['run']['planned'] == 3
    interrupted, = (run_dir / 'interrupted').iterdir()                # the running one: bag closed
    assert 'velocity_planning' in interrupted.name and (interrupted / 'metadata.yaml').is_file()
    metadata, _ = read_independently(interrupted)
    assert metadata['message_count'] > 0
    assert 'Traceback' not in run.output
    assert_clean_node_logs(run_dir)


def assert_clean_node_logs(run_dir):
    """Every node of the run stopped without a traceback (a clean stop prints none)."""
    logs = list((run_dir / 'logs').glob('*/*.log'))
    assert logs
    dirty = {str(log.relative_to(run_dir)): log.read_text(errors='replace')[-1500:] for log in logs
             if 'Traceback' in log.read_text(errors='replace')}
    assert not dirty, dirty


def test_a_second_sigint_kills_every_node_and_cleans_the_domains_shared_memory(tmp_path, run_env):
    import time

    from leg_common.processes import stale_port_files

    domain, env = run_env
    run = Run(['--strategies', 'none', '--jobs', '1', '--duration', '0.3', '--domain-base', str(domain)],
              env, tmp_path)
    run.wait_for(lambda line: 'nodes connected' in line, 120)
    run_dir, = tmp_path.glob('*_drop_trial')
    assert len(processes_of(run_dir)) == 1       # leg_buffer_stack with the bridge and the recorder (the default)
    run.process.send_signal(signal.SIGINT)
    time.sleep(0.1)
    run.process.send_signal(signal.SIGINT)
    assert run.finish(timeout=30) == 130, run.output[-3000:]
    assert 'killed' in run.output, run.output[-3000:]
    assert not processes_of(run_dir), processes_of(run_dir)
    assert not stale_port_files(domain), stale_port_files(domain)     # SIGKILL leaves them: cleaned


def test_runs_take_domains_no_other_run_holds_and_a_stranger_makes_a_trial_invalid(tmp_path, run_env):
    """Another run holds the domain asked for: this one takes the next. A publisher the node table does
    not name on a contract topic (here /imu from a node of someone else) invalidates the trial, loudly."""
    import sys

    from leg_common.processes import NodeProcess, lease_domains, ros_env

    domain, env = run_env
    stranger_code = ('import rclpy, time\nfrom sensor_msgs.msg import Imu\nrclpy.init()\n'
                     "node = rclpy.create_node('someone_elses_imu')\npub = node.create_publisher(Imu, '/imu', 10)\n"
                     'while True:\n    pub.publish(Imu())\n    time.sleep(0.02)\n')
    with lease_domains(1, [domain]):                    # "another run" holds the domain
        stranger = NodeProcess([sys.executable, '-c', stranger_code], ros_env(domain + 1, tmp_path / 'stranger'),
                               tmp_path / 'stranger.log')
        try:
            run = Run(['--strategies', 'none', '--jobs', '1', '--duration', '0.3',
                       '--domain-base', str(domain)], env, tmp_path)
            code = run.finish(timeout=240)
        finally:
            stranger.stop()
    assert f'ROS_DOMAIN_IDs {domain + 1}' in run.output, run.output[-3000:]   # not the held one
    assert code == 1, run.output[-3000:]
    assert "is not this trial's alone" in run.output and "someone_elses_imu" in run.output, run.output[-3000:]
    run_dir, = tmp_path.glob('*_drop_trial')
    assert not [p for p in run_dir.iterdir() if (p / 'metadata.yaml').exists()]    # nothing reported
    assert list((run_dir / 'invalid').iterdir())                                    # the bag set aside


@pytest.mark.parametrize('args, message', [
    (['--domain-base', '500'], '--domain-base must be within 0..232'),
    (['--jobs', '0'], '--jobs must be at least 1'),
])
def test_bad_arguments_are_refused_naming_them(tmp_path, args, message):
    result = subprocess.run(['drop_trial', *args, '--output', str(tmp_path)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert not list(tmp_path.iterdir())


def test_an_output_folder_that_cannot_be_written_is_named_without_a_traceback(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    result = subprocess.run(['drop_trial', '--mode', 'inprocess', '--strategies', 'none', '--duration', '0.2',
                             '--output', str(blocker / 'runs')], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1, result.stderr
    assert 'cannot create the run folder' in result.stderr and 'Traceback' not in result.stderr, result.stderr


def test_a_drop_from_zero_height_runs(tmp_path):
    """0 mm is allowed by --heights (the leg set down); it must not be refused for the controller's
    fallback touchdown height."""
    result = subprocess.run(['drop_trial', '--mode', 'inprocess', '--heights', '0', '--strategies', 'none',
                             '--duration', '0.2', '--output', str(tmp_path)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert 'touchdown.drop_height' not in result.stderr


def test_a_full_disk_is_named_the_bag_closed_and_the_run_stopped(tmp_path, run_env):
    """--output on a 3 MB file system (tmpfs in a mount namespace of its own): the recorder runs out of
    space mid-trial, closes its bag with what it has, and drop_trial stops the run saying why. The recorder
    takes every topic here (--recorder-only): with the bridge's part bag, whose reserve is set aside at
    start-up, this disk is full before the drop (then the bridge's refusal is named as a full disk)."""
    import shutil
    if os.geteuid() != 0 or not shutil.which('unshare'):
        pytest.skip('needs root for a small tmpfs in a mount namespace')
    domain, env = run_env
    disk = tmp_path / 'small_disk'
    disk.mkdir()
    script = (f'mount -t tmpfs -o size=3m tmpfs {disk} && {{ drop_trial --recorder-only --strategies none,velocity_planning '
              f'--jobs 1 --duration 2.0 --domain-base {domain} --output {disk}/runs; code=$?; '
              f'cp -r {disk}/runs {tmp_path}/copy; exit $code; }}')
    result = subprocess.run(['unshare', '-m', 'bash', '-c', script], env=env, capture_output=True, text=True,
                            timeout=300)
    output = result.stdout + result.stderr
    assert result.returncode == 1, output[-3000:]
    assert 'No space left on device' in output and 'the run stopped early' in output, output[-3000:]
    assert 'Traceback' not in output and 'flush of closed file' not in output, output[-3000:]
    assert not [line for line in output.splitlines() if '[2/2' in line and 'cancelled' not in line], output[-3000:]
    run_dir, = (tmp_path / 'copy').glob('*_drop_trial')
    bag, = (run_dir / 'invalid').iterdir()                       # closed with what it had, set aside
    metadata, by_topic = read_independently(bag)
    assert metadata['message_count'] > 100 and sum(map(len, by_topic.values())) == metadata['message_count']
    progress = json.loads((bag / 'recording.json').read_text())
    assert progress['complete'] and progress['stopped_errno'] == 28
    parameters, = run_dir.glob('logs/*/trial_parameters.json')
    assert json.loads(parameters.read_text())['strategy'] == 'none'     # whole, never a 0-byte file


def test_a_lockstep_trial_whose_buffer_never_engaged_is_rerun_then_fails_naming_it(tmp_path, run_env):
    """Lockstep rules out a buffer that never engages after the touchdown: such a trial (here the
    controller is never armed, so it holds the joints throughout and gives the unbuffered peak) is set
    aside, run once more, and the run fails naming why -- it was reported as a valid cubic trial with
    the 'none' peak (seen twice in 20 runs under a CPU load)."""
    domain, env = run_env
    params = tmp_path / 'never_armed.yaml'
    params.write_text(yaml.safe_dump({'buffer_controller': {'ros__parameters': {'arm_on_free_fall': False}}}))
    result = subprocess.run(['drop_trial', '--strategies', 'velocity_planning', '--jobs', '1', '--duration', '0.4',
                             '--domain-base', str(domain), '--output', str(tmp_path / 'out'),
                             '--params-file', str(params)], env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 1, result.stdout[-3000:] + result.stderr[-3000:]
    output = result.stdout + result.stderr
    assert 'the buffer never engaged after the touchdown' in output, output[-3000:]
    assert 'running it again' in output, output[-3000:]
    run_dir, = (tmp_path / 'out').glob('*_drop_trial')
    assert len(list((run_dir / 'invalid').iterdir())) == 2          # both attempts kept, neither reported


def test_on_a_pad_the_controller_is_not_told_the_guidance_leads_the_cubic_through_the_nodes(tmp_path, run_env):
    """The robust-buffer issue's node-set test: the sim pad 3 x stiffer than buffer_controller.yaml's
    assumption, the node processes in lockstep. stopping_guidance plans from the measured state, not the
    pad: it lands below the cubic (1115.4 against 1190.6 N at this height, 2026-12-25), with the
    in-process peaks (the bridge takes the release as a step of its own; before, 900.9 against 821.6 N),
    and its foot never leaves the ground after the touchdown (the cubic's does, 5 ms). How far below
    depends on where in the 1 ms step the contact falls; the lead over a cycle of phases is
    src/leg_drop_trials/test/test_untold_pad.py's (the median 0.82 x the cubic's), not one height's."""
    from leg_drop_trials.analysis import analyse
    from leg_drop_trials.inprocess import run_trial

    domain, env = run_env
    params = tmp_path / 'stiff_pad.yaml'
    params.write_text(yaml.safe_dump({'leg_sim_bridge': {'ros__parameters': {'contact': {'stiffness': 3.0e5}}}}))
    result = subprocess.run(['drop_trial', '--mode', 'nodes', '--strategies', 'velocity_planning,stopping_guidance',
                             '--jobs', '2', '--domain-base', str(domain), '--output', str(tmp_path / 'out'),
                             '--params-file', str(params)], env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    run_dir, = (tmp_path / 'out').glob('*_drop_trial')
    trials = {t['strategy']: t for t in json.loads((run_dir / 'summary.json').read_text())['trials']}
    cubic, guidance = trials['velocity_planning'], trials['stopping_guidance']
    assert guidance['peak_force'] < cubic['peak_force'], (guidance['peak_force'], cubic['peak_force'])
    assert guidance['airborne_time'] == 0.0, guidance['airborne_time']
    for trial in (cubic, guidance):
        peak = analyse(run_trial(trial['strategy'], trial['drop_height'], [params])).peak_force
        assert trial['peak_force'] == pytest.approx(peak, rel=1e-9), (trial['strategy'], trial['peak_force'], peak)


def test_a_node_set_that_never_connects_is_started_again_and_the_run_says_so(tmp_path, run_env):
    """A DDS discovery failure at start-up (seen with a Fast DDS discovery server: the recorder's
    participant never made known to drop_trial for 60 s, every process alive): the first node set is
    stopped, its bag and logs set aside, a fresh one started, and the report names the second start.
    Here the failure is real DDS, made on purpose: the first recorder runs with discovery OFF."""
    import shutil
    domain, env = run_env
    wrappers = tmp_path / 'bin'
    wrappers.mkdir()
    first = tmp_path / 'first_recorder_started'
    recorder = wrappers / 'trial_recorder'
    recorder.write_text('#!/usr/bin/env bash\n'
                        f'if [[ ! -e {first} ]]; then touch {first}; export ROS_AUTOMATIC_DISCOVERY_RANGE=OFF; fi\n'
                        f'exec {shutil.which("trial_recorder", path=env["PATH"])} "$@"\n')
    recorder.chmod(0o755)
    env = {**env, 'PATH': f'{wrappers}:{env["PATH"]}'}
    # --loop stack: the recorder a process of its own (the default composes it into the loop's).
    result = subprocess.run(['drop_trial', '--strategies', 'velocity_planning', '--jobs', '1', '--duration', '0.3',
                             '--loop', 'stack', '--domain-base', str(domain), '--output', str(tmp_path / 'out')],
                            env=env, capture_output=True, text=True, timeout=600)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert first.exists()
    assert 'waiting for trial_recorder' in output and 'running it again' in output, output[-3000:]
    assert 'subscriptions not seen: trial_recorder on /clock (its subscribers seen: [' in output, output[-3000:]
    run_dir, = (tmp_path / 'out').glob('*_drop_trial')
    summary = json.loads((run_dir / 'summary.json').read_text())
    again, = summary['run']['run_again']
    assert again.startswith('velocity_planning 100 mm: timed out after 30 s'), again
    assert [t['strategy'] for t in summary['trials']] == ['velocity_planning']
    assert 'Run a second time' in (run_dir / 'report.md').read_text()
    first_logs, = run_dir.glob('logs/*_attempt1')
    assert (first_logs / 'trial_recorder.log').is_file()
    assert len(list((run_dir / 'invalid').iterdir())) == 1          # the first attempt's bag, set aside
