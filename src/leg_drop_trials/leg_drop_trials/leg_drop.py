"""leg_drop: one drop trial of a node set that is already running, recorded and analysed as drop_trial does.

Start leg_sim_bridge, force_sensor_driver and buffer_controller yourself, in any order (README, "Running
the nodes yourself"), then ``leg_drop``. It finds the three nodes on this ROS_DOMAIN_ID, reads their
parameters through their parameter services (strategy, drop height, clock; a node on the wall clock
makes the trial invalid and nothing is dropped), sets the bridge's ``lockstep.resync_quiet`` to
drop_trial's value (which re-enters lockstep through that quiet pause: nothing stale stays in flight),
starts a recorder of its own (``leg_drop_recorder``), waits until everything is wired and the bridge is in
lockstep, resets the controller, lets the leg stand 50 ms, drops it, records ``--duration`` of sim time,
checks lockstep held (else the bag goes to ``invalid/`` and the trial runs once more), stops its
recorder and writes the report (table, report.md, summary.json, trials.csv, figures) into
``<output>/<UTC>_leg_drop/``. The steps after the wiring are drop_trial's own
(``TrialSupervisor._drop_and_run``). The nodes keep running: run it again for the next drop.

``leg_drop --wait-listening trial_recorder,force_sensor_driver,buffer_controller`` only waits until those
nodes of the trial table listen, then exits 0 (sim_trial.launch.py starts the bridge after it).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import os
import shutil
import sys
import time

from .inprocess import TRIAL_DURATION
from .supervisor import (LockstepLost, RunStop, TrialFailed, TrialInterrupted, TrialSpec, TrialSupervisor,
                         write_json_atomically)
from .trial_nodes import (ATTACHED_RECORDER, ATTACHED_STACK_NODES, ATTACHED_TRIAL_NODES, BRIDGE_STATE,
                          RESYNC_QUIET, SIM_TRIAL_NODES, TrialNode)

LOOP_NODES = ('/leg_sim_bridge', '/force_sensor_driver', '/buffer_controller')
SIM_TIME_NODES = ('/force_sensor_driver', '/buffer_controller')   # must follow the bridge's /clock
# The driver and the controller composed in one process (started by hand: ``leg_buffer_stack``, with the
# bridge in it too when ``sim_bridge:=true``): the node names are the same; the composed driver runs on
# the wall clock by design (it copies its samples' stamps), so only the controller must follow /clock.
STACK_NODE = '/leg_buffer_stack'
RESYNC = 'resync'
EXIT_INVALID_NODE_SET = 1


class NodeSetInvalid(RuntimeError):
    """The running nodes cannot give a valid trial (missing, on the wall clock, ...): nothing dropped."""


def parse_args(argv: list[str]) -> argparse.Namespace:
    from rclpy.utilities import remove_ros_args

    parser = argparse.ArgumentParser(prog='leg_drop', description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=TRIAL_DURATION,
                        help=f'sim time recorded after the release [s] (0.1..30, default {TRIAL_DURATION:g})')
    parser.add_argument('--output', default='trials', help='parent folder of the run folder (default trials/)')
    parser.add_argument('--description', default='', help='free text stored in the bag\'s metadata')
    parser.add_argument('--timeout', type=float, default=30.0,
                        help='[s] wait this long for the running nodes to appear and answer (default 30)')
    parser.add_argument('--wait-listening', metavar='NODES',
                        help='only wait until these nodes of the trial table (comma-separated executables) '
                             'subscribe their inputs, then exit 0 (launch files)')
    args = parser.parse_args(remove_ros_args(argv)[1:])     # launch_ros appends --ros-args: accepted
    if not 0.1 <= args.duration <= 30.0:
        parser.error('--duration must be within 0.1..30 s')
    if args.timeout <= 0.0:
        parser.error('--timeout must be positive')
    if args.wait_listening is not None:
        names = [n.strip() for n in args.wait_listening.split(',') if n.strip()]
        known = {n.executable for n in SIM_TRIAL_NODES}
        unknown = sorted(set(names) - known)
        if unknown or not names:
            parser.error(f'--wait-listening: unknown node(s) {", ".join(unknown) or "(none given)"} '
                         f'(allowed: {", ".join(sorted(known))})')
        args.wait_listening = names
    return args


def domain_id() -> int:
    try:
        return int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
    except ValueError:
        return 0


# --- the running node set ----------------------------------------------------------------------------
class RunningLoop:
    """A short-lived node of its own that reads the running loop nodes' parameters and checks them."""

    def __init__(self, argv: list[str]):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.context = rclpy.Context()
        rclpy.init(args=argv, context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('leg_drop', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_once(self) -> None:
        self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()

    def listening(self, entry: TrialNode) -> bool:
        return all(any(i.node_name in entry.node_names for i in self.node.get_subscriptions_info_by_topic(t))
                   for t in entry.listens)

    def wait_listening(self, names: list[str], timeout: float) -> list[str]:
        """The nodes of ``names`` that still do not listen after ``timeout`` (empty: all do)."""
        entries = [n for n in SIM_TRIAL_NODES if n.executable in names]
        deadline = time.monotonic() + timeout
        while True:
            missing = [e.executable for e in entries if not self.listening(e)]
            if not missing or time.monotonic() >= deadline:
                return missing
            self.spin_once()

    def parameters(self, timeout: float) -> dict[str, dict]:
        """{'/node': {name: value}} of the three loop nodes; NodeSetInvalid naming the ones missing."""
        from .node_parameters import fetch_parameters, full_name

        values: dict[str, dict] = {}
        deadline = time.monotonic() + timeout

        def ask(target: str) -> None:
            answer = fetch_parameters(self.node, target, self.spin_once, max(0.5, deadline - time.monotonic()))
            if answer is not None:
                values[target] = answer
        for target in LOOP_NODES:
            ask(target)
        # Once the loop nodes answered: whether they are composed (leg_buffer_stack) is in the graph now.
        if STACK_NODE in {full_name(name, ns) for name, ns in self.node.get_node_names_and_namespaces()}:
            ask(STACK_NODE)
        missing = [t.lstrip('/') for t in LOOP_NODES if t not in values]
        if missing:
            raise NodeSetInvalid(
                f'not running on ROS_DOMAIN_ID {domain_id()} (no answer in {timeout:g} s): {", ".join(missing)}. '
                'Start them first (README, "Running the nodes yourself"), with the same ROS_DOMAIN_ID.')
        return values


def check_node_set(values: dict[str, dict]) -> list[str]:
    """What makes the running set unfit for a trial (empty: fit). Pure: the parameter values only."""
    problems = []
    composed = STACK_NODE in values
    for target in SIM_TIME_NODES:
        if composed and target == '/force_sensor_driver':
            continue
        if not values.get(target, {}).get('use_sim_time', False):
            problems.append(f'{target.lstrip("/")} runs on the wall clock (use_sim_time is false) while the '
                            'bridge steps sim time: restart it with --ros-args -p use_sim_time:=true')
    bridge = values.get('/leg_sim_bridge', {})
    if bridge.get('use_sim_time', False):
        problems.append('leg_sim_bridge has use_sim_time:=true: it publishes /clock itself and must run on '
                        'the wall clock (start it without use_sim_time)')
    if bridge.get('mode') not in ('lockstep', 'realtime'):
        problems.append(f'leg_sim_bridge mode {bridge.get("mode")!r} is unknown')
    return problems


# --- the trial -----------------------------------------------------------------------------------------
class AttachedTrial(TrialSupervisor):
    """One trial of the running loop: only the recorder is started here (and stopped); the drop and the
    checks are TrialSupervisor's."""

    def __init__(self, spec: TrialSpec, run_dir: str, progress, stop: RunStop, trial_parameters: dict,
                 description: str = ''):
        nodes = ATTACHED_STACK_NODES if spec.loop != 'nodes' else ATTACHED_TRIAL_NODES
        super().__init__(spec, run_dir, domain_id(), progress, stop, nodes=nodes)
        self.trial_parameters = trial_parameters
        self.description = description
        self.last_resync_at: float | None = None     # [s sim] header stamp of the newest 'resync' state

    def _on_bridge_state(self, message) -> None:
        if message.source == RESYNC:
            self.last_resync_at = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
        super()._on_bridge_state(message)

    def _resync_bridge(self) -> None:
        """drop_trial's lockstep.resync_quiet on the running bridge; the set re-enters lockstep through it."""
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        client = self._node.create_client(SetParameters, '/leg_sim_bridge/set_parameters')
        try:
            self._wait(client.service_is_ready, 30.0, 'the bridge\'s parameter service')
            self._wait(lambda: self.sim_time is not None, 30.0, 'the bridge\'s /clock')
            # A resync published from now on (the latched history may hold older ones: earlier sim times).
            before = self.sim_time
            future = client.call_async(SetParameters.Request(parameters=[Parameter(
                name='lockstep.resync_quiet', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                   double_value=float(RESYNC_QUIET)))]))
            self._wait(future.done, 30.0, 'the bridge to take lockstep.resync_quiet')
            (result,) = future.result().results
            if not result.successful:
                raise self._failed(TrialFailed(f'the bridge refused lockstep.resync_quiet: {result.reason}'))
            self._wait(lambda: self.last_resync_at is not None and self.last_resync_at >= before, 30.0,
                       f'the bridge to re-sync ({BRIDGE_STATE})')
        finally:
            self._node.destroy_client(client)

    def run(self) -> str:
        spec = self.spec
        self._check_stop()
        os.makedirs(self.logs, exist_ok=True)
        write_json_atomically(self.metadata_file, self.trial_parameters)
        try:
            self._open_ros()
            started = time.monotonic()
            if spec.timing == 'lockstep':
                self._resync_bridge()
            self._start(ATTACHED_RECORDER)
            self._wait(self._wired, 60.0, 'the nodes to connect')
            self._wired_once = True
            self._check_publishers()
            self.progress(spec, f'nodes connected ({time.monotonic() - started:.1f} s)')
            self._drop_and_run()
        finally:
            self._close_ros()
            self.stop_nodes()
        return self._checked_bag()

    def _start(self, entry: TrialNode) -> None:
        if self.description:
            entry = _with_description(entry, self.description)
        super()._start(entry)


def _with_description(entry: TrialNode, description: str) -> TrialNode:
    from dataclasses import replace
    base = entry.trial
    return replace(entry, trial=lambda s, h: {**base(s, h), 'trial.description': description})


def set_aside(bag: str | None, run_dir: str, folder: str) -> str | None:
    if bag and os.path.isdir(bag):
        target = os.path.join(run_dir, folder)
        os.makedirs(target, exist_ok=True)
        shutil.move(bag, os.path.join(target, os.path.basename(bag)))
        return target
    return None


def report(run_dir: str, bag: str, argv: list[str], wall: float, progress) -> dict:
    from .analysis import analyse, compare_to_none
    from .bag_reader import read_trial_bag
    from .report import format_table, write_report
    from .trial_metadata import installed_revision

    data = read_trial_bag(bag)
    metrics = [analyse(data)]
    compare_to_none(metrics)
    print(format_table(metrics), flush=True)
    intro = (f'`leg_drop {" ".join(argv)}` — one drop of the node set running on ROS_DOMAIN_ID {domain_id()} '
             f'(parameters read from the running nodes), {wall:.1f} s wall, git {installed_revision()}.')
    paths = write_report(run_dir, [data], metrics, title='Drop trial (leg_drop, running nodes)', intro=intro,
                         extra_summary={'run': {'mode': 'attached', 'wall_time_s': wall,
                                                'strategies': [data.strategy], 'heights_m': [data.drop_height],
                                                'bag': bag, 'failures': []}})
    progress(None, f'report {paths["report"]}, summary {paths["summary"]}')
    return paths


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv if argv is None else ['leg_drop', *argv]
    args = parse_args(argv)
    from .drop_trial import EXIT_SIGNAL, Progress, install_stop_handlers
    from .node_parameters import trial_parameters_from_nodes

    loop = RunningLoop(argv)
    try:
        if args.wait_listening is not None:
            missing = loop.wait_listening(args.wait_listening, args.timeout)
            if missing:
                print(f'leg_drop: {", ".join(missing)} not listening after {args.timeout:g} s', file=sys.stderr)
                sys.exit(1)
            print(f'leg_drop: {", ".join(args.wait_listening)} listening', flush=True)
            sys.exit(0)
        try:
            values = loop.parameters(args.timeout)
        except NodeSetInvalid as error:
            print(f'leg_drop: {error}', file=sys.stderr)
            sys.exit(EXIT_INVALID_NODE_SET)
    finally:
        loop.close()
    problems = check_node_set(values)
    if problems:
        print('leg_drop: the running node set cannot give a valid trial; nothing dropped:\n  '
              + '\n  '.join(problems), file=sys.stderr)
        sys.exit(EXIT_INVALID_NODE_SET)
    bridge, controller = values['/leg_sim_bridge'], values['/buffer_controller']
    strategy, height, mode = controller['strategy'], float(bridge['drop.height']), bridge['mode']
    stack = values.get(STACK_NODE)
    loop = 'nodes' if stack is None else ('composed' if stack.get('sim_bridge') else 'stack')
    # The running bridge was started without an in-process bag: its recorder takes every topic.
    spec = TrialSpec(0, strategy, height, (), args.duration, timing=mode, loop=loop,
                     realtime_priority=int(bridge.get('realtime_priority', 0)), bridge_writes_streams=False)
    parameters = {**trial_parameters_from_nodes(values), 'timing': mode, 'loop': loop,
                  'realtime_priority': spec.realtime_priority,
                  'realtime_factor': bridge.get('realtime_factor'), 'attached': True}
    progress = Progress(1)
    if mode != 'lockstep':
        progress(spec, 'the bridge runs in realtime mode: the physics free-runs on the wall clock, the loop '
                       'keeps up as it can (not lockstep: the trial depends on this machine\'s load)')
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    run_dir = os.path.abspath(os.path.join(args.output, f'{stamp}_leg_drop'))
    try:
        os.makedirs(run_dir, exist_ok=False)
    except OSError as error:
        print(f'leg_drop: cannot create the run folder {run_dir}: {error.strerror}', file=sys.stderr)
        sys.exit(1)
    stop = RunStop()
    install_stop_handlers(stop, progress)
    progress(spec, f'{strategy}, {height * 1000:g} mm, {mode}, on ROS_DOMAIN_ID {domain_id()}; run folder {run_dir}')
    started = time.monotonic()
    bag = None
    for attempt in (1, 2):     # as drop_trial: a trial that lost lockstep (machine stalled) runs once more
        trial = AttachedTrial(spec, run_dir, progress, stop, parameters, args.description)
        try:
            bag = trial.run()
            break
        except LockstepLost as error:
            folder = set_aside(error.bag, run_dir, 'invalid')
            progress(spec, f'INVALID: {error} (bag moved to {folder})')
            if attempt == 2:
                sys.exit(1)
        except TrialInterrupted:
            set_aside(trial.bag, run_dir, 'interrupted')
            progress(spec, f'interrupted ({stop.reason}): recorder stopped, bag closed (not reported)')
            sys.exit(EXIT_SIGNAL.get(stop.signal, 130))
        except TrialFailed as error:
            folder = set_aside(error.bag, run_dir, 'invalid')
            print(f'leg_drop: FAILED: {error}' + (f' (bag moved to {folder})' if folder else ''), file=sys.stderr)
            sys.exit(1)
    progress(spec, f'bag: {bag}')
    report(run_dir, bag, argv[1:], time.monotonic() - started, progress)
    sys.exit(0)
