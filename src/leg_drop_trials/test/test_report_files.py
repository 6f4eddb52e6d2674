"""trials.csv beside report.md (every figure, one row per trial) and the calibration-range warning."""
from __future__ import annotations

import csv
import dataclasses
import json
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))   # --import-mode=importlib: reuse the helpers next door
from test_analysis import synthetic  # noqa: E402

from leg_drop_trials.analysis import TrialMetrics, analyse, compare_to_none  # noqa: E402
from leg_drop_trials.report import write_report  # noqa: E402


@pytest.fixture
def report(tmp_path):
    trials = [synthetic('none', peak=1756.6), synthetic('velocity_planning', peak=598.3, travel=0.23)]
    trials[0].metadata = {'parameters': {'force_sensor': {'calibration.range_max': 34.321}}}
    trials[1].metadata = {'parameters': {'force_sensor': {'calibration.range_max': 5000.0}}}
    metrics = [analyse(d) for d in trials]
    compare_to_none(metrics)
    return write_report(tmp_path, trials, metrics), trials, metrics


def test_trials_csv_has_every_figure_of_every_trial(report):
    paths, trials, metrics = report
    assert os.path.dirname(paths['trials_csv']) == os.path.dirname(paths['report'])
    with open(paths['trials_csv'], newline='', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == len(trials)
    fields = [f.name for f in dataclasses.fields(TrialMetrics)]
    assert list(rows[0])[:len(fields)] == fields
    summary = json.load(open(paths['summary'], encoding='utf-8'))
    for row, expected in zip(rows, summary['trials']):
        for name in fields:
            value = expected[name]
            if name == 'notes':
                assert row[name] == '; '.join(value)
            elif name == 'flags':
                assert row[name] == ';'.join(value)
            elif value is None:
                assert row[name] == ''
            elif isinstance(value, float):
                assert float(row[name]) == pytest.approx(value, rel=1e-12), name
            else:
                assert row[name] == str(value), name
    assert float(rows[0]['peak_force']) == pytest.approx(1756.6, rel=1e-3)
    assert float(rows[1]['peak_force_vs_none']) == pytest.approx(598.3 / 1756.6, rel=1e-3)
    assert float(rows[0]['load_cell_peak_force']) == pytest.approx(1756.6, rel=1e-3)
    assert rows[0]['calibration_range_max'] == '34.321'
    assert '[trials.csv](trials.csv)' in open(paths['report'], encoding='utf-8').read()


def test_report_warns_of_the_load_cell_beyond_its_calibration(report):
    paths, _, _ = report
    text = open(paths['report'], encoding='utf-8').read()
    assert '## Load cell beyond its calibrated range' in text
    assert '* **none**: the load cell read up to 1757 N, calibrated only to 34.3 N (51 x)' in text
    assert '**velocity_planning**: the load cell' not in text     # within its (made-up) 5 kN range
