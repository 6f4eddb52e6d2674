#!/usr/bin/env python3
"""Benchmark of the drop rig alone (no ROS): speed headless at 1 kHz, and how the contact model sets
the peak contact force.

* speed: drop trials (free fall, impact, standing) stepped back to back; steps per wall second and
  the real-time factor (sim s per wall s), with the split between PyBullet's stepSimulation and the
  rig's own work (commands, sensors, sample), measured side by side in one run.
* peak contact force of the no-buffer drop (joints held at zero velocity, 150 N m motors) over the
  contact stiffness, damping, time step and solver substeps, so docs/leg_sim_bridge.md can say how
  much the peak depends on each (a rigid contact would make it a time-step artefact).
Writes bench/results/leg_sim_bridge_physics.{md,json}.
    python bench/leg_sim_bridge_physics.py [--trials 20]
"""
from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

from leg_sim_bridge.rig import DropRig

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))   # bench_support, also when imported from elsewhere
from bench_support import write_report  # noqa: E402
HOLD = np.zeros(2)
TRIAL_STEPS = 600       # 143 ms of fall, the impact, standing


def peak_of_drop(rig: DropRig, steps: int = TRIAL_STEPS) -> dict:
    rig.drop()
    peak, peak_time, touchdown = 0.0, None, None
    for _ in range(int(round(steps * 0.001 / rig.time_step))):
        sample = rig.step('velocity', HOLD)
        if sample.in_contact and touchdown is None:
            touchdown = sample.time
        if sample.contact_force_world[2] > peak:
            peak, peak_time = sample.contact_force_world[2], sample.time
    return {'peak_N': peak, 'time_to_peak_ms': (peak_time - touchdown) * 1000.0}


def speed(trials: int) -> dict:
    with DropRig.from_config() as rig:
        peak_of_drop(rig)                                     # warm-up
        start = time.perf_counter()
        steps = 0
        for _ in range(trials):
            rig.drop()
            for _ in range(TRIAL_STEPS):
                rig.step('velocity', HOLD)
            steps += TRIAL_STEPS
        rig_wall = time.perf_counter() - start
        client = rig.client
        rig.drop()
        start = time.perf_counter()
        for _ in range(steps):
            client.stepSimulation()
        engine_wall = time.perf_counter() - start
        sim_seconds = steps * rig.time_step
    return {'steps': steps, 'time_step_s': rig.time_step,
            'rig_step_us': rig_wall / steps * 1e6, 'stepSimulation_us': engine_wall / steps * 1e6,
            'rig_overhead_us': (rig_wall - engine_wall) / steps * 1e6,
            'realtime_factor': sim_seconds / rig_wall,
            'engine_only_realtime_factor': sim_seconds / engine_wall}


def sweep() -> list[dict]:
    rows = []
    with DropRig.from_config() as rig:
        sim = rig.sim
    cases = [(f'default: {sim.contact_model} k={sim.contact_stiffness:g} N/m, '
              f'beta={sim.hunt_crossley_damping:g} s/m, {1.0 / sim.time_step:g} Hz', {})]
    for k in (3e4, 3e5, 1e6):
        cases.append((f'stiffness {k:g} N/m', {'contact.stiffness': k}))
    for beta in (0.0, 0.2, 1.0, 2.0):
        cases.append((f'Hunt-Crossley damping {beta:g} s/m', {'contact.hunt_crossley_damping': beta}))
    for c in (300.0, 1000.0):
        cases.append((f'kelvin_voigt (PyBullet) k=1e5, c={c:g} N s/m',
                       {'contact.model': 'kelvin_voigt', 'contact.damping': c}))
    for substeps in (2, 4, 10):
        cases.append((f'substeps {substeps} (1 kHz samples)', {'physics.substeps': substeps}))
    cases.append(('time step 0.25 ms (4 kHz)', {'physics.time_step': 0.00025}))
    cases.append(('time step 2 ms (500 Hz)', {'physics.time_step': 0.002}))
    for k in (1e6, 1e7):
        cases.append((f'stiffness {k:g} N/m, substeps 10', {'contact.stiffness': k,
                                                           'physics.substeps': 10}))
    cases.append(('motors 1000 N m (near-rigid leg)', {'motors.max_torque': [1000.0, 1000.0]}))
    for label, overrides in cases:
        with DropRig.from_config(overrides=overrides) as rig:
            result = peak_of_drop(rig)
        rows.append({'case': label, **overrides, **result})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--trials', type=int, default=20)
    args = parser.parse_args()
    figures = {'speed': speed(args.trials), 'peak_force_sweep': sweep(),
               'machine': {'python': platform.python_version(), 'cpus': __import__('os').cpu_count(),
                           'load_average': list(__import__('os').getloadavg())}}
    s = figures['speed']
    lines = ['# leg_sim_bridge: the rig alone (no ROS)', '',
             f'`python bench/leg_sim_bridge_physics.py --trials {args.trials}` '
             f'(load average at the end {figures["machine"]["load_average"][0]:.2f}, '
             f'{figures["machine"]["cpus"]} CPUs, shared)', '',
             '## Speed, headless, 1 kHz', '',
             '| figure | value |', '|---|---|',
             f'| rig step (command + stepSimulation + sensors) | {s["rig_step_us"]:.1f} µs |',
             f'| of which PyBullet stepSimulation | {s["stepSimulation_us"]:.1f} µs |',
             f'| of which the rig (commands, contact/joint reads, sensor models) | '
             f'{s["rig_overhead_us"]:.1f} µs |',
             f'| **real-time factor (rig)** | **{s["realtime_factor"]:.1f}×** (target ≥ 30×) |',
             f'| real-time factor (stepSimulation only) | {s["engine_only_realtime_factor"]:.1f}× |',
             '', '## Peak contact force of the no-buffer drop (100 mm, joints held)', '',
             '| case | peak force [N] | time to peak [ms] |', '|---|---|---|']
    for row in figures['peak_force_sweep']:
        lines.append(f'| {row["case"]} | {row["peak_N"]:.1f} | {row["time_to_peak_ms"]:.1f} |')
    text = '\n'.join(lines) + '\n'
    print(text)
    write_report('leg_sim_bridge_physics', text, figures)


if __name__ == '__main__':
    main()
