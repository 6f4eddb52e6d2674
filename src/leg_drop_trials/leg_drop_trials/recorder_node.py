"""trial_recorder: records the configured topics of one trial into one rosbag2 bag (MCAP), raw CDR.

Subscriptions are generic (``raw=True``): the bytes received are stored unchanged. A topic is subscribed
when its first publisher appears, with QoS that matches it (reliable unless a publisher is best effort or
``sensor_data_qos``; transient-local when every publisher is, so latched state like the phase arrives).
Log time: the DDS reception time (wall clock), or under ``use_sim_time`` the sim time of the /clock last
published before the message was sent (``clock_map``, keyed by DDS source timestamps). On SIGINT/SIGTERM the queues are drained and the bag closed (``on_shutdown``).
Every node of the graph is asked for its parameters once when it appears (``node_parameters``), stored as
``trial.node_parameters``; a recorder started without a trial name takes it from the running nodes.
"""
from __future__ import annotations

import importlib
import itertools
import json
import os
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from leg_common.diagnostics import DiagnosticsPublisher
from leg_common.health import ERROR, OK, WARN, RateMeter, StatusReport
from leg_common.interfaces import CLOCK, TRIAL_METADATA, TRIAL_RECORDER
from leg_common.node_main import make_main
from leg_common.param_spec import ParameterValidationError
from leg_common.qos import LATCHED_QOS
from leg_common.realtime import set_fifo_priority
from leg_common.ros_params import declare_parameters
from leg_common.stop_signals import install_stop_signals
from leg_common.take import take_pending

from .bag import TrialBag, ament_share_dirs, to_bag_qos, typestore_with
from .cdr import stamp_ns
from .clock_map import SimClockMap
from .naming import TrialExistsError, new_trial_path, refuse_existing
from .node_parameters import NodeParameterCapture, running_trial, trial_parameters_from_nodes
from .parameters import RECORDER_PARAMS
from .topics import METADATA_TOPIC, METADATA_TYPE, parse_topic_entries
from .trial_metadata import load_metadata_file, trial_custom_data


# [s wall] a recorder started by hand asks the running controller and bridge for the trial's name.
RUNNING_TRIAL_TIMEOUT = 2.0


def message_class(type_name: str):
    """'geometry_msgs/msg/WrenchStamped' -> the Python message class (importlib, no rosidl_runtime_py)."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


DRAIN_BATCH = 256          # messages of each topic one executor turn takes at most
SHUTDOWN_DRAIN_S = 2.0     # [s] longest the stop drains what arrived before the signal

class TrialRecorder(Node):
    def __init__(self, parameter_overrides=None, trial_of_nodes=None):
        """``parameter_overrides``: rclpy's, over the command line's (``leg_buffer_stack`` composes the
        recorder with ``batch_period`` 0: no pause in the loop's thread). ``trial_of_nodes``: () ->
        (strategy, drop height) of the nodes composed with it, for a trial not named by parameters (asked
        through their services instead, the nodes of this process would not answer: nothing spins them
        yet)."""
        super().__init__(TRIAL_RECORDER, parameter_overrides=parameter_overrides)
        p = declare_parameters(self, RECORDER_PARAMS, config_files=('trial_recorder.yaml',),
                               config_node=TRIAL_RECORDER)     # also when renamed (leg_drop's recorder)
        try:
            self._wanted = parse_topic_entries(p['topics'])
        except ValueError as error:
            raise ParameterValidationError(f"parameter 'topics': {error}") from error
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._queue_depth = p['queue_depth']
        self._batch_period = p['batch_period']
        self._next_drain = 0.0
        self._best_effort = p['sensor_data_qos']
        self._checkpoint_period = p['checkpoint_period']
        try:
            metadata = load_metadata_file(p['trial.metadata_file'])
        except (OSError, ValueError) as error:
            raise ParameterValidationError(
                f"parameter 'trial.metadata_file' = {p['trial.metadata_file']!r}: {error}") from error
        strategy, drop_height = p['trial.strategy'], p['trial.drop_height']
        given = getattr(self, '_parameter_overrides', {})
        if 'trial.strategy' not in given or 'trial.drop_height' not in given:
            # Not given (a recorder started by hand): the running controller's strategy and bridge's height.
            running_strategy, running_height = (trial_of_nodes() if trial_of_nodes is not None
                                                else running_trial(self, RUNNING_TRIAL_TIMEOUT))
            if 'trial.strategy' not in given and running_strategy is not None:
                strategy = running_strategy
            if 'trial.drop_height' not in given and running_height is not None:
                drop_height = running_height
        try:
            if p['bag_path']:
                path = p['bag_path']
                refuse_existing(path)
            else:
                path = new_trial_path(p['output_dir'], strategy, drop_height)
        except TrialExistsError as error:
            raise ParameterValidationError(f"parameter 'bag_path': {error}") from error
        self._metadata_given = bool(metadata)
        self._custom = trial_custom_data(
            strategy, drop_height, p['trial.description'], metadata,
            extra={'recorder.use_sim_time': str(self._sim_time).lower(),
                   'recorder.log_time': 'sim time: the /clock last published before the message was sent'
                   if self._sim_time else 'DDS reception time (wall clock)',
                   'recorder.publish_time': 'header.stamp where the type has a Header, else receive time'})
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self._store = typestore_with([t for t in self._wanted.values() if t] + [METADATA_TYPE],
                                     ament_share_dirs())
        try:
            self.bag = TrialBag(path, self._custom, typestore=self._store)
        except OSError as error:
            raise ParameterValidationError(f"parameter 'bag_path' = {path!r}: {error.strerror}") from error
        self._recorded_subs: dict[str, object] = {}
        self._clock_map = SimClockMap()
        self._pending: list[tuple[int, str, bytes]] = []
        self._first_log_time: int | None = None
        self._last_clock_received: int | None = None      # [ns wall] the newest /clock's arrival
        # A running sim publishes /clock every step: this long without one, it has stopped.
        self._clock_stopped_after_ns = int(max(2.0 * self._checkpoint_period, 1.0) * 1e9)
        self._rate = RateMeter(1.0)
        self._errors = 0
        self._closed = False
        self._draining = False
        if self._sim_time and CLOCK.name not in self._wanted:
            self._wanted_clock_only = True
            self._wanted[CLOCK.name] = CLOCK.type
        else:
            self._wanted_clock_only = False

        self._metadata_publisher = self.create_publisher(
            String, TRIAL_METADATA.node_name(TRIAL_RECORDER), LATCHED_QOS)
        self._metadata_publisher.publish(String(data=json.dumps(self._custom, sort_keys=True)))
        # Every node's parameters, asked once when it appears (stored as trial.node_parameters).
        self._node_parameters = NodeParameterCapture(
            self, skip=(self.get_fully_qualified_name(),), on_capture=self._on_node_parameters)
        self._discover()
        # Discovery and checkpoints on the steady clock: under use_sim_time a ROS-time timer would not
        # fire before the first /clock (so no topic, /clock included, would ever be subscribed) nor after
        # the simulation stopped (no checkpoint of the end of a trial).
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p['discovery_period'], self._discover, clock=steady)
        self.create_timer(self._checkpoint_period, self._checkpoint, clock=steady)
        install_stop_signals(self)   # SIGINT/SIGTERM stop the spin between callbacks: nothing lost
        DiagnosticsPublisher(self, self._diagnostics, p['diagnostics_period'])
        if p['realtime_priority']:
            # A realtime trial: the recorder's DDS threads outrank everything but the loop, so every
            # message reaches its (deep) subscription history before the writers' keep-last histories
            # overwrite it; its Python thread, which only writes the bag, stays at normal priority: at
            # SCHED_FIFO it added enough real-time load to trip the kernel's RT throttling (95 % of a CPU)
            # and stall the loop and the bridge for tens of ms.
            problem = set_fifo_priority(p['realtime_priority'], except_main_thread=True)
            if problem:
                self.get_logger().warning(f"realtime_priority {p['realtime_priority']} not applied: {problem}")
        self.get_logger().info(f'recording {len(self._wanted)} topics into {path}')

    # --- subscriptions -------------------------------------------------------------------------
    def _on_node_parameters(self, node_name: str) -> None:
        captured = self._node_parameters.values
        updates = {'trial.node_parameters': json.dumps(captured, sort_keys=True)}
        if not self._metadata_given:      # no drop_trial file: the rig as the running nodes have it
            updates['trial.parameters'] = json.dumps(trial_parameters_from_nodes(captured), sort_keys=True)
        for key, value in updates.items():
            self._custom[key] = value
            if not self.bag.closed:
                self.bag.set_custom_data(key, value)
        self._metadata_publisher.publish(String(data=json.dumps(self._custom, sort_keys=True)))

    def capture_parameters_of(self, nodes) -> None:
        """The other nodes of this process (``leg_buffer_stack`` composing the recorder): their parameters
        read directly, not asked for through their services."""
        for node in nodes:
            if node is not self:
                self._node_parameters.capture_local(node)

    def _discover(self) -> None:
        self._node_parameters.poll()
        for topic, type_name in self._wanted.items():
            if topic in self._recorded_subs:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            type_name = type_name or publishers[0].topic_type
            try:
                msg_type = message_class(type_name)
                if type_name not in self._store.fielddefs:
                    self._store = typestore_with([type_name], ament_share_dirs())
                    self.bag._store = self._store
            except (ImportError, AttributeError, KeyError, ValueError) as error:
                self._errors += 1
                self.get_logger().error(f'cannot record {topic}: type {type_name}: {error}')
                self._recorded_subs[topic] = None
                continue
            reliable = not self._best_effort and all(
                pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE for pub in publishers)
            latched = all(pub.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for pub in publishers)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self._queue_depth,
                             reliability=ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            record = not (topic == CLOCK.name and self._wanted_clock_only)
            if record:
                self.bag.add_topic(topic, type_name, [to_bag_qos(pub.qos_profile) for pub in publishers])
            self._recorded_subs[topic] = self.create_subscription(
                msg_type, topic, self._callback_for(topic, record), qos, raw=True)
            self.get_logger().info(f'subscribed {topic} [{type_name}] '
                                   f'{"reliable" if reliable else "best effort"}'
                                   f'{", transient local" if latched else ""}')

    def _callback_for(self, topic: str, record: bool):
        def callback(data, info):
            self._on_message(topic, data, info, record)
            # One executor wake-up takes everything DDS holds for every topic: an rclpy executor turn
            # costs far more than a message (about 2 ms on this loaded machine against ~20 us), and a
            # recorder woken once per message could not take 8,000 messages/s. Once per executor pass:
            # every subscription of a pass is ready (1 kHz streams), and a full drain in each of their
            # callbacks made one pass take seconds under load -- the stop guard, served after them,
            # waited tens of seconds for its turn (a SIGINT unanswered for 30 s, then SIGKILL).
            # A callback within ``batch_period`` of the last drain waits out the rest of it, then drains:
            # the next messages wait in DDS's queues meanwhile and the CPU goes to the loop. (It had
            # returned at once instead, so until the period was over every message that came got an
            # executor turn of its own -- rebuilding the wait set of every entity: with lockstep's
            # 1-3 kHz /clock that was ≈ 0.4 of a core, the recorder's largest cost in a trial.) The other
            # subscriptions of the same executor pass find their queues drained and get no callback.
            if self._draining:
                return
            wait = self._next_drain - time.monotonic()
            if wait > 0.0:
                time.sleep(wait)        # batch_period 0 (composed): never
            self._draining = True
            try:
                self._drain()
            finally:
                self._draining = False
            self._write_mapped(force=False)     # once per batch: see _on_message
            self._next_drain = time.monotonic() + self._batch_period
        return callback

    # --- writing -------------------------------------------------------------------------------
    def _on_message(self, topic: str, data: bytes, info: dict, record: bool = True) -> None:
        received = int(info.get('received_timestamp') or 0) or time.time_ns()
        self._rate.tick(time.monotonic())
        if not self._sim_time:
            if record:
                self._write(topic, received, data)
            return
        # Sim time: key everything by the DDS *source* timestamp (same machine clock for all nodes of
        # a sim trial), so a message maps to the /clock last published before it was sent. In lockstep
        # that is exactly its step, however late the recorder takes it.
        sent = int(info.get('source_timestamp') or 0) or received
        if topic == CLOCK.name:
            sim = stamp_ns(data)
            if sim is not None:
                self._clock_map.add(sent, sim)
                self._last_clock_received = received
        if record:
            # Written once per batch (the callback, the checkpoint): scanning the whole pending list
            # for every message was quadratic in the batch, and a recorder that fell behind under load
            # took seconds per batch, then tens of seconds to answer a SIGINT (two test runs).
            self._pending.append((sent, topic, data))

    def _write(self, topic: str, log_time: int, data: bytes) -> None:
        if self._first_log_time is None or log_time < self._first_log_time:
            self._first_log_time = log_time
        try:
            self.bag.write(topic, log_time, data)
        except OSError as error:
            self._stop_recording(error)
        except Exception as error:  # noqa: BLE001 - one bad message must not end the recording
            self._errors += 1
            self.get_logger().error(f'dropped a message on {topic}: {error}')

    def _write_mapped(self, force: bool) -> None:
        """Write pending sim-time messages whose arrival the /clock history now covers (all if force)."""
        keep = []
        for wall, topic, data in self._pending:
            if force or self._clock_map.covers(wall):
                sim = self._clock_map.sim_time(wall)
                if sim is None:   # sent before the first /clock: the start of sim time
                    oldest = self._clock_map.oldest_sim
                    sim = oldest if oldest is not None else 0
                self._write(topic, sim, data)
            else:
                keep.append((wall, topic, data))
        self._pending = keep
        self._clock_map.trim()

    def _checkpoint(self) -> None:
        if self._closed:
            return
        if self._pending and self._last_clock_received is not None:
            # Messages sent after the newest /clock wait for the next one. When no /clock has come for
            # CLOCK_STOPPED_AFTER (the end of a lockstep trial) they belong to the newest: write them.
            # Take what DDS still holds for /clock first: a busy recorder lags behind a running clock.
            # Never with no /clock at all: that would stamp them 0 (a late /clock maps them right).
            self._take_clock()
            self._write_mapped(force=time.time_ns() - self._last_clock_received > self._clock_stopped_after_ns)
        try:
            self.bag.checkpoint()
        except OSError as error:
            self._stop_recording(error)

    def _stop_recording(self, error: OSError) -> None:
        """The disk is full (or failing): close the bag with what it has and say so (ERROR), once."""
        if self.bag.stopped_early is not None:
            return
        self._errors += 1
        try:
            self.bag.stop_early(error)
            outcome = f'bag closed with the {self.bag.received} messages written'
        except OSError as again:
            outcome = f'the bag could not be closed ({again.strerror}): trial_bag_recover salvages it'
        self.get_logger().error(f'{error.strerror or error} writing {self.bag.path}: recording stopped, {outcome}')

    def _take_clock(self) -> None:
        subscription = self._recorded_subs.get(CLOCK.name)
        if subscription is None:
            return
        for data, info in take_pending(subscription, raw=True):
            subscription.callback(data, info)

    def _diagnostics(self) -> list[StatusReport]:
        subscribed = sorted(t for t, s in self._recorded_subs.items() if s is not None)
        missing = sorted(set(self._wanted) - set(self._recorded_subs))
        level = ERROR if self._errors else (WARN if missing else OK)
        message = 'recording' if level == OK else (
            f'{self._errors} errors' if self._errors else f'no publisher yet on {", ".join(missing)}')
        if self.bag.stopped_early is not None:
            message = f'recording stopped: {self.bag.stopped_early}'
        return [StatusReport('bag', level, message, {
            'path': str(self.bag.path), 'messages': self.bag.received,
            'rate': self._rate.rate(time.monotonic()), 'subscribed': len(subscribed),
            'waiting_for': ' '.join(missing), 'errors': self._errors,
            'clock_ticks_lost': self._clock_map.lost_ticks})]

    def _drain(self, per_topic: int = DRAIN_BATCH) -> int:
        """Take what DDS holds for us, at most ``per_topic`` messages of each topic. Bounded: with
        streams published as fast as they are taken (a free-running bridge, a loaded machine) an
        unbounded take never ended, the executor never came back to its stop guard, and a SIGINT went
        unanswered until the recorder was killed, its bag without metadata (seen once in a full run)."""
        drained = 0
        # /clock first: the other topics' messages of this batch are then covered by its clock map.
        clock_first = sorted(self._recorded_subs.items(), key=lambda item: item[0] != CLOCK.name)
        for topic, subscription in clock_first:
            if subscription is None:
                continue
            for data, info in itertools.islice(take_pending(subscription, raw=True), per_topic):
                subscription.callback(data, info)
                drained += 1
        return drained

    def _drain_at_stop(self) -> int:
        """What arrived before the signal: batches until one comes back empty or SHUTDOWN_DRAIN_S passed."""
        deadline = time.monotonic() + SHUTDOWN_DRAIN_S
        drained = 0
        while time.monotonic() < deadline:
            taken = self._drain()
            drained += taken
            if not taken:
                break
        return drained

    def on_shutdown(self) -> None:
        if self._closed:
            return
        drained = self._drain_at_stop()
        self._write_mapped(force=True)
        if self.bag.closed:          # stopped early (disk full): nothing more can go in
            self._closed = True
            _say(f'[trial_recorder] {self.bag.path}: recording had stopped early '
                 f'({self.bag.stopped_early}); {self.bag.received} messages in the bag')
            return
        if self._sim_time:
            # Header-less messages (phase, commands) sent while /clock ticks were lost were placed by
            # interpolation (clock_map): the bag says how many, for the analysis to name.
            for key, value in (('recorder.clock_ticks_lost', str(self._clock_map.lost_ticks)),
                               ('recorder.clock_max_gap_ms', f'{self._clock_map.max_gap_ns / 1e6:g}')):
                self._custom[key] = value
                self.bag.set_custom_data(key, value)
        try:
            try:
                self.bag.add_topic(METADATA_TOPIC, METADATA_TYPE, [to_bag_qos(LATCHED_QOS)])
                metadata = self.bag.serialize(
                    self._store.types[METADATA_TYPE](data=json.dumps(self._custom, sort_keys=True)),
                    METADATA_TYPE)
                self.bag.write(METADATA_TOPIC, self._first_log_time or 0, metadata)
            finally:
                self.bag.close()
        except OSError as error:
            self._stop_recording(error)
        self._closed = True
        _say(f'[trial_recorder] closed {self.bag.path}: {self.bag.received} messages '
             f'({drained} drained at shutdown)')


def _say(line: str) -> None:
    """A last line to the log, which may sit on the disk that just filled up."""
    try:
        print(line, flush=True)
    except OSError:
        pass


main = make_main(TrialRecorder)
