#!/usr/bin/env python3
"""Benchmark of can_motor_driver against can_motor_emulator on a python-can udp_multicast bus.

Figures (driver and emulator as their own processes, this script publishes the commands and taps the bus):
* command message in -> frame on the bus: inside the driver, from the DDS receive time of the command
  (rmw ``received_timestamp``) to ``bus.send`` returning (the driver's own diagnostics, every command),
  and end to end from ``publish()`` here to the frame's kernel receive time on this script's bus socket;
* two motors at 1 kHz for ``--duration`` s: commands published, frames per motor, MIT replies per motor,
  missed replies (a command frame without its reply), /joint_states rate, driver CPU;
* watchdog: last command frame -> first zero-velocity hold frame, over several stops.
Two phases side by side in one run: the driver with normal scheduling (the default) and with
``realtime_priority:=50`` (SCHED_FIFO, as on the robot; the emulator then runs under ``chrt -f 45``, being
the motors' hardware), because this 2-core machine is shared.

Runs in a loopback-only network namespace with a multicast route (re-executes itself with ``unshare -n``
when needed), so no frame leaves the machine. Writes bench/results/can_motor_driver.{md,json}.
    python bench/can_motor_driver.py [--duration 10] [--rate 1000]
"""
from __future__ import annotations

import argparse
import collections
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))   # bench_support, also when imported from elsewhere
from bench_support import write_report  # noqa: E402
# This file's name is the package's: keep bench/ off the import path so `import can_motor_driver` finds it.
sys.path[:] = [p for p in sys.path if Path(p or '.').resolve() != Path(__file__).resolve().parent]
from leg_common.testing import free_udp_port  # noqa: E402

GROUP, PORT = '239.74.163.2', free_udp_port()    # not an ephemeral port a DDS socket may hold


def isolated() -> bool:
    from can_motor_driver.bus import non_loopback_interfaces_up
    routes = subprocess.run(['ip', 'route', 'show', 'table', 'all'], capture_output=True, text=True).stdout
    return not non_loopback_interfaces_up() and '224.0.0.0/4 dev lo' in routes


def reexec_in_netns() -> None:
    if os.environ.get('CAN_BENCH_IN_NETNS'):
        sys.exit('bench: still not isolated inside the network namespace; giving up')
    setup = 'ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; '
    command = ' '.join(shlex.quote(a) for a in [sys.executable, *sys.argv])
    os.environ['CAN_BENCH_IN_NETNS'] = '1'
    os.execvp('unshare', ['unshare', '-n', 'sh', '-c', setup + 'exec ' + command])


def percentile(values, q):
    import numpy as np
    return float(np.percentile(np.asarray(values, float), q)) if len(values) else float('nan')


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run_phase(label: str, extra: list[str], args, env, log_dir: Path, emulator_prefix=()) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger

    from can_motor_driver.protocols import mit
    from leg_common.processes import NodeProcess, clean_shared_memory
    from leg_common.testing import wait_until

    bus = ['-p', 'bus.interface{0}udp_multicast', '-p', f'bus.channel{{0}}{GROUP}', '-p', f'bus.port{{0}}{PORT}']
    from can_motor_driver.bus_tap import BusTap
    tap = BusTap(GROUP, PORT, enlarge_buffer=True)
    emulator = NodeProcess([*emulator_prefix, 'can_motor_emulator', *[a.format('=') for a in bus]], env,
                           log_dir / f'emulator-{label}.log')
    assert wait_until(lambda: 'ready' in emulator.output(), 20.0), emulator.output()
    driver = NodeProcess(['can_motor_driver', '--ros-args', *[a.format(':=') for a in bus],
                          '-p', 'diagnostics_period:=0.5', *extra], env, log_dir / f'driver-{label}.log')
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('can_motor_bench', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    states, diagnostics = [], []
    node.create_subscription(JointState, '/joint_states', lambda m: states.append(time.time()), 100)
    node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 100)
    publisher = node.create_publisher(Float64MultiArray, '/leg_velocity_controller/commands', 10)
    client = node.create_client(Trigger, '/can_motor_driver/enable')
    assert client.wait_for_service(timeout_sec=30.0)
    future = client.call_async(Trigger.Request())
    assert wait_until(future.done, 20.0, spin=lambda: executor.spin_once(timeout_sec=0.01))
    assert future.result().success, future.result().message
    assert wait_until(lambda: publisher.get_subscription_count() > 0, 20.0,
                      spin=lambda: executor.spin_once(timeout_sec=0.01))

    def stream(duration: float, sequence: list) -> None:
        period = 1.0 / args.rate
        start = time.monotonic()
        n = 0
        while time.monotonic() - start < duration:
            deadline = start + n * period
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=max(0.0, deadline - time.monotonic()))
            code = len(sequence) % 100
            # The hip velocity carries a code (0.05 rad/s steps, distinct in MIT's 12 bits) to match frames.
            velocity = -2.5 + 0.05 * code
            sequence.append((time.time(), code))
            publisher.publish(Float64MultiArray(data=[velocity, 1.0]))
            n += 1

    from can_motor_driver.parameters import load_driver
    motors = load_driver()[2]
    ranges, velocity_kd = motors[0].ranges, motors[0].velocity_kd
    stream(1.0, [])                       # warm-up
    time.sleep(0.03)                      # let the warm-up replies in before the window opens
    mark = time.time()
    cpu0, wall0 = cpu_seconds(driver.pid), time.monotonic()
    sequence: list = []
    states.clear()
    stream(args.duration, sequence)
    cpu = (cpu_seconds(driver.pid) - cpu0) / (time.monotonic() - wall0)
    end = time.time()
    settle = time.monotonic()
    while time.monotonic() - settle < 1.2:   # the last replies, and a diagnostics period
        executor.spin_once(timeout_sec=0.01)
    frames = sorted((f for f in tap.snapshot() if mark <= f.timestamp <= end + 0.1), key=lambda f: f.timestamp)
    # FIFO pairing per motor: each reply answers the oldest unanswered command (the emulator may lag a few
    # frames behind); what is left unanswered after the settle time is a missed reply.
    sent = {1: 0, 2: 0}
    answered = {1: 0, 2: 0}
    queues = {1: collections.deque(), 2: collections.deque()}
    reply_latency = []
    hip_commands = []
    for f in frames:
        data = bytes(f.data)
        if f.timestamp <= end and f.arbitration_id in sent and mit.special_frame(data) is None:
            command = mit.decode_command(data, ranges)
            if abs(command.kd - velocity_kd) < 0.05:
                sent[f.arbitration_id] += 1
                queues[f.arbitration_id].append(f.timestamp)
                if f.arbitration_id == 1:
                    hip_commands.append((f.timestamp, command.velocity))
        elif f.arbitration_id == 0 and len(data) >= 6 and data[0] in queues and queues[data[0]]:
            answered[data[0]] += 1
            reply_latency.append((f.timestamp - queues[data[0]].popleft()) * 1e3)
    # End to end: publish here -> frame on the bus (kernel receive time of this script's socket).
    last_publish = {}
    published = iter(sequence)
    pending = next(published, None)
    e2e = []
    for stamp, velocity in hip_commands:
        while pending is not None and pending[0] <= stamp:
            last_publish[pending[1]] = pending[0]
            pending = next(published, None)
        code = round((velocity + 2.5) / 0.05)
        if code in last_publish:
            e2e.append((stamp - last_publish[code]) * 1e3)
    command_status = [s for a in diagnostics for s in a.status if s.name.endswith(': commands')]
    values = {kv.key: kv.value for kv in command_status[-1].values} if command_status else {}

    # Watchdog: stop publishing, measure last command frame (-2.5 rad/s) -> first hold frame (v = 0).
    gaps = []
    for _ in range(args.stops):
        stream(0.2, [])
        stopped = time.time()
        time.sleep(0.3)
        decoded = [(f.timestamp, mit.decode_command(bytes(f.data), ranges)) for f in tap.snapshot()
                   if f.arbitration_id == 1 and f.timestamp >= stopped - 0.2
                   and mit.special_frame(bytes(f.data)) is None]
        last = max(t for t, c in decoded if abs(c.velocity + 2.5) < 0.03)
        hold = min((t for t, c in decoded if t > last and abs(c.velocity) < 0.01), default=float('nan'))
        gaps.append((hold - last) * 1e3)

    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()
    driver.stop()
    emulator.stop()
    tap.close()
    clean_shared_memory()

    def figures(key):
        return {q: float(values.get(f'{key}_{q}_ms', 'nan')) for q in ('p50', 'p99', 'max')} | {
            'samples': int(values.get(f'{key}_samples', 0))}

    return {
        'label': label, 'driver_args': extra, 'commands_published': len(sequence),
        'driver_command_to_frame_ms': figures('command_to_frame'),
        'driver_callback_to_frame_ms': figures('callback_to_frame'),
        'end_to_end_publish_to_frame_ms': {'p50': percentile(e2e, 50), 'p99': percentile(e2e, 99),
                                           'max': max(e2e) if e2e else float('nan'), 'samples': len(e2e)},
        'command_frames': sent, 'replies': answered,
        'missed_replies': {k: sent[k] - answered[k] for k in sent},
        'command_to_reply_ms': {'p50': percentile(reply_latency, 50), 'p99': percentile(reply_latency, 99),
                                'max': max(reply_latency) if reply_latency else float('nan')},
        'frame_rate_hz': {k: sent[k] / args.duration for k in sent},
        'joint_states_rate_hz': len(states) / args.duration,
        'driver_cpu_fraction': cpu,
        'watchdog_gap_ms': gaps,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--stops', type=int, default=5)
    args = parser.parse_args()
    if not isolated():
        reexec_in_netns()
    from leg_common.processes import ros_env

    log_dir = Path(tempfile.mkdtemp(prefix='can_bench_'))
    env = ros_env(int(os.environ.get('ROS_DOMAIN_ID', '130')), log_dir)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR')})
    load = os.getloadavg()
    phases = [run_phase('normal scheduling', [], args, env, log_dir),
              # The emulator stands in for the motors' hardware: real time too, or the RT driver starves it.
              run_phase('realtime_priority 50', ['-p', 'realtime_priority:=50'], args, env, log_dir,
                        emulator_prefix=('chrt', '-f', '45'))]
    lines = [
        '# can_motor_driver benchmark', '',
        f'`python bench/can_motor_driver.py --duration {args.duration:g} --rate {args.rate:g}`: driver and '
        'emulator processes (AK80-9 MIT on both joints), python-can udp_multicast bus in a loopback-only '
        f'netns, this shared 2-core machine (load average {load[0]:.1f} at start), '
        f'{time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}.', '',
        '| phase | figure | p50 [ms] | p99 [ms] | max [ms] | samples |', '|---|---|---|---|---|---|']
    for r in phases:
        for key, name in (('driver_command_to_frame_ms', 'command in (rmw receive) -> frame sent, in the driver'),
                          ('driver_callback_to_frame_ms', 'command callback -> frame sent, in the driver'),
                          ('end_to_end_publish_to_frame_ms', 'publish -> frame on the bus, end to end (incl. DDS)')):
            f = r[key]
            lines.append(f'| {r["label"]} | {name} | {f["p50"]:.3f} | {f["p99"]:.3f} | {f["max"]:.3f} | '
                         f'{f["samples"]} |')
    lines += ['', '| phase | commands published | command frames hip / knee | replies hip / knee | '
              'missed replies | frame -> reply p99 [ms] | /joint_states [Hz] | driver CPU | watchdog gap [ms] |',
              '|---|---|---|---|---|---|---|---|---|']
    for r in phases:
        s, a, m = r['command_frames'], r['replies'], r['missed_replies']
        lines.append(f'| {r["label"]} | {r["commands_published"]} | {s[1]} / {s[2]} | {a[1]} / {a[2]} | '
                     f'{m[1]} / {m[2]} | {r["command_to_reply_ms"]["p99"]:.2f} | {r["joint_states_rate_hz"]:.0f} | {100 * r["driver_cpu_fraction"]:.0f} % | '
                     + ', '.join(f'{g:.1f}' for g in r['watchdog_gap_ms']) + ' |')
    verdicts = []
    for r in phases:
        dds_ok = r['driver_command_to_frame_ms']['p99'] <= 0.5
        callback_ok = r['driver_callback_to_frame_ms']['p99'] <= 0.5
        replies_ok = all(v == 0 for v in r['missed_replies'].values()) and all(
            v >= 0.99 * r['commands_published'] for v in r['command_frames'].values())
        r['pass'] = {'rmw_receive_to_frame_p99_le_0.5ms': dds_ok, 'callback_to_frame_p99_le_0.5ms': callback_ok,
                     'two_motors_1khz_no_missed_replies': replies_ok}
        verdicts.append(
            f'- {r["label"]}: command in -> frame p99 <= 0.5 ms, from the DDS receive time: '
            f'{"PASS" if dds_ok else "FAIL"}, from the callback: {"PASS" if callback_ok else "FAIL"}; '
            f'two motors at 1 kHz (>= 99 % of the commands framed), no missed replies: '
            f'{"PASS" if replies_ok else "FAIL"}')
    lines += ['', 'Targets:', *verdicts, '',
              'Watchdog gap = last command frame -> first zero-velocity hold frame (command_timeout 50 ms, '
              'checked every 5 ms). Frames per motor below the commands published = commands the driver never '
              'received (DDS history overflow while the driver was descheduled). Driver latency '
              'figures cover the last 5000 commands (the driver\'s diagnostics window).', '']
    text = '\n'.join(lines)
    print(text)
    write_report('can_motor_driver', text, {
        'duration_s': args.duration, 'rate_hz': args.rate, 'load_average': load, 'phases': phases,
        'targets': {'command_to_frame_p99_ms': 0.5, 'missed_replies': 0}})
    return 0


if __name__ == '__main__':
    sys.exit(main())
