#!/usr/bin/env python3
"""Force sample in -> command out across two processes at 1 kHz (target p50 <= 0.5 ms, p99 <= 1 ms).

This process is the test publisher, paced at 1 kHz in lockstep like the sim bridge: at each 1 ms
tick it publishes /joint_states then /foot_force (WrenchStamped) and waits for the node's command
for that sample (a tick whose previous command has not arrived yet is delayed, and counted); the
buffer_controller runs as its own process (console script). Every second the leg is re-armed
(~/arm) and lands again, so the samples cover ARMED, BUFFERING and HOLD. Latency = command receive
time minus force publish time, per sample.
Runs inside a loopback-only network namespace (unshare -n) when it can.
    python bench/buffer_controller_latency.py [--seconds 10] [--strategy min_peak_force]
Writes bench/results/buffer_controller_latency.md and .json.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
PERIOD = 0.001
# The floor on this machine: the same two-process round trip with a node that only echoes a
# zero command per force sample (same QoS, same message types), measured in the same run.
ECHO_NODE = """
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from leg_common.qos import stream_qos
rclpy.init()
node = rclpy.create_node('buffer_controller')
pub = node.create_publisher(Float64MultiArray, '/leg_velocity_controller/commands', stream_qos())
out = Float64MultiArray(data=[0.0, 0.0])
node.create_subscription(WrenchStamped, '/foot_force', lambda m: pub.publish(out), stream_qos())
node.create_service(Trigger, '~/arm', lambda req, res: res)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def reexec_in_netns() -> None:
    if os.environ.get('LEG_IN_NETNS'):
        subprocess.run(['ip', 'link', 'set', 'lo', 'up'], check=False)
        return
    if subprocess.run(['unshare', '-n', 'true'], capture_output=True).returncode == 0:
        os.environ['LEG_IN_NETNS'] = '1'
        os.execvp('unshare', ['unshare', '-n', sys.executable, *sys.argv])
    print('warning: no network namespace; relying on ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST',
          file=sys.stderr)


def stats(values_ms) -> dict:
    v = np.asarray(values_ms, float)
    return {'p50_ms': float(np.percentile(v, 50)), 'p99_ms': float(np.percentile(v, 99)),
            'max_ms': float(v.max()), 'mean_ms': float(v.mean()), 'n': int(v.size)}


def measure(command, env, log_dir, seconds, name):
    from leg_common.processes import NodeProcess, clean_shared_memory
    from leg_common.testing import wait_until
    node = NodeProcess(command, env, os.path.join(log_dir, name.replace(' ', '_') + '.log'))
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger

    from leg_common.qos import stream_qos

    rclpy.init()
    pub_node = rclpy.create_node('buffer_controller_latency_publisher')
    executor = SingleThreadedExecutor()
    executor.add_node(pub_node)
    force_pub = pub_node.create_publisher(WrenchStamped, '/foot_force', stream_qos())
    joint_pub = pub_node.create_publisher(JointState, '/joint_states', stream_qos())
    arm = pub_node.create_client(Trigger, '/buffer_controller/arm')
    sent: list[int] = []
    received: list[int] = []
    sample_phase: list[str] = []
    pub_node.create_subscription(Float64MultiArray, '/leg_velocity_controller/commands',
                                 lambda m: received.append(time.perf_counter_ns()), stream_qos())
    joint = JointState(name=['hip_joint', 'knee_joint'], position=[-0.5235987755982988, 1.0471975511965976],
                       velocity=[0.0, 0.0], effort=[0.0, 0.0])
    force = WrenchStamped()
    force.header.frame_id = 'foot_load_cell'
    state = {'i': 0}

    def publish_sample():
        i = state['i']
        state['i'] += 1
        in_second = i % 1000
        if in_second == 0:
            arm.call_async(Trigger.Request())         # HOLD -> ARMED for the next landing
        landed = in_second >= 100
        now = pub_node.get_clock().now().to_msg()
        joint.header.stamp = now
        joint_pub.publish(joint)
        force.header.stamp = now
        force.wrench.force.z = 300.0 if landed else 0.0
        sample_phase.append('contact' if landed else 'air')
        sent.append(time.perf_counter_ns())
        force_pub.publish(force)

    late_ticks = 0
    try:
        ok = wait_until(lambda: force_pub.get_subscription_count() > 0 and arm.service_is_ready()
                        and pub_node.count_publishers('/leg_velocity_controller/commands') > 0,
                        30.0, spin=lambda: executor.spin_once(timeout_sec=0.01))
        if not ok:
            raise SystemExit('buffer_controller did not come up:\n' + node.output())
        wait_until(lambda: False, 1.0, spin=lambda: executor.spin_once(timeout_sec=0.01))
        received.clear()
        total = int(seconds / PERIOD)
        next_due = time.perf_counter()
        for _ in range(total):
            # Pace at 1 kHz without busy-waiting (the machine's 2 cores are shared).
            delay = next_due - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            publish_sample()
            expected = len(sent)
            deadline = time.perf_counter() + 2.0
            while len(received) < expected:
                executor.spin_once(timeout_sec=0.005)
                if time.perf_counter() > deadline:
                    raise SystemExit(f'no command for sample {expected}:\n' + node.output()[-2000:])
            next_due += PERIOD
            if time.perf_counter() > next_due:
                late_ticks += 1
                next_due = time.perf_counter()       # do not try to catch up with a burst
        wait_until(lambda: len(received) >= len(sent), 5.0,
                   spin=lambda: executor.spin_once(timeout_sec=0.01))
    finally:
        pub_node.destroy_node()
        rclpy.try_shutdown()
        node.stop()
        clean_shared_memory()
    return sent, received, sample_phase, late_ticks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--strategy', default='min_peak_force')
    parser.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', '110')))
    args = parser.parse_args()
    reexec_in_netns()

    from leg_common.processes import ros_env

    log_dir = tempfile.mkdtemp(prefix='buffer_controller_latency_')
    env = ros_env(args.domain, log_dir)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                           'RMW_IMPLEMENTATION', 'ROS_LOG_DIR', 'AMENT_PREFIX_PATH')})
    results = {}
    for name, command in (('echo baseline', [sys.executable, '-c', ECHO_NODE]),
                          ('buffer_controller', ['buffer_controller', '--ros-args', '-p', f'strategy:={args.strategy}',
                                                 '-p', 'start_phase:=ARMED', '-p', 'input_timeout:=0.5'])):
        results[name] = measure(command, env, log_dir, args.seconds, name)
    rows, summary = [], {}
    for name, (sent, received, sample_phase, late_ticks) in results.items():
        n = min(len(sent), len(received))
        latency_ms = (np.array(received[:n]) - np.array(sent[:n])) / 1e6
        groups = {'all': latency_ms,
                  'in the air (ARMED hold)': [l for l, p in zip(latency_ms, sample_phase) if p == 'air'],
                  'landed (BUFFERING, then HOLD)': [l for l, p in zip(latency_ms, sample_phase) if p == 'contact']}
        summary[name] = {'sent': len(sent), 'received': len(received), 'late_ticks': late_ticks,
                         **{group: stats(values) for group, values in groups.items()}}
        for group, values in groups.items():
            st = summary[name][group]
            rows.append(f"| {name} | {group} | {st['n']} | {st['p50_ms']:.3f} | {st['p99_ms']:.3f} | "
                        f"{st['max_ms']:.3f} | {st['mean_ms']:.3f} |")
    controller, echo = summary['buffer_controller']['all'], summary['echo baseline']['all']
    verdict = 'PASS' if controller['p50_ms'] <= 0.5 and controller['p99_ms'] <= 1.0 else 'FAIL'
    lines = [
        '# buffer_controller: force sample in -> command out, two processes, 1 kHz', '',
        f'Command: `python bench/buffer_controller_latency.py --seconds {args.seconds:g} --strategy {args.strategy}` '
        '(inside `unshare -n`, loopback only; reliable QoS depth 10; Fast DDS; 1 kHz lockstep pacing; '
        'shared 2-core machine under load from other engineers).',
        'The echo baseline is a node that only answers each force sample with a zero command: the '
        'floor of this two-process round trip on this machine, measured in the same run.', '',
        '| node | samples | n | p50 [ms] | p99 [ms] | max [ms] | mean [ms] |',
        '|---|---|---|---|---|---|---|', *rows, '',
        *[f"- {name}: {v['sent']} samples, {v['received']} commands (one per force sample), "
          f"{v['late_ticks']} ticks delayed past 1 ms by a late command." for name, v in summary.items()],
        f"- buffer_controller / echo baseline: p50 x{controller['p50_ms'] / echo['p50_ms']:.2f}, "
        f"p99 x{controller['p99_ms'] / echo['p99_ms']:.2f}.", '',
        f"Target p50 <= 0.5 ms and p99 <= 1 ms: **{verdict}** (p50 {controller['p50_ms']:.3f} ms, "
        f"p99 {controller['p99_ms']:.3f} ms; the echo floor in the same run: p50 {echo['p50_ms']:.3f} ms, "
        f"p99 {echo['p99_ms']:.3f} ms).", '']
    text = '\n'.join(lines)
    print(text)
    with open(os.path.join(HERE, 'results', 'buffer_controller_latency.md'), 'w', encoding='utf-8') as f:
        f.write(text)
    with open(os.path.join(HERE, 'results', 'buffer_controller_latency.json'), 'w', encoding='utf-8') as f:
        json.dump({'summary': summary, 'verdict': verdict, 'seconds': args.seconds,
                   'strategy': args.strategy}, f, indent=2)


if __name__ == '__main__':
    main()
