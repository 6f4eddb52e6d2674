"""TrialSupervisor: one trial through the node processes of ``trial_nodes.SIM_TRIAL_NODES``.

It starts the nodes wave by wave (each wave once the one before listens), waits until every node is
wired, resets the controller, drops the leg, runs until ``duration`` of sim time after the release and
stops the nodes (the loop first, the recorder last: it drains and closes the bag). What it knows of the
bridge comes typed from ``/leg_sim_bridge/state`` (sensor_msgs/TimeReference: the stepping state and the
release time), never from reply or diagnostics text. Every trial checks that each contract topic has
exactly the one publisher the table names: a stranger on the domain (another run, a user's node) makes
the trial invalid. A run-wide ``RunStop`` (a signal, a full disk) ends the trial at once, with the nodes
stopped and the bag closed.
"""
from __future__ import annotations

import errno
import json
import os
import signal
import threading
import time
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Callable

from leg_common.processes import NodeProcess, ros_env

from .bag import PROGRESS_FILE
from .bag_merge import MergeError, merge_part_bags
from .naming import trial_name
from .topics import DEFAULT_TOPICS
from .trial_nodes import (BRIDGE_STATE, CLOCK, CONTROLLER_RESET_SERVICE, DROP_SERVICE,
                          TRIAL_NODES_OF_LOOP, TrialNode, expected_publishers, for_node)

READY_TIMEOUT = 60.0       # [s wall] start-up of the four processes and discovery
# [s wall] the first attempt's start-up wait: every node process alive this long and still not all in the
# graph is a discovery failure (NotConnected), and the trial starts again with a fresh node set.
FIRST_READY_TIMEOUT = 30.0
SETTLE_SIM_TIME = 0.05     # [s sim] standing in lockstep after the controller reset, before the drop
STOP_TIMEOUT = {'trial_recorder': 30.0}   # [s wall] to exit after SIGINT (else killed); the rest 10 s
PUBLISHER_CHECK_PERIOD = 0.5              # [s wall]
# [s wall] a wait's longest turn: it wakes for the node's events (a service answer, the bridge's state)
# and else looks at /clock this often. (/clock served by the executor at 1 kHz, each tick a callback in
# Python, had cost this process ~0.4 CPU-s per trial second; 0.13 with a 5 ms pause after every turn.)
WAIT_TURN = 0.02
LOCKSTEP = 'lockstep'
FREE_RUN = 'free_run'
REALTIME = 'realtime'
RECORDER_PRIORITY_BELOW = 20   # realtime trials: the recorder this far below the loop (above the rest)
# Realtime trials: the bridge stands in for the physical world, which never waits for the controller, so
# it outranks the loop (a starved bridge would make the trial invalid, not the controller late).
BRIDGE_PRIORITY_ABOVE = 10


@dataclass(frozen=True)
class TrialSpec:
    index: int
    strategy: str
    drop_height: float             # [m]
    params_files: tuple[str, ...]
    duration: float
    timing: str = LOCKSTEP         # lockstep | realtime (the bridge on the wall clock)
    loop: str = 'nodes'            # nodes (driver + controller processes) | stack (leg_buffer_stack) |
    #                                composed (leg_buffer_stack with the sim bridge; lockstep)
    realtime_priority: int = 0     # SCHED_FIFO of the bridge and the stack; 0 = normal scheduling
    repeat: int = 0                # which repetition of the same trial (--repeat)
    bridge_writes_streams: bool = True   # the bridge writes its 1 kHz streams in-process (else the recorder)
    loop_cpu: int | None = None          # leg_buffer_stack pinned to this CPU; None = not pinned

    @property
    def label(self) -> str:
        return f'{self.strategy} {self.drop_height * 1000:.0f} mm' + (f' #{self.repeat + 1}' if self.repeat else '')


class TrialFailed(RuntimeError):
    bag: str | None = None


class LockstepLost(TrialFailed):
    """The machine stalled a node: the trial ran partly on the wall clock (retried once)."""


class LockstepResultInvalid(LockstepLost):
    """The bag of a lockstep trial shows what lockstep rules out: a buffer strategy that never engaged
    after the touchdown, commands applied steps late, force samples the controller rejected (retried once, like a lost lockstep; a second time the run fails naming it)."""


class NotConnected(TrialFailed):
    """Every node process runs, but this process's view of the ROS graph still lacks one of them or one
    of their subscriptions: DDS discovery failed (seen with a Fast DDS discovery server: one participant
    never made known to two others for 60 s). Nothing was dropped yet; retried once with new processes."""


class StrangerOnDomain(TrialFailed):
    """A contract topic had a publisher the node table does not name: the data may be mixed."""


class DiskFull(TrialFailed):
    """No space left where the run writes: this trial's bag stopped early and no later trial can fit."""


class TrialInterrupted(Exception):
    """The run was stopped (signal, full disk) while this trial ran; its nodes are stopped."""


class TrialCancelled(TrialInterrupted):
    """The run stopped before this trial started."""


class RunStop:
    """Why the whole run stops, set once from a signal handler or a worker; every trial polls it."""

    def __init__(self):
        self._event = threading.Event()
        self.reason: str | None = None
        self.signal: int | None = None

    def set(self, reason: str, signum: int | None = None) -> None:
        if not self._event.is_set():
            self.reason, self.signal = reason, signum
            self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()


def resolved_parameters(strategy: str, drop_height: float, params_files) -> dict:
    """Every rig/sensor/controller value of the trial as the nodes will see it (validated here first)."""
    from force_sensor_driver.parameters import CALIBRATION_PARAMS
    from force_sensor_driver.parameters import CONFIG_FILES as SENSOR_FILES
    from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS
    from leg_buffer_control.parameters import CONFIG_FILES as CONTROLLER_FILES
    from leg_common.config import load_config
    from leg_common.leg_config import LEG_PARAMS
    from leg_sim_bridge.parameters import CONFIG_FILES as SIM_FILES
    from leg_sim_bridge.parameters import SIM_PARAMS

    from .inprocess import controller_overrides, sim_overrides
    return {
        'strategy': strategy, 'drop_height': drop_height, 'params_files': list(params_files),
        'leg': load_config(LEG_PARAMS, 'leg_sim_bridge', SIM_FILES, params_files),
        'sim': load_config(SIM_PARAMS, 'leg_sim_bridge', SIM_FILES, params_files, sim_overrides(drop_height)),
        'force_sensor': load_config(CALIBRATION_PARAMS, 'force_sensor_driver', SENSOR_FILES, params_files),
        'buffer_controller': load_config(BUFFER_CONTROLLER_PARAMS, 'buffer_controller', CONTROLLER_FILES,
                                         params_files, controller_overrides(strategy, drop_height)),
    }


def timing_parameters(spec: TrialSpec) -> dict:
    """How the trial was clocked (in the bag's metadata: leg_drop_trials.loop_timing reads it back)."""
    from leg_common.config import load_config
    from leg_sim_bridge.parameters import BRIDGE_PARAMS
    from leg_sim_bridge.parameters import CONFIG_FILES as SIM_FILES

    bridge = load_config(BRIDGE_PARAMS, 'leg_sim_bridge', SIM_FILES, spec.params_files)
    return {'timing': spec.timing, 'loop': spec.loop, 'realtime_priority': spec.realtime_priority,
            'realtime_factor': bridge['realtime_factor'], 'loop_cpu': spec.loop_cpu}


def write_json_atomically(path: str, data) -> None:
    """All or nothing: a full disk leaves no truncated file behind (the error names the file)."""
    tmp = f'{path}.tmp'
    try:
        with open(tmp, 'w', encoding='utf-8') as stream:
            json.dump(data, stream, indent=1)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _tail(text: str, lines: int = 15) -> str:
    return '\n'.join('    ' + line for line in text.strip().splitlines()[-lines:])


class TrialSupervisor:
    """Runs one trial; ``run()`` returns the bag folder or raises TrialFailed / TrialInterrupted."""

    def __init__(self, spec: TrialSpec, run_dir: str, domain_id: int,
                 progress: Callable[[TrialSpec | None, str], None], stop: RunStop | None = None,
                 nodes: tuple[TrialNode, ...] | None = None, ready_timeout: float = READY_TIMEOUT):
        self.spec = spec
        self.ready_timeout = ready_timeout     # [s wall] each start-up wait (NotConnected after it)
        self.domain_id = domain_id
        self.progress = progress
        self.stop = stop or RunStop()
        self.nodes = nodes or TRIAL_NODES_OF_LOOP[spec.loop]
        # What the node processes write into part bags of their own (the bridge's streams; composed, the
        # loop's outputs too): the recorder waits for (and subscribes) only the rest.
        self.written_in_process = {t for n in self.nodes for t in n.writes} if spec.bridge_writes_streams \
            else set()
        if self.written_in_process:
            from dataclasses import replace
            self.nodes = tuple(replace(n, records=tuple(t for t in n.records if t not in self.written_in_process))
                               if n.records else n for n in self.nodes)
        self._stepping = REALTIME if spec.timing == REALTIME else LOCKSTEP
        name = trial_name(spec.strategy, spec.drop_height)
        if spec.timing != LOCKSTEP:
            name += f'_{spec.timing}'
        if spec.repeat:
            name += f'_r{spec.repeat + 1}'
        self.bag = os.path.join(run_dir, name)
        self.logs = os.path.join(run_dir, 'logs', name)
        self.metadata_file = os.path.join(self.logs, 'trial_parameters.json')
        # The bridge's part bag (joined into self.bag after the trial; left here if that fails).
        self.bridge_part = os.path.join(self.logs, 'bridge_streams') if spec.bridge_writes_streams else None
        self.processes: dict[str, NodeProcess] = {}
        self.expected_publishers = expected_publishers(self.nodes)
        # What the ROS side has seen (written by executor callbacks, read by the waits).
        self.sim_time: float | None = None
        self.bridge_state: str | None = None
        self.released_at: float | None = None
        self.unanswered_calls = 0      # calls whose effect was seen before (or without) their answer
        self.free_run_entries = 0
        self._node = self._executor = self._context = self._clock = self._clock_hidden = None
        self._next_publisher_check = 0.0
        self._wired_once = False
        self.analysed = None           # (TrialData, LoopFigures, TrialMetrics) of the finished bag

    # --- the trial ---------------------------------------------------------------------------------
    def run(self) -> str:
        spec = self.spec
        self._check_stop()
        os.makedirs(self.logs, exist_ok=True)
        write_json_atomically(self.metadata_file,
                              {**resolved_parameters(spec.strategy, spec.drop_height, spec.params_files),
                               **timing_parameters(spec)})
        try:
            self._open_ros()
            started = time.monotonic()
            for wave in sorted({n.wave for n in self.nodes}):
                self._wait_ready(wave)
                for entry in self.nodes:
                    if entry.wave == wave:
                        self._start(entry)
            self._wait(self._wired, self.ready_timeout, 'the nodes to connect',
                       seen=lambda: self._graph_seen(self.nodes), failure=NotConnected)
            self._wired_once = True
            self._check_publishers()
            self.progress(spec, f'nodes connected ({time.monotonic() - started:.1f} s)')
            self._drop_and_run()
        finally:
            self._close_ros()
            self.stop_nodes()
        return self._checked_bag()

    def _drop_and_run(self) -> None:
        """With every node wired: lockstep, controller reset, the drop, ``duration`` of sim time, the checks
        (also what leg_drop runs on a node set started by hand)."""
        spec = self.spec
        self._wait(lambda: self.sim_time is not None, 30.0, CLOCK)
        # The bridge free-runs until the loop answers, then waits for quiet: drop only in lockstep.
        self._wait(self._in_lockstep, READY_TIMEOUT, 'the sim bridge to run in lockstep')
        self._call(self._reset, 'buffer_controller reset')
        settle_from = self.sim_time
        self._wait(lambda: self.sim_time >= settle_from + SETTLE_SIM_TIME, 30.0,
                   'lockstep steps after the reset')
        self._wait(self._in_lockstep, 30.0, 'the sim bridge in lockstep after the reset')
        free_runs = self.free_run_entries
        released_before = self.released_at
        # The release on the bridge's state topic also completes the call: under a CPU load a realtime
        # bridge released (its log and the bag show the drop) while its answer had not reached this
        # client in 30 s (1 of 4 realtime trials beside one busy loop per core, 2026-12-17; this process
        # runs at normal priority under the FIFO node set, and its answer can come after the state).
        message = self._call(self._drop, 'leg_sim_bridge drop',
                             seen_instead=lambda: self.released_at != released_before,
                             instead=lambda: f'released at t={self.released_at:.3f} s (seen on {BRIDGE_STATE}; '
                                             'the drop call not answered yet)')
        self._wait(lambda: self.released_at != released_before, 30.0, 'the release on ' + BRIDGE_STATE)
        released = self.released_at
        end = released + spec.duration
        self.progress(spec, f'dropped: {message}')
        running = time.monotonic()
        self._run_until(end, released)
        self.progress(spec, f'{spec.duration:g} s of sim time in {time.monotonic() - running:.1f} s wall')
        self._wait(self._in_lockstep, 30.0, 'the sim bridge in lockstep after the trial')
        self._check_publishers()
        if self.free_run_entries != free_runs:
            raise self._failed(LockstepLost(
                'the sim bridge left lockstep during the trial (a node stalled for more than '
                'lockstep.timeout); the trial is not valid'))

    def _checked_bag(self) -> str:
        """After the nodes stopped: the recorder closed a complete bag (else TrialFailed)."""
        self._check_recording()
        recorder = self._recorder_process()
        if recorder is not None and (recorder.process.returncode != 0 or not os.path.isfile(
                os.path.join(self.bag, 'metadata.yaml'))):
            raise self._failed(TrialFailed('the recorder did not close its bag cleanly:\n'
                                           + _tail(recorder.output())))
        messages = None
        if self.bridge_part is not None:
            messages = []
            self._merge_bridge_part(messages)
        self._read_bag(messages)
        self._check_lockstep_result()
        return self.bag

    def _read_bag(self, messages: list | None = None) -> None:
        """The finished bag read once, here in the trial's own thread while other trials still run:
        its TrialData, loop figures and metrics (``self.analysed``) serve the lockstep check and the
        run's report, which had read every bag three times after the last trial (2026-12-22: ≈ 0.45 s a
        read). ``messages``: what the merge just wrote (then only the bag's metadata is read)."""
        from .analysis import analyse
        from .bag_reader import bag_messages, read_trial_bag
        from .loop_timing import loop_figures
        if messages is None:
            messages = list(bag_messages(self.bag)[0])
        data = read_trial_bag(self.bag, messages=messages)
        self.analysed = (data, loop_figures(self.bag, data=data, messages=messages), analyse(data))

    def _check_lockstep_result(self) -> None:
        """A lockstep trial is deterministic: what the bag shows must be the loop's answer to every step.
        (Seen under a CPU load: sigmoid and min_peak_force trials whose controller never left IDLE gave
        the unbuffered peak, 1472.0 N, and were reported valid.)"""
        if self.spec.timing != 'lockstep':
            return
        from .loop_timing import lockstep_answer_steps
        figures = self.analysed[1]
        problems = []
        if self.spec.strategy != 'none' and figures.touchdown_time is not None and figures.engage_ms is None:
            problems.append('the buffer never engaged after the touchdown (controller phases '
                            f'{" -> ".join(figures.phases) or "none recorded"})')
        late = lockstep_answer_steps(figures)
        if late:
            problems.append(f'the first buffer command came {late} steps after its trigger sample'
                            if figures.answer_steps is not None else
                            f'the first buffer command came {late} steps after the touchdown')
        if figures.rejected_force:
            problems.append(f'the controller rejected {figures.rejected_force} force samples of the drop')
        if figures.unaligned_force:
            problems.append(f'the controller acted on {figures.unaligned_force} force samples of the drop '
                            "without their step's joint states / IMU (input_alignment_wait)")
        if problems:
            raise self._failed(LockstepResultInvalid('lockstep trial not valid: ' + '; '.join(problems)))

    def _merge_bridge_part(self, written_messages: list | None = None) -> None:
        bridge = self.processes.get('leg_sim_bridge')
        if not os.path.isfile(os.path.join(self.bridge_part, 'metadata.yaml')):
            raise self._failed(TrialFailed(
                f'the sim bridge did not close its part bag {self.bridge_part} (exit code '
                f'{bridge.process.returncode if bridge else None}); the trial bag lacks its streams:\n'
                + (_tail(bridge.output()) if bridge else '')))
        self._check_recording(self.bridge_part, 'the sim bridge')
        try:
            merge_part_bags(self.bag, [self.bridge_part], written_messages=written_messages)
        except (MergeError, OSError) as error:
            raise self._failed(TrialFailed(f'joining the bridge\'s streams into the bag failed: {error} '
                                           f'(both bags are kept: {self.bag}, {self.bridge_part})'))

    def _check_recording(self, bag: str | None = None, writer: str = 'the recorder') -> None:
        """A bag's recording.json: a recording that stopped early (disk full) is not a trial."""
        try:
            with open(os.path.join(bag or self.bag, PROGRESS_FILE), encoding='utf-8') as stream:
                progress = json.load(stream)
        except (OSError, ValueError):
            return
        if progress.get('stopped_early'):
            kind = DiskFull if progress.get('stopped_errno') in (errno.ENOSPC, errno.EDQUOT) else TrialFailed
            raise self._failed(kind(
                f'{writer} stopped early: {progress["stopped_early"]}; the bag holds only the first '
                f'{progress.get("messages_on_disk")} messages (closed, in invalid/)'))

    def _run_until(self, end: float, released: float) -> None:
        reported = [0.0]

        def done():
            fraction = (self.sim_time - released) / self.spec.duration
            if fraction - reported[0] >= 0.5 and fraction < 1.0:
                reported[0] = fraction
                self.progress(self.spec, f'{fraction:.0%} (sim {self.sim_time:.3f} s)')
            return self.sim_time >= end
        self._wait(done, 60.0 + 100.0 * self.spec.duration, f'sim time {end:.3f} s')

    def _failed(self, error: TrialFailed) -> TrialFailed:
        error.bag = self.bag
        return error

    # --- processes ---------------------------------------------------------------------------------
    def _start(self, entry: TrialNode) -> None:
        extra = {}
        priority = self.spec.realtime_priority
        if entry.executable == 'trial_recorder':
            extra = self._recorder_parameters(max(1, priority - RECORDER_PRIORITY_BELOW) if priority else 0)
        elif entry.executable == 'leg_sim_bridge':
            extra = self._bridge_parameters(min(priority + BRIDGE_PRIORITY_ABOVE, 98) if priority else 0)
        elif entry.executable == 'leg_buffer_stack':
            extra = {'realtime_priority': priority}
            if self.spec.loop_cpu is not None:
                extra['cpu'] = self.spec.loop_cpu
            # Composed: the stack's priority covers every thread of the process (one loop, no world to
            # outrank, the recorder's callbacks in the loop's thread).
            if 'leg_sim_bridge' in entry.members:
                extra.update(for_node('leg_sim_bridge', self._bridge_parameters(0)))
            if 'trial_recorder' in entry.members:
                extra.update(for_node('trial_recorder', self._recorder_parameters(0)))
        command = entry.command(self.spec.strategy, self.spec.drop_height, self.spec.params_files, extra)
        env = ros_env(self.domain_id, os.path.join(self.logs, 'ros'))
        self.processes[entry.executable] = NodeProcess(
            command, env, os.path.join(self.logs, f'{entry.executable}.log'))

    def _recorder_parameters(self, priority: int) -> dict:
        values = {'bag_path': self.bag, 'trial.metadata_file': self.metadata_file, 'realtime_priority': priority}
        if self.bridge_part is not None:
            values['topics'] = [t for t in DEFAULT_TOPICS if t not in self.written_in_process]
        return values

    def _recorder_process(self) -> NodeProcess | None:
        """The process that writes the trial's bag: trial_recorder's, or the one that composes it."""
        for entry in self.nodes:
            if entry.executable == 'trial_recorder' or 'trial_recorder' in entry.members:
                return self.processes.get(entry.executable)
        return None

    def _bridge_parameters(self, priority: int) -> dict:
        values = {'mode': self.spec.timing, 'realtime_priority': priority}
        if self.bridge_part is not None:
            values['record.bag_path'] = self.bridge_part
        return values

    def stop_nodes(self) -> None:
        """SIGINT once to each; the loop first (the bridge stops stepping), the recorder last (it drains
        what it was sent and closes the bag). A node that does not exit in time is killed."""
        recorder = self._recorder_process()
        loop = [(k, p) for k, p in self.processes.items() if p is not recorder]
        for _, process in loop:
            process.send(signal.SIGINT)
        for key, process in loop:
            process.stop(signal.SIGINT, timeout=STOP_TIMEOUT.get(key, 10.0))
        if recorder is not None:
            recorder.stop(signal.SIGINT, timeout=STOP_TIMEOUT['trial_recorder'])

    def _check_alive(self) -> None:
        for key, process in self.processes.items():
            if process.poll() is not None:
                output = process.output()
                # A node that could not open its bag on a full disk (the bridge's part bag sets its
                # reserve aside at start-up): the run's disk is full, not this trial's nodes broken.
                kind = DiskFull if 'No space left on device' in output else TrialFailed
                raise self._failed(kind(f'{key} exited with code {process.poll()}:\n' + _tail(output)))

    def _check_stop(self) -> None:
        if self.stop.is_set():
            raise TrialInterrupted(self.stop.reason)

    # --- ROS side ----------------------------------------------------------------------------------
    def _open_ros(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import TimeReference
        from std_srvs.srv import Trigger

        self._Trigger = Trigger
        self._context = rclpy.Context()
        # No rclpy signal handlers: drop_trial's own decide what a signal stops (see drop_trial.main).
        rclpy.init(args=[], context=self._context, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node(f'drop_trial_{self.spec.index}', context=self._context)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        # /clock is taken when a wait looks at the time, kept from the executor: at 1 kHz it woke this
        # process every millisecond (0.13 of a core while a trial stepped, with a 5 ms pause), for a time
        # the waits need only at their own pace. Depth 1, best effort: the newest tick, nothing queued.
        from leg_common.take import kept_from_executor
        self._clock = self._node.create_subscription(
            Clock, CLOCK, self._on_clock, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._clock_hidden = ExitStack()
        self._clock_hidden.enter_context(kept_from_executor(self._node, [self._clock], with_event_handlers=True))
        self._node.create_subscription(
            TimeReference, BRIDGE_STATE, self._on_bridge_state,
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._drop = self._node.create_client(Trigger, DROP_SERVICE)
        self._reset = self._node.create_client(Trigger, CONTROLLER_RESET_SERVICE)

    def _close_ros(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=1.0)
        if self._clock_hidden is not None:
            self._clock_hidden.close()          # back in the node's list: destroy_node destroys it
        if self._node is not None:
            self._node.destroy_node()
        if self._context is not None:
            self._context.try_shutdown()

    def _on_clock(self, message) -> None:
        self.sim_time = message.clock.sec + message.clock.nanosec * 1e-9

    def _take_clock(self) -> None:
        from leg_common.take import take_pending
        for message, _ in take_pending(self._clock):
            self._on_clock(message)

    def _on_bridge_state(self, message) -> None:
        """sensor_msgs/TimeReference: source = stepping state, time_ref = the last release (sim)."""
        if message.source == FREE_RUN and self.bridge_state != FREE_RUN:
            self.free_run_entries += 1
        self.bridge_state = message.source
        released = message.time_ref.sec + message.time_ref.nanosec * 1e-9
        self.released_at = released if released > 0.0 else None

    def _in_lockstep(self) -> bool:
        """Stepping as the trial wants it: lockstep (not free-running), or realtime."""
        return self.bridge_state == self._stepping

    def _subscribed(self, entry: TrialNode, topics) -> bool:
        names = entry.node_names
        return all(any(i.node_name in names for i in self._node.get_subscriptions_info_by_topic(t))
                   for t in topics)

    def _wait_ready(self, wave: int) -> None:
        """Every node of the waves before ``wave`` listens."""
        before = [n for n in self.nodes if n.wave < wave]
        if before:
            self._wait(lambda: all(self._subscribed(n, n.listens) for n in before), self.ready_timeout,
                       ', '.join(n.executable for n in before) + ' to start',
                       seen=lambda: self._graph_seen(before), failure=NotConnected)

    def _graph_seen(self, entries) -> str:
        """What this process's view of the ROS graph holds, for a wait that timed out: the nodes it
        discovered and each subscription it still lacks, with the nodes it does see on that topic (a
        subscriber named '_NODE_NAME_UNKNOWN_' is a participant whose endpoints were discovered but whose
        node names, the ros_discovery_info topic, never arrived)."""
        try:
            nodes = sorted(self._node.get_node_names())
            missing = []
            for n in entries:
                for t in n.listens:
                    subscribers = sorted({i.node_name for i in self._node.get_subscriptions_info_by_topic(t)})
                    if not any(name in n.node_names for name in subscribers):
                        missing.append(f'{n.executable} on {t} (its subscribers seen: {subscribers or "none"})')
        except Exception as error:          # the graph query itself failed: say so, keep the timeout
            return f'the ROS graph could not be read ({error})'
        return f'nodes discovered: {nodes or "none"}; subscriptions not seen: {", ".join(missing) or "none"}'

    def _wired(self) -> bool:
        """Every node subscribed to its topics, every service up, every contract publisher seen."""
        clients = {DROP_SERVICE: self._drop, CONTROLLER_RESET_SERVICE: self._reset}
        return all(self._subscribed(n, n.listens + n.records) for n in self.nodes) and all(
            clients[s].service_is_ready() for n in self.nodes for s in n.services if s in clients) and all(
            any(i.node_name == owner for i in self._node.get_publishers_info_by_topic(topic))
            for topic, owner in self.expected_publishers.items())

    def _check_publishers(self) -> None:
        """Each contract topic: no publisher but the one the node table names (a node that dies is
        caught by its exit code; one missing for a moment under load is DDS discovery, not a stranger)."""
        problems = []
        for topic, owner in self.expected_publishers.items():
            names = sorted(i.node_name for i in self._node.get_publishers_info_by_topic(topic))
            # None (yet) is not a stranger: on a loaded machine a realtime bridge's discovery data can
            # lag the graph; a node that died is caught by _check_alive.
            if names and names != [owner]:
                problems.append(f'{topic}: publishers {names or "none"}, expected [{owner!r}]')
        if problems:
            raise self._failed(StrangerOnDomain(
                f'ROS_DOMAIN_ID {self.domain_id} is not this trial\'s alone; the trial is not valid:\n    '
                + '\n    '.join(problems)))

    def _wait(self, predicate, timeout: float, what: str, seen=None, failure=TrialFailed) -> None:
        """Spin until ``predicate()``; after ``timeout`` raise ``failure`` (every node process still alive:
        a dead one raises first, naming its exit)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._check_stop()
            self._check_alive()
            if self._wired_once and time.monotonic() >= self._next_publisher_check:
                self._next_publisher_check = time.monotonic() + PUBLISHER_CHECK_PERIOD
                self._check_publishers()
            self._take_clock()
            if predicate():
                return
            self._executor.spin_once(timeout_sec=WAIT_TURN)
        raise self._failed(failure(f'timed out after {timeout:g} s waiting for {what}'
                                       + (f' ({seen()})' if seen is not None else '')))

    def _call(self, client, what: str, seen_instead=None, instead=None) -> str:
        """Call a Trigger service; ``seen_instead`` (optional) is what the call's effect looks like from
        outside: seen before the answer, it stands for the answer (``instead()`` is then the message)."""
        future = client.call_async(self._Trigger.Request())
        self._wait(lambda: future.done() or (seen_instead is not None and seen_instead()), 30.0, what)
        if not future.done():
            client.remove_pending_request(future)
            self.unanswered_calls += 1
            return instead() if instead is not None else f'{what}: effect seen, no answer yet'
        response = future.result()
        if not response.success:
            raise self._failed(TrialFailed(f'{what} refused: {response.message}'))
        return response.message


def is_disk_full(error: BaseException) -> bool:
    return isinstance(error, OSError) and error.errno in (errno.ENOSPC, errno.EDQUOT)
