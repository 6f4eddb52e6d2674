"""drop_trial: the main job. A simulated drop per strategy and height, recorded, analysed, reported.

For every trial a ``TrialSupervisor`` starts the node set of ``trial_nodes`` for ``--loop`` (lockstep's
default: one leg_buffer_stack process with the sim bridge and the recorder composed; realtime's:
leg_buffer_stack, leg_sim_bridge and trial_recorder; ``nodes``: leg_sim_bridge, force_sensor_driver,
buffer_controller and trial_recorder) as processes, as a launch file would,
each trial on a ROS_DOMAIN_ID of its own that no other run on this machine holds (a lock per domain id),
so trials and runs can go side by side. It drops the leg, runs ``--duration`` of sim time after the
release, stops the nodes (recorder last: it drains and closes the bag), then analyses the bags and writes
report.md, summary.json and the figures into the run folder. ``--mode inprocess`` (default for sweeps
over several heights) runs the same cores without DDS.

SIGINT / SIGTERM stop the run at once: queued trials are cancelled, running ones stopped (their bags
closed and set aside in ``interrupted/``), the report is written for the finished trials and the exit
code is 130 / 143; a second signal kills every node process at once.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import os
import queue
import shutil
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

from leg_common.param_spec import ParameterValidationError
from leg_common.params_file import ParamsFileError, known_sections, unknown_entries
from leg_common.processes import (MAX_DOMAIN_ID, NoFreeDomain, clean_domain_shared_memory, discovery_profile,
                                  kill_all, lease_domains)

from .analysis import analyse, compare_to_none
from .inprocess import TRIAL_DURATION, run_trial
from .report import format_table, write_report
from .bag import RESERVE_BYTES
from .supervisor import (FIRST_READY_TIMEOUT, READY_TIMEOUT, DiskFull, LockstepLost, NotConnected, RunStop,
                         TrialCancelled, TrialFailed, TrialInterrupted, TrialSpec, TrialSupervisor, is_disk_full,
                         resolved_parameters, write_json_atomically)
from .trial_metadata import git_revision
from .trial_nodes import TRIAL_NODES_OF_LOOP

DEFAULT_STRATEGIES = ('none', 'velocity_planning', 'vmc', 'sigmoid', 'min_peak_force')
DEFAULT_HEIGHTS_MM = (100.0,)
LOOPS = tuple(TRIAL_NODES_OF_LOOP)
# Domains a run takes by default: tests take 1..100 (leg_common.testing), runs the rest.
DEFAULT_DOMAINS = range(101, MAX_DOMAIN_ID + 1)
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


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


def free_space(path: str) -> int:
    try:
        return shutil.disk_usage(path).free
    except OSError:
        return 0


def run_node_trials(specs, run_dir: str, domains: list[int], jobs: int, progress: Progress,
                    stop: RunStop, analysed: dict | None = None) -> tuple[dict, list[str], list[str]]:
    """Every spec through a TrialSupervisor, ``jobs`` side by side, one leased domain each. Returns the
    bags by spec index, the failures and the trials run a second time (each with why); ``analysed``
    (if given) gets each finished bag's (TrialData, LoopFigures, TrialMetrics) by bag path, read in
    the trial's thread."""
    results: dict[int, str] = {}
    analysed = {} if analysed is None else analysed
    failures: list[str] = []
    retried: list[str] = []
    free = queue.Queue()
    for domain in domains:
        free.put(domain)

    def set_aside(bag, folder: str) -> str | None:
        if bag and os.path.isdir(bag):
            target = os.path.join(run_dir, folder)
            os.makedirs(target, exist_ok=True)
            os.rename(bag, os.path.join(target, os.path.basename(bag)))
            return target
        return None

    def one(spec):
        if stop.is_set():
            raise TrialCancelled(stop.reason)
        domain = free.get()
        try:
            progress(spec, f'starting nodes on ROS_DOMAIN_ID {domain}')
            return supervise(spec, domain)
        finally:
            free.put(domain)

    def supervise(spec, domain):
        # Run once more: a trial that lost lockstep (machine stalled), or whose node set never connected
        # (DDS discovery; nothing dropped yet). The first start-up wait is the shorter one.
        for attempt in (1, 2):
            supervisor = TrialSupervisor(spec, run_dir, domain, progress, stop,
                                         ready_timeout=FIRST_READY_TIMEOUT if attempt == 1 else READY_TIMEOUT)
            try:
                bag = supervisor.run()
                if supervisor.analysed is not None:
                    analysed[bag] = supervisor.analysed
                return bag
            except (LockstepLost, NotConnected) as error:
                folder = set_aside(error.bag, 'invalid')
                if attempt == 2:
                    raise
                # The first attempt's node logs are the evidence: kept beside the new ones.
                if os.path.isdir(supervisor.logs):
                    os.rename(supervisor.logs, supervisor.logs + '_attempt1')
                retried.append(f'{spec.label}: {error}')
                progress(spec, f'{error}: running it again (bag moved to {folder}, node logs to '
                               f'{supervisor.logs}_attempt1)')
            except TrialInterrupted:
                set_aside(supervisor.bag, 'interrupted')
                raise
            except TrialFailed as error:
                set_aside(error.bag, 'invalid')
                if isinstance(error, DiskFull) or free_space(run_dir) < RESERVE_BYTES:
                    stop.set(f'no space left on the device of {run_dir} ({free_space(run_dir) // 1024} kB '
                             'free): no further trial can be recorded')
                raise
            except OSError as error:
                if is_disk_full(error):
                    stop.set(f'no space left on the device of {run_dir}: {error.strerror} writing '
                             f'{error.filename}')
                    raise TrialFailed(f'{error.strerror} writing {error.filename}') from error
                raise

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(one, spec): spec for spec in specs}
        pending = set(futures)
        cancelled = False
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            if stop.is_set() and not cancelled:
                cancelled = True
                queued = sum(f.cancel() for f in pending)
                progress(None, f'stopping ({stop.reason}): {queued} queued trials cancelled, '
                               'running nodes stopped')
            for future in done:
                spec = futures[future]
                if future.cancelled():
                    progress(spec, 'cancelled: the run is stopping')
                    continue
                try:
                    results[spec.index] = future.result()
                    progress(spec, f'bag: {results[spec.index]}')
                except TrialCancelled:
                    progress(spec, 'cancelled: the run is stopping')
                except TrialInterrupted:
                    progress(spec, 'interrupted: nodes stopped, bag closed (not reported)')
                except TrialFailed as error:
                    failures.append(f'{spec.label}: {error}')
                    progress(spec, f'FAILED: {error}')
    return results, failures, retried


# --- the run ---------------------------------------------------------------------------------------
def parse_args(argv):
    parser = argparse.ArgumentParser(prog='drop_trial', description=__doc__.splitlines()[0])
    parser.add_argument('--strategies', default=','.join(DEFAULT_STRATEGIES),
                        help=f'comma-separated (default {",".join(DEFAULT_STRATEGIES)})')
    parser.add_argument('--heights', default=','.join(f'{h:g}' for h in DEFAULT_HEIGHTS_MM),
                        help='drop heights in mm, comma-separated, 0..2000 (default 100)')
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
                        help='lockstep: the physics waits for every command (deterministic); realtime: the '
                             'physics runs on the wall clock and the loop keeps up as it can (one trial at a '
                             'time; the report gives the loop figures)')
    # Lockstep: the loop and the rig in one process, the commands of the separate nodes step for step
    # (test_drop_trial.py, test_drop_trial_bag_writers.py) in a fraction of the wall time
    # (bench/results/main_job_composed.md); realtime: the loop in one process, the rig in its own.
    parser.add_argument('--loop', choices=LOOPS, default=None,
                        help='composed (lockstep default): leg_buffer_stack with the sim bridge and the '
                             'recorder composed (sim_bridge:=true, trial_recorder:=true), the loop, the rig and '
                             'the recorder in one process, samples and commands on their topics inside it; stack (realtime default): force_sensor_driver and '
                             'buffer_controller composed in one leg_buffer_stack process, the loop the robot runs, '
                             'the bridge a process of its own (in realtime two loop processes answered about '
                             'half the steps a step late); nodes: every node a process of its own')
    parser.add_argument('--recorder-only', action='store_true',
                        help="the recorder takes every topic from DDS, as in a manual trial (default: the sim "
                             "bridge writes its six 1 kHz streams and /clock into the bag in-process)")
    parser.add_argument('--repeat', type=int, default=1,
                        help='run every trial this many times; the report gives median and spread')
    parser.add_argument('--realtime-priority', type=int, default=None,
                        help='SCHED_FIFO priority of the bridge and leg_buffer_stack (the recorder 20 below, '
                             'at least 1); default 50 with --timing realtime, 0 (normal scheduling) in lockstep')
    parser.add_argument('--pin-loop', action=argparse.BooleanOptionalAction, default=None,
                        help='leg_buffer_stack pinned to the last CPU (default with --timing realtime on >= 2 '
                             'CPUs: the bridge outranks the loop, and sharing its core the touchdown\'s answer '
                             'missed its step more often; docs/architecture.md)')
    parser.add_argument('--jobs', type=int, default=3, help='trials run side by side (nodes mode), >= 1')
    parser.add_argument('--output', default='trials', help='parent folder of the run folder (default trials/)')
    parser.add_argument('--domain-base', type=int, default=None,
                        help=f'first ROS_DOMAIN_ID to try (0..{MAX_DOMAIN_ID}); the run takes the first '
                             f'--jobs ids from there that no other run holds (default: from '
                             f'{DEFAULT_DOMAINS[0]})')
    parser.add_argument('--keep-going', action='store_true',
                        help='exit 0 even when a trial\'s buffer started before the real contact '
                             '(a false touchdown; reported either way)')
    parser.add_argument('--scenarios', metavar='FILE',
                        help='robustness sweep: the rigs of a scenario file (config/scenarios/robustness.yaml) '
                             'x its strategies, in-process, on a local process pool (--jobs, default: one per '
                             'core) or on a Dask cluster (--scheduler); results.csv, summary.json, a figure')
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='with --scenarios: a Dask distributed scheduler, e.g. tcp://10.0.0.5:8786')
    args = parser.parse_args(argv)
    args.jobs_given = any(a == '--jobs' or a.startswith('--jobs=') for a in argv)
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
    if args.jobs < 1:
        parser.error(f'--jobs must be at least 1 (got {args.jobs})')
    if not 1 <= args.repeat <= 1000:
        parser.error(f'--repeat must be within 1..1000 (got {args.repeat})')
    if args.realtime_priority is None:
        args.realtime_priority = 50 if args.timing == 'realtime' else 0
    if not 0 <= args.realtime_priority <= 97:
        parser.error(f'--realtime-priority must be within 0..97 (got {args.realtime_priority})')
    allowed = sorted(os.sched_getaffinity(0))
    if args.pin_loop is None:
        args.pin_loop = args.timing == 'realtime' and len(allowed) >= 2
    args.loop_cpu = allowed[-1] if args.pin_loop else None
    if args.loop is None:
        args.loop = 'stack' if args.timing == 'realtime' else 'composed'
    if args.timing == 'realtime' and args.loop == 'composed':
        parser.error('--loop composed steps the rig in the loop\'s own process: lockstep only (realtime: '
                     '--loop stack or nodes)')
    if args.timing == 'realtime':
        if args.mode == 'inprocess':
            parser.error('--timing realtime needs the node processes (--mode nodes)')
        args.mode = 'nodes'
        args.jobs = 1        # realtime trials side by side would share the cores: one at a time
    elif args.realtime_priority and args.jobs > 1:
        # Lockstep node sets under SCHED_FIFO side by side never leave the cores idle: drop_trial's own
        # supervisors (normal priority) starved, and 3 of 5 trials were invalid (buffer never engaged;
        # caught by the lockstep check, 2026-12-22). One at a time they are valid and 1.4-1.6 x real time.
        print(f'drop_trial: --realtime-priority {args.realtime_priority} in lockstep runs one trial at a time, '
              f'not {args.jobs} side by side (FIFO node sets side by side starve the supervisors)', file=sys.stderr)
        args.jobs = 1
    if args.domain_base is not None and not 0 <= args.domain_base <= MAX_DOMAIN_ID:
        parser.error(f'--domain-base must be within 0..{MAX_DOMAIN_ID} (Fast DDS ports; got {args.domain_base})')
    for path in args.params_file:
        if not os.path.isfile(path):
            parser.error(f'--params-file {path}: no such file')
    args.params_file = [os.path.abspath(p) for p in args.params_file]
    if args.mode == 'auto':
        args.mode = 'inprocess' if len(args.height_list) > 1 else 'nodes'
    return args


def install_stop_handlers(stop: RunStop, progress: Progress) -> None:
    """First SIGINT/SIGTERM: stop the run (trials end, nodes stop in order, bags close). Second: kill
    every node process at once (never leave one running)."""
    def on_signal(signum, frame):
        if not stop.is_set():
            stop.set(f'{signal.Signals(signum).name} received', signum)
            return
        killed = kill_all()
        progress(None, f'{signal.Signals(signum).name} again: killed {killed} node processes')
        if stop.signal is None:
            stop.signal = signum
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)


def fail(message: str, code: int = 1):
    print(f'drop_trial: {message}', file=sys.stderr, flush=True)
    sys.exit(code)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.scenarios:
        from .scenarios import main_from_args
        sys.exit(main_from_args(args.scenarios, args.output, args.params_file,
                                args.jobs if args.jobs_given else None, args.scheduler))
    # This process and the nodes it starts: faster DDS discovery (config/dds/fastdds_discovery.xml).
    profile = discovery_profile()
    if profile:
        os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', profile)
    specs = [TrialSpec(i, s, h, tuple(args.params_file), args.duration, args.timing, args.loop,
                       args.realtime_priority, r, bridge_writes_streams=not args.recorder_only,
                       loop_cpu=args.loop_cpu)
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
        # A value no node reads (a misspelled section or key) would leave the trial on the default:
        # refused here, where the user is, rather than a warning in one node's log.
        unused = [problem for path in args.params_file for problem in unknown_entries(path, known_sections())]
    except (ParameterValidationError, ParamsFileError) as error:
        fail(str(error), 2)
    if unused:
        fail('refusing params files with values no node reads:\n  ' + '\n  '.join(unused), 2)
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    run_dir = os.path.abspath(os.path.join(args.output, f'{stamp}_drop_trial'))
    try:
        os.makedirs(run_dir, exist_ok=False)
    except FileExistsError:
        # Another run started in the same second with the same --output: never mix two runs.
        fail(f'{run_dir} exists already; refusing to overwrite a run (start it again)')
    except OSError as error:
        fail(f'cannot create the run folder under --output {args.output}: {error.strerror} '
             f'({error.filename})')
    stop = RunStop()
    install_stop_handlers(stop, progress)
    lease = None
    if args.mode == 'nodes':
        candidates = range(args.domain_base, MAX_DOMAIN_ID + 1) if args.domain_base is not None \
            else DEFAULT_DOMAINS
        try:
            lease = lease_domains(min(args.jobs, len(specs)), candidates)
        except NoFreeDomain as error:
            fail(f'{error}: other runs hold the rest (give --domain-base or fewer --jobs)')
    domains = lease.domain_ids if lease else []
    progress(None, f'{len(specs)} trials ({args.mode}), run folder {run_dir}'
                   + (f', ROS_DOMAIN_IDs {", ".join(map(str, domains))}' if domains else ''))
    started = time.monotonic()
    analysed: dict = {}       # bag -> (TrialData, LoopFigures, TrialMetrics), as each trial finished
    try:
        if args.mode == 'nodes':
            results, failures, retried = run_node_trials(specs, run_dir, domains, min(args.jobs, len(specs)),
                                                         progress, stop, analysed)
        else:
            results, failures, retried = {}, [], []
            for spec in specs:
                if stop.is_set():
                    break
                results[spec.index] = run_trial(spec.strategy, spec.drop_height, spec.params_files,
                                                spec.duration)
                progress(spec, 'done (in-process)')
    finally:
        if lease is not None:
            # What a killed node left in /dev/shm on this run's domains (only files no live process holds).
            clean_domain_shared_memory(lease.domain_ids)
            lease.release()
    wall = time.monotonic() - started
    code = 0
    if stop.is_set():
        progress(None, f'stopped: {stop.reason}; {len(results)} of {len(specs)} trials finished')
        code = EXIT_SIGNAL.get(stop.signal, 1)
    try:
        early = report(args, argv, specs, results, failures, wall, run_dir, progress, retried, analysed)
    except OSError as error:
        fail(f'cannot write the report into {run_dir}: {error.strerror} ({error.filename})')
    if failures:
        print('failed trials:\n' + '\n'.join(failures), file=sys.stderr)
        code = code or 1
    if early:
        print('FAILED (false touchdown): the buffer started before the real contact in '
              + '; '.join(early) + ('' if not args.keep_going else ' (--keep-going: exit 0)'),
              file=sys.stderr)
        code = code or (0 if args.keep_going else 1)
    if stop.is_set() and stop.signal is None:
        print(f'drop_trial: the run stopped early: {stop.reason}', file=sys.stderr)
    sys.exit(code)


def report(args, argv, specs, results, failures, wall, run_dir, progress, retried=(), analysed=None) -> None:
    analysed = analysed or {}
    trials = []
    for spec in specs:
        result = results.get(spec.index)
        if result is None:
            continue
        if isinstance(result, str):
            from .bag_reader import read_trial_bag
            trials.append(analysed[result][0] if result in analysed else read_trial_bag(result))
        else:
            trials.append(result)
    if not trials:
        print('drop_trial: no trial completed\n' + '\n'.join(failures), file=sys.stderr)
        return []
    # Metrics of a bag the trial's thread analysed already are taken from there (analyse is a pure
    # function of the TrialData); compare_to_none then fills their ratios.
    cached = {id(entry[0]): entry[2] for entry in analysed.values()}
    metrics = [cached[id(d)] if id(d) in cached else analyse(d) for d in trials]
    early = [f'{d.strategy} {d.drop_height * 1000:g} mm ({(m.trigger_lead or 0.0) * 1000:.0f} ms early)'
             for d, m in zip(trials, metrics) if m.false_trigger]
    compare_to_none(metrics)
    print(format_table(metrics), flush=True)
    intro = (f'`drop_trial {" ".join(sys.argv[1:] if argv is None else argv)}` — mode {args.mode}, '
             f'{len(trials)} of {len(specs)} trials, {wall:.1f} s wall (trials), git {git_revision()}, '
             f'params files: {", ".join(args.params_file) or "none (config/ defaults)"}.')
    if early:
        intro += ('\n\n**FAILED — false touchdown: the buffer started before the real contact in '
                  + '; '.join(early) + '.** Its figures are not a buffer on the ground.')
    if retried:
        intro += ('\n\nRun a second time (the first attempt set aside in invalid/, its node logs in '
                  'logs/*_attempt1): ' + '; '.join(retried) + '.')
    paths = write_report(run_dir, trials, metrics, title='Drop trials', intro=intro, extra_summary={
        'run': {'mode': args.mode, 'wall_time_s': wall, 'params_files': args.params_file,
                'strategies': args.strategy_list, 'heights_m': args.height_list,
                'duration_s': args.duration, 'failures': failures, 'run_again': list(retried),
                'finished': len(trials), 'planned': len(specs), 'false_touchdowns': early}})
    bags = [(spec, results[spec.index]) for spec in specs if isinstance(results.get(spec.index), str)]
    if bags:
        report_loop_timing(bags, trials, metrics, paths, args, analysed)
    progress(None, f'report {paths["report"]}, summary {paths["summary"]} '
                   f'({time.monotonic() - progress.start:.1f} s in all)')
    return early


def report_loop_timing(bags, trials, metrics, paths, args, analysed=None) -> None:
    """The loop figures of every bag (and, over repeats, median and spread) into report.md and summary.json."""
    import json
    from pathlib import Path

    from .loop_timing import append_loop_section, format_loop_table, loop_figures, repeat_summary
    analysed = analysed or {}
    by_source = {d.source: d for d in trials}      # read_trial_bag's source: str(Path(bag))
    figures = [(spec, analysed[bag][1] if bag in analysed
                else loop_figures(bag, data=by_source.get(str(Path(bag))))) for spec, bag in bags]
    rows = [(spec.label, f) for spec, f in figures]
    by_bag = {d.source: m for d, m in zip(trials, metrics)}
    repeats = repeat_summary([(spec.strategy, getattr(by_bag.get(bag), 'peak_force', None), f)
                              for (spec, bag), (_, f) in zip(bags, figures)])
    print(format_loop_table(rows), flush=True)
    append_loop_section(paths['report'], rows, repeats if args.repeat > 1 or args.timing == 'realtime' else None)
    with open(paths['summary'], encoding='utf-8') as stream:
        document = json.load(stream)
    document['loop'] = [{'trial': label, **f.as_dict()} for label, f in rows]
    document['repeats'] = repeats
    write_json_atomically(paths['summary'], document)
