"""leg_drop: a manual trial (nodes started one by one as the README says, then ``leg_drop``) is valid and
gives drop_trial's peak; a node set that cannot give a valid trial is refused loudly, nothing dropped."""
from __future__ import annotations

import json
import os
import signal
import subprocess

import pytest
import yaml

from leg_common.testing import next_domain_id

WAIT = 600


def custom_data(bag) -> dict:
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']['custom_data']


def is_commit_of_this_repo(revision: str) -> bool:
    commit = revision.removesuffix('-dirty')
    return revision != 'unknown' and subprocess.run(
        ['git', 'cat-file', '-e', f'{commit}^{{commit}}'], capture_output=True,
        cwd=os.path.dirname(os.path.abspath(__file__))).returncode == 0


def run_command(command, env, timeout=WAIT):
    return subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout)


def start_readme_node_set(start_node, tmp_path, *, driver_sim_time=True, controller=True):
    """README, "Running the nodes yourself": the bridge first, then the driver and controller, a recorder."""
    nodes = {'bridge': start_node('leg_sim_bridge')}
    nodes['driver'] = start_node('force_sensor_driver', *(
        ('--ros-args', '-p', 'use_sim_time:=true') if driver_sim_time else ()))
    if controller:
        nodes['controller'] = start_node('buffer_controller', '--ros-args', '-p', 'use_sim_time:=true',
                                         '-p', 'strategy:=velocity_planning')
    return nodes


def test_a_manual_trial_gives_drop_trials_peak_and_a_complete_bag(start_node, node_env, tmp_path):
    from leg_common.processes import ros_env

    nodes = start_readme_node_set(start_node, tmp_path)
    session = tmp_path / 'session'
    nodes['recorder'] = start_node('trial_recorder', '--ros-args', '-p', 'use_sim_time:=true',
                                   '-p', f'output_dir:={session}')
    manual = run_command(['leg_drop', '--output', str(tmp_path / 'manual')], node_env)
    assert manual.returncode == 0, manual.stdout[-4000:] + manual.stderr[-4000:]
    assert 'released at' in manual.stdout and 'velocity_planning' in manual.stdout
    (run_dir,) = (tmp_path / 'manual').glob('*_leg_drop')
    summary = json.loads((run_dir / 'summary.json').read_text())
    (trial,) = summary['trials']
    assert trial['strategy'] == 'velocity_planning' and trial['drop_height'] == 0.1
    (bag,) = [p for p in run_dir.iterdir() if (p / 'metadata.yaml').exists()]
    assert bag.name.endswith('_velocity_planning_100mm')
    custom = custom_data(bag)
    assert custom['trial.strategy'] == 'velocity_planning'
    assert is_commit_of_this_repo(custom['trial.git_revision']), custom['trial.git_revision']
    parameters = json.loads(custom['trial.parameters'])          # the running nodes' values
    assert parameters['leg']['leg.hip_mass'] == 8.0 and parameters['attached'] is True
    assert parameters['buffer_controller']['strategy'] == 'velocity_planning'
    captured = json.loads(custom['trial.node_parameters'])       # the recorder asked every node
    assert captured['/leg_sim_bridge']['lockstep.resync_quiet'] == 0.25      # leg_drop set it
    assert captured['/buffer_controller']['use_sim_time'] is True
    assert captured['/force_sensor_driver']['calibration.gain'] > 0.0
    # The user's session recorder, started by hand without trial parameters: named and described by
    # the running nodes, every node's parameters in its bag.
    assert nodes['recorder'].stop(signal.SIGINT, timeout=60) == 0, nodes['recorder'].output()
    (session_bag,) = session.iterdir()
    assert session_bag.name.endswith('_velocity_planning_100mm'), session_bag.name
    session_custom = custom_data(session_bag)
    assert session_custom['trial.strategy'] == 'velocity_planning'
    assert is_commit_of_this_repo(session_custom['trial.git_revision'])
    session_nodes = json.loads(session_custom['trial.node_parameters'])
    assert {'/leg_sim_bridge', '/force_sensor_driver', '/buffer_controller'} <= set(session_nodes)
    assert json.loads(session_custom['trial.parameters'])['leg']['leg.hip_mass'] == 8.0
    for process in nodes.values():
        process.stop(signal.SIGINT)

    # The same rig through drop_trial, on a domain of its own.
    domain = next_domain_id()
    automatic = run_command(['drop_trial', '--strategies', 'velocity_planning', '--jobs', '1',
                             '--domain-base', str(domain), '--output', str(tmp_path / 'auto')],
                            ros_env(domain, tmp_path / 'auto_log'))
    assert automatic.returncode == 0, automatic.stdout[-4000:] + automatic.stderr[-4000:]
    (auto_dir,) = (tmp_path / 'auto').glob('*_drop_trial')
    (reference,) = json.loads((auto_dir / 'summary.json').read_text())['trials']
    print(f"peak contact force: leg_drop {trial['peak_force']:.1f} N, drop_trial {reference['peak_force']:.1f} N")
    assert trial['peak_force'] == pytest.approx(reference['peak_force'], rel=0.01)


def test_a_node_set_that_cannot_give_a_valid_trial_is_refused_and_nothing_dropped(start_node, node_env,
                                                                                     tmp_path):
    nodes = start_readme_node_set(start_node, tmp_path, driver_sim_time=False, controller=False)
    # sim_trial.launch.py's waiter: the driver listens, the controller never comes.
    listening = run_command(['leg_drop', '--wait-listening', 'force_sensor_driver', '--timeout', '60',
                             '--ros-args', '-r', '__node:=waiter'], node_env)
    assert listening.returncode == 0, listening.stdout + listening.stderr
    waiting = run_command(['leg_drop', '--wait-listening', 'buffer_controller', '--timeout', '2'], node_env)
    assert waiting.returncode == 1 and 'buffer_controller not listening' in waiting.stderr, waiting.stderr
    missing = run_command(['leg_drop', '--timeout', '5', '--output', str(tmp_path / 'x')], node_env)
    assert missing.returncode == 1 and 'not running' in missing.stderr and 'buffer_controller' in missing.stderr, \
        missing.stderr
    nodes['controller'] = start_node('buffer_controller', '--ros-args', '-p', 'use_sim_time:=true')
    wall_clock = run_command(['leg_drop', '--output', str(tmp_path / 'x')], node_env)
    assert wall_clock.returncode == 1, wall_clock.stdout + wall_clock.stderr
    assert 'force_sensor_driver runs on the wall clock' in wall_clock.stderr and 'nothing dropped' in wall_clock.stderr
    assert not (tmp_path / 'x').exists()
    assert 'released at' not in nodes['bridge'].output()
    assert nodes['bridge'].stop(signal.SIGINT) == 0


@pytest.mark.parametrize('sim_bridge', [True, False])
def test_a_manual_trial_of_leg_buffer_stack(sim_bridge, start_node, node_env, tmp_path):
    """The loop the robot runs, started by hand: leg_buffer_stack (its driver on the wall clock by design:
    it copies its samples' stamps), beside a bridge of its own or with the bridge composed into it
    (``sim_bridge:=true``). leg_drop had refused it ("force_sensor_driver runs on the wall clock"), and
    its wiring check waited for a /foot_force subscription the composed controller does not have."""
    from leg_drop_trials.analysis import analyse
    from leg_drop_trials.inprocess import run_trial

    start_node('leg_buffer_stack', '--ros-args', '-p', 'use_sim_time:=true', '-p', 'strategy:=vmc',
               *(('-p', 'sim_bridge:=true') if sim_bridge else ()))
    if not sim_bridge:
        start_node('leg_sim_bridge')
    result = run_command(['leg_drop', '--output', str(tmp_path / 'manual')], node_env)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    (run_dir,) = (tmp_path / 'manual').glob('*_leg_drop')
    (trial,) = json.loads((run_dir / 'summary.json').read_text())['trials']
    (bag,) = [p for p in run_dir.iterdir() if (p / 'metadata.yaml').exists()]
    assert json.loads(custom_data(bag)['trial.parameters'])['loop'] == ('composed' if sim_bridge else 'stack')
    peak = analyse(run_trial('vmc', 0.1)).peak_force
    assert trial['strategy'] == 'vmc' and trial['peak_force'] == pytest.approx(peak, rel=1e-9)


def test_check_node_set_names_every_problem():
    from leg_drop_trials.leg_drop import check_node_set

    fit = {'/leg_sim_bridge': {'use_sim_time': False, 'mode': 'lockstep'},
           '/force_sensor_driver': {'use_sim_time': True}, '/buffer_controller': {'use_sim_time': True}}
    assert check_node_set(fit) == []
    unfit = {'/leg_sim_bridge': {'use_sim_time': True, 'mode': 'lockstep'},
             '/force_sensor_driver': {'use_sim_time': True}, '/buffer_controller': {'use_sim_time': False}}
    problems = check_node_set(unfit)
    assert len(problems) == 2 and 'buffer_controller runs on the wall clock' in problems[0]
    assert 'leg_sim_bridge has use_sim_time' in problems[1]
    # Composed in leg_buffer_stack the driver runs on the wall clock by design; the controller must not.
    composed = {**fit, '/force_sensor_driver': {'use_sim_time': False}, '/leg_buffer_stack': {'sim_bridge': True}}
    assert check_node_set(composed) == []
    composed['/buffer_controller'] = {'use_sim_time': False}
    assert ['buffer_controller' in p for p in check_node_set(composed)] == [True]


def test_bad_arguments_exit_2(node_env):
    result = run_command(['leg_drop', '--duration', '0'], node_env, timeout=60)
    assert result.returncode == 2 and '--duration' in result.stderr
    result = run_command(['leg_drop', '--wait-listening', 'nobody'], node_env, timeout=60)
    assert result.returncode == 2 and 'unknown node(s) nobody' in result.stderr


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)      # a recorder's relative output_dir stays in the test's folder
    os.environ.setdefault('ROS_LOG_DIR', str(tmp_path))
