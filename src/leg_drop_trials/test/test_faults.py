import math

import pytest

from leg_drop_trials.faults import (SENSOR_FAULTS, Fault, FaultSpec, commands_over_limits,
                                    max_command_step, missing, percentiles, sensor_fault,
                                    standstill_time)


def replace(item, value):
    return ('replaced', item, value)


def run(fault, items, start_at=2, dt=0.001):
    out = []
    for i, item in enumerate(items):
        if i == start_at:
            fault.start(i * dt)
        out.extend(fault.process(i * dt, item, replace))
    return out


def test_passes_everything_before_start_and_after_the_end():
    fault = Fault(sensor_fault('nan'))
    out = run(fault, list(range(10)))
    assert out[:2] == [0, 1] and out[5:] == [5, 6, 7, 8, 9]
    assert [o[0] for o in out[2:5]] == ['replaced'] * 3 and all(math.isnan(o[2]) for o in out[2:5])
    assert fault.affected == 3 and not fault.active


def test_dropout_drops_for_its_duration():
    fault = Fault(sensor_fault('dropout_20ms'))
    out = run(fault, list(range(40)), start_at=5)
    assert out == list(range(5)) + list(range(25, 40))
    assert fault.dropped == 20


def test_duplicate_and_swap_keep_every_item():
    fault = Fault(FaultSpec('d', 'force', 'duplicate', samples=2))
    assert run(fault, list(range(6))) == [0, 1, 2, 2, 3, 3, 4, 5]
    fault = Fault(FaultSpec('s', 'force', 'swap', samples=2))
    assert run(fault, list(range(8))) == [0, 1, 3, 2, 5, 4, 6, 7]
    assert sorted(run(Fault(sensor_fault('out_of_order')), list(range(40)))) == list(range(40))


def test_every_issue_fault_is_defined():
    assert {s.name for s in SENSOR_FAULTS} == {'nan', 'inf', 'out_of_range_burst', 'dropout_20ms',
                                               'duplicated', 'out_of_order'}
    with pytest.raises(KeyError, match='unknown fault'):
        sensor_fault('gremlins')


def test_metrics():
    limits = [10.0, 20.0]
    assert commands_over_limits([[1.0, 2.0], [10.0, -20.0]], limits) == 0
    assert commands_over_limits([[10.5, 0.0], [math.nan, 0.0], [0.0]], limits) == 3
    assert max_command_step([[0.0, 0.0], [0.5, -1.0], [0.4, -1.0]]) == pytest.approx(1.0)
    times = [0.0, 0.001, 0.002, 0.003, 0.004, 0.005, 0.006, 0.007]
    speeds = [[3.0, 1.0], [0.01, 0.0], [2.0, 0.0]] + [[0.01, 0.02]] * 5
    assert standstill_time(times, speeds, 0.0, 0.1, hold_samples=3) == 0.003
    assert standstill_time(times, speeds, 0.0, 0.001) is None
    assert missing([1, 2, 3, 4], [4, 2]) == 2
    stats = percentiles([float(i) for i in range(101)])
    assert stats['p50'] == 50.0 and stats['p99'] == 99.0 and stats['max'] == 100.0
