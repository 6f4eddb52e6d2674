"""The stopping guidance's fall extension side by side on a scenario draw and over short drops (in-process).

``stopping_guidance.fall_extension`` E moves the foot away from the hip as the fall begins, at
``fall_extension_share`` κ of the fall speed, before the retraction: the foot meets the ground earlier, the hip slower and
with more stroke left — if the ground is farther than the extension reaches. Closer ground meets a foot
still moving down relative to the hip, at (1 + κ) × the hip's speed. This bench measures both sides:

1. a draw of the robustness ranges no other figure uses (seed 7), each E against the paper's cubic in
   the same scenario (heights 50-200 mm);
2. the default rig over short drops (10-80 mm), where the contact comes during the extension: the
   unbuffered leg, the cubic, the guidance without and with the extension.

    python bench/fall_extension.py [--seed 7] [--count N] [--jobs 2]

Writes bench/results/fall_extension.md and .json.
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
from robust_buffer import pad_trial, selection_draw, trial  # noqa: E402

# (label, fall_extension E [m], fall_extension_share κ); E 0 is the default.
EXTENSIONS = (('no extension (default)', 0.0, 1.0), ('E 10 mm, share 1', 0.01, 1.0),
              ('E 20 mm, share 1', 0.02, 1.0), ('E 30 mm, share 1', 0.03, 1.0), ('E 20 mm, share 0.5', 0.02, 0.5),
              ('E 20 mm, share 2', 0.02, 2.0))
SHORT_DROPS = (0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1)     # [m] default rig
SHORT_DROP_EXTENSIONS = (('E 20 mm, share 1', 0.02, 1.0), ('E 20 mm, share 2', 0.02, 2.0))


def overlay(extension: float, share: float) -> dict:
    return {'stopping_guidance.fall_extension': extension, 'stopping_guidance.fall_extension_share': share}


def main() -> None:
    args, spec, scenarios = selection_draw()
    started, load_before = time.monotonic(), load_average()
    short_runs = (('none', 'none', {}), ('cubic', 'velocity_planning', {}),
                  ('stopping_guidance', 'stopping_guidance', {}),
                  *((f'stopping_guidance, {label}', 'stopping_guidance', {'buffer_controller': overlay(e, k)})
                    for label, e, k in SHORT_DROP_EXTENSIONS))
    with tempfile.TemporaryDirectory() as folder:
        tasks = [(s, 'velocity_planning', spec.duration, folder, 'cubic', {}) for s in scenarios]
        tasks += [(s, 'stopping_guidance', spec.duration, folder, f'run{i}', {'buffer_controller': overlay(e, v)})
                  for i, (_, e, v) in enumerate(EXTENSIONS) for s in scenarios]
        short_tasks = [(name, strategy, extra, 'as told', None, height)
                       for name, strategy, extra in short_runs for height in SHORT_DROPS]
        with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context('spawn'),
                                 initializer=die_with_parent) as pool:
            results = list(pool.map(trial, tasks, chunksize=2))
            short = list(pool.map(pad_trial, short_tasks))
    wall, load_after = time.monotonic() - started, load_average()
    cubic = {r['scenario']: r['peak_force'] for r in results if r['tag'] == 'cubic'}
    table = []
    for i, (name, _, _) in enumerate(EXTENSIONS):
        rows = [r for r in results if r['tag'] == f'run{i}']
        ratio = np.array([r['peak_force'] / cubic[r['scenario']] for r in rows])
        worst = int(np.argmax(ratio))
        table.append({'extension': name, 'scenarios': len(rows), 'x_cubic_median': float(np.median(ratio)),
                      'x_cubic_p95': float(np.percentile(ratio, 95)), 'x_cubic_max': float(ratio.max()),
                      'worst_scenario': f"{rows[worst]['scenario']} ({rows[worst]['terrain']}, "
                                        f"{1000.0 * rows[worst]['drop_height']:.0f} mm)",
                      'share_le_0.7': float(np.mean(ratio <= 0.7)), 'share_above_cubic': float(np.mean(ratio > 1.0)),
                      'airborne_trials': sum(r['airborne_ms'] > 0.0 for r in rows),
                      'airborne_max_ms': max(r['airborne_ms'] for r in rows),
                      'torque_over_0.9': sum(max(r['hip_after_5ms'], r['knee_after_5ms']) > 0.9 for r in rows)})
    peaks = {(r['label'], r['drop_height']): r for r in short}
    short_lines = ['', 'The default rig over short drops, peak contact force [N] (x the cubic at the same height; '
                   'airborne ms after the touchdown where any):', '',
                   '| drop [mm] | ' + ' | '.join(name for name, _, _ in short_runs) + ' |',
                   '|---|' + '---|' * len(short_runs)]
    for height in SHORT_DROPS:
        cells = []
        for name, _, _ in short_runs:
            r = peaks[(name, height)]
            ratio = r['peak_force'] / peaks[('cubic', height)]['peak_force']
            airborne = f", {r['airborne_ms']:.0f} ms airborne" if r['airborne_ms'] > 0.0 else ''
            cells.append(f"{r['peak_force']:.1f} ({ratio:.2f} x{airborne})")
        short_lines.append(f'| {1000.0 * height:.0f} | ' + ' | '.join(cells) + ' |')
    command = (f'python bench/fall_extension.py --seed {args.seed} --jobs {args.jobs}'
               + (f' --count {args.count}' if args.count else ''))
    about = (f'{len(scenarios)} scenarios of config/scenarios/robustness.yaml drawn with seed {args.seed}, '
             f'{len(results) + len(short)} trials in {wall:.0f} s wall, load average (1/5/15 min) {load_before} '
             f'before, {load_after} after, {args.jobs} workers on {os.cpu_count()} cores. x_cubic: '
             'stopping_guidance\'s whole-trial peak contact force / the cubic\'s in the same scenario; '
             'torque_over_0.9: scenarios with a joint above 0.9 x its peak after the first 5 ms. The retraction '
             '(quadratic, v_f 2 m/s) follows the extension in every run. Discussion: docs/leg_buffer_control.md '
             '("Fall extension").')
    path = write_results('fall_extension', 'Fall extension of stopping_guidance (in-process)', list(table[0]),
                         table, notes=command,
                         extra={'trials': results, 'short_drops': short, 'about': about, 'seed': args.seed})
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write('\n' + '\n'.join(short_lines) + '\n\n' + about + '\n')
    print(path)


if __name__ == '__main__':
    main()
