"""Benchmark of the robust buffer on the shipped robustness set (config/scenarios/robustness.yaml).

Every scenario (heights 50-200 mm, hip 5-12 kg, every terrain, 0-3 ms delay, 1-10 x noise, the datasheet
actuator; the controller keeps its own pad assumption) runs in-process with the paper's cubic
(velocity_planning), min_peak_force and stopping_guidance (its default, and beside it its earlier
proportional retraction, its earlier static force law and its earlier rate-only stance joint_rates); then every scenario again at 10 x the default load-cell noise (0.03 V) with
stopping_guidance, for false touchdowns. Per trial: whole-trial peak contact force and its ratio to the
cubic of the same scenario and to the landing's floor (the smallest peak any planner could reach:
leg_drop_trials.analysis.landing_floor), airborne time after the touchdown, hip and knee torque outside
the first 5 ms against the actuator's peak, peak |Fx|, false touchdown. Then the default rig and its pad
3 x softer and stiffer over drop heights 95-105 mm (every phase of the contact within the 1 ms step).

    python bench/robust_buffer.py [--count N] [--jobs N]

Targets (the robust-buffer issue): peak <= 0.7 x the cubic in >= 90 % of the scenarios and never above it;
0 ms airborne; torques <= 0.9 x the actuator peak outside the first 5 ms; 0 false triggers at 10 x noise.
Writes bench/results/robust_buffer.md and .json.
"""
from __future__ import annotations

import argparse
import copy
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

STRATEGIES = ('velocity_planning', 'min_peak_force', 'stopping_guidance')
# The stopping guidance's earlier default stance, run beside the default for the comparison.
RATES_ONLY = {'buffer_controller': {'stopping_guidance.stance_control': 'joint_rates'}}
# Its earlier retraction (a fixed share of the fall speed; the default until 2026-12-25), beside the default.
PROPORTIONAL = {'buffer_controller': {'stopping_guidance.retraction_profile': 'proportional'}}
# Its earlier force law (the push taken as the ground force, damping 300 N s/m; the default until
# 2026-12-25), beside the default's inverse dynamics.
STATIC_FORCE = {'buffer_controller': {'stopping_guidance.force_model': 'static',
                                      'stopping_guidance.force_damping': 300.0}}
# The opt-in fall extension (20 mm at the fall speed's share 1, chosen on seed 7: bench/fall_extension.py),
# beside the default without it.
FALL_EXTENSION = {'buffer_controller': {'stopping_guidance.fall_extension': 0.02,
                                        'stopping_guidance.fall_extension_share': 1.0}}
# The default rig and its pad 3 x softer and stiffer, over drop heights 95-105 mm: on a stiff pad the
# peak depends on where in the 1 kHz step the contact falls (the touchdown sample's force below or above
# the threshold moves the first command by a step): a single height draws one phase of that cycle.
PAD_SCAN_HEIGHTS = tuple(round(0.095 + 0.0005 * i, 4) for i in range(21))
PAD_SCAN_PADS = (('3 x softer', 1.0e5 / 3.0), ('as told', None), ('3 x stiffer', 3.0e5))
PAD_SCAN_RUNS = (('velocity_planning', 'velocity_planning', {}), ('stopping_guidance', 'stopping_guidance', {}),
                 ('stopping_guidance (retraction proportional)', 'stopping_guidance', PROPORTIONAL),
                 ('stopping_guidance (fall extension 20 mm, opt-in)', 'stopping_guidance', FALL_EXTENSION))
NOISE_10X = 0.03          # [V] 10 x the default load-cell noise (0.003 V, ~0.2 N)
PLANNER = 'stopping_guidance'


def trial(args) -> dict:
    scenario, strategy, duration, folder, tag, overlay_extra = args
    import yaml
    from leg_drop_trials.analysis import analyse, landing_floor, touchdown
    from leg_drop_trials.inprocess import run_trial
    from leg_drop_trials.landing_metrics import landing_metrics
    from leg_sim_bridge.sim_config import load_rig_config

    overlay = copy.deepcopy(scenario.overlay)
    for node, values in overlay_extra.items():
        section = overlay.setdefault(node, {}).setdefault('ros__parameters', {})
        for key, value in values.items():
            target = section
            parts = key.split('.')
            for part in parts[:-1]:
                target = target.setdefault(part, {})
            target[parts[-1]] = value
    # One file per task: the strategies of a scenario run at once on different workers, and a shared
    # name let one worker read the file while another was rewriting it (an empty overlay: the default
    # rig instead of the scenario; seen as a cubic of 474 N instead of 793 N in scenario 6).
    handle, path = tempfile.mkstemp(suffix='.yaml', prefix=f'{scenario.index:04d}_{tag}_{strategy}_', dir=folder)
    with os.fdopen(handle, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(overlay, stream)
    leg, sim = load_rig_config([path])
    peak = [a.peak_torque for a in sim.actuators]
    data = run_trial(strategy, scenario.drop_height, [path], duration)
    m = analyse(data)
    td, _ = touchdown(data)
    landing = landing_metrics(data, td, getattr(data, 'contact_tangential', None), peak_torque=peak)
    floor = landing_floor(data, td, leg.position_min, leg.position_max, sim.contact_stiffness)
    return {'scenario': scenario.index, 'name': scenario.name, 'tag': tag, 'strategy': strategy,
            'drop_height': scenario.drop_height, 'terrain': scenario.drawn.get('terrain'),
            'hip_mass': scenario.drawn.get('leg.hip_mass'),
            'delay': str(scenario.drawn.get('delay.steps')),
            'peak_force': m.peak_force, 'floor': floor, 'airborne_ms': 1000.0 * (landing.airborne_time or 0.0),
            'hip_after_5ms': landing.peak_hip_torque_after_5ms / peak[0],
            'knee_after_5ms': landing.peak_knee_torque_after_5ms / peak[1],
            'tangential': landing.peak_tangential_force, 'false_trigger': bool(landing.false_trigger),
            'burst_ms': 1000.0 * landing.longest_torque_burst,
            'burst_start_ms': (1000.0 * landing.torque_burst_start
                               if landing.torque_burst_start is not None else None)}


def pad_trial(args) -> dict:
    label, strategy, overlay_extra, pad, stiffness, height = args
    from leg_drop_trials.analysis import analyse, touchdown
    from leg_drop_trials.inprocess import run_trial
    from leg_drop_trials.landing_metrics import landing_metrics

    overlay = {node: {'ros__parameters': dict(values)} for node, values in overlay_extra.items()}
    if stiffness is not None:
        overlay.setdefault('leg_sim_bridge', {'ros__parameters': {}})['ros__parameters']['contact'] = \
            {'stiffness': stiffness}
    files = []
    if overlay:
        handle, path = tempfile.mkstemp(suffix='.yaml', prefix='pad_scan_')
        with os.fdopen(handle, 'w', encoding='utf-8') as stream:
            import yaml
            yaml.safe_dump(overlay, stream)
        files = [path]
    try:
        data = run_trial(strategy, height, files)
    finally:
        for path in files:
            os.unlink(path)
    td, _ = touchdown(data)
    landing = landing_metrics(data, td, getattr(data, 'contact_tangential', None))
    return {'label': label, 'pad': pad, 'drop_height': height, 'peak_force': analyse(data).peak_force,
            'airborne_ms': 1000.0 * (landing.airborne_time or 0.0)}


def selection_draw():
    """The command line and scenarios of a selection bench (retraction_profiles, fall_extension): a draw
    of the robustness ranges, by default seed 7, which no other figure uses. Returns (args, spec,
    scenarios)."""
    parser = argparse.ArgumentParser()
    parser.add_argument('--seed', type=int, default=7, help='the draw of the robustness ranges (default 7: '
                        'the selection draw, used by no other figure)')
    parser.add_argument('--count', type=int, help='the first N scenarios of the draw (default: all)')
    parser.add_argument('--jobs', type=int, default=2)
    args = parser.parse_args()
    from leg_common.params_file import config_path
    from leg_drop_trials.scenarios import load_scenarios

    spec = load_scenarios(config_path('scenarios/robustness.yaml'), seed=args.seed)
    return args, spec, (spec.scenarios[:args.count] if args.count else spec.scenarios)


def pad_scan_lines(rows) -> list[str]:
    """The pad scan's table: per pad and run, the peak's median (min-max) over the heights and its ratio
    to the cubic at the same height."""
    cubic = {(r['pad'], r['drop_height']): r['peak_force'] for r in rows if r['label'] == 'velocity_planning'}
    lines = ['', f'The default rig over drop heights {1000 * PAD_SCAN_HEIGHTS[0]:.1f}-{1000 * PAD_SCAN_HEIGHTS[-1]:.1f} mm '
             f'({len(PAD_SCAN_HEIGHTS)} heights: the contact falls at every phase of the 1 ms step), peak contact '
             'force median (min-max) [N], the median over the cubic\'s median, x the cubic at the same height '
             'median (min-max; the two contacts fall at different phases, so this ratio jumps about), heights '
             'above the cubic, heights with the foot airborne after the touchdown:', '',
             '| run | pad | peak median | peak min-max | median x the cubic\'s | x cubic median | x cubic min-max | '
             'above the cubic | airborne |',
             '|---|---|---|---|---|---|---|---|---|']
    for label, _, _ in PAD_SCAN_RUNS:
        for pad, _ in PAD_SCAN_PADS:
            mine = [r for r in rows if r['label'] == label and r['pad'] == pad]
            peaks = np.array([r['peak_force'] for r in mine])
            ratios = np.array([r['peak_force'] / cubic[(pad, r['drop_height'])] for r in mine])
            cubic_median = np.median([r['peak_force'] for r in rows if r['label'] == 'velocity_planning'
                                      and r['pad'] == pad])
            lines.append(f'| {label} | {pad} | {np.median(peaks):.1f} | {peaks.min():.1f}-{peaks.max():.1f} | '
                         f'{np.median(peaks) / cubic_median:.3f} | '
                         f'{np.median(ratios):.3f} | {ratios.min():.3f}-{ratios.max():.3f} | '
                         f'{int(np.sum(ratios > 1.0))} of {len(mine)} | '
                         f'{sum(r["airborne_ms"] > 0.0 for r in mine)} of {len(mine)} |')
    return lines


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--count', type=int, help='the first N scenarios of the seeded set (default: all)')
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--seed', type=int, help="draw the scenarios from this seed instead of the file's "
                        '(a held-out set of the same ranges)')
    parser.add_argument('--name', default='robust_buffer', help='results file name in bench/results/')
    args = parser.parse_args()
    from leg_common.params_file import config_path
    from leg_drop_trials.scenarios import load_scenarios

    spec = load_scenarios(config_path('scenarios/robustness.yaml'), seed=args.seed)
    scenarios = spec.scenarios[:args.count] if args.count else spec.scenarios
    noise = {'leg_sim_bridge': {'sensors.load_cell.noise_stddev': NOISE_10X}}
    started = time.monotonic()
    load_before = load_average()
    with tempfile.TemporaryDirectory() as folder:
        tasks = [(s, strategy, spec.duration, folder, 'set', {}) for s in scenarios for strategy in STRATEGIES]
        tasks += [(s, PLANNER, spec.duration, folder, 'joint_rates', RATES_ONLY) for s in scenarios]
        tasks += [(s, PLANNER, spec.duration, folder, 'noise10x', noise) for s in scenarios]
        tasks += [(s, PLANNER, spec.duration, folder, 'proportional', PROPORTIONAL) for s in scenarios]
        tasks += [(s, PLANNER, spec.duration, folder, 'static_force', STATIC_FORCE) for s in scenarios]
        tasks += [(s, PLANNER, spec.duration, folder, 'fall_extension', FALL_EXTENSION) for s in scenarios]
        pad_tasks = [(label, strategy, extra, pad, stiffness, height) for label, strategy, extra in PAD_SCAN_RUNS
                     for pad, stiffness in PAD_SCAN_PADS for height in PAD_SCAN_HEIGHTS]
        # Workers die with the benchmark (PR_SET_PDEATHSIG), also when it is killed outright.
        with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context('spawn'),
                                 initializer=die_with_parent) as pool:
            results = []
            for i, row in enumerate(pool.map(trial, tasks, chunksize=2)):
                results.append(row)
                if i % 25 == 0:
                    print(f'{i + 1}/{len(tasks)} trials, {time.monotonic() - started:.0f} s', flush=True)
            pad_rows = list(pool.map(pad_trial, pad_tasks, chunksize=4))
    wall = time.monotonic() - started
    load_after = load_average()
    cubic = {r['scenario']: r['peak_force'] for r in results if r['tag'] == 'set'
             and r['strategy'] == 'velocity_planning'}
    for r in results:
        r['x_cubic'] = r['peak_force'] / cubic[r['scenario']] if cubic.get(r['scenario']) else None

    def figures(strategy, tag='set'):
        rows = [r for r in results if r['strategy'] == strategy and r['tag'] == tag]
        ratio = np.array([r['x_cubic'] for r in rows], float)
        over_floor = np.array([r['peak_force'] / r['floor'] for r in rows if r['floor']], float)
        label = {'set': strategy, 'noise10x': f'{strategy} (10 x noise)',
                 'joint_rates': f'{strategy} (stance joint_rates)',
                 'proportional': f'{strategy} (retraction proportional)',
                 'static_force': f'{strategy} (force law static)',
                 'fall_extension': f'{strategy} (fall extension 20 mm, opt-in)'}[tag]
        return rows, {
            'strategy': label, 'scenarios': len(rows),
            'x_floor_median': float(np.median(over_floor)) if len(over_floor) else None,
            'x_cubic_median': float(np.median(ratio)), 'x_cubic_p95': float(np.percentile(ratio, 95)),
            'x_cubic_max': float(ratio.max()),
            'share_le_0.7': float(np.mean(ratio <= 0.7)), 'share_above_cubic': float(np.mean(ratio > 1.0)),
            'airborne_trials': sum(r['airborne_ms'] > 0.0 for r in rows),
            'airborne_max_ms': max(r['airborne_ms'] for r in rows),
            'hip_after_5ms_max': max(r['hip_after_5ms'] for r in rows),
            'knee_after_5ms_max': max(r['knee_after_5ms'] for r in rows),
            'torque_over_0.9': sum(max(r['hip_after_5ms'], r['knee_after_5ms']) > 0.9 for r in rows),
            'burst_max_ms': max(r['burst_ms'] for r in rows),
            'bursts_over_5ms': sum(r['burst_ms'] > 5.0 for r in rows),
            'burst_start_median_ms': float(np.median([r['burst_start_ms'] for r in rows
                                                      if r['burst_start_ms'] is not None] or [np.nan])),
            'tangential_median': float(np.median([r['tangential'] for r in rows])),
            'false_triggers': sum(r['false_trigger'] for r in rows)}

    table = ([figures(s)[1] for s in STRATEGIES] + [figures(PLANNER, 'proportional')[1]]
             + [figures(PLANNER, 'static_force')[1]] + [figures(PLANNER, 'fall_extension')[1]]
             + [figures(PLANNER, 'joint_rates')[1]]
             + [figures(PLANNER, 'noise10x')[1]])
    # The floor of each scenario (from its cubic trial): no planner can land below it, so where it is
    # above 0.7 x the cubic the target is out of any design's reach.
    cubic_rows = [r for r in results if r['tag'] == 'set' and r['strategy'] == 'velocity_planning']
    floor_share = np.array([r['floor'] / r['peak_force'] for r in cubic_rows if r['floor']], float)
    unreachable = int(np.sum(floor_share > 0.7))
    planner_rows = figures(PLANNER)[0]
    misses = sorted((r for r in planner_rows if r['x_cubic'] > 0.7 or r['airborne_ms'] > 0.0
                     or max(r['hip_after_5ms'], r['knee_after_5ms']) > 0.9),
                    key=lambda r: -r['x_cubic'])
    for r in planner_rows:
        cubic_floor = next(c['floor'] for c in cubic_rows if c['scenario'] == r['scenario'])
        r['floor_x_cubic'] = cubic_floor / cubic[r['scenario']] if cubic_floor else None
    columns = ['scenario', 'terrain', 'drop_height', 'hip_mass', 'delay', 'peak_force', 'x_cubic',
               'floor_x_cubic', 'airborne_ms', 'hip_after_5ms', 'knee_after_5ms', 'burst_ms', 'burst_start_ms']
    lines = ['', f'{PLANNER}: scenarios missing a target (ratio > 0.7, airborne, or a torque > 0.9 x peak '
             f'after 5 ms), worst first ({len(misses)} of {len(planner_rows)}):', '',
             '| ' + ' | '.join(columns) + ' |', '|' + '---|' * len(columns)]
    for r in misses[:40]:
        lines.append('| ' + ' | '.join(f'{r[c]:.3f}' if isinstance(r[c], float) else str(r[c])
                                       for c in columns) + ' |')
    subset = f'the first {len(scenarios)} of' if args.count else 'all'
    command = ('python bench/robust_buffer.py' + (f' --count {args.count}' if args.count else '') + f' --jobs {args.jobs}'
               + (f' --seed {args.seed}' if args.seed is not None else '')
               + (f' --name {args.name}' if args.name != 'robust_buffer' else ''))
    about = (f'{subset} {len(spec.scenarios)} scenarios of config/scenarios/robustness.yaml (seed {spec.seed}), '
             f'{len(results)} trials and {len(pad_rows)} of the pad scan in {wall:.0f} s wall, load average (1/5/15 min) {load_before} before, '
             f'{load_after} after, {args.jobs} workers on {os.cpu_count()} cores. x_cubic: whole-trial peak contact force / the cubic\'s '
             'in the same scenario; torques: peak outside the first 5 ms / the actuator peak; the 10 x noise '
             'rows are ratioed to the cubic at the scenario\'s own noise; burst: the longest unbroken stretch with a '
             'joint above 0.9 x its peak (landing_metrics.longest_torque_burst), its start after the touchdown; x_floor: peak / the landing\'s floor '
             '(analysis.landing_floor: the CoM\'s work-energy over the joint travel to the limits and the ground\'s '
             f'sinking F/k; no planner lands below it). Floor above 0.7 x the cubic in {unreachable} of '
             f'{len(floor_share)} scenarios (median floor {np.median(floor_share):.3f} x the cubic): there the '
             '0.7 x target is out of any design\'s reach. Discussion: docs/leg_buffer_control.md.')
    title = 'Robust buffer on the robustness scenario set (in-process, datasheet actuator)'
    if args.seed is not None:
        title += f', held-out draw (seed {args.seed})'
    path = write_results(args.name, title,
                         list(table[0]), table, notes=command,
                         extra={'trials': results, 'pad_scan': pad_rows, 'about': about,
                                'floor_above_0.7_cubic': unreachable,
                                'load_average_before': load_before, 'load_average_after': load_after,
                                'floor_scenarios': len(floor_share)})
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write('\n\n' + about + '\n' + '\n'.join(pad_scan_lines(pad_rows) + lines) + '\n')
    print(path)


if __name__ == '__main__':
    main()
