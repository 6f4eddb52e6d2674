"""The stopping guidance's opt-in fall extension (``stopping_guidance.fall_extension``), in-process on the
default rig: the foot extends away from the hip as the fall begins, so on ground farther than it reaches
the leg lands earlier — the hip slower, more stroke left — and the stop is softer; the retraction still
follows, and the foot stays on the ground. (Ground nearer than the extension reaches is met faster, the
price of the bet: bench/results/fall_extension.md, docs/leg_buffer_control.md "Fall extension".)"""
from __future__ import annotations

import statistics

import yaml

from leg_drop_trials.analysis import touchdown, touchdown_speed
from leg_drop_trials.inprocess import run_trial
from leg_drop_trials.landing_metrics import landing_metrics

HEIGHTS = (0.095, 0.098, 0.1, 0.102, 0.105)      # phases of the contact within the 1 ms step


def landings(files):
    peaks, speeds, airborne = [], [], []
    for height in HEIGHTS:
        data = run_trial('stopping_guidance', height, files, 0.4)
        td, _ = touchdown(data)
        peaks.append(float(data.contact_force.v.max()))
        speeds.append(touchdown_speed(data, td)[0])
        airborne.append(landing_metrics(data, td, data.contact_tangential).airborne_time or 0.0)
    return peaks, speeds, airborne


def test_with_the_fall_extension_the_leg_lands_earlier_slower_and_softer(tmp_path):
    path = tmp_path / 'extension.yaml'
    path.write_text(yaml.safe_dump({'buffer_controller': {'ros__parameters': {'stopping_guidance': {
        'fall_extension': 0.02, 'fall_extension_share': 1.0}}}}))
    plain_peaks, plain_speeds, _ = landings([])
    peaks, speeds, airborne = landings([path])
    # The hip falls ~20 mm less before the contact: at 100 mm 1.38 against 1.52 m/s. Measured
    # (2026-12-25) over these heights: 1.33-1.43 against 1.48-1.57 m/s, the peaks' median 0.85 x the
    # plain guidance's (377.0 against 441.2 N).
    assert max(speeds) < min(plain_speeds), (speeds, plain_speeds)
    assert statistics.median(peaks) < 0.92 * statistics.median(plain_peaks), (peaks, plain_peaks)
    assert max(airborne) == 0.0, airborne
