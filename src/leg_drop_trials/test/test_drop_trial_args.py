"""drop_trial's option defaults that depend on other options (no nodes started)."""
from leg_drop_trials.drop_trial import parse_args


def test_the_loop_defaults_to_the_stack_in_both_timings():
    """Trials run the loop the robot runs (leg_buffer_stack): in realtime with the two node processes about
    half the steps ran without their answer (2026-12-22), which is the DDS hop, not the buffer; in lockstep
    it gives their commands step for step in 0.8 x the CPU (2026-12-25). ``--loop nodes`` still runs them."""
    assert parse_args([]).loop == 'stack'
    realtime = parse_args(['--timing', 'realtime'])
    assert realtime.loop == 'stack' and realtime.realtime_priority == 50 and realtime.jobs == 1
    assert parse_args(['--timing', 'realtime', '--loop', 'nodes']).loop == 'nodes'
    assert parse_args(['--loop', 'nodes']).loop == 'nodes'


def test_fifo_priority_in_lockstep_runs_one_trial_at_a_time(capsys):
    """FIFO node sets side by side starved drop_trial's supervisors: trials invalid (2026-12-22)."""
    assert parse_args(['--realtime-priority', '50', '--jobs', '3']).jobs == 1
    assert 'one trial at a time, not 3 side by side' in capsys.readouterr().err
    assert parse_args(['--jobs', '3']).jobs == 3
