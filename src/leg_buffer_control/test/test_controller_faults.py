"""Dropouts, duplicated and out-of-order force samples: fault injection, core level."""
import os
import sys

import numpy as np

from leg_buffer_control.controller import Phase

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: reuse the helpers next door
from test_controller import DT, drop, make  # noqa: E402


def test_duplicated_and_out_of_order_force_stamps_are_rejected_and_counted():
    c = make(strategy='velocity_planning')
    commands, leg = drop(c, after=20)
    assert commands[-1].phase == Phase.BUFFERING
    t_last = c.last_force_time
    plan = commands[-1].values.copy()
    accepted = c.samples['force']
    duplicate = c.on_force(t_last, 5000.0)           # same stamp again (a duplicated delivery)
    older = c.on_force(t_last - 0.005, -5000.0)      # an old sample (out of order)
    assert c.duplicate_force == 1 and c.out_of_order_force == 1
    assert c.rejected['force'] == 2 and c.samples['force'] == accepted
    assert c.last_force_time == t_last
    # Neither is acted on: the plan simply continues (no spike from the bogus values).
    for command in (duplicate, older):
        assert command.phase == Phase.BUFFERING
        assert np.all(np.abs(command.values - plan) < 0.5)
    status = c.status()
    assert status['duplicate_force'] == 1 and status['out_of_order_force'] == 1


def test_dropout_mid_buffer_faults_holds_and_resumes_when_data_returns():
    c = make(strategy='velocity_planning')
    commands, leg = drop(c, after=30)
    assert c.phase == Phase.BUFFERING and c.config.input_timeout <= 0.015
    t_last = c.last_force_time
    # The force stream stops; the staleness timer checks every millisecond.
    t, hold = t_last, None
    while hold is None:
        t += DT
        hold = c.check_inputs(t)
    assert hold.phase == Phase.FAULT and np.all(hold.values == 0.0)
    assert t - t_last <= c.config.input_timeout + DT + 1e-9     # within 20 ms of the dropout
    assert 'foot force stale' in c.fault_reason
    # 20 ms after the last sample the data returns: the controller is back in BUFFERING at once.
    t_back = t_last + 0.020
    c.on_joint_state(t_back, leg.q, leg.qd, np.zeros(2))
    resumed = c.on_force(t_back, 300.0)
    assert resumed.phase == Phase.BUFFERING and c.fault_recoveries == 1 and c.fault_reason == ''
    assert np.all(np.abs(resumed.values) <= np.asarray(c.leg.velocity_limit))


def test_without_recovery_a_dropout_fault_waits_for_reset():
    c = make(strategy='velocity_planning', recover_on_fresh_input=False)
    commands, leg = drop(c, after=30)
    t_last = c.last_force_time
    assert c.check_inputs(t_last + 0.05).phase == Phase.FAULT
    c.on_joint_state(t_last + 0.06, leg.q, leg.qd, np.zeros(2))
    assert c.on_force(t_last + 0.06, 300.0).phase == Phase.FAULT
    assert c.reset()[0] and c.phase == Phase.IDLE


def test_a_fault_that_is_not_a_dropout_does_not_clear_itself():
    c = make()
    c.arm()
    c.on_imu(0.0, [0.0, 0.0, 9.81])
    c.on_force(0.0, 0.0)
    assert c.on_force(0.001, 500.0).phase == Phase.FAULT   # touchdown before any joint state
    c.on_joint_state(0.002, [-0.5, 1.0], [0.0, 0.0])
    assert c.on_force(0.002, 500.0).phase == Phase.FAULT
    assert c.fault_recoveries == 0
