"""Hand-shake and wall-clock pacing of the bridge, without ROS (its command checks: leg_common.joint_command)."""
from __future__ import annotations

import pytest

from leg_sim_bridge.lockstep import FREE_RUN, LOCKSTEP, MAX_CATCH_UP_STEPS, RESYNC, Handshake, Pacer


def test_lockstep_steps_once_per_command_then_free_runs_without_one():
    handshake = Handshake(timeout=0.5, resync_quiet=0.02)
    handshake.published(0.0)
    assert handshake.on_command(0.001) is True          # the answer to the last sample: step
    handshake.published(0.0012)
    assert handshake.on_tick(0.4) is None               # still waiting (within the timeout)
    assert handshake.on_tick(0.71) == FREE_RUN          # no controller
    assert handshake.state == FREE_RUN and handshake.free_run_entries == 1


def test_before_the_first_answer_the_wait_is_the_short_first_answer_timeout():
    """A first sample the loop never saw (its subscription matched after it went out) costs
    first_answer_timeout, not timeout; once the loop has answered, a stall gets the full timeout."""
    handshake = Handshake(timeout=5.0, resync_quiet=0.25, first_answer_timeout=0.2)
    handshake.published(0.0)
    assert handshake.on_tick(0.15) is None
    assert handshake.on_tick(0.21) == FREE_RUN
    assert handshake.on_command(0.3) is False and handshake.state == RESYNC
    assert handshake.on_tick(0.56) == LOCKSTEP
    handshake.published(0.56)
    assert handshake.on_command(0.561) is True
    handshake.published(0.562)
    assert handshake.on_tick(0.562 + 4.9) is None       # answered once: the full timeout applies
    assert handshake.on_tick(0.562 + 5.01) == FREE_RUN
    assert handshake.free_run_entries == 2
    assert Handshake(timeout=0.5, resync_quiet=0.02).waiting_limit() == 0.5   # default: no shorter wait


def test_commands_coming_back_resync_before_lockstep():
    handshake = Handshake(timeout=0.5, resync_quiet=0.02)
    handshake.published(0.0)
    handshake.on_tick(1.0)
    assert handshake.on_command(1.001) is False         # no step on a command while free-running
    assert handshake.state == RESYNC
    assert handshake.on_command(1.005) is False         # a stale answer still in flight
    assert handshake.on_tick(1.02) is None              # not quiet for long enough yet
    assert handshake.on_tick(1.026) == LOCKSTEP
    handshake.published(1.026)
    assert handshake.on_command(1.027) is True


def test_pacer_schedules_on_the_wall_clock_and_reanchors_after_a_stall():
    pacer = Pacer(0.001)
    pacer.start(10.0)
    assert pacer.due(10.0) == 1
    pacer.took()
    assert pacer.due(10.0005) == 0
    assert pacer.scheduled() == pytest.approx(10.001)
    assert pacer.due(10.0031) == 3                       # late: catch up
    for _ in range(3):
        pacer.took()
    assert pacer.due(11.0) == 1                          # stalled for a second: no burst
    assert pacer.origin == 11.0 and MAX_CATCH_UP_STEPS < 1000


def test_pacer_before_its_start_schedules_nothing():
    """The bridge's pacing thread, woken at shutdown while lockstep never broke (the pacer never
    started), asks for the next deadline: no step is due, and no TypeError."""
    pacer = Pacer(0.001)
    assert pacer.scheduled() == float('-inf')
    assert pacer.due(5.0) == 1 and pacer.scheduled() == pytest.approx(5.0)


def test_a_requested_resync_pauses_until_quiet_then_lockstep_with_the_new_quiet():
    """What a run-time set of lockstep.resync_quiet does (leg_drop): answers still in flight are taken
    without a step, and lockstep resumes only after the new quiet."""
    handshake = Handshake(timeout=0.5, resync_quiet=0.02)
    handshake.published(0.0)
    assert handshake.on_command(0.001) is True
    handshake.resync(0.002, resync_quiet=0.25)
    assert handshake.state == RESYNC and handshake.resync_quiet == 0.25
    assert handshake.on_command(0.003) is False          # a stale answer: no step
    assert handshake.on_tick(0.2) is None                # the old 20 ms quiet would have resumed here
    assert handshake.on_tick(0.254) == LOCKSTEP
    assert handshake.free_run_entries == 0


def test_step_answers_count_the_steps_that_ran_without_the_answer_to_their_sample():
    """Realtime: a command received after a sample went out answers it; the step that takes none runs
    on the older command (that answer acts a step late), and a command sent before the sample answers an
    older one. From the touchdown, the first step run on a buffer command counts how many steps the
    buffer needed to act: 1 when the touchdown sample's own answer drove the next step."""
    from leg_sim_bridge.lockstep import StepAnswers
    answers = StepAnswers()
    step = 0.001
    ms = 1_000_000
    answers.sample_out(10 * ms, 0.100, in_contact=False)        # falling
    answers.command_received(10 * ms + 300_000)                 # 0.3 ms later: in time
    answers.step_taken(0.100, step, commanding=False)
    answers.sample_out(11 * ms, 0.101, in_contact=True)         # touchdown sample
    answers.command_received(11 * ms - 100_000)                 # sent before it: an older answer
    answers.step_taken(0.101, step, commanding=True)            # ran without its answer
    answers.sample_out(12 * ms, 0.102, in_contact=True)
    answers.command_received(12 * ms + 500_000)
    answers.command_received(12 * ms + 700_000)                 # a second one: the first counts
    answers.step_taken(0.102, step, commanding=True)
    figures = answers.figures()
    assert figures['answers_in_step_since_release'] == 2
    assert figures['answers_missed_step_since_release'] == 1
    assert figures['answer_ms_p50'] == pytest.approx(0.4)
    # touchdown at 0.101; its answer missed the step from 0.101, the buffer acts from the step at 0.102,
    # seen in the sample at 0.103: two steps after the touchdown sample (lockstep: one).
    assert figures['touchdown_to_buffer_applied_steps'] == 2


def test_step_answers_take_the_touchdown_after_the_fall_not_the_standing_contact():
    from leg_sim_bridge.lockstep import StepAnswers
    answers = StepAnswers()
    answers.sample_out(1, 0.0, in_contact=True)                 # standing before the release
    answers.command_received(2)
    answers.step_taken(0.0, 0.001, commanding=True)
    assert 'touchdown_to_buffer_applied_steps' not in answers.figures()
    answers.sample_out(3, 0.001, in_contact=False)
    answers.command_received(4)
    answers.step_taken(0.001, 0.001, commanding=False)
    answers.sample_out(5, 0.002, in_contact=True)
    answers.command_received(6)
    answers.step_taken(0.002, 0.001, commanding=True)
    assert answers.figures()['touchdown_to_buffer_applied_steps'] == 1


def test_a_buffer_command_acts_also_in_a_step_its_successor_missed():
    """The touchdown sample's answer comes late, the next sample's answer misses its step: the step
    still runs on the buffer's (newest, non-zero) command, so the buffer acts from the first step after a
    command received since the touchdown sample went out."""
    from leg_sim_bridge.lockstep import StepAnswers
    answers = StepAnswers()
    answers.sample_out(10, 0.100, in_contact=False)
    answers.step_taken(0.100, 0.001, commanding=False)
    answers.sample_out(20, 0.101, in_contact=True)              # touchdown
    answers.step_taken(0.101, 0.001, commanding=False)          # no answer yet: the fall's zero command
    answers.sample_out(30, 0.102, in_contact=True)
    answers.command_received(25)                                # the touchdown answer, late
    answers.step_taken(0.102, 0.001, commanding=True)           # ran without 0.102's own answer
    figures = answers.figures()
    assert figures['answers_missed_step_since_release'] == 3
    assert figures['touchdown_to_buffer_applied_steps'] == 2
