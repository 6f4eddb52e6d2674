#!/usr/bin/env python3
"""End-to-end loop latency: load-cell sample out of the "bridge" -> /foot_force from force_sensor_driver ->
command from buffer_controller -> command back at the "bridge". p50/p99/max at 1 kHz.

The bridge's role is played by a stand-in process (``--role bridge``): it publishes
/foot_load_cell/voltage paced to 1 kHz on CLOCK_MONOTONIC exactly as the realtime bridge does and
takes the command in the same executor loop; the k-th command answers the k-th sample (the
controller publishes one command per force sample, in order; a count mismatch is reported as loss).
The driver and the controller are the real nodes (their classes, their installed config).

Configurations: one host (LOCALHOST, shared memory) and two network namespaces (the stand-in in one,
driver + controller in the other, UDPv4 over a veth), idle and with both cores loaded (two busy-loop
processes started here); then the levers on one host, idle: sensor-data QoS (best effort), the
experimental EventsExecutor, driver + controller composed in one process, everything in one process.
Breakdown: (de)serialisation cost per message, and a trivial echo node's round trip (two DDS hops +
two executor wake-ups with no work) against the driver and the controller's own work.

    scripts/bench bench/end_to_end_latency.py [--seconds 30] [--quick]
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

RATE = 1000.0
WARMUP = 2.0       # s of samples before the measured ones (discovery settled, caches warm)


# -- roles (each runs in its own process) ---------------------------------------------------------
GAIN, OFFSET = 67.3999, 4.0161      # config/force_sensor.yaml (Eq. 14): F = GAIN * V + OFFSET
SPAN = 30000                         # sample k is sent as V = 1 + (k % SPAN) * 1e-3 (1..31 V, in range)


def voltage_of(k: int) -> float:
    return 1.0 + (k % SPAN) * 1e-3


def index_of_voltage(v: float) -> int:
    return int(round((v - 1.0) / 1e-3))


def make_node(name: str):
    """The real node; the controller's command carries one extra element, the force of the sample it
    answers (nan for the staleness timer's FAULT hold), so the stand-in bridge can pair commands
    with samples even when some are lost. The stand-in ignores the extra element."""
    if name == 'driver':
        from force_sensor_driver.driver_node import ForceSensorDriver
        return ForceSensorDriver()
    if name == 'echo':
        return make_echo()
    from leg_buffer_control.buffer_controller_node import BufferControllerNode
    node = BufferControllerNode()
    tag = [float('nan')]
    on_force = node._on_force

    def tagged_on_force(message):
        tag[0] = message.wrench.force.z
        try:
            on_force(message)
        finally:
            tag[0] = float('nan')
    node._on_force = tagged_on_force
    # The subscription holds the bound method it was created with: point it at the wrapper.
    node._force_subscription.callback = tagged_on_force
    publish = node._velocity_publisher.publish

    def tagged_publish(message):
        message.data.append(tag[0])
        publish(message)
    node._velocity_publisher.publish = tagged_publish
    return node


def run_nodes(names: list[str], executor_kind: str) -> None:
    """The real driver and/or controller (and the echo) in this process, one executor."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init(args=sys.argv)
    nodes = [make_node(name) for name in names]
    if executor_kind == 'events':
        from rclpy.experimental.events_executor import EventsExecutor
        executor = EventsExecutor()
    else:
        executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


def make_echo():
    """Voltage in -> Float64MultiArray out, no work: what two hops of rclpy + DDS cost by themselves."""
    from rclpy.node import Node
    from geometry_msgs.msg import Vector3Stamped
    from std_msgs.msg import Float64MultiArray

    from leg_common.qos import stream_qos
    node = Node('echo')
    publisher = node.create_publisher(Float64MultiArray, '/leg_velocity_controller/commands', stream_qos())
    out = Float64MultiArray()

    def on_voltage(message):
        out.data = [0.0, 0.0, GAIN * message.vector.z + OFFSET]     # tagged like the controller's
        publisher.publish(out)
    node.create_subscription(Vector3Stamped, '/foot_load_cell/voltage', on_voltage, stream_qos())
    return node


def run_bridge(seconds: float, sensor_data: bool, out_path: str, inline: list[str], executor_kind: str) -> None:
    """The stand-in bridge: like leg_sim_bridge in realtime mode, a pacing thread publishes the samples
    on the wall clock while the executor takes the commands; times saved to ``out_path`` (npz)."""
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from geometry_msgs.msg import Vector3Stamped
    from std_msgs.msg import Float64MultiArray

    from leg_common.qos import stream_qos
    from leg_common.testing import wait_until

    rclpy.init(args=sys.argv)
    sys.setswitchinterval(0.0001)         # as the bridge does: hand the GIL to the pacer quickly
    node = rclpy.create_node('latency_bridge')
    publisher = node.create_publisher(Vector3Stamped, '/foot_load_cell/voltage', stream_qos(sensor_data))
    received_at: list[int] = []
    received_tag: list[float] = []

    def on_command(message):
        received_at.append(time.perf_counter_ns())
        received_tag.append(message.data[2] if len(message.data) > 2 else float('nan'))
    node.create_subscription(Float64MultiArray, '/leg_velocity_controller/commands', on_command,
                             stream_qos(sensor_data))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    extra = [make_node(name) for name in inline]          # everything in one process
    for other in extra:
        executor.add_node(other)
    assert wait_until(lambda: publisher.get_subscription_count() > 0
                      and node.count_publishers('/leg_velocity_controller/commands') > 0, 60.0,
                      lambda: executor.spin_once(timeout_sec=0.01)), 'the loop did not connect'
    count = int((seconds + WARMUP) * RATE)
    sent = np.zeros(count, dtype=np.int64)
    done = threading.Event()

    def pace():
        message = Vector3Stamped()
        period = int(1e9 / RATE)
        start = time.perf_counter_ns() + 500_000_000
        for k in range(count):
            target = start + k * period
            remaining = target - time.perf_counter_ns()
            if remaining > 200_000:
                time.sleep((remaining - 200_000) / 1e9)
            while time.perf_counter_ns() < target:
                pass
            message.vector.z = voltage_of(k)
            message.header.stamp.sec, message.header.stamp.nanosec = divmod(time.time_ns(), 10**9)
            sent[k] = time.perf_counter_ns()
            publisher.publish(message)
        time.sleep(1.0)
        done.set()
    pacer = threading.Thread(target=pace, daemon=True)
    pacer.start()
    while not done.is_set():
        executor.spin_once(timeout_sec=0.05)
    pacer.join()
    np.savez(out_path, sent=sent, received=np.array(received_at, dtype=np.int64),
             tags=np.array(received_tag, dtype=float))
    node.destroy_node()
    for other in extra:
        other.destroy_node()
    rclpy.try_shutdown()


# -- orchestration ----------------------------------------------------------------------------------
class Namespaces:
    """Two network namespaces joined by a veth pair (the "two hosts")."""

    def __init__(self):
        tag = f'e2e{os.getpid() % 100000}'
        self.a, self.b = f'{tag}a', f'{tag}b'
        run = lambda *c: subprocess.run(c, check=True)  # noqa: E731
        run('ip', 'netns', 'add', self.a)
        run('ip', 'netns', 'add', self.b)
        run('ip', 'link', 'add', f'{tag}x', 'type', 'veth', 'peer', 'name', f'{tag}y')
        for ns, ifname, ip in ((self.a, f'{tag}x', '10.78.0.1'), (self.b, f'{tag}y', '10.78.0.2')):
            run('ip', 'link', 'set', ifname, 'netns', ns)
            run('ip', '-n', ns, 'link', 'set', 'lo', 'up')
            run('ip', '-n', ns, 'addr', 'add', f'{ip}/24', 'dev', ifname)
            run('ip', '-n', ns, 'link', 'set', ifname, 'up', 'multicast', 'on')
            run('ip', '-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', ifname)

    def close(self):
        for ns in (self.a, self.b):
            subprocess.run(['ip', 'netns', 'del', ns], check=False)


def busy_loops(n: int):
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(n)]


def measure(label: str, work: str, seconds: float, domain: int, *, sensor_data=False, executor='single',
            layout='separate', netns: Namespaces | None = None, load=0, echo=False, params=()) -> dict:
    from leg_common.processes import NodeProcess, clean_shared_memory, ros_env

    env = ros_env(domain, os.path.join(work, 'ros'))
    ros_args = ['--ros-args', '-p', f'sensor_data_qos:={str(sensor_data).lower()}']
    for value in params:
        ros_args += ['-p', value]
    if netns is not None:
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    prefix_b = ['ip', 'netns', 'exec', netns.b] if netns else []
    prefix_a = ['ip', 'netns', 'exec', netns.a] if netns else []
    me = [sys.executable, os.path.abspath(__file__)]
    processes = []
    inline = []
    if echo:
        groups = [['echo']]
    elif layout == 'separate':
        groups = [['driver'], ['controller']]
    elif layout == 'composed':
        groups = [['driver', 'controller']]
    else:                                   # 'one_process': driver + controller inside the bridge
        groups, inline = [], ['driver', 'controller']
    stress = busy_loops(load)
    try:
        for group in groups:
            processes.append(NodeProcess(prefix_b + me + ['--role', 'nodes', '--nodes', ','.join(group),
                                                          '--executor', executor] + ros_args, env,
                                         os.path.join(work, f'{label}_{"_".join(group)}.log')))
        out = os.path.join(work, f'{label}.npz')
        bridge = NodeProcess(prefix_a + me + ['--role', 'bridge', '--seconds', str(seconds), '--out', out,
                                              '--sensor-data', str(int(sensor_data)), '--inline', ','.join(inline),
                                              '--executor', executor] + ros_args,
                             env, os.path.join(work, f'{label}_bridge.log'))
        bridge.wait(timeout=seconds + WARMUP + 120)
        if bridge.poll() != 0 or not os.path.exists(out):
            raise RuntimeError(f'{label}: the bridge failed:\n{bridge.output()[-2000:]}')
    finally:
        for p in stress:
            p.kill()
        for p in processes:
            p.stop(signal.SIGINT)
        clean_shared_memory()
    data = np.load(out)
    row = {'configuration': label, **pair(data['sent'], data['received'], data['tags'])}
    print(row, flush=True)
    return row


def pair(sent, received, tags) -> dict:
    """Latency per measured sample from the command's tag (the sample's force -> its index mod SPAN):
    the answer to sample k is the tagged command with k's index received after k was sent."""
    from bench_support import latency_stats
    skip = int(WARMUP * RATE)
    latencies = {}
    holds = 0
    for at, tag in zip(received, tags):
        if not np.isfinite(tag):
            holds += 1                     # the staleness timer's FAULT hold: answers no sample
            continue
        residue = index_of_voltage((tag - OFFSET) / GAIN)
        # candidates k = residue + j * SPAN sent before the command arrived; take the latest
        k = residue + ((len(sent) - 1 - residue) // SPAN) * SPAN
        while k >= 0 and sent[k] > at:
            k -= SPAN
        if k >= skip and k not in latencies:
            latencies[k] = (at - sent[k]) / 1e6
    measured = len(sent) - skip
    values = np.array(list(latencies.values()))
    row = {'samples': measured, 'lost': measured - len(values), 'fault_holds': holds}
    row.update({k: v for k, v in latency_stats(values).items() if k != 'n'})
    if len(values):
        row['within_1ms_%'] = float(np.mean(values <= 1.0) * 100)
    return row


def serialisation_costs() -> dict:
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64, Float64MultiArray
    out = {}
    for name, message in (('Float64', Float64(data=1.0)), ('WrenchStamped', WrenchStamped()),
                          ('Float64MultiArray[2]', Float64MultiArray(data=[1.0, 2.0]))):
        n = 20000
        t0 = time.perf_counter()
        for _ in range(n):
            raw = serialize_message(message)
        t1 = time.perf_counter()
        for _ in range(n):
            deserialize_message(raw, type(message))
        t2 = time.perf_counter()
        out[name] = {'serialize_us': (t1 - t0) / n * 1e6, 'deserialize_us': (t2 - t1) / n * 1e6}
    return out


def node_work_costs() -> dict:
    """The driver's and the controller's own per-sample work, in this process (no DDS)."""
    from leg_common.config import load_config
    from leg_common.leg_config import leg_config
    from force_sensor_driver.calibration import LinearCalibration
    from force_sensor_driver.sensor_core import ForceSensorCore
    from leg_buffer_control.controller import BufferController
    from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS, CONFIG_FILES, NODE_NAME, controller_config
    core = ForceSensorCore(LinearCalibration(67.3999, 4.0161), -0.5, 45.0)
    n = 20000
    t0 = time.perf_counter()
    for k in range(n):
        core.process(1.0 + k * 1e-6)
    t1 = time.perf_counter()
    p = load_config(BUFFER_CONTROLLER_PARAMS, NODE_NAME, CONFIG_FILES)
    controller = BufferController(leg_config(p), controller_config(p))
    for k in range(n):
        controller.on_joint_state(k * 1e-3, (-0.52, 1.05), (0.0, 0.0), (0.0, 0.0))
    t2 = time.perf_counter()
    for k in range(n):
        controller.on_force(k * 1e-3 + 0.0005, 1.0)
    t3 = time.perf_counter()
    return {'driver_core_us': (t1 - t0) / n * 1e6, 'controller_on_force_us': (t3 - t2) / n * 1e6}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--role', default='main', choices=('main', 'bridge', 'nodes'))
    parser.add_argument('--seconds', type=float, default=30.0)
    parser.add_argument('--out', default='')
    parser.add_argument('--sensor-data', type=int, default=0)
    parser.add_argument('--inline', default='')
    parser.add_argument('--nodes', default='')
    parser.add_argument('--executor', default='single', choices=('single', 'events'))
    parser.add_argument('--quick', action='store_true', help='5 s per configuration (a smoke run)')
    parser.add_argument('--only', default='', help='run only the configurations whose label contains this')
    parser.add_argument('--param', action='append', default=[], help='extra -p name:=value for the nodes')
    args, _ = parser.parse_known_args()
    if args.role == 'bridge':
        run_bridge(args.seconds, bool(args.sensor_data), args.out, [n for n in args.inline.split(',') if n],
                   args.executor)
        return
    if args.role == 'nodes':
        run_nodes(args.nodes.split(','), args.executor)
        return

    from bench_support import write_results
    from leg_common.testing import next_domain_id
    seconds = 5.0 if args.quick else args.seconds
    work = tempfile.mkdtemp(prefix='e2e_latency_')
    load_before = os.getloadavg()
    rows = []
    netns = Namespaces()
    try:
        plan = [
            ('one host, idle', {}),
            ('one host, both cores loaded', {'load': 2}),
            ('two namespaces (veth, UDPv4), idle', {'netns': netns}),
            ('two namespaces (veth, UDPv4), both cores loaded', {'netns': netns, 'load': 2}),
            ('lever: sensor-data QoS (best effort), one host, idle', {'sensor_data': True}),
            ('lever: EventsExecutor (rclpy.experimental), one host, idle', {'executor': 'events'}),
            ('lever: driver + controller composed in one process, idle', {'layout': 'composed'}),
            ('lever: bridge + driver + controller in one process, idle', {'layout': 'one_process'}),
            ('breakdown: echo node (no work), one host, idle', {'echo': True}),
            ('breakdown: echo node (no work), two namespaces, idle', {'echo': True, 'netns': netns}),
        ]
        for label, options in plan:
            if args.only and args.only not in label:
                continue
            try:
                rows.append(measure(label, work, seconds, next_domain_id(), params=args.param, **options))
            except Exception as error:        # one configuration failing must not hide the others
                rows.append({'configuration': label, 'note': f'failed: {error}'[:300]})
                print(rows[-1], flush=True)
    finally:
        netns.close()
    serial = serialisation_costs()
    work_costs = node_work_costs()
    load_after = os.getloadavg()
    breakdown = {'serialisation_us': serial, 'node_work_us': work_costs,
                 'load_average_before': load_before, 'load_average_after': load_after}
    notes = (f'scripts/bench bench/end_to_end_latency.py --seconds {seconds:g}; 1 kHz; load average '
             f'{load_before[0]:.2f} / {load_before[1]:.2f} / {load_before[2]:.2f} before, '
             f'{load_after[0]:.2f} after (other agents share the machine); breakdown: {json.dumps(breakdown)}')
    columns = ['configuration', 'samples', 'lost', 'fault_holds', 'p50_ms', 'p99_ms', 'max_ms', 'mean_ms', 'within_1ms_%', 'note']
    path = write_results('end_to_end_latency', 'End-to-end loop latency: sample -> force -> command -> bridge',
                         columns, rows, notes, extra={'breakdown': breakdown})
    print(json.dumps(breakdown, indent=1))
    print(path)


if __name__ == '__main__':
    main()
