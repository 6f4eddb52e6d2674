"""The can_motor_driver node: velocity/effort commands -> CAN frames, motor replies -> /joint_states.

Thin: parameters (``parameters.py``), topics, services, timers; the logic is ``driver_core.DriverCore``,
the bus is ``bus.BusConnection``. Replies are handled in the bus reader thread as they arrive (core under
a lock, /joint_states published from there): waking the executor for each of ~4000 frames/s would cost
more than the commands themselves. Commands, timers and services run in the SingleThreadedExecutor.

Composed in leg_buffer_stack (``command_subscriptions=False, polled_bus=True``) there is no reader
thread on a bus with a socket: the stack's loop waits on ``bus.fileno()`` and calls ``poll_bus()``, and
every /joint_states also goes to ``joint_state_sink`` (the controller, in-process) before it is published.
"""
from __future__ import annotations

import collections
import os
import select
import sys
import threading
import time
from types import SimpleNamespace

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from leg_common.cdr_template import STAMP_FIELDS, CdrTemplate
from leg_common.diagnostics import DiagnosticsPublisher
from leg_common.fast_clock import FastClock
from leg_common.health import ERROR, OK, WARN, StatusReport
from leg_common.interfaces import EFFORT_COMMANDS, JOINT_STATES, VELOCITY_COMMANDS
from leg_common.joint_command import EFFORT, VELOCITY, CommandRejected
from leg_common.leg_config import leg_config
from leg_common.node_main import make_main
from leg_common.qos import stream_qos
from leg_common.ros_params import declare_parameters
from leg_common.stop_signals import install_stop_signals

from .bus import BusConnection, isolation_problem
from .driver_core import DriverCore
from .frames import Frame
from .parameters import ALL_DRIVER_PARAMS, CONFIG_FILES, NODE_NAME, bus_config, motor_specs, safety_config

LATENCY_WINDOW = 5000


def set_realtime_priority(priority: int) -> str | None:
    """SCHED_FIFO for every thread of this process (executor, bus reader, DDS threads); None if done."""
    try:
        for task in os.listdir('/proc/self/task'):
            os.sched_setscheduler(int(task), os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as error:
        return str(error)
    return None


class CanMotorDriver(Node):
    def __init__(self, command_subscriptions: bool = True, polled_bus: bool = False):
        """``command_subscriptions=False``: commands come from ``apply_command`` calls in the same
        process (leg_buffer_stack), not from the command topics. ``polled_bus``: the caller reads the
        bus (``poll_bus``) in its own thread where the interface allows it (``bus.polled`` says)."""
        super().__init__(NODE_NAME)
        # Two busy threads (executor, bus reader): hand the GIL over after 0.5 ms, not the default 5 ms,
        # so a command never waits for a whole switch interval.
        sys.setswitchinterval(0.0005)
        p = declare_parameters(self, ALL_DRIVER_PARAMS, CONFIG_FILES)
        leg = leg_config(p)
        specs = motor_specs(p, leg)
        self.bus_config = bus_config(p)
        self.safety = safety_config(p)
        self.core = DriverCore(specs, self.safety)
        self._joint_state_period = p['joint_state_period']
        self._last_publish = 0.0
        self._lock = threading.Lock()
        # Command -> frames sent: from the DDS receive time (rmw received_timestamp, includes waiting for
        # the executor) and from the callback entry (the driver's own processing).
        self._latency_ns: collections.deque = collections.deque(maxlen=LATENCY_WINDOW)
        self._processing_ns: collections.deque = collections.deque(maxlen=LATENCY_WINDOW)
        self._bus_events: collections.deque = collections.deque()
        self.bus_offs = 0
        self._last_bus_off: float | None = None
        self._faulted: dict[str, str] = {}
        # Called with each JointState before it is published (leg_buffer_stack: the controller in-process).
        self.joint_state_sink = None
        self._fast_clock = FastClock(self.get_clock())
        self._joint_state_templates: dict[tuple, CdrTemplate] = {}
        problem = isolation_problem(self.bus_config)
        if problem:
            self.get_logger().warning(problem)

        qos = stream_qos(p['sensor_data_qos'])
        self._joint_states = self.create_publisher(JointState, JOINT_STATES.node_name(NODE_NAME), qos)
        self.bus = BusConnection(self.bus_config, self._on_bus_frame, self._on_bus_event, polled=polled_bus)
        self._command_subscriptions = []
        if command_subscriptions:
            self._command_subscriptions = [
                self.create_subscription(Float64MultiArray, VELOCITY_COMMANDS.node_name(NODE_NAME),
                                         lambda msg, info: self._on_command(VELOCITY, msg, info), qos),
                self.create_subscription(Float64MultiArray, EFFORT_COMMANDS.node_name(NODE_NAME),
                                         lambda msg, info: self._on_command(EFFORT, msg, info), qos)]
        self.create_service(Trigger, '~/enable', self._enable)
        self.create_service(Trigger, '~/disable', self._disable)
        self.create_service(Trigger, '~/set_zero', self._set_zero)
        self.create_service(Trigger, '~/clear_faults', self._clear_faults)
        self._hot_timers = [self.create_timer(p['watchdog_period'], self.watchdog),
                            self.create_timer(self._joint_state_period, self._publish_if_pending)]
        self._diagnostics = DiagnosticsPublisher(self, self._reports, p['diagnostics_period'],
                                                 hardware_id=f'{self.bus_config.interface}:{self.bus_config.channel}')
        self.bus.start()
        if p['realtime_priority']:
            problem = set_realtime_priority(p['realtime_priority'])
            if problem:
                self.get_logger().warning(f'realtime_priority {p["realtime_priority"]} not applied: {problem}')
        names = ', '.join(f'{s.joint}={s.protocol}#{s.motor_id}' for s in specs)
        self.get_logger().info(f'bus {self.bus_config.interface} {self.bus_config.channel} '
                               f'({"open" if self.bus.is_open else "not open yet"}), motors {names}')
        if p['enable_on_start']:
            ok, message = self._enable_verified()
            (self.get_logger().info if ok else self.get_logger().error)(f'enable_on_start: {message}')
        install_stop_signals(self)   # SIGINT/SIGTERM stop the spin between callbacks

    def spin(self, executor) -> None:
        """Run alone (``leg_common.node_main``): the command topics served by ``leg_common.hot_loop`` (no
        executor turn per command), the watchdog and the joint-state publication at their periods from
        the same thread; the executor every 20 ms for services and diagnostics."""
        from leg_common.hot_loop import spin_hot
        spin_hot(self, executor, self._command_subscriptions,
                 timers=self._hot_timers, with_info=True)

    # ---- bus ------------------------------------------------------------------------------------
    def _on_bus_frame(self, frame: Frame, stamp: float) -> None:   # reader thread
        if frame.arbitration_id in self.core.echo_ids and not (frame.is_error_frame or frame.is_extended_id):
            return   # our own commands (udp_multicast loops every frame back), counted by nobody
        with self._lock:
            now = time.monotonic()
            # The kernel's receive time (wall clock) on the monotonic clock: reply gaps are measured on
            # the bus, not stretched by this thread waiting for the GIL or the CPU.
            arrived = now - min(max(time.time() - stamp, 0.0), 1.0) if stamp else now
            result = self.core.on_frame(frame, arrived)
            if result == 'state' and self.core.complete_update(now):
                self._publish(now)
        if result == 'bus_off':
            self.bus_offs += 1
            self._last_bus_off = time.monotonic()
            self.bus.request_reopen('bus-off error frame')

    def _on_bus_event(self, text: str) -> None:   # reader thread
        self._bus_events.append(text)

    def poll_bus(self) -> None:
        """Polled bus: the frames that arrived, handled now in the caller's thread."""
        self.bus.poll()

    def _wait_for_replies(self, seconds: float) -> None:
        """Let ``seconds`` pass while replies are handled (by the reader thread, or here when polled)."""
        if not self.bus.polled:
            time.sleep(seconds)
            return
        end = time.monotonic() + seconds
        while True:
            self.bus.poll()
            left = end - time.monotonic()
            if left <= 0.0:
                return
            fd = self.bus.fileno()
            if fd < 0:
                time.sleep(left)
                return
            select.select([fd], [], [], left)

    def _send(self, frames: list[Frame]) -> None:
        for frame in frames:
            self.bus.send(frame)

    # ---- commands -------------------------------------------------------------------------------
    def _on_command(self, kind: str, msg: Float64MultiArray, info) -> None:
        received = info.get('received_timestamp', 0) if isinstance(info, dict) else 0
        self.apply_command(kind, msg.data, received)

    def apply_command(self, kind: str, values, received_ns: int = 0) -> None:
        """One [hip, knee] command -> its frames on the bus (``received_ns``: wall time it arrived)."""
        entered = time.perf_counter_ns()
        try:
            with self._lock:
                frames = self.core.command(kind, values, time.monotonic())
        except CommandRejected as error:
            self.get_logger().warning(f'rejected: {error}', throttle_duration_sec=1.0)
            return
        self._send(frames)
        if frames:
            self._processing_ns.append(time.perf_counter_ns() - entered)
            if received_ns:
                self._latency_ns.append(time.time_ns() - received_ns)

    def watchdog(self) -> None:
        """Every ``watchdog_period``: command timeout -> hold, keepalives, motor-mode tracking (its timer;
        leg_buffer_stack calls it from its own loop, where the executor's timers get few turns)."""
        while self._bus_events:
            self.get_logger().warning(self._bus_events.popleft())
        with self._lock:
            was_timed_out = self.core.timed_out
            frames = self.core.tick(time.monotonic())
        self._send(frames)
        faulted = {m.spec.joint: m.latched_fault or m.mode_lost for m in self.core.faulted}
        for joint in faulted.keys() - self._faulted.keys():
            self.get_logger().error(f'{joint}: {faulted[joint]}: commands ignored, policy '
                                    f'{self.safety.fault_policy}')
        self._faulted = faulted
        if self.core.timed_out and not was_timed_out:
            self.get_logger().warning(
                f'no command for {self.core.command_timeout * 1e3:.0f} ms: zero velocity, damping hold')

    # ---- joint states ---------------------------------------------------------------------------
    def _publish_if_pending(self) -> None:
        with self._lock:
            now = time.monotonic()
            if now - self._last_publish >= 0.5 * self._joint_state_period and \
                    self.core.pending_update(now, grace=self._joint_state_period):
                self._publish(now)

    def _publish(self, now: float) -> None:   # with self._lock held
        sample = self.core.joint_state(now)
        self._last_publish = now
        if sample is None or not self.context.ok():
            return
        sec, nanosec = divmod(self._fast_clock.now_ns(), 1_000_000_000)
        if self.joint_state_sink is not None:
            # The fields the controller reads, as plain Python (building an rclpy JointState cost more
            # than the controller's use of it; the same shape as leg_common.cdr_view's).
            self.joint_state_sink(SimpleNamespace(
                header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)), name=sample.names,
                position=sample.position, velocity=sample.velocity, effort=sample.effort))
        try:
            self._joint_states.publish(self._joint_state_cdr(sample).fill(
                sec, nanosec, *sample.position, *sample.velocity, *sample.effort))
        except RuntimeError:
            # SIGINT/SIGTERM shut the context down while the bus reader thread was publishing (rclpy's
            # RCLError "publisher's context is invalid"): nothing to publish to any more, and the reader
            # thread must live on until on_shutdown() has sent the exit-motor-mode frames.
            if self.context.ok():
                raise

    def _joint_state_cdr(self, sample) -> CdrTemplate:
        """The pre-serialised JointState for these joints (rclpy's conversion of a JointState cost
        more than the reply it reports; one template per set of joints, as a silent motor is left out)."""
        key = (tuple(sample.names), len(sample.position), len(sample.velocity), len(sample.effort))
        template = self._joint_state_templates.get(key)
        if template is None:
            n = len(sample.position)
            fields = STAMP_FIELDS + tuple((f'{array}[{i}]', 'float64') for array, size in (
                ('position', n), ('velocity', key[2]), ('effort', key[3])) for i in range(size))
            template = self._joint_state_templates[key] = CdrTemplate(JointState(
                name=list(sample.names), position=[0.0] * n, velocity=[0.0] * key[2], effort=[0.0] * key[3]),
                fields)
        return template

    # ---- services -------------------------------------------------------------------------------
    def _enable_verified(self) -> tuple[bool, str]:
        """Enter motor mode, then wait for every motor to answer inside its limits without a fault (the
        holds keep going meanwhile); otherwise leave motor mode again and say why."""
        if not self.bus.is_open:
            return False, f'bus not open ({self.bus.last_error}): motor mode not entered'
        with self._lock:
            started = time.monotonic()
            frames = self.core.enable(started)
        self._send(frames)
        deadline = started + self.safety.enable_timeout
        while True:
            self._wait_for_replies(min(self.safety.tick_period, max(deadline - time.monotonic(), 0.0)))
            with self._lock:
                now = time.monotonic()
                frames = self.core.tick(now)
                problem = self.core.enable_problem(now)
            self._send(frames)
            if not problem:
                return True, (f'motor mode entered on {", ".join(self.core.joint_names)} '
                              f'(verified in {(now - started) * 1e3:.0f} ms)')
            if now >= deadline:
                with self._lock:
                    frames = self.core.disable(time.monotonic())
                self._send(frames)
                return False, (f'enable refused after {self.safety.enable_timeout * 1e3:.0f} ms, motors left '
                               f'out of motor mode: {problem}')

    def _enable(self, request, response):
        response.success, response.message = self._enable_verified()
        (self.get_logger().info if response.success else self.get_logger().error)(response.message)
        return response

    def _disable(self, request, response):
        with self._lock:
            frames = self.core.disable(time.monotonic())
        self._send(frames)
        response.success = self.bus.is_open
        response.message = 'motor mode left on ' + ', '.join(self.core.joint_names)
        self.get_logger().info(response.message)
        return response

    def _clear_faults(self, request, response):
        with self._lock:
            cleared = self.core.clear_faults(time.monotonic())
        response.success = True
        response.message = (f'latched faults cleared: {cleared}' if cleared else 'no latched fault') + \
            ('; call ~/enable to re-enter motor mode' if not self.core.enabled or self.core.faulted else '')
        self.get_logger().info(response.message)
        return response

    def _set_zero(self, request, response):
        try:
            with self._lock:
                frames = self.core.set_zero(time.monotonic())
        except CommandRejected as error:
            response.success, response.message = False, str(error)
            return response
        self._send(frames)
        response.success = True
        response.message = 'present positions set as the motors\' zero on ' + ', '.join(self.core.joint_names)
        self.get_logger().info(response.message)
        return response

    # ---- diagnostics ----------------------------------------------------------------------------
    def _reports(self) -> list[StatusReport]:
        with self._lock:
            reports = self.core.reports(time.monotonic())
        for key, samples in (('command_to_frame', self._latency_ns), ('callback_to_frame', self._processing_ns)):
            if samples:
                latency = np.array(samples) * 1e-6
                reports[0].values.update({f'{key}_p50_ms': float(np.percentile(latency, 50)),
                                          f'{key}_p99_ms': float(np.percentile(latency, 99)),
                                          f'{key}_max_ms': float(latency.max()),
                                          f'{key}_samples': int(latency.size)})
        stats = self.bus.stats()
        stats['bus_off'] = self.bus_offs
        now = time.monotonic()
        window = self.bus_config.error_window
        recent = [t for t in (self.bus.last_problem, self._last_bus_off) if t is not None and now - t < window]
        if not self.bus.is_open:
            level, message = ERROR, f'bus not open: {self.bus.last_error}'
        elif recent or self.core.recent_errors.rate(now):
            level, message = WARN, (f'bus errors within the last {window:g} s (totals: {self.core.error_frames} '
                                    f'error frames, {self.bus_offs} bus-off, {self.bus.send_errors} send errors, '
                                    f'{self.bus.reopens} reopens)')
        else:
            level, message = OK, 'bus open'
        reports.insert(0, StatusReport('bus', level, message, stats))
        return reports

    def on_shutdown(self) -> None:
        """SIGINT/SIGTERM: a damping phase (zero velocity, so the leg does not drop), then every motor leaves
        motor mode before the bus closes."""
        try:
            if self.bus.is_open:
                damping = self.safety.shutdown_damping if self.core.enabled else 0.0
                end = time.monotonic() + damping
                while time.monotonic() < end:
                    with self._lock:
                        frames = self.core.hold_all(time.monotonic())
                    self._send(frames)
                    time.sleep(min(self.safety.keepalive_period, max(end - time.monotonic(), 0.0)))
                with self._lock:
                    frames = self.core.disable(time.monotonic())
                self._send(frames)
                # The rosout logger is gone once SIGINT shut the context down: plain stderr.
                print(f'[{NODE_NAME}] shutdown: {damping:g} s damping, then exit motor mode sent to every '
                      'motor', file=sys.stderr, flush=True)
        finally:
            self.bus.stop()


main = make_main(CanMotorDriver)
