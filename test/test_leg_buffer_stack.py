"""leg_buffer_stack (driver + controller in one process) against the separate node processes.

A drop is recorded once in-process (the rig stepped with the controller core: every step's /clock,
joint states, IMU and load-cell voltage, stamped). The test then plays that trace in lockstep (one
step, then wait for its command) into (a) force_sensor_driver + buffer_controller as two processes and
(b) leg_buffer_stack as one, and requires the same command for every step from both - and the
commands the controller core gave while the trace was recorded.
"""
from __future__ import annotations


import numpy as np
import pytest

from leg_common.qos import stream_qos
from leg_common.testing import wait_until

STANDING_STEPS = 60
DROP_STEPS = 450              # 0.45 s: the 0.14 s fall, the 0.3 s buffer, into HOLD
COMMAND_TIMEOUT = 10.0        # [s wall] per step, a loaded machine


def record_trace(strategy: str):
    """Per step (t, q, qd, tau, rail height, rail velocity, imu acceleration, volts) and the core's
    command (mode, values) for that step."""
    from leg_drop_trials.inprocess import load_cores

    rig, sensor, controller = load_cores(strategy, 0.1)
    trace, commands = [], []
    try:
        rig.reset()
        sample = rig.step('velocity', (0.0, 0.0))    # stamps from 1 ms: a zero stamp means "unstamped"
        for k in range(STANDING_STEPS + DROP_STEPS):
            if k == STANDING_STEPS:
                sample = rig.drop()
            trace.append((sample.time, tuple(sample.joint_position), tuple(sample.joint_velocity),
                          tuple(sample.joint_effort), sample.rail_height, sample.rail_velocity,
                          tuple(sample.imu_linear_acceleration), sample.load_cell_voltage))
            controller.on_imu(sample.time, sample.imu_linear_acceleration)
            controller.on_joint_state(sample.time, sample.joint_position, sample.joint_velocity,
                                      sample.joint_effort)
            command = controller.on_force(sample.time, sensor.process(sample.load_cell_voltage).force)
            commands.append((command.mode, tuple(float(v) for v in command.values)))
            sample = rig.step(command.mode, command.values)
    finally:
        rig.close()
    assert any(v != (0.0, 0.0) for _, v in commands), 'the recorded drop never buffered'
    return trace, commands


class Player:
    """Plays the trace like the lockstep bridge: a step's samples, then wait for its one command."""

    def __init__(self, context):
        import rclpy
        from geometry_msgs.msg import Vector3Stamped
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64MultiArray

        self.node = rclpy.create_node('trace_player', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        n = self.node
        self.clock = n.create_publisher(Clock, '/clock', 10)
        self.joints = n.create_publisher(JointState, '/joint_states', stream_qos())
        self.imu = n.create_publisher(Imu, '/imu', stream_qos())
        self.voltage = n.create_publisher(Vector3Stamped, '/foot_load_cell/voltage', stream_qos())
        self.types = Clock, JointState, Imu, Vector3Stamped
        self.commands: list[tuple[str, tuple]] = []
        n.create_subscription(Float64MultiArray, '/leg_velocity_controller/commands',
                              lambda m: self.commands.append(('velocity', tuple(m.data))), stream_qos())
        n.create_subscription(Float64MultiArray, '/leg_effort_controller/commands',
                              lambda m: self.commands.append(('effort', tuple(m.data))), stream_qos())
        from diagnostic_msgs.msg import DiagnosticArray
        self.loop_status: dict[str, str] = {}      # the stack's last 'loop' status values
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def _on_diagnostics(self, message) -> None:
        for status in message.status:
            if status.name.endswith(': loop'):
                self.loop_status = {item.key: item.value for item in status.values}

    def spin(self):
        self.executor.spin_once(timeout_sec=0.002)

    def connected(self) -> bool:
        return (self.voltage.get_subscription_count() > 0 and self.joints.get_subscription_count() > 0
                and self.imu.get_subscription_count() > 0
                and self.node.count_publishers('/leg_velocity_controller/commands') > 0)

    def play(self, trace) -> list[tuple[str, tuple]]:
        self.commands.clear()
        # The first step again until it is answered: the graph shows the nodes before every DDS reader
        # has matched its writer (driver -> controller -> here). A repeat of the standing step is
        # rejected as a duplicate stamp and answered with the same hold, so the commands do not change.
        assert wait_until(lambda: self._publish_step(trace[0]) or wait_until(
            lambda: bool(self.commands), 1.0, self.spin), 30.0), 'no command for the first step'
        wait_until(lambda: False, 0.3, self.spin)
        assert len(set(self.commands)) == 1, f'repeats of the first step answered differently: {self.commands}'
        del self.commands[1:]
        for k, step in enumerate(trace[1:], start=1):
            self._publish_step(step)
            assert wait_until(lambda: len(self.commands) > k, COMMAND_TIMEOUT, self.spin), \
                f'no command for step {k} (t = {step[0]:.3f} s)'
        wait_until(lambda: False, 0.3, self.spin)     # anything extra would show as a longer list
        return list(self.commands)

    def _publish_step(self, step) -> None:
        from builtin_interfaces.msg import Time
        Clock, JointState, Imu, Vector3Stamped = self.types
        t, q, qd, tau, z, vz, accel, volts = step
        ns = int(round(t * 1e9))
        stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
        self.clock.publish(Clock(clock=stamp))
        joints = JointState(name=['hip_joint', 'knee_joint', 'rail_joint'],
                            position=[q[0], q[1], z], velocity=[qd[0], qd[1], vz],
                            effort=[tau[0], tau[1], 0.0])
        joints.header.stamp = stamp
        self.joints.publish(joints)
        imu = Imu()
        imu.header.stamp = stamp
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = accel
        self.imu.publish(imu)
        voltage = Vector3Stamped()
        voltage.header.stamp = stamp
        voltage.vector.z = volts
        self.voltage.publish(voltage)


def _same(a, b):
    assert len(a) == len(b), f'{len(a)} commands vs {len(b)}'
    for k, ((mode_a, values_a), (mode_b, values_b)) in enumerate(zip(a, b)):
        assert mode_a == mode_b and np.allclose(values_a, values_b, rtol=1e-9, atol=1e-9), \
            f'step {k}: {mode_a} {values_a} vs {mode_b} {values_b}'


@pytest.mark.parametrize('strategy', ['velocity_planning', 'vmc'])
def test_stack_gives_the_commands_of_the_separate_nodes(strategy, start_node, ros_context):
    trace, core_commands = record_trace(strategy)
    player = Player(ros_context)
    sim = ('-p', 'use_sim_time:=true')
    controller_args = ('--ros-args', *sim, '-p', f'strategy:={strategy}', '-p', 'touchdown.drop_height:=0.1')

    driver = start_node('force_sensor_driver', '--ros-args', *sim)
    controller = start_node('buffer_controller', *controller_args)
    assert wait_until(player.connected, 60.0, player.spin), 'driver + controller did not come up'
    separate = player.play(trace)
    for process in (driver, controller):
        process.stop()
    assert wait_until(lambda: not player.connected(), 30.0, player.spin)

    stack = start_node('leg_buffer_stack', *controller_args)
    assert wait_until(player.connected, 60.0, player.spin), 'leg_buffer_stack did not come up'
    composed = player.play(trace)
    # The touchdown sample's own time in the process, for the realtime benchmarks (diagnostics at 1 Hz).
    assert wait_until(lambda: 'touchdown_sample_to_command_us' in player.loop_status, 5.0, player.spin), \
        player.loop_status
    assert 0.0 < float(player.loop_status['touchdown_sample_to_command_us']) < 1e6
    stack.stop()

    _same(separate, composed)
    _same(composed, core_commands)
    buffered = [v for m, v in composed if v != (0.0, 0.0)]
    assert len(buffered) > 100, f'only {len(buffered)} buffer commands'


def test_a_parameter_of_one_composed_node_is_not_called_ignored_by_the_others(start_node):
    """rclpy gives a -p to every node of the process: drop_trial's `strategy`, `touchdown.drop_height` (the
    controller's) and `realtime_priority` (the stack's) had each composed node warn "is not used by ...;
    ignored" for the others' in every stack trial's log. A name no composed node has is still named."""
    stack = start_node('leg_buffer_stack', '--ros-args', '-p', 'use_sim_time:=true', '-p', 'strategy:=vmc',
                       '-p', 'touchdown.drop_height:=0.15', '-p', 'realtime_priority:=0',
                       '-p', 'calibration.gain:=67.0', '-p', 'no_such_parameter:=1')
    assert wait_until(lambda: 'one process:' in stack.output(), 60.0), stack.output()[-3000:]
    output = stack.output()
    assert stack.stop() == 0
    for name in ('strategy', 'touchdown.drop_height', 'realtime_priority', 'calibration.gain'):
        assert f"parameter '{name}' is not used" not in output, output[-3000:]
    assert "parameter 'no_such_parameter' is not used by buffer_controller; ignored" in output, output[-3000:]
    assert "strategy=vmc" in output, output[-3000:]          # the controller took it


@pytest.mark.parametrize('arguments, problem', [
    (('-p', 'sim_bridge:=true', '-p', 'mode:=realtime'),
     "parameter 'sim_bridge' = true needs leg_sim_bridge's mode lockstep (it is 'realtime')"),
    (('-p', 'sim_bridge:=true', '-p', 'motor_driver:=true'),
     "parameters 'motor_driver' and 'sim_bridge' are both true"),
    (('-p', 'trial_recorder:=true'), "parameter 'trial_recorder' = true needs 'sim_bridge' = true"),
])
def test_the_composed_sim_bridge_is_refused_in_realtime_and_beside_the_motors(arguments, problem, start_node):
    """Composed, the rig would step in the loop's own thread: in realtime a late answer could never show.
    The commands go to the CAN motors or to the simulated leg, never both; the recorder is composed only
    with the simulated leg. Each stops the process before anything runs, naming the parameter (exit 2)."""
    stack = start_node('leg_buffer_stack', '--ros-args', '-p', 'use_sim_time:=true', *arguments)
    assert wait_until(lambda: stack.poll() is not None, 60.0), stack.output()[-3000:]
    assert stack.poll() == 2, stack.output()[-3000:]
    assert problem in stack.output(), stack.output()[-3000:]


def test_a_composed_recorder_started_by_hand_names_its_trial_from_the_composed_nodes(start_node, tmp_path):
    """``leg_buffer_stack`` with the bridge and the recorder composed, no trial parameters: the bag is
    named from the composed controller's strategy and the bridge's drop height. (Asked through their
    services, as a recorder of its own asks the running nodes, nodes of the same process that nothing
    spins yet never answered: 'unknown', after two timeouts.) SIGINT leaves a complete bag."""
    output = tmp_path / 'trials'
    stack = start_node('leg_buffer_stack', '--ros-args', '-p', 'use_sim_time:=true', '-p', 'sim_bridge:=true',
                       '-p', 'trial_recorder:=true', '-p', 'strategy:=vmc', '-p', 'drop.height:=0.15',
                       '-p', f'trial_recorder:output_dir:={output}')
    assert wait_until(lambda: 'one process:' in stack.output(), 60.0), stack.output()[-3000:]
    assert stack.stop() == 0, stack.output()[-3000:]
    bag, = output.iterdir()
    assert bag.name.endswith('_vmc_150mm'), bag.name
    assert (bag / 'metadata.yaml').is_file(), sorted(p.name for p in bag.iterdir())
