#!/usr/bin/env python3
"""Core work per sample of the buffer controller (target <= 20 µs), per strategy and phase.

One "sample" is what the node does per force message: on_joint_state + on_imu + on_force (the
command). The trigger sample (planning) is reported on its own. Pure Python, no DDS.
    python bench/buffer_controller_core.py [--samples N]
Writes bench/results/buffer_controller_core.md and .json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from leg_common.config import load_config
from leg_common.leg_config import leg_config
from leg_buffer_control.controller import BufferController, Phase
from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS, CONFIG_FILES, NODE_NAME, controller_config

STRATEGIES = ('none', 'velocity_planning', 'sigmoid', 'vmc', 'min_peak_force', 'stopping_guidance')
DT = 0.001
TARGET_US = 20.0
HERE = os.path.dirname(os.path.abspath(__file__))


def controller(strategy: str) -> BufferController:
    p = load_config(BUFFER_CONTROLLER_PARAMS, NODE_NAME, CONFIG_FILES, (),
                    {'strategy': strategy, 'vmc.duration': 5.0, 'none.duration': 5.0})
    return BufferController(leg_config(p), controller_config(p))


def measure(strategy: str, samples: int, rehearse: bool = False) -> dict:
    """``rehearse``: ``rehearse_touchdown`` after every falling sample (outside the timed samples), as
    the node does with ``rehearse_while_falling``."""
    c = controller(strategy)
    q = c.leg.touchdown_position.copy()
    qd = np.zeros(2)
    effort = np.zeros(2)
    falling = np.array([0.0, 0.0, 0.1])
    standing = np.array([0.0, 0.0, 9.81])
    t = 0.0
    falling_ns = []
    for _ in range(samples):                       # IDLE -> FALLING, then FALLING samples
        t += DT
        start = time.perf_counter_ns()
        c.on_joint_state(t, q, qd, effort)
        c.on_imu(t, falling)
        c.on_force(t, 0.0)
        falling_ns.append(time.perf_counter_ns() - start)
        if rehearse:
            c.rehearse_touchdown()
    assert c.phase == Phase.FALLING
    t += DT
    start = time.perf_counter_ns()
    c.on_joint_state(t, q, qd, effort)
    c.on_imu(t, standing)
    command = c.on_force(t, 400.0)
    trigger_ns = time.perf_counter_ns() - start
    assert command.phase == Phase.BUFFERING, command
    buffering_ns = []
    force_only_ns = []
    while c.phase == Phase.BUFFERING and len(buffering_ns) < samples:
        t += DT
        start = time.perf_counter_ns()
        c.on_joint_state(t, q, qd, effort)
        c.on_imu(t, standing)
        middle = time.perf_counter_ns()
        command = c.on_force(t, 300.0)
        end = time.perf_counter_ns()
        buffering_ns.append(end - start)
        force_only_ns.append(end - middle)
        if command.mode == 'velocity':
            qd = command.values
            q = q + qd * DT
    def stats(ns):
        us = np.array(ns) / 1000.0
        return {'median_us': float(np.median(us)), 'p99_us': float(np.percentile(us, 99)),
                'mean_us': float(us.mean()), 'samples': len(us)}
    return {'strategy': strategy, 'falling': stats(falling_ns), 'buffering': stats(buffering_ns),
            'buffering_on_force_only': stats(force_only_ns), 'trigger_sample_us': trigger_ns / 1000.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--samples', type=int, default=3000)
    parser.add_argument('--repeats', type=int, default=5, help='best-of repeats (noisy machine)')
    args = parser.parse_args()
    results = []
    for strategy in STRATEGIES:
        runs = [measure(strategy, args.samples) for _ in range(args.repeats)]
        best = min(runs, key=lambda r: r['buffering']['median_us'])
        # The trigger sample is one sample a run: the median over the runs, cold and rehearsed.
        best['trigger_sample_median_us'] = float(np.median([r['trigger_sample_us'] for r in runs]))
        best['trigger_sample_rehearsed_median_us'] = float(np.median(
            [measure(strategy, args.samples, rehearse=True)['trigger_sample_us'] for _ in range(args.repeats)]))
        results.append(best)
    rows = ['| strategy | FALLING median / p99 [µs] | BUFFERING median / p99 [µs] | on_force alone median [µs] | '
            'trigger sample [µs], cold / rehearsed while falling |',
            '|---|---|---|---|---|']
    for r in results:
        rows.append(f"| {r['strategy']} | {r['falling']['median_us']:.1f} / {r['falling']['p99_us']:.1f} | "
                    f"{r['buffering']['median_us']:.1f} / {r['buffering']['p99_us']:.1f} | "
                    f"{r['buffering_on_force_only']['median_us']:.1f} | {r['trigger_sample_median_us']:.0f} / "
                    f"{r['trigger_sample_rehearsed_median_us']:.0f} |")
    worst = max(r['buffering']['median_us'] for r in results)
    verdict = 'PASS' if worst <= TARGET_US else 'FAIL'
    text = '\n'.join([
        '# buffer_controller core: work per sample',
        '',
        f'Command: `python bench/buffer_controller_core.py --samples {args.samples} --repeats {args.repeats}` '
        f'(best of {args.repeats} runs by median; {platform.python_implementation()} {platform.python_version()}, '
        f'{platform.machine()}, shared noisy machine).',
        'One sample = on_joint_state + on_imu + on_force, as the node does per /foot_force message.',
        '',
        *rows,
        '',
        f'Target: work per sample <= {TARGET_US:.0f} µs (median, BUFFERING, every strategy): worst median '
        f'{worst:.1f} µs -> **{verdict}**. The trigger sample also builds the plan (once per drop); its '
        'figure is the median over the runs, cold (the fall\'s samples before it, nothing else) and with '
        '`rehearse_touchdown` after every falling sample (the node\'s `rehearse_while_falling`).',
        ''])
    print(text)
    with open(os.path.join(HERE, 'results', 'buffer_controller_core.md'), 'w', encoding='utf-8') as f:
        f.write(text)
    with open(os.path.join(HERE, 'results', 'buffer_controller_core.json'), 'w', encoding='utf-8') as f:
        json.dump({'target_us': TARGET_US, 'worst_median_us': worst, 'verdict': verdict,
                   'samples': args.samples, 'repeats': args.repeats, 'results': results}, f, indent=2)


if __name__ == '__main__':
    main()
