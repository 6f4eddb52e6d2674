#!/usr/bin/env python3
"""Benchmark of leg_sim_bridge in realtime mode: step jitter against the wall clock.

The bridge paces its steps to absolute deadlines (``origin + k * time_step``) in a thread of its
own; jitter = how late each step starts. Figures from the bridge's /diagnostics (its last 10000
steps = 10 s, so with the defaults the first ``--warmup`` seconds are left out), and, independently, the spread of /clock
arrival intervals seen by this process (adds DDS delivery). Phases side by side in one run:
the bridge alone, and with the stand-in driver and controller of bench/leg_sim_bridge_lockstep.py
streaming commands back (as in a hardware-in-the-loop run); each with normal scheduling and with
``realtime_priority:=50`` (SCHED_FIFO, as for hardware-in-the-loop on a robot computer).
Runs in a loopback-only network namespace. Writes bench/results/leg_sim_bridge_realtime.{md,json}.
    python bench/leg_sim_bridge_realtime.py [--duration 15] [--warmup 5]
"""
from __future__ import annotations

import argparse
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))   # bench_support, also when imported from elsewhere
from bench_support import write_report  # noqa: E402
LOCKSTEP_BENCH = Path(__file__).resolve().parent / 'leg_sim_bridge_lockstep.py'


def reexec_in_netns() -> None:
    if os.environ.get('LSB_BENCH_IN_NETNS'):
        return
    os.environ['LSB_BENCH_IN_NETNS'] = '1'
    command = ' '.join(shlex.quote(a) for a in [sys.executable, *sys.argv])
    os.execvp('unshare', ['unshare', '-n', 'sh', '-c', 'ip link set lo up; exec ' + command])


def measure(label: str, with_loop: bool, domain: int, duration: float, warmup: float,
            work: Path, priority: int = 0) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from leg_common.processes import ros_env

    log_dir = work / f'phase{domain}'
    log_dir.mkdir()
    env = ros_env(domain, log_dir)
    processes = [subprocess.Popen(['leg_sim_bridge', '--ros-args', '-p', 'mode:=realtime',
                                   '-p', f'realtime_priority:={priority}'], env=env,
                                  stdout=open(log_dir / 'bridge.log', 'wb'), stderr=subprocess.STDOUT)]
    if with_loop:
        for role in ('driver', 'controller'):
            processes.append(subprocess.Popen(
                [sys.executable, str(LOCKSTEP_BENCH), '--role', role, '--stats',
                 str(log_dir / f'{role}.json')], env=env, stdout=open(log_dir / f'{role}.log', 'wb'),
                stderr=subprocess.STDOUT))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('bench_observer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    arrivals: list[float] = []
    physics: list[dict] = []
    commands: list[dict] = []
    node.create_subscription(Clock, '/clock', lambda m: arrivals.append(time.monotonic()),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))

    def on_diagnostics(array):
        for status in array.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == 'leg_sim_bridge: physics':
                physics.append(values | {'_wall': time.monotonic()})
            elif status.name == 'leg_sim_bridge: commands':
                commands.append(values)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    try:
        start = time.monotonic()
        while time.monotonic() - start < warmup:
            executor.spin_once(timeout_sec=0.05)
        first = len(arrivals)
        first_physics = len(physics)
        while time.monotonic() - start < warmup + duration:
            executor.spin_once(timeout_sec=0.05)
        window = np.asarray(arrivals[first:])
    finally:
        node.destroy_node()
        context.try_shutdown()
        for process in processes:
            process.send_signal(signal.SIGINT)
        for process in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
    last = physics[-1]
    begin = physics[first_physics]
    step_rate = ((float(last['sim_time']) - float(begin['sim_time'])) / 0.001
                 / (last['_wall'] - begin['_wall']))
    intervals = np.diff(window) * 1000.0
    return {'phase': label, 'steps_seen': len(window),
            'step_rate_hz': step_rate,
            'bridge_jitter_p50_ms': float(last['step_jitter_p50_ms']),
            'bridge_jitter_p99_ms': float(last['step_jitter_p99_ms']),
            'bridge_jitter_max_ms': float(last['step_jitter_max_ms']),
            'bridge_jitter_samples': int(float(last['jitter_samples'])),
            'commands_accepted': int(commands[-1]['accepted']) if commands else 0,
            'clock_interval_p1_ms': float(np.percentile(intervals, 1)),
            'clock_interval_p99_ms': float(np.percentile(intervals, 99)),
            'clock_interval_max_ms': float(intervals.max())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--warmup', type=float, default=5.0)
    parser.add_argument('--phases', help='comma-separated phase numbers (default: all)')
    parser.add_argument('--no-write', action='store_true', help='print only')
    args = parser.parse_args()
    reexec_in_netns()
    work = Path(tempfile.mkdtemp(prefix='lsb_rt_bench_'))
    phases = [('bridge alone', False, 0), ('with driver + controller stand-ins', True, 0),
              ('bridge alone, realtime_priority 50', False, 50),
              ('with stand-ins, realtime_priority 50', True, 50)]
    selected = [phases[int(i)] for i in args.phases.split(',')] if args.phases else phases
    results = [measure(label, loop, 110 + i, args.duration, args.warmup, work, priority)
               for i, (label, loop, priority) in enumerate(selected)]
    load = os.getloadavg()
    lines = ['# leg_sim_bridge: realtime mode step jitter', '',
             f'`python bench/leg_sim_bridge_realtime.py --duration {args.duration:g} --warmup '
             f'{args.warmup:g}` (load average {load[0]:.2f}, {os.cpu_count()} CPUs, shared; 1 kHz)', '',
             'Jitter = how late a step starts after its wall-clock deadline (bridge diagnostics, its '
             'last 10000 steps); /clock intervals as received by a separate process (adds DDS).', '',
             '| phase | step rate [Hz] | jitter p50 [ms] | **jitter p99 [ms]** (target ≤ 0.5) | '
             'jitter max [ms] | /clock interval p1..p99 [ms] | commands accepted |',
             '|---|---|---|---|---|---|---|']
    for r in results:
        lines.append(f'| {r["phase"]} | {r["step_rate_hz"]:.1f} | {r["bridge_jitter_p50_ms"]:.3f} | '
                     f'**{r["bridge_jitter_p99_ms"]:.3f}** | {r["bridge_jitter_max_ms"]:.2f} | '
                     f'{r["clock_interval_p1_ms"]:.2f}..{r["clock_interval_p99_ms"]:.2f} | '
                     f'{r["commands_accepted"]} |')
    text = '\n'.join(lines) + '\n'
    print(text)
    if args.no_write:
        return
    write_report('leg_sim_bridge_realtime', text, results)


if __name__ == '__main__':
    main()
