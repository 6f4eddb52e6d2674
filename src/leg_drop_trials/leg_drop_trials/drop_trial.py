"""drop_trial: the main job. A simulated drop per strategy and height, recorded, analysed, reported.

For every trial it starts leg_sim_bridge, force_sensor_driver, buffer_controller and trial_recorder as
separate processes (as a launch file would; each trial on a ROS_DOMAIN_ID of its own, so trials can run
side by side), waits until every node is connected, resets the controller, drops the leg, runs until
``--duration`` of sim time after the release, stops the nodes (recorder last: it drains and closes the
bag), then analyses the bags and writes report.md, summary.json and the figures into the run folder.
``--mode inprocess`` (default for sweeps over several heights) runs the same cores without DDS.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import queue
import re
import signal
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from leg_common.param_spec import ParameterValidationError
from leg_common.params_file import ParamsFileError

from .analysis import analyse, compare_to_none
from .inprocess import TRIAL_DURATION, controller_overrides, run_trial, sim_overrides
from .naming import trial_name
from .report import format_table, write_report
from .trial_metadata import git_revision

DEFAULT_STRATEGIES = ('none', 'velocity_planning', 'vmc', 'sigmoid', 'min_peak_force')
DEFAULT_HEIGHTS_MM = (100.0,)
# (topic, node that must subscribe to it) before a drop: the control loop and the recorder are wired.
LOOP_SUBSCRIPTIONS = (
    ('/foot_load_cell/voltage', 'force_sensor_driver'), ('/foot_force', 'buffer_controller'),
    ('/joint_states', 'buffer_controller'), ('/imu', 'buffer_controller'),
    ('/leg_velocity_controller/commands', 'leg_sim_bridge'),
    ('/leg_effort_controller/commands', 'leg_sim_bridge'))
RECORDED = ('/clock', '/foot_load_cell/voltage', '/foot_force', '/joint_states', '/imu',
            '/leg_velocity_controller/commands', '/leg_effort_controller/commands',
            '/buffer_controller/phase', '/buffer_controller/plan', '/sim/foot_contact_wrench',
            '/sim/hip_odometry')
READY_TIMEOUT = 60.0       # [s wall] start-up of the four processes and discovery
RESYNC_QUIET = 0.25        # [s wall] bridge: quiet before (re-)entering lockstep (see run_node_trial)
SETTLE_SIM_TIME = 0.05     # [s sim] standing in lockstep after the controller reset, before the drop


@dataclass(frozen=True)
class TrialSpec:
    index: int
    strategy: str
    drop_height: float             # [m]
    params_files: tuple[str, ...]
    duration: float
    timing: str = 'lockstep'       # lockstep | realtime (the bridge on the wall clock)
    loop: str = 'nodes'            # nodes (driver + controller processes) | stack (leg_buffer_stack)
    realtime_priority: int = 0     # SCHED_FIFO of the bridge and the stack (recorder: 20 below); 0 = off
    repeat: int = 0                # repetition of the same trial (--repeat)

    @property
    def label(self) -> str:
        return f'{self.strategy} {self.drop_height * 1000:.0f} mm' + (f' #{self.repeat + 1}' if self.repeat else '')


class TrialFailed(RuntimeError):
    pass


class LockstepLost(TrialFailed):
    """The machine stalled a node: the trial ran partly on the wall clock (retried once)."""


class Progress:
    """One line per event, prefixed with the trial; thread-safe."""

    def __init__(self, total: int):
        self.total = total
        self.start = time.monotonic()
        self._lock = threading.Lock()

    def __call__(self, spec: TrialSpec | None, message: str) -> None:
        prefix = f'[{spec.index + 1}/{self.total} {spec.label}]' if spec else '[drop_trial]'
        with self._lock:
            print(f'{time.monotonic() - self.start:6.1f} s {prefix} {message}', flush=True)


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

    return {
        'strategy': strategy, 'drop_height': drop_height, 'params_files': list(params_files),
        'leg': load_config(LEG_PARAMS, 'leg_sim_bridge', SIM_FILES, params_files),
        'sim': load_config(SIM_PARAMS, 'leg_sim_bridge', SIM_FILES, params_files, sim_overrides(drop_height)),
        'force_sensor': load_config(CALIBRATION_PARAMS, 'force_sensor_driver', SENSOR_FILES, params_files),
        'buffer_controller': load_config(BUFFER_CONTROLLER_PARAMS, 'buffer_controller', CONTROLLER_FILES,
                                         params_files, controller_overrides(strategy, drop_height)),
    }


def timing_parameters(spec: TrialSpec) -> dict:
    """How the trial was clocked (for the bag's metadata: loop_timing reads it back)."""
    from leg_common.config import load_config
    from leg_sim_bridge.parameters import BRIDGE_PARAMS
    from leg_sim_bridge.parameters import CONFIG_FILES as SIM_FILES

    bridge = load_config(BRIDGE_PARAMS, 'leg_sim_bridge', SIM_FILES, spec.params_files)
    return {'timing': spec.timing, 'loop': spec.loop, 'realtime_priority': spec.realtime_priority,
            'realtime_factor': bridge['realtime_factor']}


# --- one trial through the full node set ---------------------------------------------------------
def run_node_trial(spec: TrialSpec, run_dir: str, domain_id: int, progress: Progress) -> str:
    """Run one trial through the four node processes; returns the bag folder."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import Trigger

    from leg_common.testing import NodeProcess, ros_env

    name = trial_name(spec.strategy, spec.drop_height)
    if spec.timing != 'lockstep':
        name += f'_{spec.timing}'
    if spec.repeat:
        name += f'_r{spec.repeat + 1}'
    bag = os.path.join(run_dir, name)
    logs = os.path.join(run_dir, 'logs', name)
    os.makedirs(logs, exist_ok=True)
    metadata_file = os.path.join(logs, 'trial_parameters.json')
    with open(metadata_file, 'w', encoding='utf-8') as stream:
        json.dump({**resolved_parameters(spec.strategy, spec.drop_height, spec.params_files),
                   **timing_parameters(spec)}, stream, indent=1)
    env = ros_env(domain_id, os.path.join(logs, 'ros'))
    files = [arg for path in spec.params_files for arg in ('--params-file', path)]
    height = repr(float(spec.drop_height))
    realtime = spec.timing == 'realtime'
    priority = spec.realtime_priority
    recorder_priority = max(1, priority - 20) if priority else 0
    commands = {
        'leg_sim_bridge': ['leg_sim_bridge', '--ros-args', *files, '-p', f'drop.height:={height}',
                           '-p', f'lockstep.resync_quiet:={RESYNC_QUIET!r}', '-p', 'diagnostics_period:=0.2',
                           '-p', f'mode:={spec.timing}', '-p', f'realtime_priority:={priority}'],
        'force_sensor_driver': ['force_sensor_driver', '--ros-args', *files, '-p', 'use_sim_time:=true'],
        'buffer_controller': ['buffer_controller', '--ros-args', *files, '-p', 'use_sim_time:=true',
                              '-p', f'strategy:={spec.strategy}', '-p', f'touchdown.drop_height:={height}'],
        'leg_buffer_stack': ['leg_buffer_stack', '--ros-args', *files, '-p', 'use_sim_time:=true',
                             '-p', f'realtime_priority:={priority}',
                             '-p', f'strategy:={spec.strategy}', '-p', f'touchdown.drop_height:={height}'],
        'trial_recorder': ['trial_recorder', '--ros-args', '-p', 'use_sim_time:=true',
                           '-p', f'bag_path:={bag}', '-p', f'trial.strategy:={spec.strategy}',
                           '-p', f'trial.drop_height:={height}', '-p', f'trial.metadata_file:={metadata_file}',
                           '-p', f'realtime_priority:={recorder_priority}'],
    }
    processes: dict[str, NodeProcess] = {}
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        # The recorder, driver and controller first; the bridge once they listen. The bridge free-runs
        # until the loop answers, and every free-run sample still queued in the driver/controller after
        # it re-enters lockstep would leave one more command in flight for the rest of the run (commands
        # applied steps late): keep that phase short and give it a generous quiet period to drain.
        loop_keys = ('leg_buffer_stack',) if spec.loop == 'stack' else ('force_sensor_driver', 'buffer_controller')
        for key in ('trial_recorder', *loop_keys):
            processes[key] = NodeProcess(commands[key], env, os.path.join(logs, f'{key}.log'))
        node = rclpy.create_node(f'drop_trial_{spec.index}', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        clock = {'t': None}

        def on_clock(message):
            clock['t'] = message.clock.sec + message.clock.nanosec * 1e-9
        node.create_subscription(Clock, '/clock', on_clock,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        bridge = {'state': None, 'free_run_entries': None, 'reports': 0}

        def on_diagnostics(message):
            for status in message.status:
                if status.name == 'leg_sim_bridge: physics':
                    values = {kv.key: kv.value for kv in status.values}
                    bridge.update(state=values.get('state'), free_run_entries=values.get('free_run_entries'),
                                  reports=bridge['reports'] + 1)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
        drop = node.create_client(Trigger, '/leg_sim_bridge/drop')
        reset = node.create_client(Trigger, '/buffer_controller/reset')

        def check_alive():
            for key, process in processes.items():
                if process.poll() is not None:
                    raise TrialFailed(f'{key} exited with code {process.poll()}:\n'
                                      + _tail(process.output()))

        def wait(predicate, timeout, what):
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                check_alive()
                if predicate():
                    return
                executor.spin_once(timeout_sec=0.02)
            raise TrialFailed(f'timed out after {timeout:g} s waiting for {what}')

        def call(client, what):
            future = client.call_async(Trigger.Request())
            wait(future.done, 30.0, what)
            response = future.result()
            if not response.success:
                raise TrialFailed(f'{what} refused: {response.message}')
            return response.message

        started = time.monotonic()
        wait(lambda: _listening(node, spec.loop), READY_TIMEOUT, 'the driver, controller and recorder to start')
        processes['leg_sim_bridge'] = NodeProcess(commands['leg_sim_bridge'], env,
                                                  os.path.join(logs, 'leg_sim_bridge.log'))
        wait(lambda: _wired(node, spec.loop) and drop.service_is_ready() and reset.service_is_ready(),
             READY_TIMEOUT, 'the nodes to connect')
        progress(spec, f'nodes connected ({time.monotonic() - started:.1f} s)')
        wait(lambda: clock['t'] is not None, 30.0, '/clock')

        def in_lockstep(after_reports: int):
            state = 'realtime' if realtime else 'lockstep'
            return lambda: bridge['reports'] > after_reports and bridge['state'] == state
        # The bridge free-runs until the loop answers, then waits for quiet: drop only in lockstep.
        wait(in_lockstep(0), READY_TIMEOUT, 'the sim bridge to run in lockstep')
        call(reset, 'buffer_controller reset')
        settle_from = clock['t']
        wait(lambda: clock['t'] >= settle_from + SETTLE_SIM_TIME, 30.0, 'lockstep steps after the reset')
        wait(in_lockstep(bridge['reports']), 30.0, 'a lockstep report from the sim bridge')
        free_runs = bridge['free_run_entries']
        message = call(drop, 'leg_sim_bridge drop')
        match = re.search(r't=([0-9.]+)', message)
        released = float(match.group(1)) if match else clock['t']
        end = released + spec.duration
        progress(spec, f'dropped: {message}')
        running = time.monotonic()
        reported = [0.0]

        def done():
            fraction = (clock['t'] - released) / spec.duration
            if fraction - reported[0] >= 0.5 and fraction < 1.0:
                reported[0] = fraction
                progress(spec, f'{fraction:.0%} (sim {clock["t"]:.3f} s)')
            return clock['t'] >= end
        wait(done, 60.0 + 100.0 * spec.duration, f'sim time {end:.3f} s')
        progress(spec, f'{spec.duration:g} s of sim time in {time.monotonic() - running:.1f} s wall')
        wait(in_lockstep(bridge['reports']), 30.0, 'a report from the sim bridge after the trial')
        if bridge['free_run_entries'] != free_runs:
            lost = LockstepLost('the sim bridge left lockstep during the trial (a node stalled for more '
                                'than lockstep.timeout); the trial is not valid')
            lost.bag = bag
            raise lost
    finally:
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
        _stop(processes)
    if processes['trial_recorder'].process.returncode != 0 or not os.path.isfile(
            os.path.join(bag, 'metadata.yaml')):
        raise TrialFailed('the recorder did not close its bag cleanly:\n'
                          + _tail(processes['trial_recorder'].output()))
    return bag


def _loop_subscriptions(loop: str):
    """In leg_buffer_stack the controller takes /foot_force in-process, not from DDS."""
    return tuple(s for s in LOOP_SUBSCRIPTIONS if not (loop == 'stack' and s[0] == '/foot_force'))


def _listening(node, loop: str = 'nodes') -> bool:
    """Driver, controller and recorder are up with their subscriptions (before the bridge starts)."""
    wanted = tuple(s for s in _loop_subscriptions(loop) if s[1] != 'leg_sim_bridge')
    for topic, subscriber in wanted + (('/clock', 'trial_recorder'),):
        if not any(i.node_name == subscriber for i in node.get_subscriptions_info_by_topic(topic)):
            return False
    return True


def _wired(node, loop: str = 'nodes') -> bool:
    for topic, subscriber in _loop_subscriptions(loop):
        if not any(i.node_name == subscriber for i in node.get_subscriptions_info_by_topic(topic)):
            return False
    for topic in RECORDED:
        if not any(i.node_name == 'trial_recorder' for i in node.get_subscriptions_info_by_topic(topic)):
            return False
    return True


def _stop(processes) -> None:
    """The loop first (the bridge stops stepping), the recorder last (it drains what it was sent)."""
    loop = [p for key, p in processes.items() if key != 'trial_recorder']
    for process in loop:
        process.send(signal.SIGINT)
    for process in loop:
        process.stop(signal.SIGINT, timeout=10.0)
    if 'trial_recorder' in processes:
        processes['trial_recorder'].stop(signal.SIGINT, timeout=30.0)


def _tail(text: str, lines: int = 15) -> str:
    return '\n'.join('    ' + line for line in text.strip().splitlines()[-lines:])


# --- the run ---------------------------------------------------------------------------------------
def parse_args(argv):
    parser = argparse.ArgumentParser(prog='drop_trial', description=__doc__.splitlines()[0])
    parser.add_argument('--strategies', default=','.join(DEFAULT_STRATEGIES),
                        help=f'comma-separated (default {",".join(DEFAULT_STRATEGIES)})')
    parser.add_argument('--heights', default=','.join(f'{h:g}' for h in DEFAULT_HEIGHTS_MM),
                        help='drop heights in mm, comma-separated (default 100)')
    parser.add_argument('--params-file', action='append', default=[],
                        help='params file (config/ format) overriding rig, sensor or controller values; '
                             'repeatable, later files win')
    parser.add_argument('--mode', choices=('auto', 'nodes', 'inprocess'), default='auto',
                        help='nodes: every trial through the node processes and a bag; inprocess: the same '
                             'cores without DDS (fast, no bags); auto: nodes for one height, inprocess '
                             'for sweeps')
    parser.add_argument('--duration', type=float, default=TRIAL_DURATION,
                        help=f'sim time recorded after the release [s] (default {TRIAL_DURATION:g})')
    parser.add_argument('--timing', choices=('lockstep', 'realtime'), default='lockstep',
                        help='lockstep: the physics waits for every command (deterministic); realtime: '
                             'the physics runs on the wall clock and the loop keeps up as it can')
    parser.add_argument('--loop', choices=('nodes', 'stack'), default='nodes',
                        help='nodes: force_sensor_driver and buffer_controller as two processes; stack: '
                             'both in one leg_buffer_stack process')
    parser.add_argument('--realtime-priority', type=int, default=None,
                        help='SCHED_FIFO priority of the bridge and leg_buffer_stack (the recorder 20 below); '
                             'default 50 with --timing realtime, 0 (normal scheduling) in lockstep')
    parser.add_argument('--repeat', type=int, default=1,
                        help='run every trial this many times; the report gives median and spread')
    parser.add_argument('--jobs', type=int, default=3, help='trials run side by side (nodes mode)')
    parser.add_argument('--output', default='trials', help='parent folder of the run folder (default trials/)')
    parser.add_argument('--domain-base', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', '42')),
                        help='ROS_DOMAIN_ID of the first parallel trial (default $ROS_DOMAIN_ID)')
    args = parser.parse_args(argv)
    try:
        args.strategy_list = [s.strip() for s in args.strategies.split(',') if s.strip()]
        args.height_list = [float(h) / 1000.0 for h in args.heights.split(',') if h.strip()]
    except ValueError:
        parser.error('--heights takes numbers in mm, e.g. 50,100,150')
    if not args.strategy_list or not args.height_list:
        parser.error('give at least one strategy and one height')
    if any(not 0.0 <= h <= 2.0 for h in args.height_list):
        parser.error('drop heights must be within 0..2000 mm')
    if not 0.1 <= args.duration <= 30.0:
        parser.error('--duration must be within 0.1..30 s')
    args.jobs = max(1, args.jobs)
    if not 1 <= args.repeat <= 1000:
        parser.error('--repeat must be within 1..1000')
    if args.realtime_priority is None:
        args.realtime_priority = 50 if args.timing == 'realtime' else 0
    if not 0 <= args.realtime_priority <= 97:
        parser.error('--realtime-priority must be within 0..97')
    if args.timing == 'realtime':
        args.jobs = 1        # realtime trials side by side would share the cores: one at a time
    for path in args.params_file:
        if not os.path.isfile(path):
            parser.error(f'--params-file {path}: no such file')
    args.params_file = [os.path.abspath(p) for p in args.params_file]
    if args.mode == 'auto':
        args.mode = 'inprocess' if len(args.height_list) > 1 else 'nodes'
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from leg_common.testing import discovery_profile
    # This process and the nodes it starts: faster DDS discovery (config/dds/fastdds_discovery.xml).
    profile = discovery_profile()
    if profile:
        os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', profile)
    specs = [TrialSpec(i, s, h, tuple(args.params_file), args.duration, args.timing, args.loop,
                       args.realtime_priority, r)
             for i, (r, h, s) in enumerate(
        (r, h, s) for r in range(args.repeat) for h in args.height_list for s in args.strategy_list)]
    progress = Progress(len(specs))
    try:   # every value validated before anything starts: a bad one names the parameter
        from leg_buffer_control.parameters import STRATEGIES
        for strategy in args.strategy_list:
            if strategy not in STRATEGIES:
                raise ParameterValidationError(
                    f"strategy {strategy!r} is unknown (allowed: {', '.join(STRATEGIES)})")
        for height in args.height_list:
            resolved_parameters(args.strategy_list[0], height, args.params_file)
    except (ParameterValidationError, ParamsFileError) as error:
        print(f'drop_trial: {error}', file=sys.stderr)
        sys.exit(2)
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    run_dir = os.path.abspath(os.path.join(args.output, f'{stamp}_drop_trial'))
    try:
        os.makedirs(run_dir, exist_ok=False)
    except FileExistsError:
        # Another run started in the same second with the same --output: never mix two runs.
        print(f'drop_trial: {run_dir} exists already; refusing to overwrite a run (start it again)',
              file=sys.stderr)
        sys.exit(1)
    progress(None, f'{len(specs)} trials ({args.mode}), run folder {run_dir}')
    started = time.monotonic()
    results: dict[int, object] = {}
    failures: list[str] = []
    try:
        if args.mode == 'nodes':
            domains = queue.Queue()   # one domain per worker: trials side by side never share one
            for k in range(args.jobs):
                domains.put((args.domain_base + k) % 233)

            def one(spec):
                domain = domains.get()
                try:
                    progress(spec, f'starting nodes on ROS_DOMAIN_ID {domain}')
                    try:
                        return run_node_trial(spec, run_dir, domain, progress)
                    except LockstepLost as error:
                        invalid = os.path.join(run_dir, 'invalid')
                        os.makedirs(invalid, exist_ok=True)
                        if os.path.isdir(error.bag):
                            os.rename(error.bag, os.path.join(invalid, os.path.basename(error.bag)))
                        progress(spec, f'{error}: running it again (bag moved to {invalid})')
                        return run_node_trial(spec, run_dir, domain, progress)
                finally:
                    domains.put(domain)
            with ThreadPoolExecutor(max_workers=args.jobs) as pool:
                futures = {spec.index: pool.submit(one, spec) for spec in specs}
                for spec in specs:
                    try:
                        results[spec.index] = futures[spec.index].result()
                        progress(spec, f'bag: {results[spec.index]}')
                    except TrialFailed as error:
                        failures.append(f'{spec.label}: {error}')
                        progress(spec, f'FAILED: {error}')
        else:
            for spec in specs:
                results[spec.index] = run_trial(spec.strategy, spec.drop_height, spec.params_files,
                                                spec.duration)
                progress(spec, 'done (in-process)')
    except KeyboardInterrupt:
        progress(None, 'interrupted: nodes stopped, bags closed')
        sys.exit(130)
    wall = time.monotonic() - started
    trials = []
    for spec in specs:
        result = results.get(spec.index)
        if result is None:
            continue
        if isinstance(result, str):
            from .bag_reader import read_trial_bag
            trials.append(read_trial_bag(result))
        else:
            trials.append(result)
    if not trials:
        print('drop_trial: no trial completed\n' + '\n'.join(failures), file=sys.stderr)
        sys.exit(1)
    metrics = [analyse(d) for d in trials]
    compare_to_none(metrics)
    print(format_table(metrics), flush=True)
    intro = (f'`drop_trial {" ".join(sys.argv[1:] if argv is None else argv)}` — mode {args.mode}, '
             f'{len(trials)} of {len(specs)} trials, {wall:.1f} s wall (trials), git {git_revision()}, '
             f'params files: {", ".join(args.params_file) or "none (config/ defaults)"}.')
    paths = write_report(run_dir, trials, metrics, title='Drop trials', intro=intro, extra_summary={
        'run': {'mode': args.mode, 'wall_time_s': wall, 'params_files': args.params_file,
                'strategies': args.strategy_list, 'heights_m': args.height_list,
                'duration_s': args.duration, 'failures': failures}})
    bags = [(spec, results[spec.index]) for spec in specs if isinstance(results.get(spec.index), str)]
    if bags:
        from .loop_timing import append_loop_section, format_loop_table, loop_figures, repeat_summary
        figures = [(spec, loop_figures(bag)) for spec, bag in bags]
        rows = [(spec.label, f) for spec, f in figures]
        by_bag = {d.source: m for d, m in zip(trials, metrics)}
        repeats = repeat_summary([(spec.strategy, getattr(by_bag.get(bag), 'peak_force', None), f)
                                  for (spec, bag), (_, f) in zip(bags, figures)])
        print(format_loop_table(rows), flush=True)
        append_loop_section(paths['report'], rows, repeats if args.repeat > 1 or args.timing == 'realtime'
                            else None)
        with open(paths['summary'], encoding='utf-8') as stream:
            document = json.load(stream)
        document['loop'] = [{'trial': label, **f.as_dict()} for label, f in rows]
        document['repeats'] = repeats
        with open(paths['summary'], 'w', encoding='utf-8') as stream:
            json.dump(document, stream, indent=1)
    progress(None, f'report {paths["report"]}, summary {paths["summary"]} '
                   f'({time.monotonic() - progress.start:.1f} s in all)')
    if failures:
        print('failed trials:\n' + '\n'.join(failures), file=sys.stderr)
        sys.exit(1)
