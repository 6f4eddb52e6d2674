#!/usr/bin/env python3
"""Voltage in -> force out through force_sensor_driver: latency p50/p99/max and loss at 1 kHz and 5 kHz.

Three processes: a sender (publishes /foot_load_cell/voltage at the target rate), the driver, and this
receiver (/foot_force). Sender and receiver are separate so neither's executor limits the other
(rclpy tops out near 5,000 callbacks/s per process). Each sample's voltage encodes its sequence number
(k * 1e-4 V), recovered from the force through the calibration; send and receive times are
CLOCK_MONOTONIC (perf_counter_ns), comparable across processes.

    scripts/bench bench/force_sensor_driver_latency.py [--seconds 10] [--rates 1000,5000]
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_support import latency_stats, write_results  # noqa: E402

import rclpy  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402

from leg_common.qos import stream_qos  # noqa: E402
from leg_common.processes import NodeProcess, ros_env  # noqa: E402
from leg_common.testing import next_domain_id, wait_until  # noqa: E402

GAIN, OFFSET = 67.3999, 4.0161
STEP_V = 1e-4


def sender(rate: float, count: int, sensor_data: bool, out_path: str) -> None:
    """Child process: wait for the driver, then publish ``count`` paced samples; save send times."""
    rclpy.init()
    node = Node('latency_sender')
    publisher = node.create_publisher(Vector3Stamped, '/foot_load_cell/voltage', stream_qos(sensor_data))
    message = Vector3Stamped()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    # Start only when the driver listens and the receiver's /foot_force subscription is in the graph.
    wait_until(lambda: publisher.get_subscription_count() > 0
               and node.count_subscribers('/foot_force') > 0, 20.0,
               lambda: executor.spin_once(timeout_sec=0.01))
    time.sleep(1.5)   # let the driver -> receiver match complete
    sent = np.zeros(count, dtype=np.int64)
    period_ns = int(1e9 / rate)
    start = time.perf_counter_ns()
    for k in range(count):
        target = start + k * period_ns
        while (remaining := target - time.perf_counter_ns()) > 150_000:
            time.sleep((remaining - 150_000) / 1e9)
        while time.perf_counter_ns() < target:
            pass
        sent[k] = time.perf_counter_ns()
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(time.time_ns(), 10**9)
        message.vector.z = (k + 1) * STEP_V
        publisher.publish(message)
    np.save(out_path, sent)
    time.sleep(0.5)
    node.destroy_node()
    rclpy.shutdown()


def run_rate(rate: float, seconds: float, sensor_data: bool, log_dir: str) -> dict:
    domain = next_domain_id()
    env = ros_env(domain, log_dir)
    qos_flag = 'true' if sensor_data else 'false'
    tag = f'{int(rate)}_{qos_flag}'
    count = int(rate * seconds)
    driver = NodeProcess(['force_sensor_driver', '--ros-args', '-p', f'sensor_data_qos:={qos_flag}'],
                         env, os.path.join(log_dir, f'driver_{tag}.log'))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = Node('latency_receiver', context=context)
    received = np.full(count, -1, dtype=np.int64)

    def on_force(message: WrenchStamped):
        now = time.perf_counter_ns()
        k = int(round((message.wrench.force.z - OFFSET) / GAIN / STEP_V)) - 1
        if 0 <= k < count and received[k] < 0:
            received[k] = now

    node.create_subscription(WrenchStamped, '/foot_force', on_force, stream_qos(sensor_data))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sent_path = os.path.join(log_dir, f'sent_{tag}.npy')
    send = subprocess.Popen([sys.executable, __file__, '--sender', str(rate), str(count), qos_flag,
                             sent_path], env=env)
    try:
        while send.poll() is None:
            executor.spin_once(timeout_sec=0.01)
        wait_until(lambda: bool(np.all(received >= 0)), 2.0, lambda: executor.spin_once(timeout_sec=0.01))
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
        driver.stop(signal.SIGINT)
    sent = np.load(sent_path)
    ok = received >= 0
    stats = latency_stats((received[ok] - sent[ok]) / 1e6)
    stats.update(rate_hz=rate, seconds=seconds, sent=count, received=int(ok.sum()),
                 loss_percent=100.0 * (1 - ok.mean()), qos='sensor_data' if sensor_data else 'reliable')
    return stats


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == '--sender':
        rate, count, qos_flag, out_path = sys.argv[2:6]
        sender(float(rate), int(count), qos_flag == 'true', out_path)
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--rates', default='1000,5000')
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as log_dir:
        for rate in [float(r) for r in args.rates.split(',')]:
            for sensor_data in (False, True):
                row = run_rate(rate, args.seconds, sensor_data, log_dir)
                rows.append(row)
                print(f"{row['rate_hz']:6.0f} Hz {row['qos']:>11}: p50 {row['p50_ms']:.3f} ms  "
                      f"p99 {row['p99_ms']:.3f} ms  max {row['max_ms']:.3f} ms  "
                      f"loss {row['loss_percent']:.2f} % ({row['received']}/{row['sent']})", flush=True)
    write_results('force_sensor_driver_latency',
                  'Voltage in -> force out through force_sensor_driver (3 processes)',
                  ['rate_hz', 'qos', 'p50_ms', 'p99_ms', 'max_ms', 'loss_percent', 'received', 'sent'],
                  rows, notes=f'scripts/bench bench/force_sensor_driver_latency.py --seconds {args.seconds:g} '
                              f'--rates {args.rates}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
