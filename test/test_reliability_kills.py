"""Nodes killed mid-buffer during a real drop trial: the loop reaches a safe state.

- force sensor driver SIGKILLed: the controller's staleness timer faults and publishes a
  zero-velocity hold; the joints stand still within the bridge's command timeout;
- buffer controller SIGKILLed: the bridge's command watchdog holds the joints (its diagnostics
  say so); the CAN driver's watchdog is tested across processes in
  test/test_can_motor_driver.py::test_commands_frames_replies_joint_states_and_watchdog;
- trial recorder SIGTERM / SIGINT mid-trial: the bag holds every message the probe saw before the
  signal, read back with mcap (an independent reader); SIGKILL: trial_bag_recover recovers what
  was on disk and says how much was lost. (Synthetic streams: test/test_trial_recorder.py.)

Times are sim time (see reliability_harness); bench/fault_injection.py measures them.
"""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys

import pytest

from leg_common.config import load_config
from leg_common.leg_config import LEG_PARAMS, leg_config

from leg_drop_trials.faults import commands_over_limits, standstill_time

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: the helpers next door
from reliability_harness import FaultTrial  # noqa: E402
from test_trial_recorder import read_with_mcap  # noqa: E402

LIMITS = list(leg_config(load_config(LEG_PARAMS, 'buffer_controller', ('leg.yaml',))).velocity_limit)
COMMAND_TIMEOUT = 0.05      # [s sim] sim.yaml command_timeout (the bridge's watchdog)
STILL = 0.05                # [rad/s] joints count as stopped below this
MARGIN = 0.1                # [s sim] for the loaded machine (the probe's clock lags the bridge's)


def kill_mid_buffer(trial, name, sig=signal.SIGKILL, delay=0.05):
    trial.start()
    trial.drop(fault_delay=None)
    trial.wait(lambda: trial.record.sim_time >= trial.buffering_sim + delay, 60.0, 'mid-buffer')
    trial.kill(name, sig)
    return trial.events['kill_sim']


def test_force_driver_killed_controller_holds_and_joints_stop(tmp_path, ros_domain):
    with FaultTrial(tmp_path / 'driver', ros_domain) as trial:
        killed = kill_mid_buffer(trial, 'force_sensor_driver')
        trial.wait_sim(0.3)
        trial.finish()
    phases = trial.phases_after(killed, trial.events['end_sim'])
    assert [p for _, p in phases][-1:] == ['FAULT'], phases
    fault_at = phases[-1][0]
    assert fault_at - killed < 0.02 + MARGIN
    after = trial.commands_between(fault_at - 0.005)
    assert after and after[-1] == [0.0, 0.0]             # the hold is the last word
    assert commands_over_limits(trial.commands_between(trial.buffering_sim), LIMITS) == 0
    times = [t for t, _ in trial.record.joints]
    speeds = [v for _, v in trial.record.joints]
    moving = max(max(abs(x) for x in v) for t, v in trial.record.joints if trial.buffering_sim < t < killed)
    assert moving > 10 * STILL                           # the joints were buffering when it died
    stopped = standstill_time(times, speeds, killed, STILL)
    assert stopped is not None and stopped - killed < COMMAND_TIMEOUT + MARGIN, stopped


def test_controller_killed_bridge_watchdog_stops_the_joints(tmp_path, ros_domain):
    with FaultTrial(tmp_path / 'controller', ros_domain) as trial:
        killed = kill_mid_buffer(trial, 'buffer_controller')
        trial.wait_sim(0.4)
        trial.finish()
    last_command = max(s for _, s, _, _ in trial.record.commands)
    times = [t for t, _ in trial.record.joints]
    speeds = [v for _, v in trial.record.joints]
    moving = max(max(abs(x) for x in v) for t, v in trial.record.joints if trial.buffering_sim < t < killed)
    assert moving > 10 * STILL
    stopped = standstill_time(times, speeds, killed, STILL)
    assert stopped is not None and stopped - last_command < COMMAND_TIMEOUT + MARGIN, (stopped, last_command)
    held = [m for w, name, level, m in trial.record.diagnostics
            if name.endswith('commands') and 'joints held' in m and w > trial.events['kill']]
    assert held, trial.record.diagnostics[-10:]


def bag_stamps(bag_dir, topic):
    return [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            for t, _, _, m in read_with_mcap(pathlib.Path(bag_dir)) if t == topic]


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_recorder_signalled_mid_trial_leaves_a_complete_bag(tmp_path, ros_domain, sig):
    with FaultTrial(tmp_path / 'recorder', ros_domain) as trial:
        kill_mid_buffer(trial, 'trial_recorder', sig, delay=0.1)
        assert trial.processes['trial_recorder'].wait(timeout=60) == 0
        signalled = trial.events['kill']
        seen = [stamp for wall, stamp, _ in list(trial.record.forces) if trial.events['wired'] < wall < signalled - 0.05]
    bag = trial.bag_path
    recorded = bag_stamps(bag, '/foot_force')
    assert len(seen) > 200
    missing = set(seen) - set(recorded)
    assert not missing, f'{len(missing)} of {len(seen)} /foot_force messages seen before the signal are not in the bag'
    # Nothing made up either: every recorded sample is one the probe saw too.
    assert set(recorded) <= {stamp for _, stamp, _ in trial.record.forces}


def assert_gap_free_prefix(recorded, seen, everything):
    """What is recovered is a gap-free prefix of the stream (the tail after the last checkpoint is lost):
    every recorded sample is one the probe saw (``everything``), the recorded ones are a contiguous run
    of that stream with none missing in between, and the run starts no later than the first sample
    the probe saw after the wiring (``seen``: the window the loss is counted in)."""
    stream = sorted(set(everything))
    recorded = sorted(recorded)
    assert len(set(recorded)) == len(recorded), 'a sample recorded twice'
    made_up = set(recorded) - set(stream)
    assert not made_up, f'{len(made_up)} recorded samples the probe never saw'
    first = stream.index(recorded[0])
    run = stream[first:first + len(recorded)]
    gaps = sorted(set(run) - set(recorded))
    assert run == recorded, f'{len(gaps)} samples missing inside the recovered part (first at {gaps[:1]})'
    assert recorded[0] <= min(seen), 'the recovered part starts after samples it should hold'


def test_recorder_sigkill_then_recover_says_what_was_lost(tmp_path, ros_domain, node_env):
    with FaultTrial(tmp_path / 'recorder', ros_domain) as trial:
        kill_mid_buffer(trial, 'trial_recorder', signal.SIGKILL, delay=0.1)
        trial.processes['trial_recorder'].wait(timeout=30)
        killed = trial.events['kill']
        seen = [stamp for wall, stamp, _ in list(trial.record.forces) if trial.events['wired'] < wall < killed - 0.05]
    bag = trial.bag_path
    assert not os.path.exists(os.path.join(bag, 'metadata.yaml'))
    result = subprocess.run(['trial_bag_recover', bag], capture_output=True, text=True, timeout=120,
                            env=node_env)
    assert result.returncode == 0, result.stderr
    assert 'recovered' in result.stdout and 'could not be read back' in result.stdout, result.stdout
    recorded = bag_stamps(bag, '/foot_force')
    assert recorded, result.stdout
    assert_gap_free_prefix(recorded, seen, [stamp for _, stamp, _ in trial.record.forces])
    lost = len(set(seen) - set(recorded))
    # checkpoint_period 0.1 s wall in the harness: at most a few checkpoint periods of samples.
    assert lost <= 100, (lost, len(seen), result.stdout)
