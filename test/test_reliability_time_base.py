"""The controller must not be blinded by a time base that jumps (real processes, see reliability_harness).

- leg_sim_bridge restarted under a running force driver and controller: its sim time starts again
  from 0, every sample after it is stamped earlier than the last one before it. Without a resync the
  controller rejected them all as out of order (the drop ran unbuffered, diagnostics only WARN);
- one /foot_force stamped 1000 s ahead of the clock: adopted as the time base, every true sample
  after it was rejected as old and the controller FAULTed on "joint states stale (999.999 s old)".
In both cases the next drop must be buffered, with an ERROR (log and /diagnostics) naming what
happened. The decisions themselves are tested on the cores: src/leg_common/test/test_stamp_guard.py,
src/leg_buffer_control/test/test_controller_time_base.py, src/force_sensor_driver/test/test_sensor_core.py.
"""
from __future__ import annotations

import os
import signal
import sys

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped

from leg_common.processes import NodeProcess

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: the helper next door
from reliability_harness import FaultTrial  # noqa: E402

RUN_BEFORE_RESTART = 1.5    # [s sim] longer than max_stamp_lead (1 s): the restart goes back further


def buffered_drop(trial):
    """Drop; the phases from the release to the end of the trial."""
    released = trial.record.sim_time
    trial.drop(fault_delay=None)
    trial.wait_sim(0.5)
    trial.finish()
    return [p for _, p in trial.phases_after(released, trial.events['end_sim'])]


def assert_buffered(phases, log):
    """The drop was buffered. (At 0.1 x real time on two loaded cores the harness's controller flaps
    FAULT <-> running on its 10 ms staleness timer, recovering each time: those FAULTs are expected and
    not what this test is about; a FAULT that stays - a time base the controller cannot use - is.)"""
    assert 'BUFFERING' in phases, (phases, log[-3000:])
    assert 'phase FALLING -> BUFFERING' in log or 'phase ARMED -> BUFFERING' in log, log[-3000:]
    assert 'during BUFFERING' not in log and 'during FALLING' not in log, log[-3000:]


def controller_errors(trial) -> list[str]:
    return [m for _, name, level, m in trial.record.diagnostics
            if name.startswith('buffer_controller') and bytes(level) == bytes([2])]


def test_a_restarted_bridge_resynchronises_the_controller_and_the_drop_is_buffered(tmp_path, ros_domain):
    with FaultTrial(tmp_path / 'restart', ros_domain) as trial:
        trial.start()
        trial.wait(lambda: trial.record.sim_time >= RUN_BEFORE_RESTART, 120.0, 'sim time to run on')
        before = trial.record.sim_time
        bridge = trial.processes['leg_sim_bridge']
        assert bridge.stop(signal.SIGINT, timeout=30.0) == 0
        trial.processes['leg_sim_bridge'] = NodeProcess(
            trial.command('leg_sim_bridge'), trial.env, os.path.join(trial.log_dir, 'leg_sim_bridge-restarted.log'))
        commands = len(trial.record.commands)
        trial.wait(lambda: trial.record.sim_time is not None and trial.record.sim_time < before
                   and len(trial.record.commands) > commands + 100, 60.0, 'the restarted bridge in the loop')
        phases = buffered_drop(trial)
    log = trial.processes['buffer_controller'].output()
    assert_buffered(phases, log)
    assert 'stamps went back' in log and 'the source restarted' in log, log[-3000:]
    errors = controller_errors(trial)
    assert any('stamps went back' in m for m in errors), errors
    # The driver saw its load-cell stamps go back too and said so.
    driver = trial.processes['force_sensor_driver'].output()
    assert 'load-cell stamps went back' in driver, driver[-3000:]


def test_one_force_sample_from_the_future_is_rejected_and_the_drop_is_buffered(tmp_path, ros_domain):
    with FaultTrial(tmp_path / 'future', ros_domain) as trial:
        trial.start()
        now = trial.record.sim_time
        future = now + 1000.0
        message = WrenchStamped()
        message.header.frame_id = 'foot_load_cell'
        message.header.stamp = Time(sec=int(future), nanosec=int((future % 1.0) * 1e9))
        message.wrench.force.z = 0.0
        trial._force_out.publish(message)
        trial.wait_sim(0.1)
        phases = buffered_drop(trial)
    log = trial.processes['buffer_controller'].output()
    assert_buffered(phases, log)
    assert 'joint states stale (99' not in log
    assert 'ahead of the clock, rejected' in log, log[-3000:]
    assert any('ahead of the clock' in m for m in controller_errors(trial)), controller_errors(trial)
