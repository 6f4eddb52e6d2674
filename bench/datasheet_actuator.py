"""The default rig with the datasheet actuator beside PyBullet's ideal velocity motor, and the paper.

Runs the five strategies at 100 mm in-process with ``actuator.model: ideal`` and ``datasheet``
(config/actuator.yaml: RobStride RS04), and with ``--nodes`` the default drop_trial through the node
processes as well (its peaks against the in-process ones: target within 2 %). Reports, as they are, the
whole-trial ratios, the bounce (airborne time), the knee torque inside and after the first 5 ms and
whether it saturated, beside the paper's 0.671 x (force) and 0.583 x (knee torque).

    python bench/datasheet_actuator.py [--nodes]

Writes bench/results/datasheet_actuator.md and .json.
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_support import write_results  # noqa: E402

STRATEGIES = ('none', 'velocity_planning', 'sigmoid', 'vmc', 'min_peak_force')
PAPER_FORCE, PAPER_TORQUE = 0.671, 0.583


def overlay(model: str) -> str:
    path = os.path.join(tempfile.mkdtemp(prefix='actuator_'), f'{model}.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(f'leg_sim_bridge:\n  ros__parameters:\n    actuator:\n      model: {model}\n')
    return path


def in_process(model: str):
    from leg_drop_trials.analysis import analyse, compare_to_none
    from leg_drop_trials.inprocess import run_trial
    files = [overlay(model)]
    metrics = [analyse(run_trial(s, 0.1, files)) for s in STRATEGIES]
    compare_to_none(metrics)
    return metrics


def nodes_run() -> list[dict]:
    out = tempfile.mkdtemp(prefix='datasheet_nodes_')
    subprocess.run(['drop_trial', '--output', out], check=True, stdout=subprocess.DEVNULL)
    summary = glob.glob(os.path.join(out, '*', 'summary.json'))[0]
    with open(summary, encoding='utf-8') as stream:
        return json.load(stream)['trials']


def row(model, m, ref_after):
    knee_after = m.peak_knee_torque_after_5ms
    return {'actuator': model, 'strategy': m.strategy, 'peak F [N]': round(m.peak_force, 1),
            'F / none': round(m.peak_force_vs_none, 3), 'F / lower bound': round(m.ratio_to_com_bound, 3),
            'airborne [ms]': round((m.airborne_time or 0.0) * 1000.0),
            'liftoffs': m.liftoff_count, '|Fx| [N]': round(m.peak_tangential_force or 0.0),
            'knee tau [N m]': round(m.peak_knee_torque, 1),
            'knee tau 0-5 ms': round(m.peak_knee_torque_first_5ms, 1),
            'knee tau > 5 ms': round(knee_after, 1),
            'tau / none': round(m.peak_knee_torque_vs_none, 3),
            'tau > 5 ms / none': round(knee_after / ref_after, 3) if ref_after else None,
            'hip travel [mm]': round(m.hip_travel * 1000.0, 1)}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--nodes', action='store_true', help='also the default drop_trial through the nodes')
    args = parser.parse_args()
    rows = []
    for model in ('ideal', 'datasheet'):
        metrics = in_process(model)
        ref = next(m for m in metrics if m.strategy == 'none').peak_knee_torque_after_5ms
        rows += [row(model, m, ref) for m in metrics]
    extra = {'paper': {'force_ratio': PAPER_FORCE, 'torque_ratio': PAPER_TORQUE}}
    if args.nodes:
        trials = nodes_run()
        inproc = {r['strategy']: r['peak F [N]'] for r in rows if r['actuator'] == 'datasheet'}
        from leg_sim_bridge.sim_config import load_rig_config
        default_model = load_rig_config()[1].actuator_model
        extra['nodes'] = {'default_actuator_model': default_model, 'trials': [
            {'strategy': t['strategy'], 'peak_force': t['peak_force'],
             'in_process': inproc.get(t['strategy']) if default_model == 'datasheet' else None,
             'difference': (t['peak_force'] / inproc[t['strategy']] - 1.0)
             if default_model == 'datasheet' and t['strategy'] in inproc else None} for t in trials]}
    cubic = next(r for r in rows if r['actuator'] == 'datasheet' and r['strategy'] == 'velocity_planning')
    notes = 'python bench/datasheet_actuator.py' + (' --nodes' if args.nodes else '')
    path = write_results('datasheet_actuator', 'Default rig, 100 mm: datasheet actuator (RobStride RS04) '
                         'and the ideal motor, in-process', list(rows[0]), rows, notes, extra)
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write(f"\nThe paper: cubic / none = {PAPER_FORCE} (force, experiment), {PAPER_TORQUE} "
                     f"(knee torque, ADAMS). Here with the datasheet actuator: {cubic['F / none']} and "
                     f"{cubic['tau / none']} whole trial ({cubic['tau > 5 ms / none']} after the first 5 ms).\n")
        if args.nodes:
            stream.write('\nNode set (default drop_trial) against in-process: ' + ', '.join(
                f"{t['strategy']} {t['peak_force']:.1f} N"
                + (f" ({t['difference'] * 100:+.2f} %)" if t['difference'] is not None else '')
                for t in extra['nodes']['trials']) + '\n')
    print(open(path, encoding='utf-8').read())
    return 0


if __name__ == '__main__':
    sys.exit(main())
