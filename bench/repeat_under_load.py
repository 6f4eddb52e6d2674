"""Repeated runs under a CPU load: is the main job's lockstep figure the same every time, and how often
does a test fail that once failed intermittently?

    scripts/bench bench/repeat_under_load.py main-job --count 20
    scripts/bench bench/repeat_under_load.py tests --count 50 NODEID [NODEID ...]

The load: one busy-looping process pinned to each core, at the same priority as the run, for the whole
benchmark (``--no-load`` to compare). ``main-job`` runs the default five-strategy ``drop_trial`` (what
``scripts/setup`` runs) ``--count`` times and reports per strategy the distinct peak forces, their spread,
how many trials drop_trial set aside as invalid and re-ran, and every run's exit code
(bench/results/repeat_main_job.md/.json). ``tests`` runs each pytest node id ``--count`` times in a fresh
pytest process and reports passes and failures, with the tail of each failure's output
(bench/results/repeat_tests.md/.json; the full outputs under log/bench/repeat/).
"""
from __future__ import annotations

import argparse
import contextlib
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from bench_support import RESULTS_DIR, _revision, busy_load, load_average, write_report  # noqa: E402

LOG_DIR = os.path.join(ROOT, 'log', 'bench', 'repeat')


def main_job_summary(runs: list[dict], count: int, load: bool, before: str) -> dict:
    strategies = sorted({s for r in runs for s in r['peaks']})
    per_strategy = {}
    for strategy in strategies:
        values = [r['peaks'][strategy] for r in runs if strategy in r['peaks']]
        per_strategy[strategy] = {'runs': len(values), 'distinct': len({round(v, 6) for v in values}),
                                  'min': min(values), 'max': max(values),
                                  'spread_relative': (max(values) - min(values)) / min(values)}
    return {'count': count, 'done': len(runs), 'load': 'one busy loop per core' if load else 'none',
            'load_before': before, 'load_after': load_average(), 'runs': runs, 'per_strategy': per_strategy}


def run_main_job(count: int, load: bool, resume: bool) -> dict:
    runs = []
    before = load_average()
    if resume and os.path.exists(os.path.join(RESULTS_DIR, 'repeat_main_job.json')):
        with open(os.path.join(RESULTS_DIR, 'repeat_main_job.json'), encoding='utf-8') as stream:
            previous = json.load(stream)
        runs, before = previous['runs'], previous['load_before']
    with busy_load() if load else contextlib.nullcontext():
        for n in range(len(runs), count):
            output = tempfile.mkdtemp(prefix=f'repeat_main_job_{n}_')
            started = time.monotonic()
            result = subprocess.run(['drop_trial', '--output', output, '--domain-base', '60'],
                                    capture_output=True, text=True)
            wall = time.monotonic() - started
            folders = glob.glob(os.path.join(output, '*_drop_trial'))
            peaks, invalid = {}, 0
            if folders:
                with open(os.path.join(folders[0], 'summary.json'), encoding='utf-8') as stream:
                    summary = json.load(stream)
                peaks = {t['strategy']: t['peak_force'] for t in summary['trials']}
                invalid = len(glob.glob(os.path.join(folders[0], 'invalid', '*')))
            runs.append({'run': n, 'returncode': result.returncode, 'wall_s': round(wall, 1), 'peaks': peaks,
                         'set_aside_invalid': invalid, 'load': load_average(),
                         'stderr_tail': result.stderr[-1500:] if result.returncode else ''})
            print(f'run {n}: rc {result.returncode}, {wall:.0f} s, invalid re-run {invalid}, '
                  + ', '.join(f'{s} {p:.1f}' for s, p in peaks.items()), flush=True)
            reference = runs[0]['peaks'] if runs[:-1] else {}
            odd = result.returncode != 0 or invalid or any(abs(peaks.get(k, 0.0) - v) > 1e-6 * v for k, v in reference.items())
            if odd:              # kept for the diagnosis: bags, node logs, report
                kept = os.path.join(LOG_DIR, f'main_job_{n}')
                shutil.move(output, kept)
                runs[-1]['kept'] = os.path.relpath(kept, ROOT)
            else:
                shutil.rmtree(output, ignore_errors=True)
            data = main_job_summary(runs, count, load, before)
            write_report('repeat_main_job', main_job_markdown(data), data)     # a stopped run keeps its rows
    return data


def main_job_markdown(data: dict) -> str:
    lines = ['# The default drop_trial, repeated under a CPU load', '',
             f"{data['done']} of {data['count']} runs of `drop_trial` (5 strategies, 100 mm, node set, lockstep), load: "
             f"{data['load']}; load average before {data['load_before']}, after {data['load_after']}.", '',
             'Command: `scripts/bench bench/repeat_under_load.py main-job --count '
             f"{data['count']}`", '',
             '| strategy | runs | distinct peaks | min [N] | max [N] | spread |', '|---|---|---|---|---|---|']
    for strategy, s in data['per_strategy'].items():
        lines.append(f"| {strategy} | {s['runs']} | {s['distinct']} | {s['min']:.3f} | {s['max']:.3f} | "
                     f"{s['spread_relative']:.2e} |")
    failed = [r for r in data['runs'] if r['returncode'] != 0]
    rerun = sum(r['set_aside_invalid'] for r in data['runs'])
    lines += ['', f"Exit codes: {len(data['runs']) - len(failed)} × 0, {len(failed)} non-zero. Trials drop_trial "
              f'set aside as invalid and ran again: {rerun} in {len(data["runs"]) * 5}.', '',
              '| run | rc | wall [s] | invalid re-runs | load average after |', '|---|---|---|---|---|']
    lines += [f"| {r['run']} | {r['returncode']} | {r['wall_s']} | {r['set_aside_invalid']} | {r['load']} |"
              + (f" kept: {r['kept']}" if r.get('kept') else '') for r in data['runs']]
    for r in failed:
        lines += ['', f"Run {r['run']} stderr (tail):", '', '```', r['stderr_tail'], '```']
    return '\n'.join(lines)


def run_tests(node_ids: list[str], count: int, load: bool, resume: bool) -> dict:
    os.makedirs(LOG_DIR, exist_ok=True)
    results = {}
    before = load_average()
    if resume and os.path.exists(os.path.join(RESULTS_DIR, 'repeat_tests.json')):
        with open(os.path.join(RESULTS_DIR, 'repeat_tests.json'), encoding='utf-8') as stream:
            previous = json.load(stream)
        results = {node_id: previous['tests'].get(node_id, []) for node_id in node_ids}
        before = previous['load_before']
    first_round = min(len(outcomes) for outcomes in results.values()) if results else 0
    with busy_load() if load else contextlib.nullcontext():
        for n in range(first_round, count):     # rounds: a stopped run has covered every test alike
            for node_id in node_ids:
                if len(results.get(node_id, [])) > n:
                    continue                    # resumed: this round already ran for this test
                outcomes = results.setdefault(node_id, [])
                name = node_id.replace('/', '_').replace(':', '_').replace('[', '_').replace(']', '')
                # The test's tmp_path kept for a failure (its bags, logs and summaries), removed on a pass.
                basetemp = os.path.join(LOG_DIR, f'{name}.{n}.tmp')
                started = time.monotonic()
                result = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                                         '--basetemp', basetemp, node_id], capture_output=True, text=True, cwd=ROOT)
                wall = time.monotonic() - started
                passed = result.returncode == 0
                entry = {'run': n, 'passed': passed, 'wall_s': round(wall, 1), 'load': load_average(),
                         'revision': _revision()}
                # A pass may hold a trial drop_trial had to start again (its node set never connected):
                # counted, so that a retry never hides how often discovery failed.
                again = run_again_entries(basetemp)
                if again:
                    entry['run_again'] = again
                    entry['kept'] = os.path.relpath(basetemp, ROOT)    # the first attempt's logs and bag
                if passed and not again:
                    shutil.rmtree(basetemp, ignore_errors=True)
                if not passed:
                    path = os.path.join(LOG_DIR, f'{name}.{n}.log')
                    with open(path, 'w', encoding='utf-8') as stream:
                        stream.write(result.stdout + result.stderr)
                    entry['log'] = os.path.relpath(path, ROOT)
                    entry['tail'] = (result.stdout + result.stderr)[-2000:]
                outcomes.append(entry)
                print(f'{node_id} run {n}: {"pass" if passed else "FAIL"} ({wall:.0f} s)', flush=True)
                data = {'count': count, 'load': 'one busy loop per core' if load else 'none (what else runs)',
                        'load_before': before, 'load_after': load_average(), 'tests': results}
                write_report('repeat_tests', tests_markdown(data), data)       # a stopped run keeps its rows
    return data


def run_again_entries(folder: str) -> list[str]:
    """Every trial some drop_trial run under ``folder`` ran a second time (summary.json run.run_again)."""
    entries = []
    # Each file once: pytest's '<name>current' symlinks lead to the same folders again.
    for path in sorted({os.path.realpath(p) for p in glob.glob(os.path.join(folder, '**', 'summary.json'),
                                                                recursive=True)}):
        try:
            with open(path, encoding='utf-8') as stream:
                entries += json.load(stream).get('run', {}).get('run_again', [])
        except (OSError, ValueError, AttributeError):
            continue
    return entries


def tests_markdown(data: dict) -> str:
    lines = ['# Once-intermittent tests, repeated under a CPU load', '',
             f"Each test up to {data['count']} times (in rounds) in a fresh pytest process, load: {data['load']}; load average "
             f"before {data['load_before']}, after {data['load_after']}.", '',
             'Command: `scripts/bench bench/repeat_under_load.py tests --count '
             f"{data['count']} NODEID ...`", '',
             '"started again": runs in which drop_trial ran a trial a second time (lockstep lost, or a node set '
             'that never connected); such a run can still pass.', '',
             '| test | runs | passed | failed | started again | median wall [s] | revisions |',
             '|---|---|---|---|---|---|---|']
    for node_id, outcomes in data['tests'].items():
        walls = sorted(o['wall_s'] for o in outcomes)
        passed = sum(o['passed'] for o in outcomes)
        revisions = ', '.join(sorted({o.get('revision', '?') for o in outcomes}))
        again = sum(bool(o.get('run_again')) for o in outcomes)
        lines.append(f'| `{node_id}` | {len(outcomes)} | {passed} | {len(outcomes) - passed} | {again} | '
                     f'{walls[len(walls) // 2]} | {revisions} |')
    for node_id, outcomes in data['tests'].items():
        for o in outcomes:
            if not o['passed']:
                lines += ['', f"`{node_id}` run {o['run']} ({o['log']}), tail:", '', '```', o['tail'], '```']
            for entry in o.get('run_again', []):
                lines += ['', f"`{node_id}` run {o['run']} (passed: {o['passed']}) started a trial again: {entry}"]
    return '\n'.join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('what', choices=['main-job', 'tests'])
    parser.add_argument('node_ids', nargs='*', help='pytest node ids (tests)')
    parser.add_argument('--count', type=int, default=20)
    parser.add_argument('--no-load', action='store_true', help='no busy loops beside the runs')
    parser.add_argument('--resume', action='store_true', help='continue the runs of the results file')
    args = parser.parse_intermixed_args()       # node ids before or after the options
    if args.what == 'main-job':
        run_main_job(args.count, not args.no_load, args.resume)
        print(os.path.join(RESULTS_DIR, 'repeat_main_job.md'))
    else:
        if not args.node_ids:
            parser.error('tests: give at least one pytest node id')
        run_tests(args.node_ids, args.count, not args.no_load, args.resume)
        print(os.path.join(RESULTS_DIR, 'repeat_tests.md'))


if __name__ == '__main__':
    main()
