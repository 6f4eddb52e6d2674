"""A manually recorded trial whose sim bridge free-ran after the release is marked by trial_report.

The README's manual recipe (bridge in lockstep, force driver, controller, recorder, ~/drop), plus the
bridge's /leg_sim_bridge/state in the recording. The controller is stopped (SIGSTOP) just after the
release for longer than lockstep.timeout: the bridge free-runs on the wall clock and the leg lands
unbuffered. Before, trial_report analysed such a bag as any other (1428 N instead of 598 N, no word);
now it reads the bridge's state and diagnostics in the bag and marks the trial [free-running]. The
lockstep bags of test/test_bag_integrity.py are the control: no flag there.
"""
from __future__ import annotations

import json
import signal
import subprocess

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import TimeReference

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
STALL = 1.5      # [s wall] controller stopped at least this long: > lockstep.timeout (0.5 s, config/sim.yaml)
LANDED = 0.3     # [s sim] after the release: the foot is down and the impact over


def test_a_bridge_that_free_ran_after_the_release_is_marked(start_node, ros_probe, tmp_path):
    bag = tmp_path / 'manual'
    states = ros_probe.collect('/leg_sim_bridge/state', TimeReference, STATE_QOS)
    clock = ros_probe.collect('/clock', Clock, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))

    def sim_time() -> float:
        return clock[-1].clock.sec + clock[-1].clock.nanosec * 1e-9 if clock else 0.0
    recorder = start_node('trial_recorder', '--ros-args', '-p', 'use_sim_time:=true', '-p', f'bag_path:={bag}',
                          '-p', 'trial.strategy:=velocity_planning', '-p',
                          'topics:=["*", "/leg_sim_bridge/state"]')
    start_node('force_sensor_driver', '--ros-args', '-p', 'use_sim_time:=true')
    controller = start_node('buffer_controller', '--ros-args', '-p', 'use_sim_time:=true',
                            '-p', 'strategy:=velocity_planning')
    bridge = start_node('leg_sim_bridge')
    # Lockstep established (the bridge free-runs until the loop answers, then settles into lockstep).
    assert ros_probe.spin_until(lambda: states and states[-1].source == 'lockstep', 60.0), \
        [s.source for s in states]
    # The recorder records the bridge's state too (it may take a while to start on a loaded machine).
    assert ros_probe.spin_until(lambda: ros_probe.node.count_subscribers('/leg_sim_bridge/state') >= 2, 120.0)
    assert ros_probe.spin_until(lambda: states[-1].source == 'lockstep', 30.0), [s.source for s in states]
    ros_probe.spin_for(1.0)
    response = ros_probe.call('/leg_sim_bridge/drop')
    assert response.success, response.message
    controller.send(signal.SIGSTOP)
    try:
        assert ros_probe.spin_until(lambda: states[-1].source == 'free_run', 10.0), [s.source for s in states]
        ros_probe.spin_for(STALL)
        # Stalled until the free-running physics is past the landing (~0.14 s fall at 100 mm).
        released = states[-1].time_ref.sec + states[-1].time_ref.nanosec * 1e-9
        assert ros_probe.spin_until(lambda: sim_time() > released + LANDED, 300.0), (sim_time(), released)
    finally:
        controller.send(signal.SIGCONT)
    # Failed once in a full suite (2026-12-25: no lockstep within 30 s of the SIGCONT; 6 of 6 passed alone,
    # 3 of them under a busy loop per core): the nodes' own account of it, for the next time.
    assert ros_probe.spin_until(lambda: states[-1].source == 'lockstep', 30.0), (
        [s.source for s in states], 'bridge:\n' + bridge.output()[-3000:],
        'controller:\n' + controller.output()[-3000:])
    ros_probe.spin_for(1.0)
    assert recorder.stop(signal.SIGINT, timeout=30.0) == 0
    result = subprocess.run(['trial_report', str(bag), '--drop-height', '0.1', '--output', str(tmp_path / 'r')],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    assert 'velocity_planning [free-running]' in result.stdout, result.stdout[-3000:]
    assert 'the sim bridge free-ran (lost lockstep)' in result.stderr, result.stderr[-3000:]
    summary = json.loads((tmp_path / 'r' / 'summary.json').read_text())
    trial = summary['trials'][0]
    assert trial['flags'] == ['free-running']
    assert trial['peak_force'] is not None, trial['notes']       # the landing is in the bag
    report = (tmp_path / 'r' / 'report.md').read_text()
    assert 'NOT A LOCKSTEP TRIAL' in report and '[free-running]' in report
