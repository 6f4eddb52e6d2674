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
from .bag_reader import read_trial_bag
from .report import format_table, write_report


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
        if not os.path.isfile(os.path.join(bag, 'metadata.yaml')):
            print(f'{bag}: not a complete bag (no metadata.yaml); try trial_bag_recover {bag}',
                  file=sys.stderr)
            sys.exit(1)
        data = read_trial_bag(bag, args.params_file)
        if data.drop_height is None and args.drop_height is not None:
            data.drop_height = args.drop_height
        trials.append(data)
    metrics = [analyse(d) for d in trials]
    compare_to_none(metrics)
    print(format_table(metrics), flush=True)
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    folder = args.output or os.path.join('trials', f'report_{stamp}')
    paths = write_report(folder, trials, metrics, title='Trial report',
                         intro='Bags: ' + ', '.join(f'`{b}`' for b in args.bags))
    from .loop_timing import append_loop_section, format_loop_table, loop_figures, repeat_summary
    figures = [loop_figures(bag) for bag in args.bags]
    rows = [(os.path.basename(os.path.normpath(bag)), f) for bag, f in zip(args.bags, figures)]
    print(format_loop_table(rows), flush=True)
    repeats = repeat_summary([(m.strategy, m.peak_force, f) for m, f in zip(metrics, figures)])
    append_loop_section(paths['report'], rows, repeats)
    print(f'report: {paths["report"]}\ntrials: {paths["trials_csv"]}\nsummary: {paths["summary"]}', flush=True)
