"""Benchmark of the drop-trial targets, measured side by side in one run:

1. the default 5-strategy ``drop_trial`` run through every node process: wall time (target < 60 s);
2. on its bags: the paper's cubic <= 0.671 x no buffer; the new planner (min_peak_force) >= 15 % below the
   cubic with no more hip travel and <= 1.15 x the physical lower bound after the touchdown transient;
3. the in-process fast path against those node-set trials (target: peak force within 2 %);
4. the same targets on other rigs (drop heights, masses, foot stiffness given by params files), in-process.

    python bench/drop_trial_targets.py [--skip-nodes]

Prints its figures and writes bench/results/drop_trial_targets.md and .json.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, 'results')
CUBIC, NEW, NONE = 'velocity_planning', 'min_peak_force', 'none'
PAPER_RATIO = 0.671
NEW_BELOW_CUBIC = 0.85
BOUND_RATIO = 1.15
STROKE_MARGIN = 0.005      # [m] new planner's stroke below the cubic's measured hip travel (pad sink + tracking)
TRAVEL_TOLERANCE = 0.001   # [m] "no more hip travel": allowed to exceed the cubic's by at most 1 mm

RIGS = {
    'paper rig (default)': {},
    'drop 50 mm': {'height': 0.05},
    'drop 150 mm': {'height': 0.15},
    'drop 200 mm': {'height': 0.20},
    'heavy hip 12 kg': {'params': {'leg': {'hip_mass': 12.0}}},
    'light hip 4 kg': {'params': {'leg': {'hip_mass': 4.0}}},
    # A user changing the foot pad tells the sim (contact.*) and the planner (min_peak_force.*).
    'soft foot 50 kN/m': {'params': {'contact': {'stiffness': 50000.0},
                                     'min_peak_force': {'contact_stiffness': 50000.0}}},
    'stiff foot 200 kN/m': {'params': {'contact': {'stiffness': 200000.0},
                                       'min_peak_force': {'contact_stiffness': 200000.0}}},
    # Robustness: the pad is not what the planner was told (planner keeps 100 kN/m, beta 0.4 s/m).
    'soft foot 50 kN/m, planner not told': {'params': {'contact': {'stiffness': 50000.0}}},
    'stiff, lossy foot 200 kN/m beta 1.0, planner not told': {
        'params': {'contact': {'stiffness': 200000.0, 'hunt_crossley_damping': 1.0}}},
}


def params_file(folder: str, name: str, values: dict) -> list[str]:
    if not values:
        return []
    import yaml
    path = os.path.join(folder, name.replace(' ', '_').replace('/', '_') + '.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump({'/**': {'ros__parameters': values}}, stream)
    return [path]


def targets(rows: dict) -> dict:
    """Target checks from {strategy: metrics dict}."""
    none, cubic, new = rows.get(NONE), rows.get(CUBIC), rows.get(NEW)
    out = {}
    if none and cubic:
        ratio = cubic['peak_force'] / none['peak_force']
        out['cubic_vs_none'] = {'value': ratio, 'target': f'<= {PAPER_RATIO}', 'met': ratio <= PAPER_RATIO}
    if cubic and new:
        ratio = new['peak_force'] / cubic['peak_force']
        out['new_vs_cubic'] = {'value': ratio, 'target': f'<= {NEW_BELOW_CUBIC}', 'met': ratio <= NEW_BELOW_CUBIC}
        extra = new['hip_travel'] - cubic['hip_travel']
        out['new_travel_minus_cubic_mm'] = {'value': extra * 1000.0, 'target': f'<= {TRAVEL_TOLERANCE * 1000:g}',
                                            'met': extra <= TRAVEL_TOLERANCE}
        bound = new['ratio_to_bound_after_transient']
        out['new_vs_bound_after_transient'] = {'value': bound, 'target': f'<= {BOUND_RATIO}',
                                               'met': bound is not None and bound <= BOUND_RATIO}
        com = new.get('ratio_to_com_bound_after_transient')
        out['new_vs_com_bound_after_transient'] = {'value': com, 'target': f'<= {BOUND_RATIO}',
                                                   'met': com is not None and com <= BOUND_RATIO}
    return out


def node_run(folder: str) -> tuple[float, dict, str]:
    started = time.monotonic()
    result = subprocess.run(['drop_trial', '--output', folder], capture_output=True, text=True, timeout=600)
    wall = time.monotonic() - started
    if result.returncode != 0:
        raise RuntimeError(f'drop_trial failed:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}')
    run_dir = next(os.path.join(folder, d) for d in os.listdir(folder) if d.endswith('_drop_trial'))
    with open(os.path.join(run_dir, 'summary.json'), encoding='utf-8') as stream:
        summary = json.load(stream)
    return wall, summary, result.stdout


def inprocess_rows(strategies, height, files) -> dict:
    from leg_drop_trials.analysis import analyse, compare_to_none
    from leg_drop_trials.inprocess import run_trial

    metrics = [analyse(run_trial(s, height, files)) for s in strategies]
    compare_to_none(metrics)
    return {m.strategy: m.as_dict() for m in metrics}


def fmt(value, digits=3):
    return '-' if value is None else f'{value:.{digits}f}'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--skip-nodes', action='store_true', help='only the in-process parts')
    args = parser.parse_args()
    os.makedirs(RESULTS, exist_ok=True)
    report: dict = {'command': 'python bench/drop_trial_targets.py' + (' --skip-nodes' if args.skip_nodes else ''),
                    'date_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}
    from leg_drop_trials.trial_metadata import git_revision
    report['git_revision'] = git_revision(HERE)
    lines = ['# Drop-trial targets', '', f'`{report["command"]}` at {report["date_utc"]}, git {report["git_revision"]}.',
             'Load on the machine varies (other engineers run tests); figures measured side by side in this run.', '']
    with tempfile.TemporaryDirectory() as folder:
        if not args.skip_nodes:
            wall, summary, stdout = node_run(folder)
            rows = {t['strategy']: t for t in summary['trials']}
            report['default_run'] = {'wall_time_s': wall, 'target_s': 60.0, 'met': wall < 60.0,
                                     'trials_wall_time_s': summary['run']['wall_time_s'], 'trials': rows,
                                     'targets': targets(rows)}
            print(f'default run: {wall:.1f} s wall (target < 60 s)')
            lines += ['## Default run through every node process', '',
                      f'`drop_trial` (5 strategies, 100 mm, 4 processes per trial, 3 trials side by side): '
                      f'**{wall:.1f} s wall** end to end (target < 60 s: {"met" if wall < 60 else "MISSED"}).', '',
                      '| strategy | peak F [N] | F / none | hip travel [mm] | F / bound | F / bound after transient '
                      '| F / CoM bound after transient | knee moves [ms] |', '|---|---|---|---|---|---|---|---|']
            for s, t in rows.items():
                lines.append(f'| {s} | {fmt(t["peak_force"], 1)} | {fmt(t["peak_force_vs_none"])} | '
                             f'{fmt(t["hip_travel"] and t["hip_travel"] * 1000, 1)} | {fmt(t["ratio_to_bound"])} | '
                             f'{fmt(t["ratio_to_bound_after_transient"])} | '
                             f'{fmt(t.get("ratio_to_com_bound_after_transient"))} | '
                             f'{fmt(t.get("actuation_latency") and t["actuation_latency"] * 1000, 1)} |')
            lines += ['', '| target | value | required | met |', '|---|---|---|---|']
            for name, check in report['default_run']['targets'].items():
                lines.append(f'| {name} | {fmt(check["value"])} | {check["target"]} | {"yes" if check["met"] else "NO"} |')
            # in-process against the node set
            fast = inprocess_rows(list(rows), 0.1, [])
            compare = {s: {'nodes': rows[s]['peak_force'], 'inprocess': fast[s]['peak_force'],
                           'difference': fast[s]['peak_force'] / rows[s]['peak_force'] - 1.0} for s in rows}
            report['inprocess_vs_nodes'] = compare
            lines += ['', '## In-process fast path against the node set (same default trials)', '',
                      '| strategy | nodes peak [N] | in-process peak [N] | difference |', '|---|---|---|---|']
            for s, c in compare.items():
                lines.append(f'| {s} | {c["nodes"]:.1f} | {c["inprocess"]:.1f} | {c["difference"] * 100:+.2f} % |')
                print(f'in-process vs nodes {s}: {c["difference"] * 100:+.2f} %')
        # other rigs, in-process
        lines += ['', '## Other rigs (in-process; params files as a user would write them)', '',
                  '| rig | none [N] | cubic [N] | new [N] | cubic / none | new / cubic | new travel - cubic [mm] '
                  '| new / bound after transient | new / CoM bound after transient | all targets (hip bound) |',
                  '|---|---|---|---|---|---|---|---|---|---|']
        report['rigs'] = {}
        started = time.monotonic()
        for name, rig in RIGS.items():
            files = params_file(folder, name, rig.get('params', {}))
            height = rig.get('height', 0.1)
            rows = inprocess_rows([NONE, CUBIC], height, files)
            stroke = None
            if rig:
                # Equal-travel comparison: the new planner gets the stroke the cubic used on this rig
                # (its measured hip travel less STROKE_MARGIN, as in the default config).
                stroke = rows[CUBIC]['hip_travel'] - STROKE_MARGIN
                files = files + params_file(folder, name + ' stroke',
                                            {'min_peak_force': {'stroke': round(stroke, 4)}})
            rows.update(inprocess_rows([NEW], height, files))
            checks = targets(rows)
            report['rigs'][name] = {'params': rig, 'new_planner_stroke': stroke,
                                    'peaks': {s: r['peak_force'] for s, r in rows.items()},
                                    'targets': checks}
            met = all(c['met'] for k, c in checks.items() if k != 'new_vs_com_bound_after_transient')
            lines.append(f'| {name} | {rows[NONE]["peak_force"]:.1f} | {rows[CUBIC]["peak_force"]:.1f} | '
                         f'{rows[NEW]["peak_force"]:.1f} | {checks["cubic_vs_none"]["value"]:.3f} | '
                         f'{checks["new_vs_cubic"]["value"]:.3f} | {checks["new_travel_minus_cubic_mm"]["value"]:+.1f} | '
                         f'{fmt(checks["new_vs_bound_after_transient"]["value"])} | '
                         f'{fmt(checks["new_vs_com_bound_after_transient"]["value"])} | {"yes" if met else "NO"} |')
            print(f'{name}: ' + ', '.join(f'{k}={c["value"]:.3f} ({"ok" if c["met"] else "MISSED"})'
                                          for k, c in checks.items()))
        report['rigs_wall_time_s'] = time.monotonic() - started
        lines += ['', f'{len(RIGS)} rigs x 3 strategies in-process: {report["rigs_wall_time_s"]:.1f} s wall.', '',
                  'Targets: cubic <= 0.671 x none; new planner <= 0.85 x cubic (whole-trial peak), hip travel '
                  'not above the cubic\'s (1 mm tolerance), <= 1.15 x W + m v^2/(2 d) after the first 30 ms, d = the '
                  'hip travel ("bound"); the CoM bound uses the centre of mass\'s travel instead, the true physical '
                  'lower bound (the hip travels farther than the CoM, so the hip "bound" is stricter than physics).',
                  f'On every rig but the default the new planner is given the cubic\'s measured hip travel less '
                  f'{STROKE_MARGIN * 1000:g} mm as its stroke (min_peak_force.stroke), so both are compared at equal '
                  'travel; the default rig runs config/buffer_controller.yaml as shipped (stroke 0.228 m).']
    with open(os.path.join(RESULTS, 'drop_trial_targets.json'), 'w', encoding='utf-8') as stream:
        json.dump(report, stream, indent=1)
    with open(os.path.join(RESULTS, 'drop_trial_targets.md'), 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines) + '\n')
    print('\n'.join(lines))


if __name__ == '__main__':
    sys.exit(main())
