"""Benchmark of the robust-buffer options on the rig with the pad the planner is not told.

In-process (leg_drop_trials.inprocess), 100 mm: the sim's pad 3 x softer / as told / 3 x stiffer than the
planner's min_peak_force.contact_stiffness; load-cell noise 1 x and 100 x; the IMU touchdown confirmation;
the pad-stiffness re-plan; an impossible plan (start_time_constant 0.2 s) with the cubic fallback. Per
trial: whole-trial peak contact force, its ratio to the cubic of the same rig, airborne time after the
touchdown (ground-truth vertical contact force <= 0), whether the buffer started before the contact.

    python bench/robust_buffer.py

Writes bench/results/robust_buffer.md and .json. The shipped robustness scenario set (sim-realism
branch) is not on this branch yet; this is the mismatched-pad subset it will extend.
"""
from __future__ import annotations

import os
import sys
import tempfile

import numpy as np
import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_support import write_results  # noqa: E402

from leg_drop_trials.analysis import analyse  # noqa: E402
from leg_drop_trials.inprocess import run_trial  # noqa: E402

PADS = {'3x softer': 33333.0, 'as told': 100000.0, '3x stiffer': 300000.0}
NOISE = {'1x': 0.003, '100x': 0.3}
VARIANTS = {
    'cubic': ('velocity_planning', {}),
    'min_peak_force': ('min_peak_force', {}),
    'min_peak_force + k estimate': ('min_peak_force', {'min_peak_force': {'estimate_stiffness_samples': 2}}),
    'cubic + IMU confirmation': ('velocity_planning', {'contact': {
        'confirmation': 'imu', 'debounce_samples': 2, 'persistence_time': 0.001}}),
    'min_peak_force + IMU confirmation': ('min_peak_force', {'contact': {
        'confirmation': 'imu', 'debounce_samples': 2, 'persistence_time': 0.001}}),
    'impossible plan -> cubic fallback': ('min_peak_force', {'min_peak_force': {'start_time_constant': 0.2}}),
}


def overlay(folder: str, name: str, stiffness: float, noise: float, controller: dict) -> str:
    path = os.path.join(folder, name + '.yaml')
    doc = {'leg_sim_bridge': {'ros__parameters': {'contact': {'stiffness': stiffness},
                                                  'sensors': {'load_cell': {'noise_stddev': noise}}}},
           'buffer_controller': {'ros__parameters': controller}}
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(doc, stream)
    return path


def main() -> None:
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for noise_name, noise in NOISE.items():
            for pad_name, stiffness in PADS.items():
                cubic_peak = None
                for variant, (strategy, controller) in VARIANTS.items():
                    if noise_name == '100x' and 'estimate' in variant:
                        continue
                    path = overlay(folder, f'{len(rows)}', stiffness, noise, controller)
                    data = run_trial(strategy, 0.1, [path], duration=0.6)
                    m = analyse(data)
                    after = data.contact_force.t >= m.touchdown_time
                    airborne = float(np.sum(data.contact_force.v[after] <= 0.0)) * 0.001
                    if variant == 'cubic':
                        cubic_peak = m.peak_force
                    rows.append({'noise': noise_name, 'pad': pad_name, 'variant': variant,
                                 'peak_N': float(m.peak_force),
                                 'x_cubic': float(m.peak_force / cubic_peak) if cubic_peak else '',
                                 'airborne_ms': airborne * 1000.0,
                                 'false_touchdown': 'yes' if m.false_trigger else 'no'})
                    print(rows[-1], flush=True)
    path = write_results('robust_buffer', 'Robust buffer options on a pad the planner is not told (100 mm, in-process)',
                         ['noise', 'pad', 'variant', 'peak_N', 'x_cubic', 'airborne_ms', 'false_touchdown'],
                         rows, notes='python bench/robust_buffer.py')
    print(path)


if __name__ == '__main__':
    main()
