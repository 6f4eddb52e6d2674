#!/usr/bin/env python3
"""The robot path: load-cell ADC frame in -> motor command frame out, on python-can udp_multicast buses.

An emulated ADC board (a process of this script) sends the load cell's CAN frame (``config/force_sensor.yaml``
``can.*``, ``force_sensor_driver.can_adc.AdcFrameFormat.encode``) at ``--rate`` for ``--duration`` s; the
loop answers each with the motors' command frames (``can_motor_driver``, MIT or ODrive) to
``can_motor_emulator``, which replies as the motors do and so gives the driver its /joint_states. This
script taps both buses; for every ADC frame:

    latency = kernel receive time of the first command frame after it - kernel receive time of the ADC frame

(both on the tap's sockets, SO_TIMESTAMPNS; on loopback the ADC frame reaches the tap inside the board's
send call, so its receive time is its time on the bus). Missed: an ADC frame with no command frame before
the next ADC frame; of those, ``late`` were answered after the next one (the command count caught up) and
``lost`` never were (fewer command frames than ADC frames).

Layouts, measured in the same run, one after the other under the same condition:
* ``stack``: ``leg_buffer_stack`` with ``motor_driver:=true``, the force driver's source ``can``
  (one process, the sample's callback calls the controller core and the CAN driver core);
* ``nodes``: ``force_sensor_driver`` (source can) -> /foot_force -> ``buffer_controller`` ->
  /leg_velocity_controller/commands -> ``can_motor_driver``, three processes over DDS;
* ``floor``: a bare python-can loop (receive the ADC frame, send one command frame; one thread, no ROS):
  what python-can's udp_multicast costs alone, the floor of any Python loop on this bus.
Conditions: CPU load (none / one busy loop per core started here, or a lockstep drop_trial beside it) x
priority (normal / SCHED_FIFO: the loop's ``realtime_priority`` parameter, or ``chrt -f`` for the nodes that
have none; the emulator under ``chrt -f 45`` as the motors' hardware). The ADC board runs at SCHED_FIFO 60 in
every condition (it is hardware; its pacing is not under test). ``uptime`` is recorded before and after
every run: the machine may be shared.

Where the time goes: the stack's own sample -> command-frames time (its /diagnostics ``loop``), the CAN
driver's command -> frame times (its /diagnostics), the floor row, and the ADC board's own send cost.

    scripts/bench bench/robot_path.py [--duration 60] [--rate 1000] [--layouts stack nodes floor]
                                      [--loads none busy] [--priorities normal fifo] [--odrive target]

Writes bench/results/robot_path.{md,json}. Runs inside a loopback-only network namespace with a multicast
route (scripts/bench makes one; run directly, it re-executes itself under ``unshare -n``).
"""
from __future__ import annotations

import argparse
import bisect
import datetime
import json
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))
from bench_support import busy_load, write_report  # noqa: E402
# bench/can_motor_driver.py shares the package's name: keep bench/ off the path for the imports below.
sys.path[:] = [p for p in sys.path if Path(p or '.').resolve() != Path(__file__).resolve().parent]

from leg_common.testing import free_udp_port  # noqa: E402

# The buses' groups are the config's; the ports are free ones below the ephemeral range (the config's
# 43113 / 43114, python-can's default and the next, can be held by any process's port-0 socket).
ADC_GROUP, ADC_PORT = '239.74.163.3', free_udp_port()      # the ADC board's bus (config: can.channel)
MOTOR_GROUP, MOTOR_PORT = '239.74.163.2', free_udp_port()  # the motors' bus (config: bus.channel)
RT_LOOP, RT_EMULATOR, RT_BOARD = 50, 45, 60       # SCHED_FIFO priorities: loop, motors, ADC board
STANDING_VOLTS = 0.200        # [V] ~17.5 N standing load (Eq. 14), below the 40 N touchdown threshold
CODES = 100                   # the raw count carries k % CODES (+0.1 V at most): each frame identifiable
SETTLE = 2.0                  # [s] frames sent after the load started, before the measured window
FIRMWARE_TIMEOUT = 1.0        # [s] motors' CAN timeout: a stalled emulator is not what is measured here
LAYOUT_NAMES = {'stack': 'leg_buffer_stack (one process)', 'nodes': 'three processes over DDS',
                'floor': 'python-can alone (floor)'}


# ---- helper processes: the ADC board and the bare python-can loop ---------------------------------
def set_fifo(priority: int) -> None:
    if priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))


def adc_format():
    """The ADC frame layout of the installed config (the driver's own defaults)."""
    from force_sensor_driver.can_adc import AdcFrameFormat
    from force_sensor_driver.parameters import CONFIG_FILES
    from leg_common.params_file import config_path, node_parameters
    p = node_parameters([config_path(name) for name in CONFIG_FILES], 'force_sensor_driver')
    return AdcFrameFormat(p['can.frame_id'], p['can.extended_id'], p['can.byte_offset'], p['can.data_type'],
                          p['can.byte_order'], p['can.scale'], p['can.voltage_offset'])


def run_board(args) -> int:
    """The ADC board: one frame every 1/rate s on absolute deadlines; the wall time before each send
    and its code go to ``--log`` (also on SIGTERM)."""
    import can
    set_fifo(args.priority)
    frame_format = adc_format()
    bus = can.Bus(interface='udp_multicast', channel=ADC_GROUP, port=ADC_PORT, fd=False)
    messages = [can.Message(arbitration_id=frame_format.frame_id, is_extended_id=frame_format.extended_id,
                            data=frame_format.encode(STANDING_VOLTS + code * frame_format.scale))
                for code in range(CODES)]
    stopped = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopped.set())
    period = 1e9 / args.rate
    count = int(round(args.seconds * args.rate))
    sent = []
    start = time.monotonic_ns() + 20_000_000
    try:
        for k in range(count):
            if stopped.is_set():
                break
            delay = (start + k * period - time.monotonic_ns()) * 1e-9
            if delay > 0:
                time.sleep(delay)
            sent.append(time.time_ns())
            bus.send(messages[k % CODES])
    finally:
        bus.shutdown()
        Path(args.log).write_text(json.dumps(sent))
    return 0


def run_floor(args) -> int:
    """The bare python-can loop: every ADC frame -> one MIT command frame (zero velocity, hold kd)."""
    import can

    from can_motor_driver.protocols import mit
    set_fifo(args.priority)
    frame_format = adc_format()
    adc = can.Bus(interface='udp_multicast', channel=ADC_GROUP, port=ADC_PORT, fd=False)
    motors = can.Bus(interface='udp_multicast', channel=MOTOR_GROUP, port=MOTOR_PORT, fd=False)
    command = can.Message(arbitration_id=1, is_extended_id=False,
                          data=mit.encode_command(mit.MitCommand(0.0, 0.0, 0.0, 1.0, 0.0), mit.AK80_9))
    stopped = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopped.set())
    signal.signal(signal.SIGINT, lambda *_: stopped.set())
    print('floor ready', flush=True)
    try:
        while not stopped.is_set():
            message = adc.recv(timeout=0.1)
            if message is not None and frame_format.matches(message.arbitration_id, message.is_extended_id):
                frame_format.decode(message.data)
                motors.send(command)
    finally:
        adc.shutdown()
        motors.shutdown()
    return 0


# ---- the tap ----------------------------------------------------------------------------------------
class Tap:
    """Every datagram on one group with its kernel receive time; decoded after the run (cheap while it
    runs: a busy tap must not load the machine it measures)."""

    def __init__(self, group: str, port: int):
        from can.interfaces.udp_multicast.bus import GeneralPurposeUdpMulticastBus
        from can_motor_driver.bus import RECEIVE_BUFFER
        import socket
        self._bus = GeneralPurposeUdpMulticastBus(group, port, 1)
        for option in (getattr(socket, 'SO_RCVBUFFORCE', None), socket.SO_RCVBUF):
            try:
                self._bus._socket.setsockopt(socket.SOL_SOCKET, option, 4 * RECEIVE_BUFFER)
                break
            except (OSError, TypeError):
                continue
        self.datagrams: list[tuple[float, bytes]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        append = self.datagrams.append
        while not self._stop.is_set():
            result = self._bus.recv(0.05)
            if result is not None:
                append((result[2], result[0]))

    def frames(self, start: float, end: float):
        """(kernel time [s], can.Message) received in [start, end]."""
        from can.interfaces.udp_multicast.utils import unpack_message
        return [(t, unpack_message(data)) for t, data in list(self.datagrams) if start <= t <= end]

    def recent_commands(self, seconds: float, ids, protocol: str) -> int:
        """Command frames with one of ``ids`` received in the last ``seconds``."""
        from can.interfaces.udp_multicast.utils import unpack_message
        since = time.time() - seconds
        return sum(1 for t, data in list(self.datagrams)[-2000:]
                   if t > since and is_command(unpack_message(data), ids, protocol))

    def clear(self):
        self.datagrams.clear()

    def close(self):
        self._stop.set()
        self._thread.join(2)
        self._bus.shutdown()


def command_ids(protocol: str) -> frozenset[int]:
    """Arbitration ids of the motors' command frames (both joints, motor ids 1 and 2)."""
    from can_motor_driver.protocols import odrive
    if protocol == 'mit':
        return frozenset((1, 2))
    return frozenset(odrive.arbitration_id(node, cmd) for node in (1, 2)
                     for cmd in (odrive.SET_INPUT_VEL, odrive.SET_INPUT_TORQUE, odrive.SET_CONTROLLER_MODE))


def hip_command_ids(protocol: str) -> frozenset[int]:
    from can_motor_driver.protocols import odrive
    if protocol == 'mit':
        return frozenset((1,))
    return frozenset(odrive.arbitration_id(1, cmd) for cmd in (odrive.SET_INPUT_VEL, odrive.SET_INPUT_TORQUE))


def is_command(message, ids, protocol) -> bool:
    if message.arbitration_id not in ids or message.is_extended_id:
        return False
    if protocol == 'mit':
        from can_motor_driver.protocols import mit
        return len(message.data) == 8 and mit.special_frame(bytes(message.data)) is None
    return True


# ---- one run ----------------------------------------------------------------------------------------
def cpu_seconds(pid: int) -> float:
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return float('nan')
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def uptime() -> str:
    return subprocess.run(['uptime'], capture_output=True, text=True).stdout.split('load average:')[-1].strip()


def write_params(path: Path, protocol: str, realtime: bool) -> None:
    import yaml
    priority = RT_LOOP if realtime else 0
    document = {
        'force_sensor_driver': {'ros__parameters': {
            'source': 'can', 'can': {'interface': 'udp_multicast', 'channel': ADC_GROUP, 'port': ADC_PORT}}},
        'can_motor_driver': {'ros__parameters': {
            'bus': {'interface': 'udp_multicast', 'channel': MOTOR_GROUP, 'port': MOTOR_PORT},
            'motors': {'protocol': [protocol, protocol]},
            'safety': {'firmware_timeout': FIRMWARE_TIMEOUT, 'enable_timeout': 1.0},
            'enable_on_start': True, 'realtime_priority': priority}},
        'can_motor_emulator': {'ros__parameters': {'emulator': {'firmware_timeout': FIRMWARE_TIMEOUT}}},
        'leg_buffer_stack': {'ros__parameters': {'motor_driver': True, 'realtime_priority': priority}},
    }
    path.write_text(yaml.safe_dump(document))


class Load:
    """The CPU load beside the loop: ``busy`` (one spinning process per core) or ``drop_trial``
    (lockstep drop trials, one after the other, in their own ROS domains)."""

    def __init__(self, kind: str, log_dir: Path):
        self.kind, self.log_dir = kind, log_dir
        self.processes: list = []
        self._stop = threading.Event()
        self._thread = None
        self._busy = None

    def start(self) -> None:
        if self.kind == 'busy':
            self._busy = busy_load()
            self._busy.__enter__()
        elif self.kind == 'drop_trial':
            self._thread = threading.Thread(target=self._trials, daemon=True)
            self._thread.start()

    def _trials(self) -> None:
        from leg_common.processes import NodeProcess
        n = 0
        while not self._stop.is_set():
            trial = NodeProcess(['drop_trial', '--strategies', 'velocity_planning', '--domain-base', '200',
                                 '--output', str(self.log_dir / f'load_trials_{n}')], dict(os.environ),
                                self.log_dir / f'load_trial_{n}.log')
            self.processes.append(trial)
            while trial.poll() is None and not self._stop.is_set():
                time.sleep(0.1)
            trial.stop(signal.SIGINT, timeout=20)
            n += 1

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(30)
        if self._busy is not None:
            self._busy.__exit__(None, None, None)
            self._busy = None
        for process in self.processes:
            if isinstance(process, subprocess.Popen):
                process.kill()
                process.wait()
        self.processes.clear()


class Diagnostics:
    """The latest /diagnostics values per status name."""

    def __init__(self, domain: int):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('robot_path_bench', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latest: dict[str, dict] = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on, 50)

    def _on(self, message) -> None:
        for status in message.status:
            self.latest[status.name] = {'level': int.from_bytes(status.level, 'little')
                                        if isinstance(status.level, bytes) else int(status.level),
                                        'message': status.message,
                                        **{kv.key: kv.value for kv in status.values}}

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def find(statuses: dict, suffix: str) -> dict:
    return next((v for k, v in statuses.items() if k.endswith(suffix)), {})


def number(values: dict, key: str) -> float:
    try:
        return float(values[key])
    except (KeyError, ValueError):
        return float('nan')


def board(args, log: Path, seconds: float) -> list[str]:
    """The ADC board's command line."""
    return [sys.executable, str(Path(__file__).resolve()), '--role', 'board', '--rate', str(args.rate),
            '--seconds', str(seconds), '--priority', str(RT_BOARD), '--log', str(log), *bus_ports()]


def bus_ports() -> list[str]:
    """A child role's arguments naming this process's bus ports (a child would pick others)."""
    return ['--bus-ports', str(ADC_PORT), str(MOTOR_PORT)]


def run(layout: str, protocol: str, load_kind: str, realtime: bool, args, domain: int, log_dir: Path) -> dict:
    from leg_common.processes import NodeProcess, clean_shared_memory, ros_env

    label = f'{layout}-{protocol}-{load_kind}-{"fifo" if realtime else "normal"}'
    run_dir = log_dir / label
    run_dir.mkdir(parents=True, exist_ok=True)
    env = ros_env(domain, run_dir / 'ros')
    params = run_dir / 'params.yaml'
    write_params(params, protocol, realtime)
    fifo = ['chrt', '-f', str(RT_LOOP)] if realtime else []
    uptime_before = uptime()
    taps = Tap(ADC_GROUP, ADC_PORT), Tap(MOTOR_GROUP, MOTOR_PORT)
    diagnostics = Diagnostics(domain)
    processes: dict[str, NodeProcess] = {}
    load = Load(load_kind, run_dir)
    ids = command_ids(protocol)
    result: dict = {'layout': layout, 'protocol': protocol, 'load': load_kind,
                    'priority': f'SCHED_FIFO {RT_LOOP}' if realtime else 'normal', 'uptime_before': uptime_before}
    try:
        ros = ['--ros-args', '--params-file', str(params)]
        if layout != 'floor':
            emulator_prefix = ['chrt', '-f', str(RT_EMULATOR)] if realtime else []
            processes['emulator'] = emulator = NodeProcess(
                [*emulator_prefix, 'can_motor_emulator', '--params-file', str(params)], env, run_dir / 'emulator.log')
            deadline = time.monotonic() + 30
            while 'ready' not in emulator.output():
                if emulator.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f'emulator did not start: {emulator.output()[-2000:]}')
                time.sleep(0.05)
        if layout == 'stack':
            processes['leg_buffer_stack'] = NodeProcess(['leg_buffer_stack', *ros], env, run_dir / 'stack.log')
        elif layout == 'nodes':
            processes['can_motor_driver'] = NodeProcess(['can_motor_driver', *ros], env, run_dir / 'driver.log')
            processes['buffer_controller'] = NodeProcess([*fifo, 'buffer_controller', *ros], env,
                                                         run_dir / 'controller.log')
            processes['force_sensor_driver'] = NodeProcess([*fifo, 'force_sensor_driver', *ros], env,
                                                           run_dir / 'force.log')
        else:
            processes['floor'] = NodeProcess(
                [sys.executable, str(Path(__file__).resolve()), '--role', 'floor',
                 '--priority', str(RT_LOOP if realtime else 0), *bus_ports()], env, run_dir / 'floor.log')
        # Warm-up: ADC frames until command frames come back (DDS matched, motors enabled).
        processes['warm-up board'] = warm = NodeProcess(board(args, run_dir / 'warmup.json', 120.0), env,
                                                        run_dir / 'warmup.log')
        started = time.monotonic()
        ready_at = None
        while True:
            diagnostics.spin_for(0.25)
            for name, process in processes.items():
                if process.poll() is not None:
                    raise RuntimeError(f'{name} exited: {process.output()[-3000:]}')
            # Answers, not the driver's own holds (100 Hz per motor): most ADC frames answered.
            answered = taps[1].recent_commands(0.3, hip_command_ids(protocol), protocol)
            if answered >= 0.5 * args.rate * 0.3 and ready_at is None:
                ready_at = time.monotonic()
            if ready_at is not None and time.monotonic() - ready_at > 1.0:
                break
            if time.monotonic() - started > args.start_timeout:
                raise RuntimeError(f'ADC frames not answered {args.start_timeout:g} s after the start '
                                   f'(frames per second, ADC / command: {timeline(taps, protocol, ids)}): '
                                   + ' | '.join(p.output()[-1500:] for p in processes.values()))
        result['start_up_s'] = time.monotonic() - started
        del processes['warm-up board']
        warm.stop(signal.SIGTERM)
        load.start()
        seconds = SETTLE + args.duration
        log = run_dir / 'board.json'
        cpu_pids = {name: p.pid for name, p in processes.items()}
        processes['board'] = main_board = NodeProcess(board(args, log, seconds), env, run_dir / 'board.log')
        diagnostics.spin_for(SETTLE)
        cpu0 = {name: cpu_seconds(pid) for name, pid in cpu_pids.items()}
        wall0 = time.monotonic()
        while main_board.poll() is None:
            diagnostics.spin_for(0.2)
        del processes['board']
        wall = time.monotonic() - wall0
        cpu = {name: (cpu_seconds(pid) - cpu0[name]) / wall for name, pid in cpu_pids.items()}
        load.stop()
        diagnostics.spin_for(1.3)      # the loop's report after the last frame: its ring holds the window's end
        result['uptime_after'] = uptime()
        sent = json.loads(log.read_text())
        result.update(analyse(taps, sent, args, protocol, ids))
        result['cpu_fraction'] = cpu
        statuses = dict(diagnostics.latest)
        result['diagnostics'] = statuses
        loop, commands = find(statuses, 'loop'), find(statuses, ': commands')
        result['in_process_us'] = {q: number(loop, f'sample_to_command_{q}_us') for q in ('p50', 'p99', 'max')}
        result['driver_callback_to_frame_ms'] = {q: number(commands, f'callback_to_frame_{q}_ms')
                                                 for q in ('p50', 'p99', 'max')}
        result['driver_command_to_frame_ms'] = {q: number(commands, f'command_to_frame_{q}_ms')
                                                for q in ('p50', 'p99', 'max')}
        controller = find(statuses, 'buffer_controller: controller') or find(statuses, 'controller')
        result['controller'] = {k: controller.get(k) for k in ('phase', 'fault_recoveries') if k in controller}
        result['loop_problems'] = {k: v for k, v in loop.items() if k.endswith('_problem')}
    finally:
        load.stop()
        for name in reversed(list(processes)):
            processes[name].stop(signal.SIGINT, timeout=15)
        diagnostics.close()
        for tap in taps:
            tap.close()
        clean_shared_memory()
    return result


def timeline(taps, protocol: str, ids, seconds: int = 10) -> str:
    """ADC and command frames per second over the last ``seconds`` (why a start-up failed)."""
    from can.interfaces.udp_multicast.utils import unpack_message
    now = time.time()
    bins = [[0, 0] for _ in range(seconds)]
    for which, tap in enumerate(taps):
        for t, data in list(tap.datagrams):
            k = int(now - t)
            if k < seconds and (which == 0 or is_command(unpack_message(data), ids, protocol)):
                bins[seconds - 1 - k][which] += 1
    return ' '.join(f'{a}/{c}' for a, c in bins)


def analyse(taps, sent: list[int], args, protocol: str, ids) -> dict:
    """Pair every measured ADC frame with the first command frame after it (see the module doc)."""
    import numpy as np

    from bench_support import latency_stats
    frame_format = adc_format()
    if len(sent) <= int(round(SETTLE * args.rate)):
        raise RuntimeError(f'the ADC board sent {len(sent)} frames only')
    first = sent[0] * 1e-9 - 0.01
    adc = [(t, m) for t, m in taps[0].frames(first, sent[-1] * 1e-9 + 0.05)
           if frame_format.matches(m.arbitration_id, m.is_extended_id)]
    adc_times = np.array([t for t, _ in adc])
    codes = [round((frame_format.decode(m.data) - STANDING_VOLTS) / frame_format.scale) for _, m in adc]
    tapped_all = len(adc) == len(sent) and all(c == k % CODES for k, c in enumerate(codes))
    send_cost_us = (adc_times - np.array(sent[:len(adc)]) * 1e-9) * 1e6 if tapped_all else np.array([])
    skip = int(round(SETTLE * args.rate))            # the load's ramp, not measured
    window = adc_times[skip:]
    if window.size == 0:
        raise RuntimeError(f'none of the {len(sent)} ADC frames reached the tap')
    motor = taps[1].frames(window[0] - 0.01, window[-1] + 0.2) if window.size else []
    hips = hip_command_ids(protocol)
    commands = np.array([t for t, m in motor if is_command(m, ids, protocol)])
    hip_count = sum(1 for t, m in motor if m.arbitration_id in hips and is_command(m, ids, protocol)
                    and window[0] <= t <= window[-1] + 0.2)
    latencies, missed = [], 0
    period = 1.0 / args.rate
    for k, t in enumerate(window):
        following = window[k + 1] if k + 1 < window.size else t + period
        j = bisect.bisect_left(commands, t)
        if j < commands.size and commands[j] < following:
            latencies.append((commands[j] - t) * 1e3)
        else:
            missed += 1
    lost = max(0, int(window.size) - hip_count)
    intervals = np.diff(window) * 1e3
    return {
        'adc_frames': int(window.size), 'adc_frames_sent': len(sent) - skip, 'every_adc_frame_tapped': tapped_all,
        'latency_ms': latency_stats(latencies), 'missed': missed, 'lost': lost, 'late': max(0, missed - lost),
        'over_1ms': int(sum(1 for v in latencies if v > 1.0)),
        'hip_command_frames': hip_count,
        'board_send_cost_us': {'p50': float(np.percentile(send_cost_us, 50)) if send_cost_us.size else None,
                               'p99': float(np.percentile(send_cost_us, 99)) if send_cost_us.size else None},
        'board_interval_ms': {'p1': float(np.percentile(intervals, 1)), 'p99': float(np.percentile(intervals, 99)),
                              'max': float(intervals.max())} if intervals.size else {},
    }


# ---- the report -------------------------------------------------------------------------------------
def fmt(value, digits=3) -> str:
    try:
        value = float(value)
    except (TypeError, ValueError):
        return '-'
    return '-' if value != value else f'{value:.{digits}f}'


def report(results: list[dict], args, started: str, load_before: str, load_after: str, argv: list[str]) -> str:
    command = 'scripts/bench bench/robot_path.py ' + ' '.join(shlex.quote(a) for a in argv)
    lines = [
        '# The robot path: ADC frame in -> motor command frame out', '',
        f'{started}, revision {revision()}, {os.cpu_count()} cores; machine load (uptime 1/5/15 min) '
        f'{load_before} at the start, {load_after} at the end (the machine may be shared: every row has its '
        'own).', '', f'Command: `{command}`', '',
        f'ADC frames at {args.rate:g} Hz for {args.duration:g} s per row (after {SETTLE:g} s with the load '
        'running), python-can udp_multicast buses in a loopback-only netns (ADC board '
        f'{ADC_GROUP}:{ADC_PORT}, motors {MOTOR_GROUP}:{MOTOR_PORT}), can_motor_emulator as the motors. '
        'Latency = kernel receive time of the first command frame after an ADC frame - that of the ADC frame; '
        'missed = no command frame before the next ADC frame (late: answered after it; lost: never).', '',
        '| layout | protocol | CPU load | priority | ADC frames | p50 [ms] | p99 [ms] | max [ms] | missed '
        '(late / lost) | in-process sample -> frames p50 / p99 / max [µs] | driver command -> frame p50 / p99 '
        '[ms] | CPU of the loop | uptime before -> after |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results:
        if 'error' in r:
            lines.append(f"| {LAYOUT_NAMES[r['layout']]} | {r['protocol']} | {r['load']} | {r['priority']} | "
                         f"FAILED: {r['error'][:200]} |||||||||")
            continue
        lat = r['latency_ms']
        inproc = r['in_process_us']
        driver = r['driver_command_to_frame_ms']
        cpu = sum(v for v in r['cpu_fraction'].values() if v == v and True) - r['cpu_fraction'].get('emulator', 0)
        lines.append(
            f"| {LAYOUT_NAMES[r['layout']]} | {r['protocol']} | {r['load']} | {r['priority']} | {r['adc_frames']} | "
            f"{fmt(lat['p50_ms'])} | {fmt(lat['p99_ms'])} | {fmt(lat['max_ms'], 2)} | {r['missed']} "
            f"({r['late']} / {r['lost']}) | {fmt(inproc['p50'], 0)} / {fmt(inproc['p99'], 0)} / "
            f"{fmt(inproc['max'], 0)} | {fmt(driver['p50'])} / {fmt(driver['p99'])} | {100 * cpu:.0f} % | "
            f"{r['uptime_before']} -> {r['uptime_after']} |")
    lines += ['', 'Targets (realtime priority under the CPU load, 1 kHz): p50 <= 0.3 ms, p99 <= 1 ms, 0 missed.']
    for r in results:
        if 'error' in r or r['priority'] == 'normal' or r['load'] == 'none' or r['layout'] == 'floor':
            continue
        lat = r['latency_ms']
        verdict = [('p50 <= 0.3 ms', lat['p50_ms'] <= 0.3), ('p99 <= 1 ms', lat['p99_ms'] <= 1.0),
                   ('0 missed', r['missed'] == 0)]
        r['targets'] = {name: ok for name, ok in verdict}
        lines.append(f"- {LAYOUT_NAMES[r['layout']]}, {r['protocol']}: "
                     + ', '.join(f"{name} {'PASS' if ok else 'FAIL'}" for name, ok in verdict))
    board_costs = [r['board_send_cost_us']['p50'] for r in results if 'error' not in r
                   and r['board_send_cost_us']['p50'] is not None]
    lines += ['', 'Columns: "in-process" is the stack\'s own /diagnostics (`loop`: from the force driver\'s '
              'callback to the command frames sent, last 10,000 samples); "driver command -> frame" is '
              'can_motor_driver\'s (from the rmw receive time of the command message in the three-process '
              'layout, last 5,000). CPU of the loop = the loop\'s processes (not the emulator) in cores. '
              f'The ADC board\'s own python-can send (wall time before send() -> the frame\'s kernel time on '
              f'the tap): p50 {fmt(min(board_costs) if board_costs else None, 0)}-'
              f'{fmt(max(board_costs) if board_costs else None, 0)} µs over the rows. '
              'Every row\'s full figures (CPU per process, /diagnostics, board pacing) are in robot_path.json.']
    return '\n'.join(lines) + '\n'


def revision() -> str:
    return subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True, text=True, cwd=ROOT,
                          check=False).stdout.strip()


def isolated() -> bool:
    from can_motor_driver.bus import non_loopback_interfaces_up
    routes = subprocess.run(['ip', 'route', 'show', 'table', 'all'], capture_output=True, text=True).stdout
    return not non_loopback_interfaces_up() and '224.0.0.0/4 dev lo' in routes


def reexec_in_netns() -> None:
    if os.environ.get('ROBOT_PATH_IN_NETNS'):
        sys.exit('robot_path: still not isolated inside the network namespace; giving up')
    setup = 'ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; '
    command = ' '.join(shlex.quote(a) for a in [sys.executable, *sys.argv])
    os.environ['ROBOT_PATH_IN_NETNS'] = '1'
    os.execvp('unshare', ['unshare', '-n', 'sh', '-c', setup + 'exec ' + command])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=60.0, help='[s] measured per row')
    parser.add_argument('--rate', type=float, default=1000.0, help='[Hz] ADC frames')
    parser.add_argument('--layouts', nargs='+', default=['stack', 'nodes', 'floor'], choices=tuple(LAYOUT_NAMES))
    parser.add_argument('--loads', nargs='+', default=['none', 'busy'], choices=('none', 'busy', 'drop_trial'))
    parser.add_argument('--priorities', nargs='+', default=['normal', 'fifo'], choices=('normal', 'fifo'))
    parser.add_argument('--protocol', default='mit', choices=('mit', 'odrive'), help='motors of every row')
    parser.add_argument('--odrive', default='target', choices=('target', 'all', 'none'),
                        help='ODrive rows too: under the target condition (SCHED_FIFO + load), all, none')
    parser.add_argument('--floor-duration', type=float, default=20.0, help='[s] at most, for the floor rows')
    parser.add_argument('--start-timeout', type=float, default=90.0, help='[s] for the first answers')
    parser.add_argument('--output-name', default='robot_path')
    parser.add_argument('--role', choices=('bench', 'board', 'floor'), default='bench', help=argparse.SUPPRESS)
    parser.add_argument('--seconds', type=float, default=0.0, help=argparse.SUPPRESS)
    parser.add_argument('--priority', type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument('--log', default='', help=argparse.SUPPRESS)
    parser.add_argument('--bus-ports', nargs=2, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.bus_ports:          # a child role: the bench's ports
        global ADC_PORT, MOTOR_PORT
        ADC_PORT, MOTOR_PORT = args.bus_ports
    if args.role == 'board':
        return run_board(args)
    if args.role == 'floor':
        return run_floor(args)
    if not isolated():
        reexec_in_netns()
    argv = sys.argv[1:]
    log_dir = Path(tempfile.mkdtemp(prefix='robot_path_'))
    os.environ.update({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_LOG_DIR': str(log_dir / 'ros')})
    started = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    load_before = uptime()
    rows = []
    for load in args.loads:
        for priority in args.priorities:
            target = load != 'none' and priority == 'fifo'
            protocols = [args.protocol]
            if args.protocol == 'mit' and (args.odrive == 'all' or (args.odrive == 'target' and target)):
                protocols.append('odrive')
            for protocol in protocols:
                for layout in args.layouts:
                    if layout == 'floor' and protocol != protocols[0]:
                        continue            # the floor sends one fixed frame: the protocol changes nothing
                    rows.append((layout, protocol, load, priority == 'fifo'))
    results = []
    for n, (layout, protocol, load, realtime) in enumerate(rows):
        duration = min(args.duration, args.floor_duration) if layout == 'floor' else args.duration
        row_args = argparse.Namespace(**{**vars(args), 'duration': duration})
        print(f'[{n + 1}/{len(rows)}] {layout} {protocol} load={load} {"fifo" if realtime else "normal"} '
              f'({duration:g} s; uptime {uptime()})', flush=True)
        try:
            result = run(layout, protocol, load, realtime, row_args, 120 + n % 60, log_dir)
        except Exception as error:    # noqa: BLE001 - a failed row is reported, the others still run
            result = {'layout': layout, 'protocol': protocol, 'load': load,
                      'priority': f'SCHED_FIFO {RT_LOOP}' if realtime else 'normal', 'error': str(error)}
        result['duration_s'] = duration
        lat = result.get('latency_ms', {})
        print(f"    p50 {fmt(lat.get('p50_ms'))} ms, p99 {fmt(lat.get('p99_ms'))} ms, max {fmt(lat.get('max_ms'))} ms, "
              f"missed {result.get('missed', '-')} {result.get('error', '')}", flush=True)
        results.append(result)
    text = report(results, args, started, load_before, uptime(), argv)
    print(text)
    write_report(args.output_name, text, {
        'date_utc': started, 'git_revision': revision(), 'command': argv, 'duration_s': args.duration,
        'rate_hz': args.rate, 'uptime_start': load_before, 'logs': str(log_dir),
        'targets': {'p50_ms': 0.3, 'p99_ms': 1.0, 'missed': 0}, 'rows': results})
    return 0 if all('error' not in r for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())
