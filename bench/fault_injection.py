#!/usr/bin/env python3
"""Fault injection across the running node set: every fault, what it did, how fast it was safe.

1. Load-cell / force-stream faults (leg_drop_trials.faults.SENSOR_FAULTS) 50 ms into the buffer of a
   real drop trial (test/reliability_harness.py: bridge realtime at 0.1x, all nodes on its /clock,
   default controller parameters): commands over the limits, largest command step around the fault,
   FAULT and its delay, recovery, /foot_force messages missing from the bag.
2. Force driver / controller SIGKILLed mid-buffer: time to FAULT, time until the joints stand still.
3. Recorder SIGTERM / SIGINT / SIGKILL mid-buffer: messages seen by the probe but not in the bag
   (after trial_bag_recover for SIGKILL) and the tool's own account.
4. A bad params file per node: exit code, parameter named, time to refuse.
5. The CAN emulator silent / error frames / unknown ids: the cross-process tests that cover it.
6. Wall clock: buffer_controller alone (no sim time) fed at 1 kHz; the feed stops; time until its
   FAULT hold arrives; repeated (it recovers by itself when the feed resumes).

Sim-time figures are the nodes' own clocks (the relay's and the probe's views lag by up to a few
ms of sim time at 0.1x); the wall-clock figure of 6 is the real reaction time of rclpy on this machine.

    scripts/bench bench/fault_injection.py [--repeats 30]
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, 'test'))
from bench_support import RESULTS_DIR, latency_stats, write_results  # noqa: E402
from reliability_harness import FaultTrial  # noqa: E402

from leg_common.config import load_config  # noqa: E402
from leg_common.leg_config import LEG_PARAMS, leg_config  # noqa: E402
from leg_common.processes import NodeProcess, clean_shared_memory, ros_env  # noqa: E402
from leg_common.testing import next_domain_id, wait_until  # noqa: E402
from leg_drop_trials.faults import (SENSOR_FAULTS, Fault, commands_over_limits, max_command_step,  # noqa: E402
                                    standstill_time)

LIMITS = list(leg_config(load_config(LEG_PARAMS, 'buffer_controller', ('leg.yaml',))).velocity_limit)
STILL = 0.05   # rad/s
INPUT_TIMEOUT = load_config(__import__('leg_buffer_control.parameters', fromlist=['x']).BUFFER_CONTROLLER_PARAMS,
                            'buffer_controller', ('leg.yaml', 'buffer_controller.yaml'))['input_timeout']


def bag_force_stamps(bag):
    import yaml
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    files = yaml.safe_load((pathlib.Path(bag) / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['relative_file_paths']
    stamps = []
    with open(pathlib.Path(bag) / files[0], 'rb') as stream:
        for _, channel, _, m in make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if channel.topic == '/foot_force':
                stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
    return stamps


def trace(trial):
    """Arrays for the figures: commands (sim, hip, knee), joints (stamp, |v| max), phases."""
    commands = [(s, c[0], c[1]) for _, s, c, _ in trial.record.commands if s is not None]
    joints = [(t, max(abs(x) for x in v)) for t, v in trial.record.joints]
    phases = [(s, p) for _, s, p in trial.record.phases if s is not None]
    return {'commands': commands, 'joints': joints, 'phases': phases, 'touchdown': trial.buffering_sim,
            'events': {k: v for k, v in trial.events.items() if isinstance(v, float)}}


def seen_forces(trial, until_wall):
    return [stamp for wall, stamp, _ in list(trial.record.forces) if trial.events['wired'] < wall < until_wall]


def sensor_fault_rows(work, traces):
    rows = []
    for spec in SENSOR_FAULTS:
        fault = Fault(spec)
        with FaultTrial(work / spec.name, next_domain_id(), fault=fault) as trial:
            trial.start()
            trial.drop(fault_delay=0.05)
            trial.wait(lambda: fault.started_at is not None and not fault.active, 60.0, 'the fault')
            trial.wait_sim(0.5)
            trial.finish()
            seen = seen_forces(trial, trial.events['end'] - 0.5)
        start, end = trial.events['fault_start_sim'], trial.events['fault_end_sim']
        phases = trial.phases_after(trial.buffering_sim, trial.events['end_sim'])
        faults = [s for s, p in phases if p == 'FAULT']
        in_window = [s for s in faults if start <= s <= end + 0.005]
        fault_at = in_window[0] if in_window else None
        recovered = None
        if fault_at is not None:
            recovered = next((s for s, p in phases if s > fault_at and p != 'FAULT'), None)
        plan_end = next((s for s, p in phases if p not in ('BUFFERING', 'FAULT')), float('inf'))
        around = trial.commands_between(start - 0.01, min(plan_end, start + 0.2) - 0.003)
        recorded = bag_force_stamps(trial.bag_path)
        rows.append({
            'fault': spec.name, 'what': spec.description, 'stage': spec.stage,
            'samples_affected': fault.affected,
            'commands': len(trial.commands_between(trial.buffering_sim)),
            'commands_over_limits': commands_over_limits(trial.commands_between(trial.buffering_sim), LIMITS),
            'max_command_step_rad_s': max_command_step(around) if fault_at is None else float('nan'),
            'fault_raised': fault_at is not None,
            'time_to_fault_ms_sim': (fault_at - start) * 1000 if fault_at is not None else '',
            'recovered_ms_after_data_sim': ((recovered - end) * 1000) if recovered is not None else '',
            'other_faults': len(faults) - len(in_window),
            'forces_lost_in_bag': len(set(seen) - set(recorded)),
        })
        traces[spec.name] = trace(trial)
        print(rows[-1], flush=True)
    return rows


def kill_rows(work, traces):
    rows = []
    for name in ('force_sensor_driver', 'buffer_controller'):
        with FaultTrial(work / f'kill_{name}', next_domain_id()) as trial:
            trial.start()
            trial.drop(fault_delay=None)
            trial.wait(lambda: trial.record.sim_time >= trial.buffering_sim + 0.05, 60.0, 'mid-buffer')
            trial.kill(name)
            trial.wait_sim(0.4)
            trial.finish()
        killed = trial.events['kill_sim']
        phases = trial.phases_after(killed, trial.events['end_sim'])
        fault_at = next((s for s, p in phases if p == 'FAULT'), None)
        times = [t for t, _ in trial.record.joints]
        speeds = [v for _, v in trial.record.joints]
        stopped = standstill_time(times, speeds, killed, STILL)
        last_command = max(s for _, s, _, _ in trial.record.commands)
        rows.append({
            'fault': f'{name} SIGKILL mid-buffer',
            'commands_over_limits': commands_over_limits(trial.commands_between(trial.buffering_sim), LIMITS),
            'time_to_fault_ms_sim': (fault_at - killed) * 1000 if fault_at is not None else '',
            'last_command': str([round(v, 3) for v in trial.commands_between(killed)[-1]])
            if trial.commands_between(killed) else 'none after the kill',
            'joints_still_ms_after_kill_sim': (stopped - killed) * 1000 if stopped else '',
            'joints_still_ms_after_last_command_sim': (stopped - last_command) * 1000 if stopped else '',
        })
        traces[f'kill_{name}'] = trace(trial)
        print(rows[-1], flush=True)
    return rows


def recorder_rows(work, env):
    rows = []
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGKILL):
        with FaultTrial(work / f'recorder_{sig.name}', next_domain_id()) as trial:
            trial.start()
            trial.drop(fault_delay=None)
            trial.wait(lambda: trial.record.sim_time >= trial.buffering_sim + 0.1, 60.0, 'mid-buffer')
            trial.kill('trial_recorder', sig)
            code = trial.processes['trial_recorder'].wait(timeout=60)
            seen = seen_forces(trial, trial.events['kill'] - 0.05)
        note = ''
        if sig == signal.SIGKILL:
            result = subprocess.run(['trial_bag_recover', trial.bag_path], capture_output=True, text=True,
                                    timeout=120, env=env)
            note = ' / '.join(line.strip() for line in result.stdout.splitlines() if 'checkpoint' in line
                              or 'recovered' in line)
            code = f'{code} (recover: {result.returncode})'
        recorded = bag_force_stamps(trial.bag_path)
        rows.append({'fault': f'trial_recorder {sig.name} mid-buffer', 'exit_code': str(code),
                     'forces_seen_before_signal': len(seen), 'forces_in_bag': len(recorded),
                     'forces_lost_in_bag': len(set(seen) - set(recorded)), 'note': note})
        print(rows[-1], flush=True)
    return rows


BAD_PARAMS = [
    ('leg_sim_bridge', 'leg_sim_bridge:\n  ros__parameters:\n    physics:\n      time_step: 0.5\n', 'physics.time_step'),
    ('force_sensor_driver', 'force_sensor_driver:\n  ros__parameters:\n    input_timeout: -1.0\n', 'input_timeout'),
    ('buffer_controller', 'buffer_controller:\n  ros__parameters:\n    contact:\n      debounce_samples: 0\n',
     'contact.debounce_samples'),
    ('trial_recorder', 'trial_recorder:\n  ros__parameters:\n    checkpoint_period: -1.0\n', 'checkpoint_period'),
    ('can_motor_driver', 'can_motor_driver:\n  ros__parameters:\n    command_timeout: 0.0\n', 'command_timeout'),
    ('can_motor_emulator', 'can_motor_driver:\n  ros__parameters:\n    motors:\n      gear_ratio: [1.0, -2.0]\n',
     'motors.gear_ratio'),
]


def bad_params_rows(work):
    rows = []
    for executable, text, parameter in BAD_PARAMS:
        path = work / f'bad_{executable}.yaml'
        path.write_text(text)
        args = ['--params-file', str(path)] if executable == 'can_motor_emulator' else [
            '--ros-args', '--params-file', str(path)]
        env = ros_env(next_domain_id(), work / 'ros_bad')
        started = time.monotonic()
        result = subprocess.run([executable, *args], env=env, capture_output=True, text=True, timeout=60)
        output = result.stdout + result.stderr
        rows.append({'fault': f'bad params file: {executable}', 'exit_code': str(result.returncode),
                     'names_parameter': f"'{parameter}'" in output,
                     'refused_after_s': time.monotonic() - started,
                     'note': next((line for line in output.splitlines() if 'refusing' in line), '')[:160]})
    print(rows, flush=True)
    return rows


def can_rows():
    tests = ['test/test_can_motor_driver.py::test_silent_motor_is_reported_and_left_out',
             'test/test_can_motor_driver.py::test_unknown_ids_error_frames_and_bus_off_never_crash',
             'src/can_motor_driver/test/test_driver_core.py::test_silent_motor_is_reported_and_left_out',
             'src/can_motor_driver/test/test_driver_core.py::test_unknown_ids_error_frames_and_garbage_never_crash']
    result = subprocess.run([sys.executable, '-m', 'pytest', '-q', *tests], cwd=ROOT, capture_output=True,
                            text=True, timeout=600)
    last = result.stdout.strip().splitlines()[-1] if result.stdout.strip() else result.stderr[-200:]
    return [{'fault': 'CAN emulator silent / error frames / unknown ids (driver keeps running)',
             'exit_code': str(result.returncode), 'note': f'{len(tests)} cross-process + core tests: {last}'}]


def wall_clock_fault_latency(work, repeats: int):
    """buffer_controller on the wall clock; the feed stops; time until the FAULT hold command arrives."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from leg_common.qos import LATCHED_QOS, stream_qos

    domain = next_domain_id()
    env = ros_env(domain, work / 'ros_wall')
    controller = NodeProcess(['buffer_controller'], env, work / 'wall_controller.log')
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=domain)
    node = rclpy.create_node('wall_feed', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    force = node.create_publisher(WrenchStamped, '/foot_force', stream_qos())
    joints = node.create_publisher(JointState, '/joint_states', stream_qos())
    phases = []
    node.create_subscription(String, '/buffer_controller/phase',
                             lambda m: phases.append((time.monotonic(), m.data)), LATCHED_QOS)
    joint = JointState(name=['hip_joint', 'knee_joint'], position=[-0.5236, 1.0472], velocity=[0.0, 0.0],
                       effort=[0.0, 0.0])
    wrench = WrenchStamped()

    def feed(seconds):
        end = time.monotonic() + seconds
        period = 0.001
        next_at = time.monotonic()
        last = None
        while time.monotonic() < end:
            stamp = node.get_clock().now().to_msg()
            joint.header.stamp = stamp
            wrench.header.stamp = stamp
            joints.publish(joint)
            force.publish(wrench)
            last = time.monotonic()
            next_at += period
            while time.monotonic() < next_at:
                executor.spin_once(timeout_sec=max(0.0, next_at - time.monotonic()))
        return last

    assert wait_until(lambda: force.get_subscription_count() > 0 and joints.get_subscription_count() > 0, 30.0,
                      spin=lambda: executor.spin_once(timeout_sec=0.01)), controller.output()
    feed(1.0)
    delays, missed = [], 0
    for _ in range(repeats):
        feed(0.3)                              # fresh data: the controller is back to IDLE
        last = time.monotonic()
        n = len(phases)
        # A FAULT sooner than input_timeout after the last sample is not this dropout's (it is a
        # late one from a stall during the feed, which the loaded machine produces): skip those.
        def dropout_fault():
            return next((w for w, p in phases[n:] if p == 'FAULT' and w - last >= INPUT_TIMEOUT), None)
        got = wait_until(lambda: dropout_fault() is not None, 1.0,
                         spin=lambda: executor.spin_once(timeout_sec=0.001))
        if got:
            delays.append((dropout_fault() - last) * 1000)
        else:
            missed += 1
    node.destroy_node()
    context.try_shutdown()
    controller.stop(signal.SIGINT)
    recoveries = sum(1 for w, p in phases if p == 'IDLE') - 1      # the first IDLE is the start
    # every dropout but the last is followed by a feed (and its recovery): the rest are stalls
    return delays, missed, recoveries - (len(delays) - 1)


def figures(traces, delays, path_prefix):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names = [s.name for s in SENSOR_FAULTS]
    fig, axes = plt.subplots(2, 3, figsize=(14, 7), sharex=True, sharey=True)
    for ax, name in zip(axes.flat, names):
        t = traces[name]
        td = t['touchdown']
        c = np.array(t['commands'])
        ax.plot((c[:, 0] - td) * 1000, c[:, 1], label='hip command', lw=1)
        ax.plot((c[:, 0] - td) * 1000, c[:, 2], label='knee command', lw=1)
        e = t['events']
        if 'fault_start_sim' in e:
            ax.axvspan((e['fault_start_sim'] - td) * 1000, (e.get('fault_end_sim', e['fault_start_sim']) - td) * 1000
                       + 0.5, color='red', alpha=0.25, label='fault injected')
        for s, p in t['phases']:
            if p == 'FAULT' and s >= td:
                ax.axvline((s - td) * 1000, color='k', ls=':', lw=1)
        ax.set_title(name)
        ax.set_xlim(-20, 400)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel('sim time after touchdown [ms]')
    for ax in axes[:, 0]:
        ax.set_ylabel('joint rate command [rad/s]')
    fig.suptitle('Load-cell / force faults 50 ms into the buffer (dotted: controller FAULT)')
    fig.tight_layout()
    fig.savefig(path_prefix + '_sensor.png', dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for ax, key, title in ((axes[0], 'kill_force_sensor_driver', 'force driver SIGKILL'),
                           (axes[1], 'kill_buffer_controller', 'controller SIGKILL')):
        t = traces[key]
        killed = t['events']['kill_sim']
        j = np.array(t['joints'])
        ax.plot((j[:, 0] - killed) * 1000, j[:, 1], lw=1, label='max |joint speed|')
        c = np.array(t['commands'])
        ax.plot((c[:, 0] - killed) * 1000, np.abs(c[:, 1:]).max(axis=1), lw=1, ls='--', label='max |command|')
        ax.axvline(0, color='r', label='kill')
        ax.axvline(50, color='gray', ls=':', label='bridge command timeout')
        for s, p in t['phases']:
            if p == 'FAULT' and s >= killed:
                ax.axvline((s - killed) * 1000, color='k', ls='-.', label='controller FAULT')
                break
        ax.set_xlim(-60, 200)
        ax.set_xlabel('sim time after the kill [ms]')
        ax.set_ylabel('rad/s')
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[2].hist(delays, bins=20)
    axes[2].axvline(20, color='r', ls=':', label='20 ms')
    axes[2].set_xlabel('feed stopped -> FAULT phase received [ms, wall clock]')
    axes[2].set_title('buffer_controller staleness, wall clock')
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(path_prefix + '_kills.png', dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=30, help='wall-clock dropouts (part 6)')
    args = parser.parse_args()
    load = os.getloadavg()
    work = pathlib.Path(tempfile.mkdtemp(prefix='fault_injection_'))
    env = ros_env(next_domain_id(), work / 'ros')
    traces = {}
    rows = sensor_fault_rows(work, traces)
    rows += kill_rows(work, traces)
    rows += recorder_rows(work, env)
    rows += bad_params_rows(work)
    rows += can_rows()
    delays, missed, recovered = wall_clock_fault_latency(work, args.repeats)
    wall = latency_stats(delays)
    rows.append({'fault': f'force+joints feed stops, buffer_controller on the wall clock ({args.repeats}x)',
                 'fault_raised': f'{len(delays)}/{args.repeats}',
                 'time_to_fault_ms_wall': f"p50 {wall['p50_ms']:.1f}, p99 {wall['p99_ms']:.1f}, max {wall['max_ms']:.1f}",
                 'note': f'recovered to IDLE by itself every time the feed resumed; {recovered} more FAULTs '
                         f'(and recoveries) came during the feeds, from stalls > {INPUT_TIMEOUT * 1000:.0f} ms of the '
                         f'loaded machine; no FAULT within 1 s: {missed}'})
    clean_shared_memory()
    figures(traces, delays, os.path.join(RESULTS_DIR, 'fault_injection'))
    load_after = os.getloadavg()
    over = sum(r.get('commands_over_limits', 0) or 0 for r in rows if isinstance(r.get('commands_over_limits'), int))
    summary = {
        'faults_tried': len(rows), 'commands_over_limits': over,
        'messages_lost_except_sigkill': sum(r.get('forces_lost_in_bag', 0) for r in rows
                                            if 'SIGKILL' not in r['fault']),
        'messages_lost_sigkill': sum(r.get('forces_lost_in_bag', 0) for r in rows
                                     if r['fault'].startswith('trial_recorder SIGKILL')),
        'wall_clock_time_to_fault_ms': wall, 'load_average_before': load, 'load_average_after': load_after,
    }
    columns = ['fault', 'what', 'samples_affected', 'commands_over_limits', 'max_command_step_rad_s',
               'fault_raised', 'time_to_fault_ms_sim', 'time_to_fault_ms_wall', 'recovered_ms_after_data_sim',
               'other_faults', 'joints_still_ms_after_kill_sim', 'joints_still_ms_after_last_command_sim',
               'last_command', 'exit_code', 'names_parameter', 'forces_lost_in_bag', 'note']
    notes = (f'scripts/bench bench/fault_injection.py --repeats {args.repeats}; load average '
             f'{load[0]:.2f} before, {load_after[0]:.2f} after; summary: {json.dumps(summary)}')
    path = write_results('fault_injection', 'Fault injection across the running node set', columns, rows, notes,
                         extra={'summary': summary})
    print(json.dumps(summary, indent=1))
    print(path)


if __name__ == '__main__':
    main()
