"""leg_buffer_stack's real-time options, each with its effect: the realtime bridge at 1 kHz feeding the
stack for 15 s per configuration; the stack's own report (sample -> command time in its process, the
collections that ran while FALLING/BUFFERING) and the bridge's step jitter, per option set.

    scripts/bench bench/stack_realtime.py [--seconds 15]

The bridge runs at SCHED_FIFO 50 in every configuration (the rig must keep pace); the options change
the stack only. Machine load (``uptime``) with every row: other jobs share the 2 cores.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_support import write_results  # noqa: E402

CONFIGS = (
    ('no options', {'gc_freeze': False, 'gc_hold_while_buffering': False}),
    ('gc.freeze + no collection while buffering', {}),
    ('+ SCHED_FIFO 49', {'realtime_priority': 49}),
    ('+ SCHED_FIFO 49 + mlockall', {'realtime_priority': 49, 'lock_memory': True}),
    ('+ SCHED_FIFO 49 + mlockall + CPU 1', {'realtime_priority': 49, 'lock_memory': True, 'cpu': 1}),
)


def run(name: str, options: dict, seconds: float, domain: int) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from leg_common.processes import NodeProcess, ros_env

    env = ros_env(domain, f'/tmp/stack_realtime_{domain}')
    bridge = NodeProcess(['leg_sim_bridge', '--ros-args', '-p', 'mode:=realtime', '-p', 'realtime_priority:=50'],
                         env, f'/tmp/stack_realtime_{domain}_bridge.log')
    args = [a for k, v in options.items() for a in ('-p', f'{k}:={str(v).lower()}')]
    stack = NodeProcess(['leg_buffer_stack', '--ros-args', '-p', 'use_sim_time:=true',
                         '-p', 'diagnostics_period:=1.0', *args], env, f'/tmp/stack_realtime_{domain}_stack.log')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('stack_realtime_bench', context=context)
    reports = {}

    def on_diagnostics(message):
        for status in message.status:
            reports[status.name] = {kv.key: kv.value for kv in status.values}
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    load = subprocess.run(['uptime'], capture_output=True, text=True).stdout.split('load average:')[-1].strip()
    deadline = time.monotonic() + 5.0 + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    loop = next((v for k, v in reports.items() if k.endswith('loop')), {})
    physics = next((v for k, v in reports.items() if k.endswith('physics')), {})
    controller = next((v for k, v in reports.items() if k.endswith('controller')), {})
    for process in (stack, bridge):
        process.send(signal.SIGINT)
    for process in (stack, bridge):
        process.stop(signal.SIGINT, timeout=10)
    node.destroy_node()
    context.try_shutdown()
    return {'configuration': name, 'load (1/5/15 min)': load,
            'sample -> command p50 [us]': loop.get('sample_to_command_p50_us', '-'),
            'p99 [us]': loop.get('sample_to_command_p99_us', '-'),
            'max [us]': loop.get('sample_to_command_max_us', '-'),
            'collections while falling/buffering': loop.get('gc_collections_falling_or_buffering', '-'),
            'collections': loop.get('gc_collections', '-'),
            'FAULT recoveries': controller.get('fault_recoveries', '-'),
            'bridge jitter p99 [ms]': physics.get('step_jitter_p99_ms', '-'),
            'bridge rate [Hz]': physics.get('step_rate', '-'),
            'problems': ' '.join(f'{k}={v}' for k, v in loop.items() if k.endswith('_problem'))}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--seconds', type=float, default=15.0)
    args = parser.parse_args()
    rows = [run(name, options, args.seconds, 160 + k) for k, (name, options) in enumerate(CONFIGS)]
    path = write_results('stack_realtime', "leg_buffer_stack's real-time options (realtime bridge, 1 kHz)",
                         list(rows[0].keys()), rows, f'scripts/bench bench/stack_realtime.py --seconds {args.seconds:g}')
    print(open(path, encoding='utf-8').read())


if __name__ == '__main__':
    main()
