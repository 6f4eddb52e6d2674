"""drop_trial's option defaults that depend on other options (no nodes started)."""
from leg_drop_trials.drop_trial import parse_args


def test_the_loop_defaults_to_the_stack_in_realtime_and_to_the_nodes_in_lockstep():
    """Realtime trials measure the loop the robot runs (leg_buffer_stack): with the two node processes
    about half the steps ran without their answer (2026-12-22), which is the DDS hop, not the buffer."""
    assert parse_args([]).loop == 'nodes'
    realtime = parse_args(['--timing', 'realtime'])
    assert realtime.loop == 'stack' and realtime.realtime_priority == 50 and realtime.jobs == 1
    assert parse_args(['--timing', 'realtime', '--loop', 'nodes']).loop == 'nodes'
    assert parse_args(['--loop', 'stack']).loop == 'stack'
