"""``leg_buffer_stack``: the landing-buffer loop in ONE process, each sample handled to its command in
the sample's own callback.

It composes the project's nodes, unchanged in what they compute and publish: ``force_sensor_driver``
(voltage topic or CAN ADC frames), ``buffer_controller`` and, with ``motor_driver:=true`` (the robot),
``can_motor_driver``. Their parameters come from their own params-file sections as when they run alone.
The hot path is direct calls, no DDS hop inside the loop::

    voltage / ADC frame -> ForceSensorDriver.process_sample -> force_sink
        -> BufferControllerNode.take_pending_inputs (the step's joint states and IMU)
        -> BufferControllerNode.on_force_message -> BufferController.on_force (the core)
        -> command_sink (robot: CanMotorDriver.apply_command -> CAN frames) -> command topic
        -> then, for observers: /foot_force, ~/plan, ~/phase

In the sim the command topic is the loop's output to the bridge; on the robot it is published for
observers only, after the frames went out.

The loop is not rclpy's executor: with three nodes (each with its parameter services, timers and
service servers) one ``spin_once`` rebuilds a wait set of ~40 entities in Python per callback, and at
four callbacks per 1 kHz step that alone took a core. ``spin`` waits on the hot entities only (/clock,
joint states, IMU, the voltage subscription or the CAN source's guard condition), takes everything
they hold in that order as raw CDR, decodes only the fields the callbacks read (``leg_common.cdr_view``:
building rclpy's Python messages was the next largest cost) and runs the nodes' own callbacks, then the
controller's stale-input check (its timer's job, here after every wake-up); every ``SERVICE_PERIOD``
(one executor turn costs about a millisecond here) it gives the
executor a non-blocking turn for the rest (timers, services, diagnostics). One thread, so the cores
never see two callbacks at once. Real-time options (``leg_common.realtime``) are applied after start-up,
when every thread exists. ``/diagnostics`` reports the sample-to-command time and the
collections that ran while the leg was falling or buffering.
"""
from __future__ import annotations

import sys
import time

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from leg_common.diagnostics import DiagnosticsPublisher
from leg_common.health import OK, WARN, StatusReport
from leg_common.node_main import EXIT_BAD_PARAMETER, init_ros, refuse
from leg_common.param_spec import ParameterValidationError
from leg_common.params_file import ParamsFileError
from leg_common.ros_params import declare_parameters
from leg_common.stop_signals import install_stop_signals

from .parameters import CONFIG_FILES, NODE_NAME, STACK_PARAMS
from leg_common.realtime import CollectorGate, LatencyRing, lock_memory, set_affinity, set_fifo_priority


CRITICAL_PHASES = ('FALLING', 'BUFFERING')
SERVICE_PERIOD = 0.02       # [s] the executor's turn for services, diagnostics and the nodes' timers
HOT_WAIT = 0.001            # [s] longest wait on the hot entities before checking the executor's turn


class LegBufferStack:
    """The composed nodes and the glue between them (not a node itself; ``node`` is its own)."""

    def __init__(self):
        from force_sensor_driver.driver_node import ForceSensorDriver
        from leg_buffer_control.buffer_controller_node import BufferControllerNode

        # Only the controller runs on the node clock (sim time: its staleness check); the driver copies
        # its samples' stamps and this node reports on the steady clock: no /clock subscription for them.
        wall = [Parameter('use_sim_time', value=False)]
        self.node = Node(NODE_NAME, parameter_overrides=wall)
        self.params = p = declare_parameters(self.node, STACK_PARAMS, CONFIG_FILES)
        self.nodes: list[Node] = []
        try:
            # The controller first: the executor serves its joint-state and IMU subscriptions before
            # the driver's voltage one when a step's samples are ready together.
            self.controller = BufferControllerNode(force_subscription=False)
            self.nodes.append(self.controller)
            self.driver = ForceSensorDriver(parameter_overrides=wall)
            self.nodes.append(self.driver)
            self.motor = None
            if p['motor_driver']:
                from can_motor_driver.driver_node import CanMotorDriver
                self.motor = CanMotorDriver(command_subscriptions=False)
                self.nodes.append(self.motor)
        except Exception:
            self.destroy()
            raise
        self.nodes.append(self.node)
        self._phase = self.controller.core.phase
        self._sample_to_command = LatencyRing()
        self._entered = 0
        self.driver.force_sink = self._on_force
        self.controller.command_sink = self._on_command
        self.gate = CollectorGate(CRITICAL_PHASES, p['gc_hold_while_buffering'])
        self.problems: dict[str, str] = {}
        install_stop_signals(self.node)
        DiagnosticsPublisher(self.node, self._health, p['diagnostics_period'])

    def apply_realtime_options(self) -> None:
        """After start-up, when the executor's and DDS's threads exist."""
        p = self.params
        if p['cpu'] >= 0:
            self._note('cpu', set_affinity([p['cpu']]))
        if p['realtime_priority']:
            self._note('realtime_priority', set_fifo_priority(p['realtime_priority']))
        if p['lock_memory']:
            self._note('lock_memory', lock_memory())
        if p['gc_freeze']:
            self.gate.freeze()
        applied = [k for k in ('cpu', 'realtime_priority', 'lock_memory', 'gc_freeze')
                   if (p[k] if k != 'cpu' else p[k] >= 0) and k not in self.problems]
        self.node.get_logger().info(
            f"one process: force_sensor_driver -> buffer_controller{' -> can_motor_driver' if self.motor else ''}"
            f"; real-time options applied: {', '.join(applied) or 'none'}"
            + ''.join(f'; {k} NOT applied: {v}' for k, v in self.problems.items()))

    def _note(self, option: str, problem: str | None) -> None:
        if problem:
            self.problems[option] = problem
            self.node.get_logger().warning(f'{option} not applied: {problem}')

    # -- the hot path ----------------------------------------------------------------------------
    def hot_entities(self):
        """(subscriptions, guard conditions) of the loop, in the order a step's samples are served."""
        clock = getattr(self.controller._time_source, '_clock_sub', None)
        subscriptions = [s for s in (clock, *self.controller.input_subscriptions,
                                     self.driver.voltage_subscription) if s is not None]
        guards = [g for g in (self.driver.can_guard,) if g is not None]
        return subscriptions, guards

    def spin(self, executor) -> None:
        from rclpy._rclpy_pybind11 import WaitSet

        from contextlib import ExitStack

        from leg_common import cdr_view
        from leg_common.take import kept_from_executor, take_pending

        subscriptions, guards = self.hot_entities()
        decoders = []
        for subscription in subscriptions:
            kind = subscription.msg_type
            name = f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}"
            decoders.append(cdr_view.DECODERS[name])
        context = self.node.context
        wait_set = WaitSet(len(subscriptions), len(guards), 0, 0, 0, 0, context.handle)
        handles = [s.handle for s in subscriptions] + [g.handle for g in guards]
        for handle in handles:          # held for the loop's life: nothing is destroyed under the wait
            handle.__enter__()
        hidden = ExitStack()
        for node in self.nodes:
            hidden.enter_context(kept_from_executor(
                node, [s for s in subscriptions if s in node._subscriptions],
                [g for g in guards if g in node._guards]))
        try:
            next_turn = 0.0
            timeout = int(HOT_WAIT * 1e9)
            check_inputs = self.controller.check_inputs
            while context.ok():
                wait_set.clear_entities()
                for subscription in subscriptions:
                    wait_set.add_subscription(subscription.handle)
                for guard in guards:
                    wait_set.add_guard_condition(guard.handle)
                wait_set.wait(timeout)
                ready = wait_set.get_ready_entities('subscription')
                for subscription, decode in zip(subscriptions, decoders):
                    if subscription.handle.pointer in ready:
                        for data, _ in take_pending(subscription, raw=True):
                            subscription.callback(decode(data))
                check_inputs()
                if guards:
                    triggered = wait_set.get_ready_entities('guard_condition')
                    for guard in guards:
                        if guard.handle.pointer in triggered:
                            guard.callback()
                now = time.monotonic()
                if now >= next_turn:
                    next_turn = now + SERVICE_PERIOD
                    executor.spin_once(timeout_sec=0.0)
        finally:
            hidden.close()
            for handle in handles:
                handle.__exit__(None, None, None)

    def _on_force(self, message) -> None:
        self._entered = time.perf_counter_ns()
        controller = self.controller
        controller.take_pending_inputs()
        controller.on_force_message(message)
        phase = controller.core.phase
        if phase is not self._phase:
            self._phase = phase
            self.gate.update(phase.value)

    def _on_command(self, command) -> None:
        if self.motor is not None:
            self.motor.apply_command(command.mode, command.values)
        self._sample_to_command.add(time.perf_counter_ns() - self._entered)

    # -- health ----------------------------------------------------------------------------------
    def _health(self) -> list[StatusReport]:
        values = {'samples': self._sample_to_command.count, 'gc_collections': self.gate.collections,
                  'gc_collections_falling_or_buffering': self.gate.collections_critical,
                  'motor_driver': self.motor is not None,
                  **{f'{k}_problem': v for k, v in self.problems.items()}}
        latencies = sorted(self._sample_to_command.values())
        if latencies:
            for name, q in (('p50', 0.50), ('p99', 0.99)):
                values[f'sample_to_command_{name}_us'] = latencies[int(q * (len(latencies) - 1))] / 1e3
            values['sample_to_command_max_us'] = latencies[-1] / 1e3
        level = WARN if self.problems else OK
        text = 'real-time options not applied: ' + ', '.join(self.problems) if self.problems else 'running'
        return [StatusReport('loop', level, text, values)]

    def on_shutdown(self) -> None:
        self.gate.close()
        for node in self.nodes:
            hook = getattr(node, 'on_shutdown', None)
            if hook is not None:
                hook()

    def destroy(self) -> None:
        for node in self.nodes:
            node.destroy_node()
        self.nodes = []


def run(args: list[str] | None = None) -> int:
    try:
        init_ros(NODE_NAME, sys.argv if args is None else args)   # a bad params file: named, exit 2
    except ParamsFileError as error:
        return refuse(NODE_NAME, error)
    stack = None
    try:
        try:
            stack = LegBufferStack()
        except (ParameterValidationError, ParamsFileError) as error:
            print(f'[{NODE_NAME}] refusing to start: {error}', file=sys.stderr, flush=True)
            return EXIT_BAD_PARAMETER
        executor = SingleThreadedExecutor()
        for node in stack.nodes:
            executor.add_node(node)
        stack.apply_realtime_options()
        try:
            stack.spin(executor)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except RCLError:
            if rclpy.ok():
                raise
        return 0
    finally:
        if stack is not None:
            stack.on_shutdown()
            stack.destroy()
        rclpy.try_shutdown()


def main(args: list[str] | None = None) -> None:
    sys.exit(run(args if args is not None else sys.argv))
