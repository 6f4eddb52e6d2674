"""``buffer_controller``: /foot_force, /joint_states, /imu -> joint commands, one per force sample.

The node only wires ROS to ``controller.BufferController``: it reacts inside the /foot_force
callback (no timer in the control path) and publishes exactly one command per force sample in every
phase, so the sim bridge's lockstep and a motor driver's watchdog always get their command. A timer
checks for stale inputs (it fires even when /foot_force stops). Stamps are the messages'
header.stamp (sim time under use_sim_time).
"""
from __future__ import annotations

import math
import time
from typing import Callable

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: F401  (message package dependency)
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from leg_common.cdr_template import STAMP_FIELDS, CdrTemplate
from leg_common.diagnostics import DiagnosticsPublisher
from leg_common.fast_clock import FastClock
from leg_common.health import ERROR, OK, WARN, RateMeter, StatusReport
from leg_common.interfaces import (EFFORT_COMMANDS, FOOT_FORCE, IMU, JOINT_STATES, PHASE, PLAN,
                                   VELOCITY_COMMANDS)
from leg_common.leg_config import leg_config
from leg_common.node_main import make_main
from leg_common.qos import LATCHED_QOS, stream_qos
from leg_common.ros_params import declare_parameters
from leg_common.take import take_pending

from .controller import BufferController, ControlCommand, Phase, rehearse_drop
from .parameters import BUFFER_CONTROLLER_PARAMS, CONFIG_FILES, NODE_NAME, controller_config
from .strategies import VELOCITY


def stamp_seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class BufferControllerNode(Node):
    NODE_NAME = NODE_NAME        # the name in a start-up refusal, not the class's

    def __init__(self, force_subscription: bool = True, joint_state_subscription: bool = True):
        """``force_subscription=False``: the force samples come from ``on_force_message`` calls in the
        same process (leg_buffer_stack), not from /foot_force; ``joint_state_subscription=False``: the
        joint states likewise from ``on_joint_state_message`` (the stack's CAN motor driver)."""
        super().__init__(NODE_NAME)
        self.params = p = declare_parameters(self, BUFFER_CONTROLLER_PARAMS, CONFIG_FILES,
                                             on_change=self._on_parameters_set)
        self.leg = leg_config(p)
        self.core = BufferController(self.leg, controller_config(p))
        if p['rehearse_at_start']:
            rehearse_drop(self.leg, controller_config(p))
        self._rehearse_while_falling = p['rehearse_while_falling']
        self._fast_clock = FastClock(self.get_clock())      # read per sample and per check: no Time objects
        self._joint_names = list(self.leg.joint_names)
        qos = stream_qos(p['sensor_data_qos'])
        # Names from the interface table: relative / private, remappable (-r foot_force:=...).
        self._velocity_publisher = self.create_publisher(
            Float64MultiArray, VELOCITY_COMMANDS.node_name(NODE_NAME), stream_qos())
        self._effort_publisher = self.create_publisher(
            Float64MultiArray, EFFORT_COMMANDS.node_name(NODE_NAME), stream_qos())
        self._phase_publisher = self.create_publisher(String, PHASE.node_name(NODE_NAME), LATCHED_QOS)
        self._plan_publisher = self.create_publisher(TwistStamped, PLAN.node_name(NODE_NAME), stream_qos())
        # (publisher, type) of every output, for a composition that records them in-process.
        self.output_publishers = (
            (self._velocity_publisher, VELOCITY_COMMANDS.type), (self._effort_publisher, EFFORT_COMMANDS.type),
            (self._phase_publisher, PHASE.type), (self._plan_publisher, PLAN.type))
        # Joint states and IMU first: when a step's samples are ready together, the executor serves
        # subscriptions in creation order, so the force callback sees this step's pose.
        joint_states = (self.create_subscription(JointState, JOINT_STATES.node_name(NODE_NAME),
                                                 self.on_joint_state_message, qos),) if joint_state_subscription else ()
        self.input_subscriptions = (
            *joint_states, self.create_subscription(Imu, IMU.node_name(NODE_NAME), self._on_imu, qos))
        self._force_topic = self.resolve_topic_name(FOOT_FORCE.node_name(NODE_NAME))
        self._force_subscription = None
        if force_subscription:
            self._force_subscription = self.create_subscription(
                WrenchStamped, FOOT_FORCE.node_name(NODE_NAME), self.on_force_message, qos)
        # Called with each command before it is published (leg_buffer_stack: a motor driver in-process).
        self.command_sink: Callable[[ControlCommand], None] | None = None
        self.create_service(Trigger, '~/arm', self._on_arm)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self._alignment_wait = p['input_alignment_wait']
        self._check_timer = self.create_timer(p['check_period'], self.check_inputs)
        self._force_rate = RateMeter(window=1.0)
        self._commands = 0
        self._missing_joints = 0
        self._quiet_lines: list[str] = []
        self._published_phase: Phase | None = None
        # One command and one plan point per force sample: published as pre-serialised CDR (byte for
        # byte rclpy's; rclpy's own conversion cost more than the controller core, cdr_template).
        self._command_cdr = CdrTemplate(Float64MultiArray(data=[0.0, 0.0]),
                                        (('data[0]', 'float64'), ('data[1]', 'float64')))
        plan = TwistStamped()
        plan.header.frame_id = 'world'
        self._plan_cdr = CdrTemplate(plan, STAMP_FIELDS + (('twist.linear.z', 'float64'),))
        self._diagnostics = DiagnosticsPublisher(self, self._health, p['diagnostics_period'])
        self._publish_phase()
        self.get_logger().info(
            f"strategy={p['strategy']} phase={self.core.phase.value} joints={self._joint_names}; "
            f'one command per {self._force_topic} sample')

    def spin(self, executor) -> None:
        """Run alone (``leg_common.node_main``): the inputs served by ``leg_common.hot_loop`` in the order
        a step's samples must be seen (/clock, joint states, IMU, then the force sample that acts on
        them), the staleness check at its period; the executor gets a turn every 20 ms for the rest."""
        from leg_common.hot_loop import spin_hot
        clock = getattr(self._time_source, '_clock_sub', None)
        spin_hot(self, executor, [clock, *self.input_subscriptions, self._force_subscription],
                 timers=[self._check_timer])

    def _on_parameters_set(self, names: tuple[str, ...], values: dict) -> None:
        # Validated by the spec already; the core takes it at its next safe point (never mid-buffer).
        self._rehearse_while_falling = values['rehearse_while_falling']
        if self.core.reconfigure(controller_config(values)):
            self.get_logger().info(f'applied {", ".join(names)} ({self.core.phase.value})')
        else:
            self.get_logger().info(f'{", ".join(names)}: applied when the {self.core.phase.value} '
                                   'trial ends (HOLD, FAULT or ~/reset)')

    # -- inputs ----------------------------------------------------------------------------------
    def _stamp(self, header) -> float:
        t = stamp_seconds(header.stamp)
        return t if t > 0.0 else self._fast_clock.now_s()

    def take_pending_inputs(self) -> None:
        """Serve the joint states and IMU samples DDS already holds, oldest first (leg_buffer_stack calls
        this before a force sample it got in-process, so the sample sees the pose of its own step)."""
        for subscription in self.input_subscriptions:
            for message, _ in take_pending(subscription):
                subscription.callback(message)

    def on_force_message(self, message: WrenchStamped) -> None:
        t = self._stamp(message.header)
        if self._inputs_behind(t):
            self._await_inputs(t)
        self._force_rate.tick(t)
        core = self.core
        before, future, resyncs = core.rejected['force'], core.future_force, core.time_base_resyncs
        # The node clock (sim time under use_sim_time) tells a stamp from the future and a restarted
        # source from a late sample.
        command = core.on_force(t, message.wrench.force.z, self._fast_clock.now_s())
        if core.time_base_resyncs != resyncs:
            self.get_logger().error(core.time_base_error)
        elif core.future_force != future:
            self.get_logger().error(core.time_base_error, throttle_duration_sec=1.0)
        elif core.rejected['force'] != before:
            self.get_logger().warning(
                f'rejected a /foot_force sample ({message.wrench.force.z!r} at {t:.6f} s: non-finite, '
                f"duplicated or out of order; {core.rejected['force']} so far)", throttle_duration_sec=1.0)
        self._publish(command, message.header.stamp)
        if self._rehearse_while_falling and command.phase is Phase.FALLING:
            # After the answer went out (off its critical path), and only while the next sample is not due.
            core.rehearse_touchdown(self._fast_clock.now_s())

    def _inputs_behind(self, t: float) -> bool:
        """Under sim time every sample of a step has the step's stamp: a force sample newer than the last
        joint state or IMU sample came before them (DDS delivers topics independently; the driver's
        /foot_force can overtake the bridge's /joint_states under load). Acting on it with the previous
        step's pose made a lockstep trial differ (vmc 1006.3 N instead of 1007.0 N in one default run)."""
        core = self.core
        behind = ((core.last_joint_time is not None and core.last_joint_time < t - 1e-9)
                  or (core.last_imu_time is not None and core.last_imu_time < t - 1e-9))
        return behind and self._alignment_wait > 0.0 and self._fast_clock.is_sim_time

    def _await_inputs(self, t: float) -> None:
        deadline = time.monotonic() + self._alignment_wait
        while True:
            self.take_pending_inputs()
            if not self._inputs_behind(t):
                return
            if time.monotonic() >= deadline:
                self.core.note_unaligned_force()
                self.get_logger().warning(
                    f'a /foot_force sample at {t:.6f} s acted on without its step\'s joint states / IMU '
                    f'(waited {self._alignment_wait * 1e3:.0f} ms; {self.core.unaligned_force} so far)',
                    throttle_duration_sec=1.0)
                return
            time.sleep(0.0001)

    def on_joint_state_message(self, message: JointState) -> None:
        t = self._stamp(message.header)
        try:
            index = [message.name.index(name) for name in self._joint_names]
        except ValueError:
            self._missing_joints += 1
            self.core.rejected['joint_state'] += 1
            self.get_logger().warning(
                f'joint_states without {self._joint_names} (has {list(message.name)}); rejected',
                throttle_duration_sec=1.0)
            return
        try:
            position = [message.position[i] for i in index]
            velocity = [message.velocity[i] for i in index]
            effort = [message.effort[i] for i in index] if len(message.effort) else []
        except IndexError:
            position = velocity = effort = []       # wrong-length arrays: the core rejects them
        before = self.core.rejected['joint_state']
        self.core.on_joint_state(t, position, velocity, effort)
        if self.core.rejected['joint_state'] != before:
            self.get_logger().warning('rejected a joint_states message (wrong length or non-finite)',
                                      throttle_duration_sec=1.0)

    def _on_imu(self, message: Imu) -> None:
        a = message.linear_acceleration
        self.core.on_imu(self._stamp(message.header), (a.x, a.y, a.z))

    def check_inputs(self) -> None:
        command = self.core.check_inputs(self._fast_clock.now_s())
        if command is not None:
            # Throttled: on an overloaded machine a 10 ms input_timeout can flip FAULT <-> running
            # hundreds of times a second, and a log line each (stderr + /rosout) makes it worse.
            self.get_logger().error(f'FAULT: {self.core.fault_reason}; holding zero velocity '
                                    f"({self.core.status()['fault_recoveries']} recoveries so far)",
                                    throttle_duration_sec=1.0)
            self._publish(command, self.get_clock().now().to_msg())
        elif self.core.phase != self._published_phase:
            self._publish_phase()

    # -- outputs ---------------------------------------------------------------------------------
    def _publish(self, command: ControlCommand, stamp) -> None:
        if self.command_sink is not None:
            self.command_sink(command)
        data = self._command_cdr.fill(float(command.values[0]), float(command.values[1]))
        if command.mode == VELOCITY:
            self._velocity_publisher.publish(data)
        else:
            self._effort_publisher.publish(data)
        self._commands += 1
        if command.planned_hip_velocity is not None:
            self._plan_publisher.publish(self._plan_cdr.fill(stamp.sec, stamp.nanosec,
                                                             float(command.planned_hip_velocity)))
        if command.phase != self._published_phase:
            self._publish_phase()

    # Phases during which a log line waits: an rclpy log call costs 0.3-2 ms here (it inspects the
    # caller's source file, then stderr, the log file and /rosout), and the touchdown sample's line made
    # the next sample's answer miss its 1 kHz step in realtime trials (docs/architecture.md).
    QUIET_PHASES = (Phase.FALLING, Phase.BUFFERING)

    def republish_phase(self) -> None:
        """The current phase once more (latched): for a recorder attached after start-up."""
        self._phase_publisher.publish(String(data=self.core.phase.value))

    def _publish_phase(self) -> None:
        phase = self.core.phase
        previous, self._published_phase = self._published_phase, phase
        self._phase_publisher.publish(String(data=phase.value))
        if previous is None:
            return
        detail = ''
        if phase == Phase.BUFFERING:
            detail = (f' at {self.core.touchdown_time:.3f} s (touchdown speed {self.core.touchdown_speed:.3f} '
                      f'm/s from {self.core.touchdown_speed_source})')
        elif phase == Phase.HOLD:
            detail = f' ({self.core.hold_reason})'
        elif phase == Phase.FAULT:
            detail = f' ({self.core.fault_reason})'
        line = f'phase {previous.value} -> {phase.value}{detail}'
        if phase in self.QUIET_PHASES:
            self._quiet_lines.append(line)        # logged once the phase leaves them (below)
            return
        self.flush_phase_log()
        if Phase.FAULT in (phase, previous):      # dropouts and recoveries: throttled (see above)
            self.get_logger().info(line, throttle_duration_sec=1.0)
        else:
            self.get_logger().info(line)
        if previous == Phase.BUFFERING and phase == Phase.HOLD:
            # The drop's report (its first buffer command, rejected samples) now, not at the next 1 Hz
            # tick: a lockstep trial can end within the second, and its bag would lack it.
            self._diagnostics.publish_now()

    def flush_phase_log(self) -> None:
        """The phase changes held back during FALLING / BUFFERING, in order (each names its moment)."""
        lines, self._quiet_lines = self._quiet_lines, []
        for line in lines:
            self.get_logger().info(line)

    def destroy_node(self) -> None:
        self.flush_phase_log()                  # a run stopped mid-drop still says what it did
        super().destroy_node()

    # -- services --------------------------------------------------------------------------------
    def _on_arm(self, request, response):
        response.success, response.message = self.core.arm()
        self._publish_phase()
        return response

    def _on_reset(self, request, response):
        response.success, response.message = self.core.reset()
        self._publish_phase()
        return response

    # -- diagnostics -----------------------------------------------------------------------------
    def _health(self) -> list[StatusReport]:
        status = self.core.status()
        now = self.get_clock().now().nanoseconds * 1e-9
        values = {k: ('' if v is None else v) for k, v in status.items()}
        values.update(force_rate_hz=self._force_rate.rate(now), commands=self._commands,
                      missing_joint_names=self._missing_joints)
        for name, last in (('force_age_s', self.core.last_force_time),
                           ('joint_state_age_s', self.core.last_joint_time),
                           ('imu_age_s', self.core.last_imu_time)):
            values[name] = -1.0 if last is None else now - last
        rejected = status['rejected_force'] + status['rejected_joint_state'] + status['rejected_imu']
        time_base = self.core.time_base_error      # until ~/arm or ~/reset
        if self.core.phase == Phase.FAULT:
            level, text = ERROR, f'FAULT: {self.core.fault_reason}' + (f'; {time_base}' if time_base else '')
        elif time_base:
            level, text = ERROR, f'{self.core.phase.value}; {time_base}'
        elif self.core.last_force_time is None or self.core.last_joint_time is None:
            level, text = WARN, 'waiting for /foot_force and /joint_states'
        elif rejected:
            level, text = WARN, f'{self.core.phase.value}; {rejected} input samples rejected'
        else:
            level, text = OK, self.core.phase.value
        values = {k: (v if not isinstance(v, float) or math.isfinite(v) else str(v))
                  for k, v in values.items()}
        return [StatusReport('controller', level, text, values)]


main = make_main(BufferControllerNode)
