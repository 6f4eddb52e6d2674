"""Realtime drop trials: every strategy N times with the physics on the wall clock, against lockstep.

    scripts/bench bench/drop_trial_realtime.py [--repeat 20] [--strategies ...] [--loop stack|nodes]
        [--heights MM] [--params-file FILE ...] [--name RESULTS_NAME]

Off the default rig: ``--heights 180 --params-file bench/rigs/forest_heavy_late_noisy.yaml --name
drop_trial_realtime_off_rig`` (the same file for the lockstep reference and the realtime trials).

Runs ``drop_trial --timing lockstep`` once (the reference peaks) and ``drop_trial --timing realtime
--repeat N`` with the same loop, then checks the targets per strategy: the buffer engaged (first non-zero
command sent, from the bag) and acting (the bridge's count: the first step run on it) within 2 ms of the
touchdown in >= 19 of 20 trials, the median peak within 5 % of lockstep's,
0 FAULTs; trials in which the rig itself could not keep pace (leg_drop_trials.loop_timing's bound) are
counted apart. The machine load (``uptime``) is recorded before and after: other jobs share the cores.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_support import write_results  # noqa: E402

STRATEGIES = 'none,velocity_planning,vmc,sigmoid,min_peak_force'



NOT_COUNTED = 'not counted (a commanded fall, or a buffer holding zero)'

def uptime() -> str:
    return subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()


def _rounded(value, digits: int):
    """A figure for the table (sim-time differences carry float noise: 1.0000000000000009 ms)."""
    return None if value is None else round(value, digits)


def drop_trial(args: list[str], output: str) -> dict:
    started = time.monotonic()
    result = subprocess.run(['drop_trial', *args, '--output', output], capture_output=True, text=True)
    if result.returncode != 0:
        print(result.stdout[-3000:], result.stderr[-3000:], file=sys.stderr)
    run = sorted(p for p in os.listdir(output) if p.endswith('_drop_trial'))[-1]
    with open(os.path.join(output, run, 'summary.json'), encoding='utf-8') as stream:
        summary = json.load(stream)
    summary['wall_s'] = time.monotonic() - started
    summary['returncode'] = result.returncode
    summary['run_dir'] = os.path.join(output, run)
    return summary


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--repeat', type=int, default=20)
    parser.add_argument('--strategies', default=STRATEGIES)
    parser.add_argument('--loop', default='stack', choices=('stack', 'nodes'))
    parser.add_argument('--realtime-priority', type=int, default=50)
    parser.add_argument('--heights', default=None, help='drop heights in mm (drop_trial --heights)')
    parser.add_argument('--params-file', action='append', default=[], help='drop_trial --params-file')
    parser.add_argument('--name', default='drop_trial_realtime', help='results file name in bench/results/')
    args = parser.parse_args()
    load_before = uptime()
    output = tempfile.mkdtemp(prefix='drop_trial_realtime_')
    common = ['--strategies', args.strategies, '--loop', args.loop]
    if args.heights:
        common += ['--heights', args.heights]
    for path in args.params_file:
        common += ['--params-file', path]
    lockstep = drop_trial(common, output)
    realtime = drop_trial([*common, '--timing', 'realtime', '--repeat', str(args.repeat),
                           '--realtime-priority', str(args.realtime_priority)], output)
    load_after = uptime()
    reference = {t['strategy']: t['peak_force'] for t in lockstep['trials']}
    # drop_trial lists each trial whose buffer started before the real contact as '<strategy> <height> ...'
    false_touchdowns = realtime['run'].get('false_touchdowns', [])
    rows = []
    for s in realtime['repeats']:
        early = sum(1 for line in false_touchdowns if line.startswith(s['strategy'] + ' '))
        ref = reference.get(s['strategy'])
        ratio = s['peak_median_n'] / ref if (ref and s['peak_median_n'] is not None) else None
        valid = s['valid']
        rows.append({
            'strategy': s['strategy'], 'valid / trials': f"{valid} / {s['trials']}",
            'engaged <= 2 ms': f"{s['engaged_within_target']} of {valid}",
            'engage median / max [ms]': f"{_rounded(s['engage_median_ms'], 2)} / {_rounded(s['engage_max_ms'], 2)}",
            # The bridge counts the first non-zero command after the touchdown sample: it has none to
            # count where the buffer holds zero (none) and is not reported where the fall is commanded
            # (stopping_guidance retracts in the fall); the engage figure alone says when it came then.
            'acting <= 2 ms (bridge)': (f"{s['acting_within_target']} of {s['acting_counted']}"
                                        if s['acting_counted'] else NOT_COUNTED),
            'acting median [ms]': s['acting_median_ms'],
            'steps without their answer': f"{s['steps_without_answer']} of {s['steps_counted']}",
            'peak median [N]': s['peak_median_n'], 'lockstep peak [N]': ref,
            'median / lockstep': ratio,
            'peak spread [N]': f"{_rounded(s['peak_min_n'], 1)} .. {_rounded(s['peak_max_n'], 1)}",
            'FAULTs': s['faults'], 'rejected samples': s['rejected_force'],
            'false touchdowns (all trials)': early,
            'targets met': bool(valid and early == 0 and s['engaged_within_target'] >= 0.95 * valid
                                and (not s['acting_counted'] or s['acting_within_target'] >= 0.95 * valid)
                                and ratio is not None
                                and abs(ratio - 1.0) <= 0.05 and s['faults'] == 0)})
    jitter = [(e['trial'], e['step_jitter_p99_ms'], e['step_rate_hz'], e['rig_kept_pace'])
              for e in realtime['loop']]
    notes = (f"scripts/bench bench/drop_trial_realtime.py --repeat {args.repeat} --loop {args.loop} "
             f"--strategies {args.strategies}"
             + (f' --heights {args.heights}' if args.heights else '')
             + ''.join(f' --params-file {p}' for p in args.params_file)
             + (f' --name {args.name}' if args.name != 'drop_trial_realtime' else ''))
    rig = (f", {args.heights} mm" if args.heights else '') + (
        f", rig {', '.join(args.params_file)}" if args.params_file else '')
    path = write_results(
        args.name, f'Realtime drop trials ({args.loop} loop, {args.repeat} repetitions{rig})',
        list(rows[0].keys()) if rows else ['strategy'], rows, notes,
        extra={'load_before': load_before, 'load_after': load_after, 'lockstep_wall_s': lockstep['wall_s'],
               'realtime_wall_s': realtime['wall_s'], 'loop': realtime['loop'], 'bridge_jitter': jitter,
               'run_dirs': [lockstep['run_dir'], realtime['run_dir']]})
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write(f'\nMachine load before: `{load_before}`; after: `{load_after}`.\n'
                     f'Realtime run wall time {realtime["wall_s"]:.0f} s; trials in which the rig could not '
                     f'keep pace: {sum(1 for *_, ok in jitter if not ok)} of {len(jitter)}.\n')
    print(open(path, encoding='utf-8').read())


if __name__ == '__main__':
    main()
