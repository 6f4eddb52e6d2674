"""``leg_sim_bridge``: the drop rig on the robot's topics (docs/leg_sim_bridge.md).

Per step it publishes, in this order, /clock, /joint_states, /imu, /foot_load_cell/voltage,
/sim/foot_contact_wrench, /sim/hip_odometry. Commands come on /leg_velocity_controller/commands and
/leg_effort_controller/commands ([hip, knee]); the mode follows the topic last written. Lockstep
(default) takes one step per command message (``lockstep.Handshake``); realtime paces to the wall
clock. Services ~/drop and ~/reset; health on /diagnostics; the stepping state and the last release
time, typed, on the latched ~/state (docs/interfaces.md).
"""
from __future__ import annotations

import gc
import os
import sys
import threading
import time

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import Imu, JointState, TimeReference
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import Trigger

from leg_common.cdr_template import STAMP_FIELDS, CdrTemplate
from leg_common.diagnostics import DiagnosticsPublisher
from leg_common.health import ERROR, OK, WARN, RateMeter, StatusReport
from leg_common.interfaces import (CLOCK, CONTACT_WRENCH, EFFORT_COMMANDS, HIP_ODOMETRY, IMU, JOINT_STATES,
                                   VELOCITY_COMMANDS, VOLTAGE)
from leg_common.joint_command import CommandRejected, JointCommandLimiter
from leg_common.leg_config import LEG_PARAMS, leg_config
from leg_common.node_main import make_main
from leg_common.param_spec import ParameterValidationError
from leg_common.qos import stream_qos
from leg_common.realtime import set_affinity
from leg_common.ros_params import declare_parameters

from .lockstep import CONTACT_FORCE, FREE_RUN, LOCKSTEP, Handshake, Pacer, StepAnswers
from .parameters import BRIDGE_PARAMS, CONFIG_FILES, NODE_NAME, SIM_PARAMS
from .rig import DropRig, RigSample
from .sim_config import SimConfig, sim_config
from .urdf import RAIL_JOINT

LOAD_CELL_FRAME = 'foot_load_cell'     # the voltage's frame: the cell's axis is z (as /foot_force)
# /clock: reliable keep-last (matches rclpy's best-effort TimeSource subscription too). A reliable
# reader further behind than the depth loses ticks: depth 1 lost them to a recorder one step behind,
# depth 10 to one stalled 10 ms in a loaded realtime trial (its map then stamped the controller's
# phase and commands up to the gap early: clock_map). 1000 = 1 s at 1 kHz; a keep-last writer never
# waits for a reader, so the depth costs the bridge memory only.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# ~/state: latched, deep enough that a reader sees every transition (they are >= resync_quiet apart).
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
JITTER_WINDOW = 10000        # step latencies kept for the jitter statistics (10 s at 1 kHz)
# Realtime: the executor's turn for services, timers and diagnostics between steps.
REALTIME_EXECUTOR_TURN = 0.2    # [s wall]
RESYNC_QUIET = 'lockstep.resync_quiet'


def stamp(sim_time: float) -> Time:
    nanoseconds = int(round(sim_time * 1e9))
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


class LockstepTiming:
    """Where a lockstep step's wall time goes: waiting for the command vs stepping + publishing."""

    def __init__(self):
        self.steps = 0
        self.wait = 0.0
        self.work = 0.0

    def add(self, wait: float, work: float) -> None:
        self.steps += 1
        self.wait += wait
        self.work += work

    def take(self) -> dict:
        """Means since the last call [ms]."""
        if not self.steps:
            return {}
        figures = {'command_wait_ms_mean': self.wait / self.steps * 1000.0,
                   'step_and_publish_ms_mean': self.work / self.steps * 1000.0,
                   'lockstep_steps': self.steps}
        self.__init__()
        return figures


class RealtimeLoopTiming:
    """Where a realtime step's time goes, per section of the pacing loop since the last report (the
    executor's turn, the wake-up after the deadline, taking the commands, the step = physics + DDS
    publish + bag write): the time per second of each and its longest, and how many steps started more
    than ``LATE_STEP`` after their deadline. A p99 lateness of 10-20 ms is one stall of that length in a
    trial: the worst figures say in which section it fell (docs/architecture.md: in all of them, the
    vCPU was held)."""

    SECTIONS = ('executor_turn', 'wake_up', 'commands', 'step', 'physics', 'dds_publish', 'bag_write')
    LATE_STEP = 0.002       # [s] the trials' validity bound (leg_drop_trials.loop_timing)

    def __init__(self):
        self.worst = dict.fromkeys(self.SECTIONS, 0.0)
        self.total = dict.fromkeys(self.SECTIONS, 0.0)
        self.late_steps = 0
        self.started = time.monotonic()

    def add(self, section: str, seconds: float) -> None:
        self.total[section] += seconds
        if seconds > self.worst[section]:
            self.worst[section] = seconds

    def take(self) -> dict:
        """The worst of each section since the last call [ms], and the late steps."""
        figures = {f'worst_{k}_ms': v * 1000.0 for k, v in self.worst.items()}
        elapsed = max(time.monotonic() - self.started, 1e-9)
        figures.update({f'time_{k}_ms_per_s': v * 1000.0 / elapsed for k, v in self.total.items()})
        figures['late_steps_over_2ms'] = self.late_steps
        self.__init__()
        return figures


def set_realtime_priority(priority: int, pacer_thread: int | None = None) -> str | None:
    """SCHED_FIFO for every thread of this process (executor, DDS), the pacer one level above the
    rest so its deadline wins the CPU; None if done."""
    try:
        for task in os.listdir('/proc/self/task'):
            level = min(priority + 1, 99) if int(task) == pacer_thread else priority
            os.sched_setscheduler(int(task), os.SCHED_FIFO, os.sched_param(level))
    except (OSError, AttributeError) as error:
        return str(error)
    return None


class LegSimBridge(Node):
    def __init__(self, parameter_overrides=None):
        """``parameter_overrides``: rclpy's, over the command line's (``leg_buffer_stack`` composes the bridge
        on the wall clock while its controller runs on sim time)."""
        super().__init__(NODE_NAME, parameter_overrides=parameter_overrides)
        p = declare_parameters(self, LEG_PARAMS + SIM_PARAMS + BRIDGE_PARAMS, CONFIG_FILES,
                               on_change=self._on_parameters_set)
        self.params = p
        self.leg = leg_config(p)
        self.sim = sim_config(p)
        self._pending_sim: SimConfig | None = None
        self.mode = p['mode']
        self.command_timeout = p['command_timeout']
        self.commands = JointCommandLimiter(self.leg.joint_names, self.leg.velocity_limit, self.leg.effort_limit)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._step_rate = RateMeter(window=1.0)
        # Step lateness [s], the last JITTER_WINDOW in a preallocated ring: the diagnostics' percentiles
        # then cost ~0.2 ms, where converting a 10,000-entry deque took ~1 ms of a real-time turn.
        self._latencies = np.zeros(JITTER_WINDOW)
        self._latency_count = 0
        self._timing = LockstepTiming()
        self._realtime_timing = RealtimeLoopTiming()
        self._step_answers = StepAnswers()
        self._saturated = 0
        self._holding = True                   # watchdog: joints held until a command comes
        self._command_mode = 'velocity'
        self._command = np.zeros(2)
        self._last_command_sim: float | None = None
        self._imu_frame, self._world_frame = p['imu_frame'], p['world_frame']

        self.rig = DropRig(self.leg, self.sim, gui=p['gui'])
        qos = stream_qos(p['sensor_data_qos'])
        # Creation order = publishing order: /clock first, so nodes on sim time stamp with it.
        # Names from the interface table: relative (remappable), /clock absolute.
        self._clock_pub = self.create_publisher(ClockMessage, CLOCK.node_name(NODE_NAME), CLOCK_QOS)
        self._joint_pub = self.create_publisher(JointState, JOINT_STATES.node_name(NODE_NAME), qos)
        self._imu_pub = self.create_publisher(Imu, IMU.node_name(NODE_NAME), qos)
        self._voltage_pub = self.create_publisher(Vector3Stamped, VOLTAGE.node_name(NODE_NAME), qos)
        self._wrench_pub = self.create_publisher(WrenchStamped, CONTACT_WRENCH.node_name(NODE_NAME), qos)
        self._odometry_pub = self.create_publisher(Odometry, HIP_ODOMETRY.node_name(NODE_NAME), qos)
        self._prepare_messages()
        self._bag = self._open_bag(p['record.bag_path'])
        self._published_ns = 0              # the last step's sim time [ns] (its /clock)
        self._command_subscriptions = (
            ('velocity', self.create_subscription(Float64MultiArray, VELOCITY_COMMANDS.node_name(NODE_NAME),
                                                  lambda m: self._on_command('velocity', m), qos)),
            ('effort', self.create_subscription(Float64MultiArray, EFFORT_COMMANDS.node_name(NODE_NAME),
                                                lambda m: self._on_command('effort', m), qos)))
        self.create_service(Trigger, '~/drop', self._on_drop)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self._diagnostics = DiagnosticsPublisher(self, self._health, p['diagnostics_period'])
        self._state_pub = self.create_publisher(TimeReference, '~/state', STATE_QOS)
        self._released_at = 0.0
        self._drop_requested = False     # ~/drop: the next step is the release (_release)

        # One lock around the rig and the command state: the executor thread steps in lockstep,
        # the pacing thread in realtime mode and while free-running.
        self._lock = threading.Lock()
        self._pacer = Pacer(self.sim.time_step / p['realtime_factor'])
        self._handshake = Handshake(p['lockstep.timeout'], p['lockstep.resync_quiet'],
                                    p['lockstep.first_answer_timeout'])
        self._lead_steps = p['lockstep.lead_steps']
        self._publish(self.rig.reset())
        self._handshake.published(time.monotonic())
        if self._bag is not None:
            self.create_timer(p['record.checkpoint_period'], self._checkpoint_bag, clock=self._steady)
        if self.mode == LOCKSTEP:
            self._prime()
            check = min(p['lockstep.timeout'] / 4.0, 0.01)
            self._check_timer = self.create_timer(check, self._on_check, clock=self._steady)
        self._running = True
        self._pacing = threading.Event()
        # Realtime: paced by ``spin`` in the executor's own thread (no second Python thread, no GIL
        # hand-over); the pacing thread below only serves lockstep's free-run.
        # Wall-clock pacing in a thread of its own: an rclpy timer shares the executor with the
        # subscriptions and wakes up to ~1 ms late under load; sleeping to an absolute deadline
        # keeps the step jitter to the scheduler's.
        self._pace_thread = threading.Thread(target=self._pace_loop, name='pacer', daemon=True)
        self._pace_thread.start()
        self._publish_state()
        self._priority_problem = None
        if p['realtime_priority']:
            self._priority_problem = set_realtime_priority(p['realtime_priority'],
                                                           self._pace_thread.native_id)
            if self._priority_problem:
                self.get_logger().warning(f"realtime_priority {p['realtime_priority']} not applied: "
                                          f'{self._priority_problem}')
        if p['cpu'] >= 0:
            # A loop on the same core waits for every step of the (higher-priority) bridge: in realtime
            # trials the touchdown's answer then missed its step (docs/architecture.md).
            problem = set_affinity([p['cpu']])
            if problem:
                self._priority_problem = f"{self._priority_problem or ''} cpu {p['cpu']}: {problem}".strip()
                self.get_logger().warning(f"cpu {p['cpu']} not applied: {problem}")
        self.get_logger().info(
            f'{self.mode} at {1.0 / self.sim.time_step:.0f} Hz, drop height '
            f'{self.sim.drop_height * 1000:.0f} mm, {self.sim.contact_model} pad '
            f'k={self.sim.contact_stiffness:g} N/m, ' + (
                f'beta={self.sim.hunt_crossley_damping:g} s/m' if self.sim.contact_model == 'hunt_crossley'
                else f'c={self.sim.contact_damping:g} N s/m'))

    # -- run-time parameter sets ---------------------------------------------------------------
    def _on_parameters_set(self, names: tuple[str, ...], values: dict) -> None:
        if RESYNC_QUIET in names:
            # A new quiet re-enters lockstep through it at once: what the loop still has in flight
            # (answers to free-run samples) is answered and dropped before stepping resumes.
            with self._lock:
                if self.mode == LOCKSTEP:
                    self._pacing.clear()
                    self._handshake.resync(time.monotonic(), values[RESYNC_QUIET])
                    self._publish_state()
            self.get_logger().info(f'{RESYNC_QUIET} = {values[RESYNC_QUIET]:g} s: re-entering lockstep')
        sim_names = [n for n in names if n != RESYNC_QUIET]
        if sim_names:
            # Drop height, noise and seed: taken at the next ~/drop or ~/reset (which re-seed the noise),
            # so a trial in flight keeps the stream it started with.
            self._pending_sim = sim_config(values)
            self.get_logger().info(f'{", ".join(sim_names)}: applied at the next ~/drop or ~/reset')

    def _apply_pending_sim(self) -> None:
        if self._pending_sim is None:
            return
        self.sim, self._pending_sim = self._pending_sim, None
        self.rig.set_live_config(self.sim)
        self._set_imu_covariance()

    # -- messages -----------------------------------------------------------------------------
    def _set_imu_covariance(self) -> None:
        accel_var, gyro_var = self.sim.accel_noise ** 2, self.sim.gyro_noise ** 2
        self._imu_msg.linear_acceleration_covariance = [accel_var, 0., 0., 0., accel_var, 0., 0., 0.,
                                                        accel_var]
        self._imu_msg.angular_velocity_covariance = [gyro_var, 0., 0., 0., gyro_var, 0., 0., 0.,
                                                     gyro_var]
        if hasattr(self, '_templates'):      # a live change of the noise: the constant part changed
            self._templates['imu'] = self._imu_template()

    def _imu_template(self) -> CdrTemplate:
        return CdrTemplate(self._imu_msg, STAMP_FIELDS + tuple(
            (f'{v}.{a}', 'float64') for v in ('linear_acceleration', 'angular_velocity') for a in 'xyz'))

    def _prepare_messages(self) -> None:
        self._clock_msg = ClockMessage()
        self._joint_msg = JointState()
        self._joint_msg.name = [*self.leg.joint_names, RAIL_JOINT]
        self._imu_msg = Imu()
        self._imu_msg.header.frame_id = self._imu_frame
        self._imu_msg.orientation.w = 1.0         # the hip block only translates on its rail
        self._set_imu_covariance()
        # The load cell's axial channel in vector.z, stamped with its step (docs/interfaces.md).
        self._voltage_msg = Vector3Stamped()
        self._voltage_msg.header.frame_id = LOAD_CELL_FRAME
        self._wrench_msg = WrenchStamped()
        self._wrench_msg.header.frame_id = self._world_frame
        self._odometry_msg = Odometry()
        self._odometry_msg.header.frame_id = self._world_frame
        self._odometry_msg.child_frame_id = self._imu_frame
        self._odometry_msg.pose.pose.orientation.w = 1.0
        # Per step only stamps and values change: publish pre-serialised CDR (leg_common.cdr_template;
        # rclpy's message conversion cost more than the physics step).
        joint_fields = tuple((f'{a}[{i}]', 'float64') for a in ('position', 'velocity', 'effort')
                             for i in range(3))
        self._joint_msg.position = self._joint_msg.velocity = self._joint_msg.effort = [0.0] * 3
        xyz = ('x', 'y', 'z')
        self._templates = {
            'clock': CdrTemplate(self._clock_msg, (('clock.sec', 'int32'), ('clock.nanosec', 'uint32'))),
            'joints': CdrTemplate(self._joint_msg, STAMP_FIELDS + joint_fields),
            'imu': self._imu_template(),
            'voltage': CdrTemplate(self._voltage_msg, STAMP_FIELDS + (('vector.z', 'float64'),)),
            'wrench': CdrTemplate(self._wrench_msg, STAMP_FIELDS + tuple(
                (f'wrench.force.{a}', 'float64') for a in xyz)),
            'odometry': CdrTemplate(self._odometry_msg, STAMP_FIELDS + (
                ('pose.pose.position.z', 'float64'), ('twist.twist.linear.z', 'float64'))),
        }

    def _publish(self, s: RigSample) -> None:
        nanoseconds = int(round(s.time * 1e9))
        self._published_ns = nanoseconds
        sec, nanosec = nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000
        templates = self._templates
        q, qd, tau = s.joint_position, s.joint_velocity, s.joint_effort
        a, w = s.imu_linear_acceleration, s.imu_angular_velocity
        f = s.contact_force_world
        samples = (
            (self._clock_pub, templates['clock'].fill(sec, nanosec)),
            (self._joint_pub, templates['joints'].fill(
                sec, nanosec, float(q[0]), float(q[1]), s.rail_height, float(qd[0]), float(qd[1]),
                s.rail_velocity, float(tau[0]), float(tau[1]), 0.0)),
            (self._imu_pub, templates['imu'].fill(
                sec, nanosec, float(a[0]), float(a[1]), float(a[2]), float(w[0]), float(w[1]), float(w[2]))),
            (self._voltage_pub, templates['voltage'].fill(sec, nanosec, s.load_cell_voltage)),
            (self._wrench_pub, templates['wrench'].fill(sec, nanosec, float(f[0]), float(f[1]), float(f[2]))),
            (self._odometry_pub, templates['odometry'].fill(sec, nanosec, s.rail_height, s.rail_velocity)))
        t0 = time.perf_counter()
        for publisher, data in samples:
            publisher.publish(data)
        t1 = time.perf_counter()
        self._step_answers.sample_out(time.time_ns(), s.time, abs(float(f[2])) > CONTACT_FORCE)
        self._realtime_timing.add('dds_publish', t1 - t0)
        if self._bag is not None and self._bag.stopped_early is None:
            # Log time = publish time = the step's sim time: exactly what the recorder's /clock mapping
            # gives these messages, without a DDS hop (docs/leg_drop_trials.md, "who writes the bag").
            try:
                for publisher, data in samples:
                    self._bag.write(publisher.topic_name, nanoseconds, data, nanoseconds)
            except OSError as error:
                self._stop_bag(error)
            self._realtime_timing.add('bag_write', time.perf_counter() - t1)
        if s.load_cell_saturated:
            self._saturated += 1

    # -- in-process recording ---------------------------------------------------------------------
    def _open_bag(self, path: str):
        if not path:
            return None
        from leg_common.trial_bag import TrialBag, TrialExistsError, to_bag_qos
        try:
            bag = TrialBag(path, {'recorder.writer': NODE_NAME,
                                  'recorder.log_time': 'sim time of the step that produced the message'},
                           background_io=True)     # no file syscall inside the step
        except (TrialExistsError, OSError) as error:
            raise ParameterValidationError(f"parameter 'record.bag_path' = {path!r}: {error}") from error
        for publisher, spec in ((self._clock_pub, CLOCK), (self._joint_pub, JOINT_STATES), (self._imu_pub, IMU),
                                (self._voltage_pub, VOLTAGE), (self._wrench_pub, CONTACT_WRENCH),
                                (self._odometry_pub, HIP_ODOMETRY)):
            bag.add_topic(publisher.topic_name, spec.type, [to_bag_qos(publisher.qos_profile)])
        return bag

    def record_alongside(self, publisher, msgtype: str) -> bool:
        """A publisher of another node of this process (``leg_buffer_stack`` with ``sim_bridge:=true``)
        written into this bridge's part bag too, each message at the sim time of the last step published:
        the time a recorder's /clock map gives it (the loop answers the step whose /clock went out last),
        here without a DDS hop and without the recorder taking it. False when no part bag is written."""
        if self._bag is None:
            return False
        from rclpy.serialization import serialize_message

        from leg_common.trial_bag import to_bag_qos
        topic, publish, bag, lock = publisher.topic_name, publisher.publish, self._bag, self._lock
        bag.add_topic(topic, msgtype, [to_bag_qos(publisher.qos_profile)])

        def publish_and_record(message) -> None:
            publish(message)
            data = message if isinstance(message, (bytes, bytearray, memoryview)) else serialize_message(message)
            with lock:          # the free-run pacing thread writes the bag too
                if bag.stopped_early is None and not bag.closed:
                    try:
                        bag.write(topic, self._published_ns, data, self._published_ns)
                    except OSError as error:
                        self._stop_bag(error)
        publisher.publish = publish_and_record
        return True

    def _checkpoint_bag(self) -> None:
        with self._lock:
            if self._bag is None or self._bag.closed:
                return
            try:
                self._bag.checkpoint(fsync=False)     # no disk wait inside a real-time loop
            except OSError as error:
                self._stop_bag(error)

    def _stop_bag(self, error: OSError) -> None:
        """Disk full (or failing): the part bag closed with what it has, an ERROR, publishing goes on."""
        try:
            self._bag.stop_early(error)
        except OSError:
            pass
        self.get_logger().error(f'{error.strerror or error} writing {self._bag.path}: in-process '
                                f'recording stopped after {self._bag.received} messages')

    # -- stepping -----------------------------------------------------------------------------
    def _advance(self) -> None:
        """One physics step with the current command (or hold, if the watchdog says so); the step after
        a drop request is the release itself."""
        if self._drop_requested:
            self._release()
            return
        sim_time = self.rig.time
        self._holding = (self._last_command_sim is None
                         or sim_time - self._last_command_sim > self.command_timeout)
        t0 = time.perf_counter()
        if self._holding:
            sample = self.rig.step('velocity', (0.0, 0.0))
        else:
            sample = self.rig.step(self._command_mode, self._command)
        self._realtime_timing.add('physics', time.perf_counter() - t0)
        self._publish(sample)
        self._step_rate.tick(time.monotonic())

    def _release(self) -> None:
        """The release as a sample of its own, one step after the last: the leg placed at the drop
        height at rest, the IMU reading free fall. The loop answers it like any sample and that answer
        drives the first step of the fall -- as on the rig, where the controller sees the release, and as
        in the in-process path. (Placing the leg inside the drop call instead let the answer to the last
        standing sample drive the first fall step and hid the release sample from the loop: the
        controller's fall integration started a step late, 1.7 % on the cubic's peak and 9.6 % on
        stopping_guidance's on a 3 x stiffer pad, node set against in-process.)"""
        self._drop_requested = False
        self.rig.time += self.rig.time_step       # a step's slot: the stamps keep increasing
        sample = self.rig.drop()
        self._hold_until_commanded()
        self._last_command_sim = None             # the first fall step takes the answer to this sample
        self._released_at = sample.time
        self._publish(sample)
        self._publish_state()
        self.get_logger().info(f'released at t={sample.time:.3f} s with the foot '
                               f'{sample.foot_height * 1000:.1f} mm above the ground')

    def _on_command(self, mode: str, message: Float64MultiArray) -> None:
        with self._lock:
            self._take_command(mode, message)

    def _take_command(self, mode: str, message: Float64MultiArray) -> None:
        try:
            command = self.commands.apply(mode, message.data)
        except CommandRejected as error:
            self.get_logger().warning(f'rejected: {error} (total rejected '
                                      f'{self.commands.rejected_total})',
                                      throttle_duration_sec=1.0)
        else:
            self._command_mode, self._command = mode, np.array(command)
            self._last_command_sim = self.rig.time
        if self.mode == LOCKSTEP:
            # Accepted or rejected, the controller has answered the last sample: take the next step.
            now = time.monotonic()
            if self._handshake.on_command(now):
                waited = now - self._handshake.published_at
                self._advance()
                done = time.monotonic()
                self._handshake.published(done)
                self._timing.add(waited, done - now)

    def _prime(self) -> None:
        """Run ``lead_steps`` ahead: that many samples more stay in flight, each answer -> one step."""
        for _ in range(self._lead_steps):
            self._advance()

    def _on_check(self) -> None:
        with self._lock:
            answered = self._handshake.answered
            limit = self._handshake.waiting_limit()
            transition = self._handshake.on_tick(time.monotonic())
            if transition == FREE_RUN and not answered:
                # Expected at a start whose first sample the loop's subscription missed: no warning.
                self.get_logger().info(
                    f'no answer to the first sample in {limit:g} s (the loop not running or matched '
                    'yet): free-running on the wall clock until commands come, then lockstep')
            if transition == FREE_RUN:
                if answered:
                    self.get_logger().warning(
                        f'no command for {limit:g} s: free-running on the wall '
                        'clock (lockstep resumes when commands come)')
                self._pacer.start(time.monotonic())
                self._pacing.set()
                self._publish_state()
            elif transition == LOCKSTEP:
                self._pacing.clear()
                self.get_logger().info('commands are back: lockstep')
                self._advance()
                self._prime()
                self._handshake.published(time.monotonic())
                self._publish_state()
            elif self._handshake.state != FREE_RUN:
                self._pacing.clear()

    def _pace_loop(self) -> None:
        while self._running:
            if not self._pacing.wait(0.05):
                continue
            deadline = self._pacer.scheduled()
            remaining = deadline - time.monotonic()
            if remaining > 0.0:
                time.sleep(remaining)
            with self._lock:
                if not (self._running and self._pacing.is_set()):
                    continue
                now = time.monotonic()
                if self._pacer.due(now) == 0:
                    continue
                self._add_latency(now - self._pacer.scheduled())
                try:
                    self._advance()
                except RCLError:
                    if self.context.ok():
                        raise
                    return          # shut down (SIGINT/SIGTERM) between two steps
                self._pacer.took()

    def loop_starts(self) -> None:
        """A loop composed into this process starts answering now: the wait for its first answer counts
        from here, not from this node's construction (the nodes built after it are not an absent loop)."""
        with self._lock:
            self._handshake.published(time.monotonic())

    def lockstep_hot_entities(self):
        """(subscriptions, timers) a lockstep loop serves outside the executor: the command topics (each
        message steps the rig) and the lockstep watchdog. Used by ``spin`` and by ``leg_buffer_stack``
        when it composes the bridge (``sim_bridge:=true``)."""
        return [s for _, s in self._command_subscriptions], [self._check_timer]

    def spin(self, executor) -> None:
        """``leg_common.node_main`` runs this instead of ``executor.spin()``. Realtime: sleep to each
        step's deadline, take the commands DDS holds (the newest wins), step and publish; the executor
        gets a non-blocking turn every ``REALTIME_EXECUTOR_TURN`` for services, timers and diagnostics
        (one turn builds a wait set of every publisher's and subscription's event handlers: about 2 ms
        on this loaded 2-core machine, more than a step; waking it for each 1 kHz command cost a core)."""
        if self.mode == LOCKSTEP:
            # Each command steps the rig in its own callback; served by leg_common.hot_loop (an
            # executor turn per command was a third of a lockstep step), the lockstep watchdog at its
            # period, services (drop, reset) within 20 ms.
            from leg_common.hot_loop import spin_hot
            subscriptions, timers = self.lockstep_hot_entities()
            spin_hot(self, executor, subscriptions, timers=timers)
            return
        from leg_common.cdr_view import float64_multi_array
        from leg_common.take import kept_from_executor, take_pending

        with kept_from_executor(self, [s for _, s in self._command_subscriptions]):
            self._pace_realtime(executor, take_pending, float64_multi_array)

    def _pace_realtime(self, executor, take_pending, float64_multi_array) -> None:
        # Start-up's objects out of the collector's reach: a full collection of them stalled a step
        # by up to 17 ms (realtime trials on an idle machine; 3.5-7 ms after the freeze).
        gc.collect()
        gc.freeze()
        self._pacer.start(time.monotonic())
        next_turn = 0.0
        timing = self._realtime_timing
        while self.context.ok() and self._running:
            now = time.monotonic()
            if now >= next_turn:
                next_turn = now + REALTIME_EXECUTOR_TURN
                executor.spin_once(timeout_sec=0.0)
                turned = time.monotonic()
                timing.add('executor_turn', turned - now)
                now = turned
            deadline = self._pacer.scheduled()
            if deadline > now:
                time.sleep(deadline - now)
                now = time.monotonic()
                timing.add('wake_up', now - deadline)
            with self._lock:
                for mode, subscription in self._command_subscriptions:
                    # Raw, decoded by cdr_view: taken as rclpy messages they were 0.13 ms of every
                    # step in a realtime trial, 0.10 ms raw (most of it the takes themselves)
                    for data, info in take_pending(subscription, raw=True):
                        self._step_answers.command_received(info['received_timestamp'])
                        self._take_command(mode, float64_multi_array(data))
                taken = time.monotonic()
                timing.add('commands', taken - now)
                if self._pacer.due(taken) == 0:
                    continue
                late = taken - self._pacer.scheduled()
                self._add_latency(late)
                timing.late_steps += late > timing.LATE_STEP
                self._step_answers.step_taken(self.rig.time, self.rig.time_step,
                                              not self._holding and bool(np.any(self._command != 0.0)))
                self._advance()
                self._pacer.took()
                timing.add('step', time.monotonic() - taken)

    # -- services -----------------------------------------------------------------------------
    def _hold_until_commanded(self) -> None:
        self._command_mode, self._command = 'velocity', np.zeros(2)

    def _on_drop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            if self.mode == LOCKSTEP and self._handshake.state != LOCKSTEP:
                # A drop now would fall on the wall clock, or with stale commands in flight: refused.
                response.success = False
                response.message = (
                    f'refused: the loop is not in lockstep ({self._handshake.state}: '
                    + ('no command for lockstep.timeout, free-running on the wall clock'
                       if self._handshake.state == FREE_RUN else 'waiting for the commands to go quiet')
                    + '); start force_sensor_driver and buffer_controller with use_sim_time:=true, '
                    'or drop with leg_drop, which waits for lockstep')
                self.get_logger().warning(response.message)
                return response
            self._apply_pending_sim()
            # Released at the next step (``_release``): in lockstep when the loop has answered the sample
            # in flight, in realtime at the next step on the wall clock.
            self._drop_requested = True
            release_time = self.rig.time + self.rig.time_step
            if self.mode != LOCKSTEP:
                # A trial's pace counts from its release: the wall clock restarts here (the drop itself
                # took ~25 ms of this turn, which the next steps would otherwise race to make up) and so
                # does the step-lateness window reported in /diagnostics.
                self._pacer.start(time.monotonic())
                self._latency_count = 0
                self._step_answers = StepAnswers()
        response.success = True
        response.message = (f'released at t={release_time:.3f} s (the next step) with the foot '
                            f'{self.sim.drop_height * 1000:.1f} mm above the ground'
                            + (' (realtime mode: the physics free-runs on the wall clock, not in lockstep '
                               'with the loop)' if self.mode != LOCKSTEP else ''))
        return response         # logged by _release when the step is taken

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            self._apply_pending_sim()
            self._drop_requested = False          # a reset cancels a release not yet taken
            sample = self.rig.reset()
            self._hold_until_commanded()
        response.success = True
        response.message = f'standing at the start pose at t={sample.time:.3f} s'
        self.get_logger().info(response.message)
        return response

    def _publish_state(self) -> None:
        """header.stamp = now (sim), time_ref = the last release (sim), source = the stepping state."""
        self._state_pub.publish(TimeReference(
            header=Header(stamp=stamp(self.rig.time)), time_ref=stamp(self._released_at),
            source=self._handshake.state if self.mode == LOCKSTEP else 'realtime'))

    # -- health -------------------------------------------------------------------------------
    def _add_latency(self, seconds: float) -> None:
        self._latencies[self._latency_count % JITTER_WINDOW] = seconds
        self._latency_count += 1

    def jitter(self) -> dict:
        if not self._latency_count:
            return {}
        values = self._latencies[:min(self._latency_count, JITTER_WINDOW)] * 1000.0
        return {'step_jitter_p50_ms': float(np.percentile(values, 50)),
                'step_jitter_p99_ms': float(np.percentile(values, 99)),
                'step_jitter_max_ms': float(values.max()), 'jitter_samples': len(values)}

    def _health(self) -> list[StatusReport]:
        with self._lock:
            return self._collect_health()

    def _collect_health(self) -> list[StatusReport]:
        now = time.monotonic()
        state = self._handshake.state if self.mode == LOCKSTEP else 'realtime'
        physics_values = {'mode': self.mode, 'state': state, 'sim_time': self.rig.time,
                          'step_rate': self._step_rate.rate(now),
                          'free_run_entries': self._handshake.free_run_entries,
                          **self._timing.take(), **self.jitter(),
                          **(self._realtime_timing.take() if self.mode != LOCKSTEP else {}),
                          **(self._step_answers.figures() if self.mode != LOCKSTEP else {})}
        if self._priority_problem:
            physics_values['realtime_priority_problem'] = self._priority_problem
        if state == FREE_RUN:
            physics = StatusReport('physics', WARN, 'no controller: free-running on the wall clock',
                                   physics_values)
        else:
            physics = StatusReport('physics', OK, state, physics_values)
        command_values = {**self.commands.counts(), 'mode': self._command_mode}
        if self._holding:
            commands = StatusReport('commands', WARN,
                                    f'no command for more than {self.command_timeout:g} s: '
                                    'joints held', command_values)
        else:
            commands = StatusReport('commands', OK, f'{self._command_mode} commands',
                                    command_values)
        reports = [physics, commands]
        if self._bag is not None:
            stopped = self._bag.stopped_early
            reports.append(StatusReport('bag', ERROR if stopped else OK,
                                        f'recording stopped: {stopped}' if stopped else 'recording',
                                        {'path': str(self._bag.path), 'messages': self._bag.received}))
        load_cell = StatusReport('load cell', WARN if self._saturated else OK,
                                 f'ADC saturated {self._saturated} times' if self._saturated
                                 else 'in range', {'saturated_samples': self._saturated})
        return [*reports, load_cell]

    def on_shutdown(self) -> None:
        self._running = False
        self._pacing.set()
        self._pace_thread.join(timeout=2.0)
        jitter = self.jitter()
        if jitter:   # the context is gone by now: no rosout, plain stderr
            print(f'[{NODE_NAME}] step jitter: ' + ', '.join(f'{k}={v:.3g}' for k, v in
                                                           jitter.items()), file=sys.stderr)
        self.rig.close()
        if self._bag is not None:
            with self._lock:
                try:
                    self._bag.close()
                except OSError as error:
                    print(f'[{NODE_NAME}] could not close {self._bag.path}: {error}', file=sys.stderr)


main = make_main(LegSimBridge)
