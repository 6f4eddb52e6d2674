"""Garbage on the load-cell input and on /foot_force during a real drop trial.

The node processes run as on the robot (the bridge in realtime mode), a relay in the probe injects
one fault from ``leg_drop_trials.faults`` 50 ms into the buffer. Timing figures (how fast FAULT
comes) are measured by bench/fault_injection.py; here the behaviour is checked with a margin.
Core-level cases: src/leg_buffer_control/test/test_controller_faults.py; the driver's rejection of
non-finite volts: test/test_force_sensor_driver_node.py.
"""
from __future__ import annotations

import os
import sys

import pytest

from leg_common.leg_config import LEG_PARAMS, leg_config
from leg_common.config import load_config

from leg_drop_trials.faults import (Fault, FaultSpec, commands_over_limits, max_command_step,
                                    sensor_fault)

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: the harness next door
from reliability_harness import FaultTrial  # noqa: E402

LIMITS = list(leg_config(load_config(LEG_PARAMS, 'buffer_controller', ('leg.yaml',))).velocity_limit)
# Between two samples the planned joint rates change by well under 0.5 rad/s; a command acting on a
# bad sample (a 10 kV burst, a replayed old sample) would jump.
MAX_STEP = 1.0


def log(trial, name):
    with open(trial.processes[name].log_path, encoding='utf-8', errors='replace') as stream:
        return stream.read()


def run_fault(tmp_path, ros_domain, spec, after=0.5, extra=None):
    fault = Fault(spec)
    with FaultTrial(tmp_path / spec.name, ros_domain, fault=fault, extra=extra) as trial:
        trial.start()
        trial.drop(fault_delay=0.05)
        trial.wait(lambda: fault.started_at is not None and not fault.active, 60.0, 'the fault')
        trial.wait_sim(after)
        trial.finish()
    return trial, fault


@pytest.mark.parametrize('name', ['nan', 'inf', 'out_of_range_burst', 'duplicated', 'out_of_order'])
def test_bad_samples_never_reach_the_commands(tmp_path, ros_domain, name):
    # input_timeout 50 ms here: a stall of the loaded machine (the probe's relays add two hops) must
    # not be taken for the fault under test; the dropout tests below keep the 10 ms default.
    trial, fault = run_fault(tmp_path, ros_domain, sensor_fault(name),
                             extra={'buffer_controller': ['input_timeout:=0.05']})
    start = trial.events['fault_start_sim']
    commands = trial.commands_between(trial.buffering_sim)
    assert len(commands) > 100
    assert commands_over_limits(commands, LIMITS) == 0
    # No spike in the buffer around the fault: only the touchdown step and the end of the plan
    # (BUFFERING -> HOLD, back to 0) may jump.
    phases = trial.phases_after(trial.buffering_sim, trial.events['end_sim'])
    end = next((w for w, p in phases if p != 'BUFFERING'), float('inf'))
    around = trial.commands_between(start - 0.01, min(end, start + 0.2) - 0.003)   # sim s
    assert len(around) > 20 and max_command_step(around) < MAX_STEP, around
    # The buffer was not interrupted by a bad sample: BUFFERING, then HOLD when the plan ends.
    assert [p for _, p in phases][:2] == ['BUFFERING', 'HOLD'], phases
    assert 'FAULT' not in [p for _, p in phases]
    assert fault.affected >= fault.spec.samples
    for name_, process in trial.processes.items():
        assert process.poll() is not None        # stopped by the harness, not crashed
    if name in ('nan', 'inf'):
        assert 'rejected non-finite load-cell sample' in log(trial, 'force_sensor_driver')
    if name in ('duplicated', 'out_of_order'):
        assert 'duplicated or out of order' in log(trial, 'buffer_controller')


@pytest.mark.parametrize('duration', [0.020, 0.100])
def test_dropout_holds_reports_fault_and_recovers(tmp_path, ros_domain, duration):
    spec = FaultSpec(f'dropout_{duration * 1000:.0f}ms', 'voltage', 'drop', duration=duration)
    trial, fault = run_fault(tmp_path, ros_domain, spec)
    start, end = trial.events['fault_start_sim'], trial.events['fault_end_sim']
    commands = trial.commands_between(trial.buffering_sim)
    assert commands_over_limits(commands, LIMITS) == 0
    phases = trial.phases_after(start, trial.events['end_sim'])
    names = [p for _, p in phases]
    if duration >= 0.1:
        # 100 ms without data: FAULT well before the data returns (within 20 ms on an idle
        # machine; bench/fault_injection.py measures it), the hold is published, then back.
        fault_at = next(w for w, p in phases if p == 'FAULT')
        assert fault_at < end, (fault_at - start, phases)
        # The zero hold goes out with the FAULT (before the data returns; a sample that was still
        # in the pipeline may clear it once more before, on a loaded machine).
        held = trial.commands_between(fault_at - 0.005, end - 1e-6)
        assert [0.0, 0.0] in held, held
    if 'FAULT' in names:
        after_fault = names[names.index('FAULT') + 1:]
        assert after_fault and after_fault[0] in ('BUFFERING', 'HOLD'), phases   # recovered
    # The loop runs on after the dropout: commands for the samples after it, not a standing hold.
    assert len(trial.commands_between(end + 0.05, trial.events['end_sim'])) > 100
