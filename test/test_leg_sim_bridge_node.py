"""leg_sim_bridge as a real process, talking to this test process over real topics."""
from __future__ import annotations

import math
import signal
import subprocess
import sys

import pytest

from leg_common.testing import wait_until

WAIT = 30.0      # generous: the machine is shared


class Peer:
    """The test side: subscribes to everything the bridge publishes, commands it, calls services."""

    def __init__(self, context, answer_with=None, topics=None):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from geometry_msgs.msg import Vector3Stamped
        from std_msgs.msg import Float64MultiArray
        from std_srvs.srv import Trigger

        self.node = rclpy.create_node('bridge_test_peer', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.received = {name: [] for name in
                         ('clock', 'joints', 'imu', 'voltage', 'wrench', 'odometry', 'diagnostics')}
        for name, topic, kind in (('clock', '/clock', Clock), ('joints', '/joint_states', JointState),
                                  ('imu', '/imu', Imu), ('voltage', '/foot_load_cell/voltage', Vector3Stamped),
                                  ('wrench', '/sim/foot_contact_wrench', WrenchStamped),
                                  ('odometry', '/sim/hip_odometry', Odometry),
                                  ('diagnostics', '/diagnostics', DiagnosticArray)):
            if topics is not None and name not in topics:
                continue
            self.node.create_subscription(kind, topic, self._keeper(name), qos)
        self.velocity = self.node.create_publisher(Float64MultiArray,
                                                   '/leg_velocity_controller/commands', qos)
        self.effort = self.node.create_publisher(Float64MultiArray,
                                                 '/leg_effort_controller/commands', qos)
        self.drop_client = self.node.create_client(Trigger, '/leg_sim_bridge/drop')
        self.reset_client = self.node.create_client(Trigger, '/leg_sim_bridge/reset')
        self.answer_with = answer_with       # f(odometry message) -> [hip, knee] or None
        self.Float64MultiArray, self.Trigger = Float64MultiArray, Trigger

    def _keeper(self, name):
        def keep(message):
            self.received[name].append(message)
            if name == 'odometry' and self.answer_with is not None:
                command = self.answer_with(message)
                if command is not None:
                    self.command(command)
        return keep

    def command(self, values, effort=False):
        (self.effort if effort else self.velocity).publish(self.Float64MultiArray(data=list(values)))

    def spin_until(self, predicate, timeout=WAIT) -> bool:
        return wait_until(predicate, timeout, spin=lambda: self.executor.spin_once(timeout_sec=0.01))

    def call(self, client):
        assert client.wait_for_service(timeout_sec=WAIT)
        future = client.call_async(self.Trigger.Request())
        assert self.spin_until(future.done)
        return future.result()

    def diagnostic(self, component):
        """The newest status of the bridge's ``component`` and its values."""
        for array in reversed(self.received['diagnostics']):
            for status in array.status:
                if status.name == f'leg_sim_bridge: {component}':
                    return status, {kv.key: kv.value for kv in status.values}
        return None, {}

    def close(self):
        self.node.destroy_node()


def stamp_ns(message) -> int:
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec


@pytest.fixture
def peer(ros_context):
    peer = Peer(ros_context)
    yield peer
    peer.close()


def start_bridge(start_node, *params):
    args = ['--ros-args', '-p', 'diagnostics_period:=0.2']
    for param in params:
        args += ['-p', param]
    return start_node('leg_sim_bridge', *args)


def test_publishes_every_stream_in_order_and_stands_still(start_node, peer):
    # The ideal motor stands still at the start pose; the datasheet actuator's velocity hold creeps
    # (test_leg_sim_bridge_realism.py::test_the_mit_velocity_hold_creeps_under_the_standing_load).
    # Free-running at a quarter of real time: this peer takes all seven streams, and at 1 kHz that is
    # more than one rclpy process takes (about 5,000 callbacks/s); the writers' histories (/clock keeps
    # 10) would then drop the very samples the stamp check below compares.
    bridge = start_bridge(start_node, 'actuator.model:=ideal', 'realtime_factor:=0.25')
    assert peer.spin_until(lambda: len(peer.received['odometry']) >= 600), bridge.output()
    joints = peer.received['joints'][-1]
    assert list(joints.name) == ['hip_joint', 'knee_joint', 'rail_joint']
    assert joints.position[0] == pytest.approx(-math.pi / 6, abs=1e-3)
    assert joints.position[1] == pytest.approx(math.pi / 3, abs=1e-3)
    imu = peer.received['imu'][-1]
    assert imu.header.frame_id == 'hip'
    assert imu.linear_acceleration.z == pytest.approx(9.81, abs=0.1)
    assert peer.received['voltage'][-1].header.frame_id == 'foot_load_cell'
    wrench = peer.received['wrench'][-1]
    assert wrench.header.frame_id == 'world'
    assert wrench.wrench.force.z == pytest.approx(186.4, rel=0.01)
    by_stamp = {stamp_ns(j): j for j in peer.received['joints']}
    odometry = peer.received['odometry'][-10]
    assert odometry.pose.pose.position.z == pytest.approx(by_stamp[stamp_ns(odometry)].position[2])
    # every step's sensors carry the step's sim time, also sent on /clock for that step
    clocks = {c.clock.sec * 10**9 + c.clock.nanosec for c in peer.received['clock']}
    for name in ('joints', 'imu', 'voltage', 'wrench', 'odometry'):
        stamps = [stamp_ns(m) for m in peer.received[name]]
        assert all(b > a for a, b in zip(stamps, stamps[1:])), name
        assert set(stamps[:-5]) <= clocks, name
    # no controller: free-running, reported as a warning; the watchdog holds the joints
    assert peer.spin_until(lambda: peer.diagnostic('physics')[1].get('state') == 'free_run')
    status, _ = peer.diagnostic('commands')
    assert status.level == b'\x01' and 'joints held' in status.message
    assert bridge.stop(signal.SIGINT) == 0


@pytest.mark.parametrize('lead_steps', [0, 1])
def test_lockstep_one_step_per_command_and_same_trial_twice(start_node, peer, lead_steps):
    touchdown_height = 0.5196 + 0.015

    state = {'in_contact_steps': 0, 'answered': 0, 'airborne': False}

    def controller(odometry):
        # A deterministic function of the trial's samples only: hold in the air, flex the knee for
        # 100 steps after touchdown, hold again. Contact steps count only once the drop has lifted
        # the foot: the steps the leg stands before the bridge answers the drop call (its services
        # are answered every 20 ms of wall time, more steps under load) must not count, or the
        # flex would start part-spent and the two trials differ by the machine's load.
        state['answered'] += 1
        height = odometry.pose.pose.position.z
        if height > touchdown_height + 0.05:
            state['airborne'] = True
        if state['airborne'] and height < touchdown_height:
            state['in_contact_steps'] += 1
        knee = 2.0 if 0 < state['in_contact_steps'] <= 100 else 0.0
        return [0.0, knee]

    peer.answer_with = controller
    bridge = start_bridge(start_node, 'lockstep.timeout:=3.0', f'lockstep.lead_steps:={lead_steps}')
    assert peer.spin_until(lambda: peer.diagnostic('physics')[1].get('state') == 'lockstep'
                           and state['answered'] > 200), bridge.output()

    def trial(load: bool):
        burners = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                   for _ in range(2 if load else 0)]
        try:
            state['in_contact_steps'], state['airborne'] = 0, False
            response = peer.call(peer.drop_client)
            assert response.success, response.message
            start = len(peer.received['wrench'])
            assert peer.spin_until(lambda: len(peer.received['wrench']) >= start + 500)
        finally:
            for burner in burners:
                burner.kill()
                burner.wait()
        wrenches = peer.received['wrench'][start:start + 500]
        stamps = [stamp_ns(w) for w in wrenches]
        # lockstep: every step 1 ms after the previous one, none skipped or repeated
        assert all(b - a == 1_000_000 for a, b in zip(stamps, stamps[1:]))
        return max(w.wrench.force.z for w in wrenches)

    first = trial(load=False)
    second = trial(load=True)
    assert first > 500.0                      # an impact happened
    assert second == pytest.approx(first, rel=0.005)
    # exactly one step per answered sample: as many samples as answers (+ the one in flight)
    peer.answer_with = None
    assert peer.spin_until(lambda: False, timeout=0.5) is False
    assert len(peer.received['odometry']) - state['answered'] in (0, 1 + lead_steps)
    assert peer.diagnostic('physics')[1].get('free_run_entries') in ('0', '1')
    assert bridge.stop(signal.SIGINT) == 0


@pytest.fixture
def lean_peer(ros_context):
    """A peer of the three streams a realtime test reads: seven 1 kHz subscriptions are more than one
    rclpy process takes (about 5,000 callbacks/s), and the bridge's writer history (100) then drops
    the samples this peer fell behind on, the free fall among them."""
    peer = Peer(ros_context, topics=('joints', 'wrench', 'diagnostics'))
    yield peer
    peer.close()


def test_bad_commands_are_rejected_and_never_reach_the_leg_over_limit_ones_clamped(start_node, lean_peer):
    peer = lean_peer
    # A quarter of real time (250 steps/s): beside a CPU load (one busy loop per core and other tests)
    # this rclpy peer fell behind the 1 kHz wrench stream and the writer's history dropped the whole
    # free fall ("the leg never left the ground", 3 of 3 runs); what is checked is not a rate.
    bridge = start_bridge(start_node, 'mode:=realtime', 'realtime_factor:=0.25')
    assert peer.spin_until(lambda: len(peer.received['joints']) > 50), bridge.output()
    assert peer.call(peer.drop_client).success
    for bad in ([1.0], [0.0, 1.0, 2.0], [math.nan, 0.0], [0.0, math.inf]):
        peer.command(bad)
    peer.spin_until(lambda: False, timeout=0.3)
    _, values = peer.diagnostic('commands')
    assert peer.spin_until(lambda: peer.diagnostic('commands')[1].get('rejected') == '4')
    _, values = peer.diagnostic('commands')
    assert values['rejected_wrong_length'] == '2'
    assert values['rejected_not_finite'] == '2'
    assert values['accepted'] == '0' and values['clamped'] == '0'
    # the joints were never driven: held in the air, where an accepted command would spin the free
    # knee at once (after touchdown the 150 N m knee yields a little to the impact, so the check
    # stops at the first ground contact after the drop)
    def landed():
        airborne = [w for w in peer.received['wrench'] if w.wrench.force.z == 0.0]
        return bool(airborne) and any(w.wrench.force.z > 0.0 and stamp_ns(w) > stamp_ns(airborne[0])
                                      for w in peer.received['wrench'])
    peer.spin_until(landed, timeout=10.0)
    airborne = [stamp_ns(w) for w in peer.received['wrench'] if w.wrench.force.z == 0.0]
    assert airborne, 'the leg never left the ground'
    landing = min((stamp_ns(w) for w in peer.received['wrench']
                   if w.wrench.force.z > 0.0 and stamp_ns(w) > airborne[0]), default=None)
    assert landing is not None, 'no touchdown after the drop'
    in_air = [j for j in peer.received['joints'] if airborne[0] <= stamp_ns(j) < landing]
    assert len(in_air) > 50
    for joints in in_air:
        assert abs(joints.velocity[1]) < 0.05
    assert 'rejected' in bridge.output()
    # Over the limits: clamped to them and counted, as the CAN driver does (leg_common.joint_command).
    peer.command([0.0, 25.0])
    peer.command([0.0, 500.0], effort=True)
    assert peer.spin_until(lambda: peer.diagnostic('commands')[1].get('clamped') == '2')
    assert peer.diagnostic('commands')[1]['accepted'] == '2'
    # Where a realtime step's time goes, per section of the pacing loop: the step (physics, DDS
    # publish) takes time every step, the worst of each section is reported with the late steps.
    _, physics = peer.diagnostic('physics')
    assert float(physics['time_physics_ms_per_s']) > 0.0 and float(physics['time_dds_publish_ms_per_s']) > 0.0
    assert float(physics['time_step_ms_per_s']) >= float(physics['time_physics_ms_per_s'])
    assert float(physics['worst_step_ms']) >= float(physics['worst_physics_ms']) > 0.0
    assert int(physics['late_steps_over_2ms']) >= 0
    assert bridge.stop(signal.SIGINT) == 0


def test_mode_follows_the_last_topic_and_watchdog_holds(start_node, ros_context):
    # only what this test needs, so this process keeps up with the 1 kHz stream
    peer = Peer(ros_context, topics=('joints', 'diagnostics'))
    # A quarter of real time: beside a CPU load this rclpy peer fell 0.3 s and more behind the 1 kHz
    # stream (see the watchdog check below); what is checked is the mode switch and the hold, not a rate.
    bridge = start_bridge(start_node, 'mode:=realtime', 'drop.height:=1.0', 'realtime_factor:=0.25')
    assert peer.spin_until(lambda: len(peer.received['joints']) > 50), bridge.output()
    assert peer.call(peer.drop_client).success   # 1 m up: ~450 ms in the air, knee free to move

    def knee_velocity():
        return peer.received['joints'][-1].velocity[1]

    assert peer.spin_until(lambda: peer.velocity.get_subscription_count() > 0
                           and peer.effort.get_subscription_count() > 0)

    def stream(values, until, effort=False, timeout=WAIT):
        """Command at about the step rate until ``until()`` holds for the newest joint state."""
        def commanding():
            peer.command(values, effort)
            return until(peer.received['joints'][-1])
        return wait_until(commanding, timeout, spin=lambda: peer.executor.spin_once(timeout_sec=0.001))

    # a stream of velocity commands moves the knee
    assert stream([0.0, 1.5], lambda j: abs(j.velocity[1] - 1.5) < 0.05)
    # effort topic: now a torque drives the knee (its effort reads back the torque)
    assert stream([0.0, -8.0], lambda j: j.effort[1] == pytest.approx(-8.0), effort=True)
    # the watchdog: a fresh drop, a command, then silence
    assert peer.call(peer.drop_client).success
    assert stream([0.0, 1.0], lambda j: abs(j.velocity[1] - 1.0) < 0.05)
    # silence: after command_timeout (50 ms of sim time) the joints hold at zero velocity. Timed by the
    # bridge's own report, not by the newest joint state this peer has: beside a CPU load this peer
    # received the stream 0.3 s and more behind the bridge, so "300 ms after the last state seen while
    # commanding" still fell inside the commanded stretch (knee at 1.0 rad/s, 3 of 3 runs under load).
    assert peer.spin_until(lambda: 'joints held' in (peer.diagnostic('commands')[0].message
                                                     if peer.diagnostic('commands')[0] else ''))
    held_at_ns = int(float(peer.diagnostic('physics')[1]['sim_time']) * 1e9)
    assert peer.spin_until(lambda: stamp_ns(peer.received['joints'][-1]) > held_at_ns + 250_000_000)
    assert knee_velocity() == pytest.approx(0.0, abs=0.05)
    assert peer.call(peer.reset_client).success
    assert bridge.stop(signal.SIGINT) == 0
    peer.close()


def test_unreadable_config_stops_the_node_naming_the_key(start_node, tmp_path):
    bad = start_node('leg_sim_bridge', '--ros-args', '-p', 'contact.stiffness:=-1.0')
    assert bad.wait(timeout=WAIT) == 2
    assert "'contact.stiffness'" in bad.output()
    broken = tmp_path / 'broken.yaml'
    broken.write_text('leg_sim_bridge: [not, a, mapping\n')
    unreadable = start_node('leg_sim_bridge', '--ros-args', '--params-file', str(broken))
    assert unreadable.wait(timeout=WAIT) != 0
    wrong_type = tmp_path / 'wrong_type.yaml'
    wrong_type.write_text('leg_sim_bridge:\n  ros__parameters:\n    contact:\n      damping: soft\n')
    typed = start_node('leg_sim_bridge', '--ros-args', '--params-file', str(wrong_type))
    assert typed.wait(timeout=WAIT) == 2
    assert "'contact.damping'" in typed.output()


def test_drop_height_and_noise_are_live_and_taken_at_the_next_drop(start_node, peer):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    bridge = start_bridge(start_node, 'mode:=realtime')
    client = AsyncParameterClient(peer.node, 'leg_sim_bridge')
    assert peer.spin_until(lambda: client.wait_for_services(timeout_sec=0.05)), bridge.output()

    def set_parameters(**values):
        future = client.set_parameters([Parameter(name.replace('__', '.'), value=value)
                                        for name, value in values.items()])
        assert peer.spin_until(future.done)
        return future.result().results

    assert '100.0 mm above the ground' in peer.call(peer.drop_client).message
    results = set_parameters(drop__height=0.2, sensors__load_cell__noise_stddev=0.01)
    assert all(r.successful for r in results), results
    assert '200.0 mm above the ground' in peer.call(peer.drop_client).message
    (negative,) = set_parameters(sensors__imu__accel_noise_stddev=-1.0)
    assert not negative.successful and 'sensors.imu.accel_noise_stddev' in negative.reason
    (physics,) = set_parameters(physics__time_step=0.002)
    assert not physics.successful and 'read-only' in physics.reason
    (calibration,) = set_parameters(calibration__gain=100.0)      # built into the rig's load cell
    assert not calibration.successful and 'read-only' in calibration.reason
    assert bridge.stop(signal.SIGINT) == 0


def test_a_first_sample_nobody_answers_costs_the_first_answer_timeout_not_the_stall_timeout(start_node, ros_context):
    """drop_trial's bridges wait 5 s for a stalled loop; a loop that was not matched yet when the first
    sample went out never answers it, and the bridge free-runs after lockstep.first_answer_timeout
    (logged, not warned), then resyncs into lockstep on the loop's first answers."""
    peer = Peer(ros_context, topics=('odometry', 'diagnostics'))
    bridge = start_bridge(start_node, 'lockstep.timeout:=60.0', 'lockstep.first_answer_timeout:=0.2',
                          'realtime_factor:=0.25')
    assert peer.spin_until(lambda: peer.diagnostic('physics')[1].get('state') == 'free_run',
                           timeout=20.0), bridge.output()
    peer.answer_with = lambda odometry: [0.0, 0.0]      # the loop, now matched
    assert peer.spin_until(lambda: peer.diagnostic('physics')[1].get('state') == 'lockstep'), bridge.output()
    assert bridge.stop(signal.SIGINT) == 0
    assert 'no answer to the first sample in 0.2 s' in bridge.output()
    assert 'free-running on the wall clock (lockstep resumes' not in bridge.output()   # no warning


def test_a_drop_outside_lockstep_is_refused_and_realtime_says_it_free_runs(start_node, ros_context):
    """Lockstep mode without a loop answering: the bridge free-runs and refuses the drop, saying why;
    commands coming back re-enter lockstep and the drop is taken. Realtime mode drops, and says the
    physics free-runs on the wall clock."""
    peer = Peer(ros_context, topics=('odometry', 'diagnostics'))
    bridge = start_bridge(start_node, 'lockstep.timeout:=2.0', 'realtime_factor:=0.25')
    assert peer.spin_until(lambda: peer.diagnostic('physics')[1].get('state') == 'free_run'), bridge.output()
    refused = peer.call(peer.drop_client)
    assert not refused.success and 'not in lockstep' in refused.message and 'free_run' in refused.message
    assert 'released at' not in bridge.output()
    peer.answer_with = lambda odometry: [0.0, 0.0]      # a loop: one command per sample
    assert peer.spin_until(lambda: peer.diagnostic('physics')[1].get('state') == 'lockstep'), bridge.output()
    taken = peer.call(peer.drop_client)
    assert taken.success and 'released at' in taken.message and 'realtime' not in taken.message
    assert bridge.stop(signal.SIGINT) == 0
    peer.answer_with = None
    realtime = start_bridge(start_node, 'mode:=realtime', 'realtime_factor:=0.25')
    dropped = peer.call(peer.drop_client)
    assert dropped.success and 'realtime mode: the physics free-runs on the wall clock' in dropped.message
    assert realtime.stop(signal.SIGINT) == 0
    peer.close()
