"""The stopping guidance's pre-contact retraction profiles side by side on a scenario draw (in-process).

How the default was chosen (2026-12-25): on a draw of the robustness ranges that no other figure uses
(seed 7), the proportional profile (retraction 0.2, the default until then), no retraction, and the
quadratic profile at foot speeds v_f of 1.5-2.5 m/s, each against the paper's cubic in the same
scenario; the default is then checked on the shipped set (seed 12) and seed 2026 (bench/robust_buffer.py).

    python bench/retraction_profiles.py [--seed 7] [--count N] [--jobs 2]

Writes bench/results/retraction_profiles.md and .json.
"""
from __future__ import annotations

import multiprocessing
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_support import die_with_parent, load_average, write_results  # noqa: E402
from robust_buffer import selection_draw, trial  # noqa: E402

FOOT_SPEEDS = (1.5, 1.75, 2.0, 2.5)   # [m/s] quadratic profile


def profiles() -> list[tuple[str, dict]]:
    runs = [('proportional, retraction 0.2', {'stopping_guidance.retraction_profile': 'proportional',
                                              'stopping_guidance.retraction': 0.2}),
            ('none', {'stopping_guidance.retraction_profile': 'none'})]
    runs += [(f'quadratic, v_f {v:g} m/s', {'stopping_guidance.retraction_profile': 'quadratic',
                                             'stopping_guidance.retraction_foot_speed': v}) for v in FOOT_SPEEDS]
    return runs


def main() -> None:
    args, spec, scenarios = selection_draw()
    runs = profiles()
    started, load_before = time.monotonic(), load_average()
    with tempfile.TemporaryDirectory() as folder:
        tasks = [(s, 'velocity_planning', spec.duration, folder, 'cubic', {}) for s in scenarios]
        tasks += [(s, 'stopping_guidance', spec.duration, folder, f'run{i}', {'buffer_controller': values})
                  for i, (_, values) in enumerate(runs) for s in scenarios]
        with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context('spawn'),
                                 initializer=die_with_parent) as pool:
            results = list(pool.map(trial, tasks, chunksize=2))
    wall, load_after = time.monotonic() - started, load_average()
    cubic = {r['scenario']: r['peak_force'] for r in results if r['tag'] == 'cubic'}
    table = []
    for i, (label, values) in enumerate(runs):
        rows = [r for r in results if r['tag'] == f'run{i}']
        ratio = np.array([r['peak_force'] / cubic[r['scenario']] for r in rows])
        table.append({'retraction': label, 'scenarios': len(rows), 'x_cubic_median': float(np.median(ratio)),
                      'x_cubic_p95': float(np.percentile(ratio, 95)), 'x_cubic_max': float(ratio.max()),
                      'share_le_0.7': float(np.mean(ratio <= 0.7)), 'share_above_cubic': float(np.mean(ratio > 1.0)),
                      'airborne_trials': sum(r['airborne_ms'] > 0.0 for r in rows),
                      'airborne_max_ms': max(r['airborne_ms'] for r in rows)})
    command = (f'python bench/retraction_profiles.py --seed {args.seed} --jobs {args.jobs}'
               + (f' --count {args.count}' if args.count else ''))
    about = (f'{len(scenarios)} scenarios of config/scenarios/robustness.yaml drawn with seed {args.seed}, '
             f'{len(results)} trials in {wall:.0f} s wall, load average (1/5/15 min) {load_before} before, '
             f'{load_after} after, {args.jobs} workers on {os.cpu_count()} cores. x_cubic: stopping_guidance\'s '
             'whole-trial peak contact force / the cubic\'s in the same scenario. Quadratic: the retraction rate '
             'v^2 / (4 v_f) of the fall speed v (v - v_f beyond 2 v_f); proportional: retraction x v; both at most '
             'retraction_limit (50 mm). Discussion: docs/leg_buffer_control.md ("Pre-contact retraction").')
    path = write_results('retraction_profiles', 'Pre-contact retraction profiles of stopping_guidance (in-process)',
                         list(table[0]), table, notes=command,
                         extra={'trials': results, 'about': about, 'seed': args.seed})
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write('\n\n' + about + '\n')
    print(path)


if __name__ == '__main__':
    main()
