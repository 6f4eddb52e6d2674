"""drop_trial's option defaults that depend on other options (no nodes started)."""
import pytest

from leg_drop_trials.drop_trial import parse_args


def test_the_loop_defaults_to_the_composed_rig_in_lockstep_and_the_stack_in_realtime():
    """Lockstep trials run the loop and the rig in one process (leg_buffer_stack with sim_bridge:=true):
    the separate processes' commands step for step in a fraction of the wall time (2026-12-25). Realtime
    trials run the loop the robot runs (leg_buffer_stack) beside a bridge of its own: with the two node
    processes about half the steps ran without their answer (2026-12-22), which is the DDS hop, not the
    buffer. ``--loop stack`` and ``--loop nodes`` still run the others."""
    assert parse_args([]).loop == 'composed'
    realtime = parse_args(['--timing', 'realtime'])
    assert realtime.loop == 'stack' and realtime.realtime_priority == 50 and realtime.jobs == 1
    assert parse_args(['--timing', 'realtime', '--loop', 'nodes']).loop == 'nodes'
    assert parse_args(['--loop', 'nodes']).loop == 'nodes'
    assert parse_args(['--loop', 'stack']).loop == 'stack'


def test_a_composed_rig_is_refused_in_realtime(capsys):
    """Composed, the rig steps in the loop's own thread: a late answer could never show."""
    with pytest.raises(SystemExit) as stopped:
        parse_args(['--timing', 'realtime', '--loop', 'composed'])
    assert stopped.value.code == 2
    assert '--loop composed steps the rig in the loop\'s own process: lockstep only' in capsys.readouterr().err


def test_the_composed_loop_gives_the_bridge_its_parameters_alone():
    """rcl gives a plain -p to every node of a process: the bridge's ``diagnostics_period`` (5 Hz in a
    trial) would reach the stack's own node and the controller too, and its ``mode`` / ``drop.height``
    would be declared by no one else. Addressed as ``leg_sim_bridge:name`` (``trial_recorder:name``) they
    reach the bridge (the recorder) only."""
    from leg_drop_trials.trial_nodes import COMPOSED_LOOP, RECORDER, SIM_BRIDGE

    command = COMPOSED_LOOP.command('vmc', 0.15)
    values = dict(a.split(':=', 1) for a in command if ':=' in a)
    assert values['sim_bridge'] == values['trial_recorder'] == 'true' and values['strategy'] == 'vmc'
    assert values['leg_sim_bridge:drop.height'] == '0.15'
    assert values['leg_sim_bridge:diagnostics_period'] == '0.2'
    assert values['trial_recorder:trial.strategy'] == 'vmc'
    for name in (*SIM_BRIDGE.trial('vmc', 0.15), *SIM_BRIDGE.supervised, *RECORDER.trial('vmc', 0.15)):
        assert name not in values, name
    assert set(SIM_BRIDGE.publishes) <= set(COMPOSED_LOOP.publishes)
    assert all(COMPOSED_LOOP.publisher_of[t] == 'leg_sim_bridge' for t in SIM_BRIDGE.publishes)


def test_fifo_priority_in_lockstep_runs_one_trial_at_a_time(capsys):
    """FIFO node sets side by side starved drop_trial's supervisors: trials invalid (2026-12-22)."""
    assert parse_args(['--realtime-priority', '50', '--jobs', '3']).jobs == 1
    assert 'one trial at a time, not 3 side by side' in capsys.readouterr().err
    assert parse_args(['--jobs', '3']).jobs == 3
