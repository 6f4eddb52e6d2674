"""StampGuard: duplicates and swaps rejected, a restart resynchronised, a future stamp never adopted."""
import pytest

from leg_common.stamp_guard import (ACCEPTED, DUPLICATE, FUTURE, OUT_OF_ORDER, RESYNC_BACK, RESYNC_FORWARD,
                                    StampGuard)

DT = 0.001


def run(guard, times, clock=False):
    return [guard.check(t, t if clock else None) for t in times]


def test_increasing_stamps_and_gaps_within_the_lead_are_accepted():
    guard = StampGuard(max_lead=1.0)
    assert run(guard, [0.001, 0.002, 0.5, 1.4]) == [ACCEPTED] * 4
    assert guard.last == 1.4


def test_duplicates_and_swaps_are_rejected_and_the_time_base_kept():
    guard = StampGuard()
    run(guard, [i * DT for i in range(1, 11)])
    assert guard.check(0.010) == DUPLICATE
    assert guard.check(0.009) == OUT_OF_ORDER
    # Ten swapped pairs: each late one is rejected, the stream goes on (never a resync).
    verdicts = []
    for i in range(11, 31, 2):
        verdicts += run(guard, [(i + 1) * DT, i * DT])
    assert verdicts == [ACCEPTED, OUT_OF_ORDER] * 10
    assert guard.counts[RESYNC_BACK] == 0 and guard.last == pytest.approx(0.030)
    # Twenty duplicates of one sample: rejected, never mistaken for a new stream.
    assert run(guard, [0.030] * 20) == [DUPLICATE] * 20 and guard.counts[RESYNC_BACK] == 0


def test_a_restart_seen_on_the_clock_resynchronises_at_once():
    guard = StampGuard(max_lead=1.0)
    run(guard, [i * DT for i in range(1, 6013)], clock=True)       # ran to 6.012 s
    assert guard.check(0.001, now=0.001) == RESYNC_BACK
    assert guard.last_resync.previous == pytest.approx(6.012) and guard.last_resync.stamp == 0.001
    assert 'went back 6.011 s' in guard.last_resync.describe('foot force')
    assert run(guard, [0.002, 0.003], clock=True) == [ACCEPTED, ACCEPTED]


def test_a_restart_without_a_clock_is_confirmed_by_the_stream():
    guard = StampGuard(max_lead=1.0, confirm_samples=3)
    run(guard, [i * DT for i in range(1, 6013)])
    verdicts = run(guard, [0.001, 0.002, 0.003, 0.004, 0.005])
    assert verdicts == [OUT_OF_ORDER] * 3 + [RESYNC_BACK, ACCEPTED]
    # A restart shorter than the lead (the old run was short): the same.
    guard = StampGuard(max_lead=1.0)
    run(guard, [0.1, 0.2, 0.3])
    assert run(guard, [0.01, 0.02, 0.03, 0.04]) == [OUT_OF_ORDER] * 3 + [RESYNC_BACK]


def test_a_clock_that_went_back_but_a_stamp_that_did_not_is_still_rejected():
    # The stream is ahead of the receiver's clock, and so is this sample: a late sample of the old run,
    # not a new stream.
    guard = StampGuard(max_lead=1.0)
    run(guard, [5.0, 5.001])
    assert guard.check(4.0, now=4.5) == OUT_OF_ORDER


def test_a_sample_from_the_future_is_rejected_and_never_becomes_the_time_base():
    guard = StampGuard(max_lead=1.0)
    run(guard, [i * DT for i in range(1, 101)], clock=True)
    assert guard.check(1000.1, now=0.1) == FUTURE
    assert guard.last == pytest.approx(0.1) and guard.last_future == 1000.1
    assert run(guard, [0.101, 0.102], clock=True) == [ACCEPTED, ACCEPTED]
    # A steady stream from the future is rejected sample by sample while the clock says so.
    guard = StampGuard(max_lead=1.0)
    run(guard, [0.1])
    assert [guard.check(1000.0 + i * DT, now=0.1 + i * DT) for i in range(10)] == [FUTURE] * 10
    assert guard.counts[FUTURE] == 10 and guard.last == 0.1


def test_without_a_clock_one_future_sample_is_rejected_a_lasting_jump_adopted():
    guard = StampGuard(max_lead=1.0, confirm_samples=3)
    run(guard, [0.001, 0.002])
    assert guard.check(1000.0) == FUTURE
    assert run(guard, [0.003, 0.004]) == [ACCEPTED, ACCEPTED]
    # A long pause of the source (its clock went on): the first samples wait for confirmation.
    assert run(guard, [10.0, 10.001, 10.002, 10.003]) == [FUTURE] * 3 + [RESYNC_FORWARD]
    assert 'jumped forward' in guard.last_resync.describe('load-cell')


def test_a_clock_that_has_not_started_is_ignored():
    guard = StampGuard(max_lead=1.0)
    assert guard.check(6.0, now=0.0) == ACCEPTED        # sim time before the first /clock reads 0


def test_reset_forgets_the_time_base():
    guard = StampGuard()
    run(guard, [5.0])
    guard.reset()
    assert guard.check(0.001) == ACCEPTED


@pytest.mark.parametrize('kwargs', [{'max_lead': 0.0}, {'confirm_samples': 0}])
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        StampGuard(**kwargs)
