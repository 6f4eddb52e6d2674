"""Lockstep speed with the real node processes: the default five-strategy run, wall time, CPU and sim/wall.

    scripts/bench bench/drop_trial_speed.py [--loops composed,stack,nodes,stack-fifo] [--rounds N] [--name NAME]

For each loop (``composed``: leg_buffer_stack with the sim bridge in its process, drop_trial's lockstep
default; ``stack``: leg_buffer_stack beside a bridge process; ``nodes``: driver + controller processes;
a ``-fifo`` suffix: the node set at SCHED_FIFO, ``--realtime-priority 50``, which drop_trial runs one trial
at a time; a ``-j<N>`` suffix: N trials side by side instead of ``--jobs``; a ``-cold`` suffix: the page
cache dropped before the run, as on a fresh machine — root only) it runs the default ``drop_trial``
(5 strategies, 100 mm, 3 trials side by side) and reads the run's wall time, its CPU time (user + system
of drop_trial and every node process) and every trial's "1 s of sim time in X s wall" line: x real time =
sim seconds / wall seconds of the trial, while the bridge steps in lockstep (targets: >= 1 x real time,
the run < 15 s) and, before each run, how long a fixed CPU loop takes (the machine's speed of the
moment). ``--rounds N`` runs the loops N times alternating (A B C A B C ...: each sees the same
machine) and reports every run and each loop's median. The peaks are checked against the baseline
(within 0.5 %). Machine load (``uptime``) before and after.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_support import write_results  # noqa: E402

# The default rig's node-set peaks [N] (README, datasheet actuator with the velocity mode's position term).
BASELINE = {'none': 1472.0, 'velocity_planning': 504.0, 'vmc': 1007.0, 'sigmoid': 504.3, 'min_peak_force': 495.5}


def uptime() -> str:
    return subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()


def drop_page_cache() -> None:
    """As on a fresh machine: the packages' files, the wheels' libraries and Python's bytecode on disk."""
    subprocess.run(['sync'], check=True)
    with open('/proc/sys/vm/drop_caches', 'w', encoding='ascii') as stream:
        stream.write('3\n')


def machine_speed() -> float:
    """[s wall] a fixed CPU loop (sum(range(30_000_000))) just before a run: this machine's speed swung
    2 x within the hour (0.36-0.73 s, 2026-12-25), so a run's time says little without it."""
    started = time.perf_counter()
    sum(range(30_000_000))
    return time.perf_counter() - started


def one_run(loop: str, jobs_default: int) -> dict:
    output = tempfile.mkdtemp(prefix=f'drop_trial_speed_{loop}_')
    name, *variants = loop.split('-')
    jobs = next((int(v[1:]) for v in variants if re.fullmatch(r'j[0-9]+', v)), jobs_default)
    command = ['drop_trial', '--loop', name, '--jobs', str(jobs), '--output', output]
    if 'fifo' in variants:
        command += ['--realtime-priority', '50']
    if 'cold' in variants:
        drop_page_cache()
    speed = machine_speed()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.monotonic()
    result = subprocess.run(command, capture_output=True, text=True)
    wall = time.monotonic() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    speeds = [float(sim) / float(w) for sim, w in
              re.findall(r'([0-9.]+) s of sim time in ([0-9.]+) s wall', result.stdout)]
    run = sorted(p for p in os.listdir(output) if p.endswith('_drop_trial'))[-1]
    with open(os.path.join(output, run, 'summary.json'), encoding='utf-8') as stream:
        summary = json.load(stream)
    shutil.rmtree(output, ignore_errors=True)
    peaks = {t['strategy']: t['peak_force'] for t in summary['trials']}
    worst = max(abs(peaks[s] / BASELINE[s] - 1.0) for s in BASELINE if s in peaks)
    return {'loop': loop, 'fixed loop before [s]': speed, 'run wall [s]': wall, 'CPU [s]': cpu,
            'trials wall [s]': summary['run']['wall_time_s'],
            'x real time (trial median)': sorted(speeds)[len(speeds) // 2] if speeds else None,
            'x real time (min)': min(speeds) if speeds else None,
            'peaks vs baseline (worst)': f'{worst:.2%}', 'returncode': result.returncode}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--loops', default='composed,stack,nodes,composed-fifo')
    parser.add_argument('--jobs', type=int, default=3)
    parser.add_argument('--rounds', type=int, default=1, help='run the loops this many times, alternating')
    parser.add_argument('--name', default='drop_trial_speed', help='bench/results/<name>.md')
    args = parser.parse_args()
    loops = args.loops.split(',')
    load_before = uptime()
    rows = []
    for round_index in range(args.rounds):
        for loop in loops:
            row = one_run(loop, args.jobs)
            rows.append({'round': round_index + 1, **row})
            print(f"round {round_index + 1} {loop}: {row['run wall [s]']:.2f} s wall, {row['CPU [s]']:.1f} CPU-s, "
                  f"exit {row['returncode']}", flush=True)
    load_after = uptime()
    medians = []
    for loop in loops:
        mine = [r for r in rows if r['loop'] == loop]
        walls = sorted(r['run wall [s]'] for r in mine)
        cpus = sorted(r['CPU [s]'] for r in mine)
        medians.append({'loop': loop, 'runs': len(mine), 'wall median [s]': statistics.median(walls),
                        'wall min [s]': walls[0], 'wall max [s]': walls[-1],
                        'runs < 15 s': sum(w < 15.0 for w in walls), 'CPU median [s]': statistics.median(cpus),
                        'failed runs': sum(r['returncode'] != 0 for r in mine)})
    command = (f'scripts/bench bench/drop_trial_speed.py --loops {args.loops} --jobs {args.jobs} '
               f'--rounds {args.rounds}' + (f' --name {args.name}' if args.name != 'drop_trial_speed' else ''))
    path = write_results(args.name, 'Lockstep speed, default five-strategy drop_trial', list(rows[0].keys()),
                         rows, command, extra={'load_before': load_before, 'load_after': load_after,
                                               'medians': medians})
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write('\nPer loop:\n\n| ' + ' | '.join(medians[0]) + ' |\n|' + '---|' * len(medians[0]) + '\n')
        for row in medians:
            stream.write('| ' + ' | '.join(f'{v:.2f}' if isinstance(v, float) else str(v) for v in row.values())
                         + ' |\n')
        stream.write(f'\nMachine load before: `{load_before}`; after: `{load_after}`.\n')
    print(open(path, encoding='utf-8').read())


if __name__ == '__main__':
    main()
