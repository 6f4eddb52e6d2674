"""Realtime drop trials with and without ``rehearse_while_falling``, alternating, side by side.

    scripts/bench bench/ab_touchdown_rehearsal.py [--rounds 6] [--repeat 3]
        [--strategies min_peak_force,stopping_guidance,velocity_planning] [--name ab_touchdown_rehearsal]

Each round runs ``drop_trial --timing realtime --repeat N`` (the stack loop and its defaults) once with
the controller's default (the touchdown rehearsed after every falling sample's command) and once with
``rehearse_while_falling: false``, in alternating order, so both sides see the same minutes of this
shared machine. Per trial: the peak contact force, the steps from the touchdown sample to the first step
the bridge ran on a buffer command (1 = the touchdown's answer made the next step, as in lockstep), the
bridge's count of steps that ran without the answer to their own sample (the whole trial), and the
touchdown sample's own time in the loop process (``leg_buffer_stack`` /diagnostics
``touchdown_sample_to_command_us``, read back from the bag with rosbags). The lockstep peaks are the
reference (one lockstep run first).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_support import write_results  # noqa: E402
from drop_trial_realtime import drop_trial, uptime  # noqa: E402

SIDES = {'rehearsed': None, 'cold': {'rehearse_while_falling': False}}


def touchdown_sample_us(bag: str) -> float | None:
    """The loop's last ``touchdown_sample_to_command_us`` in the bag's /diagnostics."""
    from rosbags.highlevel import AnyReader

    value = None
    with AnyReader([Path(bag)]) as reader:
        connections = [c for c in reader.connections if c.topic == '/diagnostics']
        for connection, _, raw in reader.messages(connections=connections):
            for status in reader.deserialize(raw, connection.msgtype).status:
                for item in status.values:
                    if item.key == 'touchdown_sample_to_command_us':
                        value = float(item.value)
    return value


def params_file(directory: str, overrides: dict | None) -> list[str]:
    if not overrides:
        return []
    import yaml
    path = os.path.join(directory, 'cold.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump({'buffer_controller': {'ros__parameters': overrides}}, stream)
    return ['--params-file', path]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--rounds', type=int, default=6)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--strategies', default='min_peak_force,stopping_guidance,velocity_planning')
    parser.add_argument('--name', default='ab_touchdown_rehearsal')
    args = parser.parse_args()
    load_before = uptime()
    output = tempfile.mkdtemp(prefix='ab_touchdown_rehearsal_')
    common = ['--strategies', args.strategies]
    reference = {t['strategy']: t['peak_force'] for t in drop_trial(common, output)['trials']}
    trials: dict[str, dict[str, list[dict]]] = {side: {} for side in SIDES}
    for round_index in range(args.rounds):
        order = list(SIDES) if round_index % 2 == 0 else list(SIDES)[::-1]
        for side in order:
            run = drop_trial([*common, *params_file(output, SIDES[side]), '--timing', 'realtime',
                              '--repeat', str(args.repeat)], output)
            loops = {entry['bag']: entry for entry in run['loop']}
            for trial in run['trials']:
                loop = loops.get(trial['source'], {})
                trials[side].setdefault(trial['strategy'], []).append({
                    'peak': trial['peak_force'], 'applied_steps': loop.get('applied_steps'),
                    'steps_missed': loop.get('answers_missed_step', 0),
                    'steps': loop.get('answers_missed_step', 0) + loop.get('answers_in_step', 0),
                    'valid': loop.get('rig_kept_pace'), 'touchdown_us': touchdown_sample_us(trial['source'])})
            print(f'round {round_index + 1}/{args.rounds} {side}: done ({uptime()})', flush=True)
    load_after = uptime()
    rows = []
    for strategy in args.strategies.split(','):
        for side in SIDES:
            runs = [t for t in trials[side].get(strategy, []) if t['valid']]
            if not runs:
                continue
            ref = reference.get(strategy)
            peaks = [t['peak'] for t in runs]
            spent = [t['touchdown_us'] for t in runs if t['touchdown_us'] is not None]
            rows.append({
                'strategy': strategy, 'side': side, 'valid trials': len(runs),
                'touchdown sample in the loop, median / max [us]':
                    f'{statistics.median(spent):.0f} / {max(spent):.0f}' if spent else None,
                "touchdown's answer on the next step": f"{sum(t['applied_steps'] == 1 for t in runs)} of {len(runs)}",
                'at the lockstep peak (0.1 %)': f"{sum(abs(p - ref) <= 1e-3 * ref for p in peaks)} of {len(runs)}",
                'peak median [N]': round(statistics.median(peaks), 1), 'lockstep peak [N]': round(ref, 1),
                'median / lockstep': round(statistics.median(peaks) / ref, 3),
                'steps without their answer (whole trials)':
                    f"{sum(t['steps_missed'] for t in runs)} of {sum(t['steps'] for t in runs)}",
                'peaks [N]': ' '.join(f'{p:.1f}' for p in sorted(peaks))})
    notes = (f'scripts/bench bench/ab_touchdown_rehearsal.py --rounds {args.rounds} --repeat {args.repeat} '
             f'--strategies {args.strategies}; load before `{load_before}`, after `{load_after}`. '
             "rehearsed: the controller's default; cold: rehearse_while_falling false. Rounds alternate "
             'the order of the two sides.')
    path = write_results(args.name, 'Realtime trials: the touchdown rehearsed while falling, or cold',
                         list(rows[0].keys()) if rows else ['strategy'], rows, notes,
                         extra={'trials': trials, 'lockstep': reference})
    print(open(path, encoding='utf-8').read())


if __name__ == '__main__':
    main()
