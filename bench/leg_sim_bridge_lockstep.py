#!/usr/bin/env python3
"""Benchmark of leg_sim_bridge in lockstep with a force driver and a controller in the loop over DDS.

Every step waits on three DDS hops: bridge -> /foot_load_cell/voltage -> driver -> /foot_force ->
controller -> /leg_*_controller/commands -> bridge. Phases, side by side in one run:
* ``stand-in``: echo processes written here (driver: volts -> WrenchStamped through Eq. 14;
  controller: one zero-velocity command per force sample) -- the loop's transport cost alone;
* ``stand-in, sensor-data QoS``: the same with best-effort streams on every node;
* ``lead_steps 1``: the bridge one step ahead of the loop (two samples in flight; each answer is
  applied one step later than with the plain hand-shake, still deterministic);
* ``real nodes``: the project's force_sensor_driver and buffer_controller (use_sim_time), when
  their console scripts are installed.
For each: the real-time factor (sim s per wall s, from /clock), and where a step's wall time goes:
the bridge's own step + publish time and its wait for the command (its /diagnostics), the echo
processes' callback times, and what is left for the three hops.
Runs in a loopback-only network namespace (re-executes itself with ``unshare -n``).
Writes bench/results/leg_sim_bridge_lockstep.{md,json}.
    python bench/leg_sim_bridge_lockstep.py [--duration 10]
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))   # bench_support, also when imported from elsewhere
from bench_support import write_report  # noqa: E402


def reexec_in_netns() -> None:
    if os.environ.get('LSB_BENCH_IN_NETNS'):
        return
    os.environ['LSB_BENCH_IN_NETNS'] = '1'
    command = ' '.join(shlex.quote(a) for a in [sys.executable, *sys.argv])
    os.execvp('unshare', ['unshare', '-n', 'sh', '-c', 'ip link set lo up; exec ' + command])


# -- stand-in processes -------------------------------------------------------------------------
def run_echo(role: str, stats_path: str, sensor_data: bool) -> None:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from geometry_msgs.msg import Vector3Stamped
    from std_msgs.msg import Float64MultiArray

    from leg_common.qos import stream_qos

    rclpy.init()
    node = rclpy.create_node(f'bench_echo_{role}')
    qos = stream_qos(sensor_data)
    busy = []
    if role == 'driver':
        publisher = node.create_publisher(WrenchStamped, '/foot_force', qos)
        message = WrenchStamped()
        message.header.frame_id = 'foot_load_cell'

        def on_voltage(sample):
            start = time.perf_counter()
            message.header.stamp = sample.header.stamp
            message.wrench.force.z = 67.3999 * sample.vector.z + 4.0161    # Eq. 14
            publisher.publish(message)
            busy.append(time.perf_counter() - start)
        node.create_subscription(Vector3Stamped, '/foot_load_cell/voltage', on_voltage, qos)
    else:
        publisher = node.create_publisher(Float64MultiArray, '/leg_velocity_controller/commands', qos)
        command = Float64MultiArray(data=[0.0, 0.0])

        def on_force(sample):
            start = time.perf_counter()
            publisher.publish(command)
            busy.append(time.perf_counter() - start)
        node.create_subscription(WrenchStamped, '/foot_force', on_force, qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        Path(stats_path).write_text(json.dumps({'callbacks': len(busy),
                                                'callback_us_mean': 1e6 * sum(busy) / max(len(busy), 1)}))
        node.destroy_node()
        rclpy.try_shutdown()


# -- the measurement ----------------------------------------------------------------------------
def env_for(domain: int, log_dir: Path) -> dict:
    from leg_common.processes import ros_env
    return ros_env(domain, log_dir)


def measure(label: str, processes: list[list[str]], env: dict, duration: float,
            bridge_args: list[str], stats_files: list[Path]) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    log_dir = Path(env['ROS_LOG_DIR'])
    started = []
    bridge_log = open(log_dir / 'bridge.log', 'wb')
    started.append(subprocess.Popen(['leg_sim_bridge', '--ros-args', *bridge_args], env=env,
                                    stdout=bridge_log, stderr=subprocess.STDOUT))
    for index, command in enumerate(processes):
        log = open(log_dir / f'peer{index}.log', 'wb')
        started.append(subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('bench_observer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    clocks: list[tuple[float, float]] = []
    physics: list[dict] = []
    node.create_subscription(Clock, '/clock', lambda m: clocks.append(
        (time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9)),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))

    def on_diagnostics(array):
        for status in array.status:
            if status.name == 'leg_sim_bridge: physics':
                physics.append({kv.key: kv.value for kv in status.values} | {'_t': time.monotonic()})
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not (physics and physics[-1].get('state') == 'lockstep'
                                                   and float(physics[-1].get('step_rate', 0)) > 0):
            executor.spin_once(timeout_sec=0.05)
        if not physics or physics[-1].get('state') != 'lockstep':
            raise RuntimeError(f'{label}: never reached lockstep; see {log_dir}')
        for _ in range(200):                         # settle (discovery, first diagnostics)
            executor.spin_once(timeout_sec=0.01)
        first_clock = len(clocks)
        first_physics = len(physics)
        start = time.monotonic()
        while time.monotonic() - start < duration:
            executor.spin_once(timeout_sec=0.05)
        window = clocks[first_clock:]
        wall = window[-1][0] - window[0][0]
        sim = window[-1][1] - window[0][1]
        reports = [p for p in physics[first_physics:] if 'command_wait_ms_mean' in p]
        free_runs = {p.get('free_run_entries') for p in physics[first_physics:]}
    finally:
        node.destroy_node()
        context.try_shutdown()
        for process in reversed(started):
            process.send_signal(signal.SIGINT)
        for process in started:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()

    def weighted(key):
        steps = sum(float(p['lockstep_steps']) for p in reports)
        return sum(float(p[key]) * float(p['lockstep_steps']) for p in reports) / steps

    step_ms = wall / (sim / 0.001) * 1000.0
    result = {'phase': label, 'wall_s': wall, 'sim_s': sim, 'realtime_factor': sim / wall,
              'step_wall_ms': step_ms, 'bridge_wait_ms': weighted('command_wait_ms_mean'),
              'bridge_step_publish_ms': weighted('step_and_publish_ms_mean'),
              'free_run_entries_seen': sorted(free_runs)}
    echo = [json.loads(f.read_text()) for f in stats_files if f.exists()]
    if echo:
        result['echo_callback_us'] = [e['callback_us_mean'] for e in echo]
        callbacks_ms = sum(e['callback_us_mean'] for e in echo) / 1000.0
        result['three_hops_ms'] = result['bridge_wait_ms'] - callbacks_ms
        result['per_hop_ms'] = result['three_hops_ms'] / 3.0
    else:
        result['three_hops_ms'] = None
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--role', choices=('driver', 'controller'))
    parser.add_argument('--stats')
    parser.add_argument('--sensor-data', action='store_true')
    args = parser.parse_args()
    if args.role:
        run_echo(args.role, args.stats, args.sensor_data)
        return
    reexec_in_netns()
    work = Path(tempfile.mkdtemp(prefix='lsb_bench_'))
    results = []
    phases = [('stand-in (reliable)', False, 0), ('stand-in (sensor-data QoS)', True, 0),
              ('stand-in, lead_steps 1', False, 1), ('stand-in, sensor-data QoS, lead_steps 1', True, 1)]
    for index, (label, sensor_data, lead) in enumerate(phases):
        log_dir = work / f'phase{index}'
        log_dir.mkdir()
        env = env_for(120 + index, log_dir)
        stats = [log_dir / 'driver.json', log_dir / 'controller.json']
        echo = [[sys.executable, __file__, '--role', role, '--stats', str(path)]
                + (['--sensor-data'] if sensor_data else [])
                for role, path in zip(('driver', 'controller'), stats)]
        bridge_args = ['-p', f'sensor_data_qos:={str(sensor_data).lower()}',
                       '-p', f'lockstep.lead_steps:={lead}']
        results.append(measure(label, echo, env, args.duration, bridge_args, stats))
        print(json.dumps(results[-1]), flush=True)
    if shutil.which('force_sensor_driver') and shutil.which('buffer_controller'):
        log_dir = work / 'real'
        log_dir.mkdir()
        env = env_for(129, log_dir)
        real = [['force_sensor_driver', '--ros-args', '-p', 'use_sim_time:=true'],
                ['buffer_controller', '--ros-args', '-p', 'use_sim_time:=true']]
        try:
            results.append(measure('real force_sensor_driver + buffer_controller', real, env,
                                   args.duration, [], []))
            print(json.dumps(results[-1]), flush=True)
        except (RuntimeError, ZeroDivisionError, IndexError) as error:
            results.append({'phase': 'real force_sensor_driver + buffer_controller',
                            'error': str(error)})
    load = os.getloadavg()
    lines = ['# leg_sim_bridge: lockstep with a driver and a controller over DDS', '',
             f'`python bench/leg_sim_bridge_lockstep.py --duration {args.duration:g}` '
             f'(load average {load[0]:.2f}, {os.cpu_count()} CPUs, shared; 1 kHz physics; each phase '
             f'{args.duration:g} s after lockstep is reached)', '',
             '| phase | real-time factor | wall per step [ms] | bridge: step + publish [ms] | '
             'bridge: wait for command [ms] | echo callbacks [µs] | 3 hops [ms] (per hop) |',
             '|---|---|---|---|---|---|---|']
    for r in results:
        if 'error' in r:
            lines.append(f'| {r["phase"]} | failed: {r["error"]} | | | | | |')
            continue
        hops = (f'{r["three_hops_ms"]:.3f} ({r["per_hop_ms"]:.3f})' if r.get('three_hops_ms')
                else 'n/a (callbacks not instrumented)')
        callbacks = ', '.join(f'{v:.0f}' for v in r.get('echo_callback_us', [])) or 'n/a'
        lines.append(f'| {r["phase"]} | **{r["realtime_factor"]:.2f}×** | {r["step_wall_ms"]:.3f} | '
                     f'{r["bridge_step_publish_ms"]:.3f} | {r["bridge_wait_ms"]:.3f} | {callbacks} | '
                     f'{hops} |')
    text = '\n'.join(lines) + '\n'
    print(text)
    write_report('leg_sim_bridge_lockstep', text, results)


if __name__ == '__main__':
    main()
