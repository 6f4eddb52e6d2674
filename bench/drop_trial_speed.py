"""Lockstep speed with the real node processes: the default five-strategy run, wall time and sim/wall.

    scripts/bench bench/drop_trial_speed.py [--loops nodes,stack,stack-fifo]

For each loop (``nodes``: driver + controller processes; ``stack``: leg_buffer_stack; a ``-fifo`` suffix:
the node set at SCHED_FIFO, ``--realtime-priority 50``, which drop_trial runs one trial at a time; a
``-j<N>`` suffix: N trials side by side instead of ``--jobs``) it runs
the default ``drop_trial`` (5 strategies, 100 mm, 3 trials side by side) and reads the run's wall time and every
trial's "1 s of sim time in X s wall" line: x real time = sim seconds / wall seconds of the trial, while
the bridge steps in lockstep (targets: >= 1 x real time, the run < 15 s). The peaks are checked against
the baseline (within 0.5 %). Machine load (``uptime``) before and after.
"""
from __future__ import annotations

import argparse
import json
import os
import re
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


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--loops', default='nodes,stack,stack-fifo')
    parser.add_argument('--jobs', type=int, default=3)
    args = parser.parse_args()
    load_before = uptime()
    rows = []
    for loop in args.loops.split(','):
        output = tempfile.mkdtemp(prefix=f'drop_trial_speed_{loop}_')
        started = time.monotonic()
        name, *variants = loop.split('-')
        jobs = next((int(v[1:]) for v in variants if re.fullmatch(r'j[0-9]+', v)), args.jobs)
        command = ['drop_trial', '--loop', name, '--jobs', str(jobs), '--output', output]
        if 'fifo' in variants:
            command += ['--realtime-priority', '50']
        result = subprocess.run(command, capture_output=True, text=True)
        wall = time.monotonic() - started
        speeds = [float(sim) / float(w) for sim, w in
                  re.findall(r'([0-9.]+) s of sim time in ([0-9.]+) s wall', result.stdout)]
        run = sorted(p for p in os.listdir(output) if p.endswith('_drop_trial'))[-1]
        with open(os.path.join(output, run, 'summary.json'), encoding='utf-8') as stream:
            summary = json.load(stream)
        peaks = {t['strategy']: t['peak_force'] for t in summary['trials']}
        worst = max(abs(peaks[s] / BASELINE[s] - 1.0) for s in BASELINE if s in peaks)
        rows.append({'loop': loop, 'run wall [s]': wall, 'trials wall [s]': summary['run']['wall_time_s'],
                     'x real time (trial median)': sorted(speeds)[len(speeds) // 2] if speeds else None,
                     'x real time (min)': min(speeds) if speeds else None,
                     'peaks vs baseline (worst)': f'{worst:.2%}', 'returncode': result.returncode})
    load_after = uptime()
    path = write_results('drop_trial_speed', 'Lockstep speed, default five-strategy drop_trial',
                         list(rows[0].keys()), rows, f'scripts/bench bench/drop_trial_speed.py --loops {args.loops}',
                         extra={'load_before': load_before, 'load_after': load_after})
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write(f'\nMachine load before: `{load_before}`; after: `{load_after}`.\n')
    print(open(path, encoding='utf-8').read())


if __name__ == '__main__':
    main()
