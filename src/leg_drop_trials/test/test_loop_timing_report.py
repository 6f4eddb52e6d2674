"""loop_timing's reading of the controller's first-buffer-command report (diagnostics values, strings)."""
from leg_drop_trials.loop_timing import LoopFigures, _first_buffer_command, lockstep_answer_steps


def test_the_report_is_read_exactly_and_a_missing_or_bad_one_is_none():
    report = {'first_buffer_command': 'velocity -5.8658054881973145 10.619499356831874',
              'buffer_start_sample_time': '1.1'}
    mode, values, stamp = _first_buffer_command(report)
    assert mode == 'velocity' and values == (-5.8658054881973145, 10.619499356831874) and stamp == 1.1
    assert _first_buffer_command({'first_buffer_command': 'effort 1.5 -2.5', 'buffer_start_sample_time': '0.5'})[0] \
        == 'effort'
    for bad in ({}, None, {'first_buffer_command': '', 'buffer_start_sample_time': ''},
                {'first_buffer_command': 'velocity 1.0 2.0', 'buffer_start_sample_time': ''},
                {'first_buffer_command': 'position 1.0 2.0', 'buffer_start_sample_time': '1.0'},
                {'first_buffer_command': 'velocity one two', 'buffer_start_sample_time': '1.0'}):
        assert _first_buffer_command(bad) is None, bad


def test_lockstep_lateness_counts_from_the_trigger_sample_where_the_controller_reported_it():
    # The contact's first sample under the threshold: engaged a step after the contact, answered in the
    # trigger sample's own step -- not late.
    assert lockstep_answer_steps(LoopFigures(bag='', engage_steps=1, answer_steps=0)) == 0
    assert lockstep_answer_steps(LoopFigures(bag='', engage_steps=2, answer_steps=1)) == 1
    assert lockstep_answer_steps(LoopFigures(bag='', engage_steps=1)) == 1      # an older bag: as before
