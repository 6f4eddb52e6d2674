"""Benchmark of the robustness sweep: config/scenarios/robustness.yaml (200 random rigs x 5 strategies)
in-process on a local process pool (target < 10 min on this machine), and optionally the same set on a
Dask LocalCluster (its figures must be identical).

    python bench/robustness_sweep.py [--jobs N] [--dask] [--count N] [--output DIR]

Prints the per-strategy distributions and writes bench/results/robustness_sweep.md/.json (+ the figure
robustness_sweep.png, copied from the run folder).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_support import RESULTS_DIR, write_results  # noqa: E402

TARGET_S = 600.0
FIELDS = ('peak_force_vs_none', 'ratio_to_com_bound', 'knee_torque_vs_actuator_peak', 'airborne_time')


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--jobs', type=int, default=os.cpu_count())
    parser.add_argument('--dask', action='store_true', help='also run the set on a Dask LocalCluster')
    parser.add_argument('--count', type=int, help='fewer scenarios (a quick look)')
    parser.add_argument('--output', default=None, help='run folder (default: a temporary one)')
    args = parser.parse_args()
    os.environ.setdefault('LEG_NO_PROGRESS', '0')
    from leg_common.params_file import config_path
    from leg_drop_trials.scenarios import run_sweep

    scenario_file = config_path('scenarios/robustness.yaml')
    if args.count:
        with open(scenario_file, encoding='utf-8') as stream:
            doc = yaml.safe_load(stream)
        doc['count'] = args.count
        scenario_file = os.path.join(tempfile.mkdtemp(prefix='sweep_'), 'robustness.yaml')
        with open(scenario_file, 'w', encoding='utf-8') as stream:
            yaml.safe_dump(doc, stream)
    output = args.output or tempfile.mkdtemp(prefix='robustness_')
    local = run_sweep(scenario_file, os.path.join(output, 'local'), jobs=args.jobs)
    s = local['summary']
    wall = s['run']['wall_time_s']
    identical = None
    dask_wall = None
    if args.dask:
        import distributed
        with distributed.LocalCluster(n_workers=args.jobs, threads_per_worker=1, processes=True,
                                      dashboard_address=None) as cluster, distributed.Client(cluster) as client:
            remote = run_sweep(scenario_file, os.path.join(output, 'dask'), scheduler=client)
        keys = list(local['rows'][0])
        identical = ([[r.get(k) for k in keys] for r in local['rows']]
                     == [[r.get(k) for k in keys] for r in remote['rows']])
        dask_wall = remote['summary']['run']['wall_time_s']
    rows = []
    for strategy, f in s['per_strategy'].items():
        row = {'strategy': strategy, 'trials': f['trials'], 'failed': f['failed'],
               'false triggers': f'{f["false_trigger_rate"]:.1%}' if f['false_trigger_rate'] is not None else '-',
               'knee saturated': f'{f["saturated_knee_rate"]:.0%}' if f['saturated_knee_rate'] is not None else '-',
               'bounced': f'{f["bounced_rate"]:.0%}' if f['bounced_rate'] is not None else '-'}
        for name in FIELDS:
            st = f.get(name)
            scale = 1000.0 if name == 'airborne_time' else 1.0
            row[name] = (f'{st["median"] * scale:.3f} ({st["p5"] * scale:.3f}-{st["p95"] * scale:.3f})'
                         if st else '-')
        rows.append(row)
    full = s['scenarios'] >= 200 and len(s['strategies']) >= 5
    verdict = ('met' if wall < TARGET_S else 'MISSED') if full else 'not assessed: a subset of the 200 x 5'
    load = os.getloadavg()[0]
    notes = (f'python bench/robustness_sweep.py --jobs {args.jobs}' + (' --dask' if args.dask else '')
             + (f' --count {args.count}' if args.count else ''))
    extra = {'wall_time_s': wall, 'target_s': TARGET_S, 'scenarios': s['scenarios'],
             'trials': s['run']['trials'], 'engine': s['run']['engine'], 'dask_identical': identical,
             'dask_wall_time_s': dask_wall, 'summary': s}
    path = write_results('robustness_sweep', 'Robustness sweep (config/scenarios/robustness.yaml)',
                         ['strategy', 'trials', 'failed', *FIELDS, 'knee saturated', 'bounced',
                          'false triggers'], rows, notes, extra)
    shutil.copy(local['paths']['figure'], os.path.join(RESULTS_DIR, 'robustness_sweep.png'))
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write(f'\nCells: median (5-95 %); airborne_time in ms. {s["scenarios"]} scenarios x '
                     f'{len(s["strategies"])} strategies = {s["run"]["trials"]} trials in {wall:.0f} s wall '
                     f'({s["run"]["engine"]}; target < {TARGET_S:.0f} s for 200 x 5: {verdict}; load average '
                     f'{load:.1f} at the end).'
                     + (f' Dask LocalCluster: {dask_wall:.0f} s, figures identical: {identical}.'
                        if args.dask else '') + '\n\n![robustness](robustness_sweep.png)\n')
    print(open(path, encoding='utf-8').read())
    return 0 if (wall < TARGET_S or not full) and identical in (None, True) else 1


if __name__ == '__main__':
    sys.exit(main())
