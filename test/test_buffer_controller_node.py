"""buffer_controller as its own process, driven in lockstep by a test publisher (sim time on /clock).

The test plays the rig: it publishes /clock, /imu, /joint_states (with the passive rail_joint and the
joints in a scrambled order) and /foot_force, waits for the one command per force sample, and
integrates the commanded joint rates as an ideal velocity-controlled leg would.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from leg_common.qos import LATCHED_QOS, stream_qos
from leg_common.testing import wait_until

DT = 0.001
G = 9.81
TOUCHDOWN = np.array([-math.pi / 6, math.pi / 3])
L1 = L2 = 0.3


def forward(q):
    return np.array([L1 * math.sin(q[0]) + L2 * math.sin(q[0] + q[1]),
                     L1 * math.cos(q[0]) + L2 * math.cos(q[0] + q[1])])


def stamp(t: float) -> Time:
    sec = int(math.floor(t))
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)))


class Rig:
    """Publishes the inputs and collects the node's outputs in this test's ROS context."""

    def __init__(self, context):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node('buffer_controller_test_rig', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        n = self.node
        self.clock = n.create_publisher(Clock, '/clock', 10)
        self.force = n.create_publisher(WrenchStamped, '/foot_force', stream_qos())
        self.joints = n.create_publisher(JointState, '/joint_states', stream_qos())
        self.imu = n.create_publisher(Imu, '/imu', stream_qos())
        self.velocity_commands: list[list[float]] = []
        self.effort_commands: list[list[float]] = []
        self.phases: list[str] = []
        self.plans: list[tuple[float, float]] = []
        n.create_subscription(Float64MultiArray, '/leg_velocity_controller/commands',
                              lambda m: self.velocity_commands.append(list(m.data)), stream_qos())
        n.create_subscription(Float64MultiArray, '/leg_effort_controller/commands',
                              lambda m: self.effort_commands.append(list(m.data)), stream_qos())
        n.create_subscription(String, '/buffer_controller/phase',
                              lambda m: self.phases.append(m.data), LATCHED_QOS)
        n.create_subscription(TwistStamped, '/buffer_controller/plan',
                              lambda m: self.plans.append(
                                  (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                                   m.twist.linear.z)), stream_qos())
        self.q = TOUCHDOWN.copy()
        self.qd = np.zeros(2)
        self.t = 0.0

    def spin(self):
        self.executor.spin_once(timeout_sec=0.005)

    def connected(self) -> bool:
        return (self.force.get_subscription_count() > 0 and self.joints.get_subscription_count() > 0
                and self.imu.get_subscription_count() > 0 and self.clock.get_subscription_count() > 0
                and bool(self.phases)
                and self.node.count_publishers('/leg_velocity_controller/commands') > 0)

    def publish_clock(self):
        self.clock.publish(Clock(clock=stamp(self.t)))

    def publish_imu(self, az: float):
        m = Imu()
        m.header.stamp = stamp(self.t)
        m.header.frame_id = 'hip'
        m.linear_acceleration.z = az
        self.imu.publish(m)

    def publish_joints(self):
        m = JointState()
        m.header.stamp = stamp(self.t)
        # Scrambled order plus the passive rail: the node must pick its joints by name.
        m.name = ['rail_joint', 'knee_joint', 'hip_joint']
        m.position = [0.6, float(self.q[1]), float(self.q[0])]
        m.velocity = [-1.0, float(self.qd[1]), float(self.qd[0])]
        m.effort = [0.0, 0.0, 0.0]
        self.joints.publish(m)

    def publish_force(self, force: float):
        m = WrenchStamped()
        m.header.stamp = stamp(self.t)
        m.header.frame_id = 'foot_load_cell'
        m.wrench.force.z = force
        self.force.publish(m)

    def step(self, force: float, az: float | None = G, joints: bool = True) -> list[float]:
        """One lockstep sample: inputs out, wait for the command, integrate it."""
        self.t += DT
        self.publish_clock()
        if az is not None:
            self.publish_imu(az)
        if joints:
            self.publish_joints()
        count = len(self.velocity_commands) + len(self.effort_commands)
        self.publish_force(force)
        assert wait_until(lambda: len(self.velocity_commands) + len(self.effort_commands) > count,
                          timeout=10.0, spin=self.spin), f'no command for the sample at {self.t:.3f} s'
        command = (self.velocity_commands + self.effort_commands)[-1]
        if len(self.velocity_commands) > 0 and command is self.velocity_commands[-1]:
            self.qd = np.array(command)
            self.q = self.q + self.qd * DT
        return command

    def call(self, service: str) -> Trigger.Response:
        client = self.node.create_client(Trigger, service)
        assert wait_until(lambda: client.wait_for_service(timeout_sec=0.05), 20.0, spin=self.spin)
        future = client.call_async(Trigger.Request())
        assert wait_until(future.done, 10.0, spin=self.spin)
        return future.result()

    def wait_phase(self, phase: str, timeout: float = 10.0) -> bool:
        return wait_until(lambda: bool(self.phases) and self.phases[-1] == phase, timeout, spin=self.spin)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def rig(ros_context):
    r = Rig(ros_context)
    yield r
    r.close()


def start_controller(start_node, *params: str):
    args = ['--ros-args', '-p', 'use_sim_time:=true']
    for p in params:
        args += ['-p', p]
    return start_node('buffer_controller', *args)


def connect(rig, process):
    # Clock first so the node's sim time is defined before any sample arrives.
    ok = wait_until(lambda: (rig.publish_clock() or True) and rig.connected(), 30.0, spin=rig.spin)
    assert ok, process.output()


def test_arms_on_free_fall_triggers_on_contact_and_rates_integrate_to_the_plan(start_node, rig):
    process = start_controller(start_node, 'strategy:=velocity_planning')
    connect(rig, process)
    assert rig.phases[-1] == 'IDLE'
    for _ in range(50):                       # hanging on the rope: 1 g, no load
        assert rig.step(0.0, az=G) == [0.0, 0.0]
    fall = 143                                # ~0.1 m of free fall
    for _ in range(fall):
        assert rig.step(0.0, az=0.2) == [0.0, 0.0]
    assert rig.wait_phase('FALLING'), rig.phases
    # Its log line waits (a log call cost the next sample its 1 kHz step): not there during the drop.
    wait_until(lambda: False, 0.3, spin=rig.spin)
    assert '-> FALLING' not in process.output()
    start = forward(rig.q)
    plans_before = len(rig.plans)
    first = rig.step(350.0, az=G)             # the touchdown sample itself gets the buffer command
    assert first[1] > 5.0 and first[0] < -2.0
    assert wait_until(lambda: len(rig.plans) > plans_before, 5.0, spin=rig.spin)
    assert rig.plans[-1][1] == pytest.approx(-G * fall * DT, rel=0.03)   # v_r from the fall time
    for _ in range(400):
        rig.step(300.0, az=G)
    assert rig.wait_phase('HOLD'), rig.phases
    # ... and comes, in order and naming the touchdown's moment, once the drop has ended.
    lines = ('phase IDLE -> FALLING', 'phase FALLING -> BUFFERING at ', 'phase BUFFERING -> HOLD')
    assert wait_until(lambda: all(line in process.output() for line in lines), 5.0), process.output()
    output = process.output()
    assert [output.index(line) for line in lines] == sorted(output.index(line) for line in lines)
    assert rig.velocity_commands[-1] == [0.0, 0.0]
    assert 'BUFFERING' in rig.phases and rig.phases.index('FALLING') < rig.phases.index('BUFFERING')
    # The commanded rates, integrated by the ideal leg, moved the hip along the published plan
    # (Σ S dt) with the foot still under the hip.
    assert wait_until(lambda: len(rig.plans) >= 295, 5.0, spin=rig.spin)     # T = 0.3 s of plan
    planned_travel = sum(v for _, v in rig.plans) * DT
    end = forward(rig.q)
    assert planned_travel == pytest.approx(-0.2325, abs=0.01)            # Eq. 12 at 1.4 m/s
    assert end[1] - start[1] == pytest.approx(planned_travel, abs=2e-3)
    assert end[0] == pytest.approx(start[0], abs=2e-3)
    # One command per force sample, and nothing else.
    assert len(rig.velocity_commands) == 50 + fall + 1 + 400
    assert rig.effort_commands == []
    assert process.poll() is None


def test_holds_and_faults_on_stale_input_and_recovers_on_reset(start_node, rig):
    process = start_controller(start_node, 'strategy:=min_peak_force', 'input_timeout:=0.05')
    connect(rig, process)
    for _ in range(20):
        rig.step(0.0)
    assert rig.call('/buffer_controller/arm').success
    assert rig.wait_phase('ARMED')
    # Joint states stop while force keeps coming: the next force sample after the timeout faults.
    for _ in range(60):
        command = rig.step(0.0, joints=False)
    assert command == [0.0, 0.0]
    assert rig.wait_phase('FAULT'), rig.phases
    refused = rig.call('/buffer_controller/arm')
    assert not refused.success and 'FAULT' in refused.message
    assert rig.call('/buffer_controller/reset').success
    assert rig.wait_phase('IDLE')
    rig.t += DT
    rig.publish_clock()
    rig.publish_joints()                      # joints resume before the next force sample
    wait_until(lambda: False, 0.3, spin=rig.spin)
    for _ in range(10):
        rig.step(0.0)
    assert rig.phases[-1] == 'IDLE'
    # Now the force stream stops while the clock and joints go on: the staleness timer faults and
    # publishes a zero-velocity hold even though no force sample arrives.
    commands_before = len(rig.velocity_commands)
    for _ in range(200):
        rig.t += DT
        rig.publish_clock()
        rig.publish_joints()
        rig.spin()
        time.sleep(0.0005)
    assert rig.wait_phase('FAULT'), rig.phases
    assert wait_until(lambda: len(rig.velocity_commands) > commands_before, 5.0, spin=rig.spin)
    assert rig.velocity_commands[-1] == [0.0, 0.0]
    assert process.poll() is None


def test_bad_input_is_rejected_without_a_spike(start_node, rig):
    process = start_controller(start_node, 'strategy:=sigmoid', 'start_phase:=ARMED')
    connect(rig, process)
    for _ in range(10):
        rig.step(0.0)
    assert rig.step(float('nan')) == [0.0, 0.0]          # still one (hold) command for it
    rig.step(500.0)
    assert rig.wait_phase('BUFFERING')
    planned = rig.step(500.0)
    during = rig.step(float('inf'))                      # mid-buffer: the plan just continues
    assert np.allclose(during, planned, atol=0.3)
    assert 'rejected a /foot_force sample' in process.output() or wait_until(
        lambda: 'rejected a /foot_force sample' in process.output(), 5.0)


def test_bad_parameter_exits_2_naming_it(start_node):
    process = start_node('buffer_controller', '--ros-args', '-p', 'contact.debounce_samples:=0')
    assert process.wait(timeout=30) == 2
    output = process.output()
    assert "'contact.debounce_samples'" in output and '[1, 100]' in output
    process = start_node('buffer_controller', '--ros-args', '-p', 'strategy:=magic')
    assert process.wait(timeout=30) == 2
    assert "'strategy'" in process.output() and 'min_peak_force' in process.output()


def set_parameters(rig, **values):
    """Set parameters on the running node through its parameter services; the results, in order."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(rig.node, 'buffer_controller')
    assert wait_until(lambda: client.wait_for_services(timeout_sec=0.05), 20.0, spin=rig.spin)
    future = client.set_parameters([Parameter(name.replace('__', '.'), value=value)
                                    for name, value in values.items()])
    assert wait_until(future.done, 10.0, spin=rig.spin)
    return future.result().results


def describe(rig, *names):
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(rig.node, 'buffer_controller')
    assert wait_until(lambda: client.wait_for_services(timeout_sec=0.05), 20.0, spin=rig.spin)
    future = client.describe_parameters(list(names))
    assert wait_until(future.done, 10.0, spin=rig.spin)
    return {d.name: d for d in future.result().descriptors}


def test_live_parameters_are_checked_by_the_spec_and_applied_at_the_next_safe_point(start_node, rig):
    process = start_controller(start_node, 'start_phase:=ARMED', 'arm_on_free_fall:=false')
    connect(rig, process)
    descriptors = describe(rig, 'use_sim_time', 'strategy', 'contact.force_threshold')
    assert descriptors['use_sim_time'].read_only and descriptors['strategy'].read_only
    assert not descriptors['contact.force_threshold'].read_only
    # A set breaking a rule between parameters, a structural one and the clock are refused, saying why.
    (below,) = set_parameters(rig, contact__force_threshold=5.0)
    assert not below.successful and ("'contact.release_threshold' = 15.0 is invalid (allowed: below "
                                     "'contact.force_threshold' = 5.0") in below.reason
    (structural,) = set_parameters(rig, strategy='vmc')
    assert not structural.successful and 'read-only' in structural.reason
    (clock,) = set_parameters(rig, use_sim_time=False)
    assert not clock.successful and 'read-only' in clock.reason
    for _ in range(20):
        rig.step(0.0)                      # still on sim time: commands keep coming, no FAULT
    assert rig.phases[-1] == 'ARMED'
    # Accepted while ARMED: the new threshold holds from the next sample.
    (threshold,) = set_parameters(rig, contact__force_threshold=400.0)
    assert threshold.successful, threshold.reason
    rig.step(0.0)
    for _ in range(5):
        rig.step(300.0)
    assert rig.phases[-1] == 'ARMED'
    rig.step(450.0)
    assert rig.wait_phase('BUFFERING')
    # Accepted mid-BUFFERING: the running plan (T = 0.3 s) is not touched.
    (duration,) = set_parameters(rig, velocity_planning__duration=0.1)
    assert duration.successful, duration.reason
    steps = 1
    while rig.phases[-1] == 'BUFFERING' and steps < 600:
        rig.step(450.0)
        steps += 1
    assert rig.phases[-1] == 'HOLD' and steps == pytest.approx(300, abs=5)
    # Applied at the HOLD: the next trial follows the 0.1 s plan.
    assert rig.call('/buffer_controller/reset').success
    assert rig.wait_phase('ARMED')
    rig.step(0.0)
    rig.step(450.0)
    assert rig.wait_phase('BUFFERING')
    steps = 1
    while rig.phases[-1] == 'BUFFERING' and steps < 600:
        rig.step(450.0)
        steps += 1
    assert rig.phases[-1] == 'HOLD' and steps == pytest.approx(100, abs=5)
    assert 'FAULT' not in rig.phases


def test_a_force_sample_waits_for_the_joint_states_and_imu_of_its_own_step(start_node, rig):
    """Under sim time the bridge stamps every sample of a step alike; DDS may deliver the force first (a
    lockstep default run gave vmc 1006.3 N instead of 1007.0 N when the controller acted on the previous
    step's pose). The sample waits for them; one whose step's joint states never come is acted on after
    input_alignment_wait and counted."""
    process = start_controller(start_node, 'strategy:=sigmoid', 'start_phase:=ARMED', 'input_alignment_wait:=0.5')
    connect(rig, process)
    for _ in range(5):
        rig.step(0.0)
    commands = len(rig.velocity_commands)
    rig.t += DT
    rig.publish_clock()
    rig.publish_force(0.0)                      # the step's force before its pose
    end = time.monotonic() + 0.1
    while time.monotonic() < end:
        rig.spin()
    assert len(rig.velocity_commands) == commands, 'acted on the force sample before its joint states came'
    rig.publish_imu(G)
    rig.publish_joints()
    assert wait_until(lambda: len(rig.velocity_commands) > commands, 10.0, spin=rig.spin)
    assert 'without its step' not in process.output()
    commands = len(rig.velocity_commands)
    rig.t += DT
    rig.publish_clock()
    rig.publish_force(0.0)                      # its joint states and IMU never come
    assert wait_until(lambda: len(rig.velocity_commands) > commands, 10.0, spin=rig.spin)
    assert wait_until(lambda: "acted on without its step's joint states / IMU" in process.output(), 10.0), \
        process.output()
