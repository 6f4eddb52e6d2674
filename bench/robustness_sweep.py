"""Benchmark of the robustness sweep: config/scenarios/robustness.yaml (200 random rigs x 5 strategies)
in-process on a local process pool (target < 10 min on this machine), and optionally the same set on a
Dask LocalCluster (its figures must be identical).

    python bench/robustness_sweep.py [--jobs N] [--dask] [--count N] [--output DIR] [--nodes]

Also measured: where one scenario's time goes in-process (config + rig set-up, the 1 kHz loop, the
analysis; CPU seconds, so the machine's other load does not count), the pool's start-up (the first
scenario's extra time in a fresh worker), the machine's load average before and after (the machine is
shared), and with ``--nodes`` the default rig's node-set trial against the in-process path (target:
peak force within 2 %).

Prints the per-strategy distributions and writes bench/results/robustness_sweep.md/.json (+ the figure
robustness_sweep.png, copied from the run folder).
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_support import RESULTS_DIR, write_results  # noqa: E402

TARGET_S = 600.0
FIELDS = ('peak_force_vs_none', 'ratio_to_com_bound', 'knee_torque_vs_actuator_peak', 'airborne_time')


def time_one_scenario(scenario_file: str) -> dict:
    """CPU seconds of one scenario (every strategy) in this process, by part: the first call pays the
    imports (what a fresh pool worker pays once), the second is the steady cost."""
    from leg_drop_trials.analysis import analyse, touchdown
    from leg_drop_trials.inprocess import TrialBench
    from leg_drop_trials.landing_metrics import landing_metrics
    from leg_drop_trials.scenarios import load_scenarios

    spec = load_scenarios(scenario_file)
    folder = tempfile.mkdtemp(prefix='sweep_timing_')
    parts = {}
    for attempt in ('first', 'steady'):
        scenario = spec.scenarios[0 if attempt == 'first' else 1]
        overlay = os.path.join(folder, f'{scenario.index}.yaml')
        with open(overlay, 'w', encoding='utf-8') as stream:
            yaml.safe_dump(scenario.overlay, stream)
        t0 = time.process_time()
        bench = TrialBench(scenario.drop_height, [overlay])
        t1 = time.process_time()
        loop = analysis = 0.0
        for strategy in spec.strategies:
            a = time.process_time()
            data = bench.run(strategy, spec.duration)
            b = time.process_time()
            m = analyse(data)
            landing_metrics(data, touchdown(data)[0], data.contact_tangential)
            loop, analysis = loop + b - a, analysis + time.process_time() - b
            assert m.peak_force is not None
        bench.close()
        parts[attempt] = {'setup_s': t1 - t0, 'loop_s': loop, 'analysis_s': analysis,
                          'total_s': time.process_time() - t0, 'strategies': len(spec.strategies),
                          'duration_s': spec.duration}
    return parts


def worker_start_cpu() -> float:
    """CPU seconds a fresh (spawned) pool worker spends importing what a scenario needs: the pool's
    start-up, paid once per worker."""
    code = ('import time; t = time.process_time(); import leg_drop_trials.scenarios, leg_drop_trials.inprocess, '
            'leg_drop_trials.analysis, leg_drop_trials.landing_metrics, leg_sim_bridge.rig, '
            'leg_buffer_control.controller, force_sensor_driver.sensor_core; print(time.process_time() - t)')
    return float(subprocess.run([sys.executable, '-c', code], check=True, capture_output=True,
                                text=True).stdout.split()[-1])


def nodes_against_inprocess() -> list[dict]:
    """The default drop_trial through the node processes against the in-process path, per strategy."""
    from leg_drop_trials.analysis import analyse
    from leg_drop_trials.inprocess import run_trial

    out = tempfile.mkdtemp(prefix='sweep_nodes_')
    subprocess.run(['drop_trial', '--output', out], check=True, stdout=subprocess.DEVNULL)
    with open(glob.glob(os.path.join(out, '*', 'summary.json'))[0], encoding='utf-8') as stream:
        trials = json.load(stream)['trials']
    rows = []
    for trial in trials:
        nodes = trial['peak_force']
        fast = analyse(run_trial(trial['strategy'], trial['drop_height'])).peak_force
        difference = (fast - nodes) / nodes
        rows.append({'strategy': trial['strategy'], 'node set peak [N]': round(nodes, 1),
                     'in-process peak [N]': round(fast, 1), 'difference': f'{difference * 100:+.2f} %',
                     'within 2 %': abs(difference) <= 0.02})
    return rows


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--jobs', type=int, default=os.cpu_count())
    parser.add_argument('--dask', action='store_true', help='also run the set on a Dask LocalCluster')
    parser.add_argument('--count', type=int, help='fewer scenarios (a quick look)')
    parser.add_argument('--output', default=None, help='run folder (default: a temporary one)')
    parser.add_argument('--nodes', action='store_true',
                        help='also the default node-set trial against the in-process path (within 2 %%)')
    args = parser.parse_args()
    load_before = os.getloadavg()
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
    timing = time_one_scenario(scenario_file)
    timing['worker_start_s'] = worker_start_cpu()
    local = run_sweep(scenario_file, os.path.join(output, 'local'), jobs=args.jobs)
    load_after_local = os.getloadavg()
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
    nodes = nodes_against_inprocess() if args.nodes else None
    load = os.getloadavg()[0]
    notes = (f'python bench/robustness_sweep.py --jobs {args.jobs}' + (' --dask' if args.dask else '')
             + (f' --count {args.count}' if args.count else '') + (' --nodes' if args.nodes else ''))
    steady = timing['steady']
    cpu_estimate = steady['total_s'] * 200 / max(1, args.jobs) + timing['worker_start_s']
    extra = {'wall_time_s': wall, 'target_s': TARGET_S, 'scenarios': s['scenarios'],
             'trials': s['run']['trials'], 'engine': s['run']['engine'], 'dask_identical': identical,
             'dask_wall_time_s': dask_wall, 'summary': s, 'scenario_cpu_s': timing,
             'load_average_before': load_before, 'load_average_after_local': load_after_local,
             'cpu_bound_estimate_200_s': cpu_estimate, 'nodes_vs_inprocess': nodes}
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
                        if args.dask else '') + '\n')
        stream.write(
            f'\nMachine load (shared; 1/5/15-min load averages): before {_load(load_before)}, after the local '
            f'sweep {_load(load_after_local)}, on {os.cpu_count()} cores.\n\n'
            f'Where one scenario\'s time goes (in-process, CPU seconds of one process, {steady["strategies"]} '
            f'strategies x {steady["duration_s"]:g} s): config + rig set-up {steady["setup_s"]:.3f} s (once per '
            f'scenario: the rig is reused for every strategy), the 1 kHz loop (rig, sensor, controller) '
            f'{steady["loop_s"]:.3f} s, analysis {steady["analysis_s"]:.3f} s, total {steady["total_s"]:.3f} s. '
            f'A fresh pool worker\'s imports (the pool\'s start-up, once per worker): '
            f'{timing["worker_start_s"]:.2f} s. '
            f'CPU-bound estimate for 200 scenarios on {args.jobs} idle cores: {cpu_estimate:.0f} s '
            f'(target < {TARGET_S:.0f} s).\n')
        if nodes:
            stream.write('\n## The default rig: node-set trial against the in-process path (target: within 2 %)\n\n'
                         '| strategy | node set peak [N] | in-process peak [N] | difference | within 2 % |\n'
                         '|---|---|---|---|---|\n'
                         + ''.join(f'| {r["strategy"]} | {r["node set peak [N]"]} | {r["in-process peak [N]"]} | '
                                   f'{r["difference"]} | {r["within 2 %"]} |\n' for r in nodes))
        stream.write('\n![robustness](robustness_sweep.png)\n')
    print(open(path, encoding='utf-8').read())
    nodes_ok = nodes is None or all(r['within 2 %'] for r in nodes)
    return 0 if (wall < TARGET_S or not full) and identical in (None, True) and nodes_ok else 1


def _load(values) -> str:
    return ' / '.join(f'{v:.1f}' for v in values)


if __name__ == '__main__':
    sys.exit(main())
