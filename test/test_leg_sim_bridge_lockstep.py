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
