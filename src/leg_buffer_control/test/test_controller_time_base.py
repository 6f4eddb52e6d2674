"""The controller's time base: a restarted source and a sample from the future must not blind it."""
import os
import sys

import numpy as np

from leg_buffer_control.controller import Phase

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: reuse the helpers next door
from test_controller import DT, G, KinematicLeg, make  # noqa: E402


def run(controller, t0, samples, clock, leg=None, fall_at=None, fall_samples=143, contact_force=300.0):
    """Samples from t0 on, every stream stamped alike; a drop from ``fall_at`` (sample index) if given.
    ``clock``: the receiver's clock is passed (it follows the stamps, as /clock does in the sim)."""
    leg = leg or KinematicLeg(controller)
    commands = []
    for i in range(samples):
        t = t0 + i * DT
        falling = fall_at is not None and fall_at <= i < fall_at + fall_samples
        loaded = fall_at is not None and i >= fall_at + fall_samples
        controller.on_imu(t, np.array([0.0, 0.0, 0.0 if falling else G]))
        controller.on_joint_state(t, leg.q, leg.qd, np.zeros(2))
        command = controller.on_force(t, contact_force if loaded else 0.0, t if clock else None)
        leg.apply(command)
        commands.append(command)
    return commands, leg


def phases(commands):
    return [c.phase for c in commands]


def test_a_restarted_source_is_resynchronised_and_the_next_drop_is_buffered():
    for clock in (True, False):
        c = make(strategy='velocity_planning')
        run(c, DT, 6012, clock)                              # the old run: up to 6.012 s, no drop
        commands, _ = run(c, DT, 500, clock, fall_at=20)     # sim time starts again from 0
        seen = phases(commands)
        assert Phase.BUFFERING in seen and Phase.FAULT not in seen, (clock, c.status())
        assert c.time_base_resyncs == 1
        first = 0.001 if clock else 0.004
        assert f'went back {6.012 - first:.3f} s (from 6.012 to {first:.3f} s)' in c.time_base_error
        assert 'the source restarted' in c.time_base_error
        # Without a clock the jump is confirmed by 3 samples, which are rejected; with one, none is.
        assert c.out_of_order_force == (0 if clock else 3)
        assert c.status()['time_base_resyncs'] == 1 and c.status()['time_base_error']


def test_a_restart_in_flight_faults_until_reset():
    c = make(strategy='velocity_planning')
    commands, leg = run(c, 2.0, 400, True, fall_at=20)
    assert commands[-1].phase == Phase.BUFFERING
    commands, _ = run(c, DT, 5, True, leg=leg)
    assert c.phase == Phase.FAULT and 'during BUFFERING' in c.fault_reason
    assert np.all(commands[-1].values == 0.0)
    commands, _ = run(c, 0.006, 50, True)       # fresh input does not clear it: the drop is gone
    assert c.phase == Phase.FAULT
    c.reset()
    commands, _ = run(c, 0.1, 500, True, fall_at=20)
    assert Phase.BUFFERING in phases(commands)


def test_one_sample_from_the_future_is_rejected_counted_and_the_drop_is_buffered():
    c = make(strategy='velocity_planning')
    run(c, DT, 1000, True)
    t = c.last_force_time
    hold = c.on_force(t + 1000.0, 0.0, t)
    assert hold.phase == Phase.IDLE and np.all(hold.values == 0.0)
    assert c.future_force == 1 and c.last_force_time == t
    assert 'ahead of the clock' in c.time_base_error
    commands, _ = run(c, t + DT, 500, True, fall_at=20)
    seen = phases(commands)
    assert Phase.BUFFERING in seen and Phase.FAULT not in seen, c.status()
    assert c.check_inputs(t + 0.5) is None            # no "joint states stale (999.999 s old)"
    assert c.status()['future_force'] == 1
    c.arm()                                           # a new trial: the error is acknowledged
    assert c.time_base_error == ''


def test_reset_starts_a_new_time_base_at_once():
    # Without a clock a first sample far ahead is taken as the time base (nothing to judge it by):
    # ~/reset must let the true stream in again at once, not after the jump is confirmed.
    c = make(strategy='velocity_planning')
    run(c, 1000.0, 10, False)
    c.reset()
    assert c.last_force_time is None
    commands, _ = run(c, DT, 500, False, fall_at=20)
    assert c.out_of_order_force == 0 and c.rejected['force'] == 0
    assert Phase.BUFFERING in phases(commands)
