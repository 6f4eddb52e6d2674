"""trial_report BAG...: the drop_trial table, report.md, summary.json and figures for existing bags.

Works for robot bags too: ground-truth topics are optional (force from /foot_force, travel from the joint
angles, touchdown speed from the drop height in the bag's metadata or --drop-height).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import os
import sys

from .analysis import analyse, compare_to_none
from .bag_reader import BagError, read_trial_bag
from .report import format_table, write_report
from .trial_checks import rig_groups


def missing(bag: str) -> str:
    """'' if ``bag`` looks like a bag folder (the reader verifies it), else exactly what is missing."""
    if not os.path.exists(bag):
        return f'{bag}: no such file or folder'
    if not os.path.isdir(bag):
        return f'{bag}: a file, not a bag folder (a bag is a folder with metadata.yaml and an .mcap)'
    names = os.listdir(bag)
    if not names:
        return f'{bag}: an empty folder: no metadata.yaml and no .mcap file'
    if 'metadata.yaml' not in names and not any(n.endswith('.mcap') for n in names):
        inside = sorted(n for n in names if os.path.isfile(os.path.join(bag, n, 'metadata.yaml')))
        inside += sorted(f'{n}/{m}' for n in names if os.path.isdir(os.path.join(bag, n))
                         for m in os.listdir(os.path.join(bag, n))
                         if os.path.isfile(os.path.join(bag, n, m, 'metadata.yaml')))
        if inside:
            return (f'{bag}: no metadata.yaml and no .mcap file here, but it holds bags: '
                    + ', '.join(os.path.join(bag, n) for n in inside[:10]) + (' ...' if len(inside) > 10 else ''))
        return f'{bag}: no metadata.yaml and no .mcap file (holds: {", ".join(sorted(names)[:10])})'
    return ''


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog='trial_report', description=__doc__.splitlines()[0])
    parser.add_argument('bags', nargs='+', help='trial bag folders (with metadata.yaml)')
    parser.add_argument('--output', help='report folder (default: trials/report_<UTC>)')
    parser.add_argument('--params-file', action='append', default=[],
                        help='params file with the leg (masses, lengths) when the bags do not carry it')
    parser.add_argument('--drop-height', type=float, help='[m] for bags without one in their metadata')
    args = parser.parse_args(argv)
    trials = []
    for bag in args.bags:
        problem = missing(bag)
        if problem:
            print(f'trial_report: {problem}', file=sys.stderr)
            sys.exit(1)
        try:
            data = read_trial_bag(bag, args.params_file)
        except BagError as error:
            print(f'trial_report: {error}', file=sys.stderr)
            sys.exit(1)
        if data.drop_height is None and args.drop_height is not None:
            data.drop_height = args.drop_height
        trials.append(data)
    metrics = [analyse(d) for d in trials]
    rigs, warnings = rig_groups(trials)
    compare_to_none(metrics, rigs)
    for line in warnings + [f'{d.source}: ' + '; '.join(d.warnings) for d in trials if d.flags]:
        print(f'WARNING: {line}', file=sys.stderr, flush=True)
    print(format_table(metrics), flush=True)
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    folder = args.output or os.path.join('trials', f'report_{stamp}')
    paths = write_report(folder, trials, metrics, title='Trial report',
                         intro='Bags: ' + ', '.join(f'`{b}`' for b in args.bags), warnings=warnings)
    from .loop_timing import append_loop_section, format_loop_table, loop_figures, repeat_summary
    figures = [loop_figures(bag) for bag in args.bags]
    rows = [(os.path.basename(os.path.normpath(bag)), f) for bag, f in zip(args.bags, figures)]
    print(format_loop_table(rows), flush=True)
    repeats = repeat_summary([(m.strategy, m.peak_force, f) for m, f in zip(metrics, figures)])
    append_loop_section(paths['report'], rows, repeats)
    print(f'report: {paths["report"]}\ntrials: {paths["trials_csv"]}\nsummary: {paths["summary"]}', flush=True)
