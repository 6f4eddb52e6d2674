"""can_motor_driver and can_motor_emulator as two processes on a real python-can bus (udp_multicast).

This kernel has no CAN, so the bus is python-can's udp_multicast, which is only safe in a loopback-only
network namespace (``scripts/test`` makes one): every test checks that first. The test process is a
third member of the bus (it sees every frame) and a ROS node (commands in, /joint_states and
/diagnostics out, services).
"""
from __future__ import annotations

import itertools
import os
import re
import signal
import subprocess
import threading
import time

import can
import pytest

from leg_common.testing import wait_until

from can_motor_driver.bus import non_loopback_interfaces_up
from can_motor_driver.protocols import mit

GROUP = '239.74.163.2'
_ports = itertools.count(43200 + (os.getpid() % 200) * 10)
EMULATOR_PROBLEM = ('udp_multicast CAN frames must not leave this machine: run the tests through '
                    'scripts/test (a loopback-only network namespace with a multicast route on lo)')


def require_isolated_loopback() -> None:
    others = non_loopback_interfaces_up()
    if others:
        pytest.fail(f'{EMULATOR_PROBLEM}; interfaces up besides lo: {", ".join(others)}')
    routes = subprocess.run(['ip', 'route', 'show', 'table', 'all'], capture_output=True, text=True).stdout
    if '224.0.0.0/4 dev lo' not in routes:
        pytest.fail(f'{EMULATOR_PROBLEM}; no 224.0.0.0/4 route on lo')


class BusTap:
    """Every frame on the bus, with its kernel receive time."""

    def __init__(self, port: int):
        self.bus = can.Bus(interface='udp_multicast', channel=GROUP, port=port, fd=False)
        self.frames: list[can.Message] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            message = self.bus.recv(timeout=0.05)
            if message is not None:
                with self._lock:
                    self.frames.append(message)

    def snapshot(self) -> list[can.Message]:
        with self._lock:
            return list(self.frames)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2)
        self.bus.shutdown()


@pytest.fixture
def bus_port():
    require_isolated_loopback()
    return next(_ports)


@pytest.fixture
def tap(bus_port):
    tap = BusTap(bus_port)
    yield tap
    tap.close()


def bus_args(port: int) -> list[str]:
    return ['-p', 'bus.interface:=udp_multicast', '-p', f'bus.channel:={GROUP}', '-p', f'bus.port:={port}']


def emulator_args(port: int) -> list[str]:
    return ['-p', 'bus.interface=udp_multicast', '-p', f'bus.channel={GROUP}', '-p', f'bus.port={port}']


def start_pair(start_node, port, driver_extra=(), emulator_extra=()):
    emulator = start_node('can_motor_emulator', *emulator_args(port), *emulator_extra)
    assert wait_until(lambda: 'ready' in emulator.output() or emulator.poll() is not None, 20.0), \
        emulator.output()
    assert emulator.poll() is None, emulator.output()
    driver = start_node('can_motor_driver', '--ros-args', *bus_args(port), *driver_extra)
    return emulator, driver


class Probe:
    """The test's ROS side (the shared RosProbe): publishes commands, keeps /joint_states and /diagnostics."""

    def __init__(self, ros_probe):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.ros = ros_probe
        self.joint_states = ros_probe.collect('/joint_states', JointState)
        self.diagnostics = ros_probe.collect_diagnostics()
        self.velocity = ros_probe.publisher('/leg_velocity_controller/commands', Float64MultiArray)
        self.effort = ros_probe.publisher('/leg_effort_controller/commands', Float64MultiArray)
        self.spin, self.call, self.statuses = ros_probe.spin, ros_probe.call, ros_probe.statuses
        self._message = Float64MultiArray

    def stream(self, values, duration: float, topic: str = 'velocity', period: float = 0.002) -> int:
        publisher = self.velocity if topic == 'velocity' else self.effort
        end = time.monotonic() + duration
        count = 0
        while time.monotonic() < end:
            publisher.publish(self._message(data=list(values)))
            count += 1
            self.spin(period)
        return count


@pytest.fixture
def probe(ros_probe):
    return Probe(ros_probe)


def log_of(process) -> str:
    """The process output, also after stop() (NodeProcess.output() flushes its closed log file then)."""
    with open(process.log_path, encoding='utf-8', errors='replace') as stream:
        return stream.read()


def values_of(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def mit_frames(frames, motor_id):
    return [f for f in frames if f.arbitration_id == motor_id and not f.is_error_frame]


def test_commands_frames_replies_joint_states_and_watchdog(start_node, probe, tap, bus_port):
    emulator, driver = start_pair(start_node, bus_port)
    reply = probe.call('/can_motor_driver/enable')
    assert reply.success, reply.message
    assert probe.stream([1.0, 0.5], 1.5) > 100
    ranges = mit.AK80_9
    # Commands in -> MIT frames (kp 0, kd = velocity_kd 2, v_des) for both motors.
    for motor_id, velocity in ((1, 1.0), (2, 0.5)):
        commands = [mit.decode_command(bytes(f.data), ranges) for f in mit_frames(tap.snapshot(), motor_id)
                    if mit.special_frame(bytes(f.data)) is None]
        moving = [c for c in commands if abs(c.velocity - velocity) < 0.03 and abs(c.kd - 2.0) < 0.01]
        assert len(moving) > 100, f'motor {motor_id}: {len(moving)} velocity frames'
        assert all(c.kp == 0.0 for c in moving)
    # Replies -> /joint_states with both joints tracking the command (while it was streamed: by now
    # the watchdog may have stopped them, which is checked below).
    assert wait_until(lambda: len(probe.joint_states) > 50, 10.0, spin=probe.spin)
    assert list(probe.joint_states[-1].name) == ['hip_joint', 'knee_joint']
    tracking = [s for s in probe.joint_states
                if abs(s.velocity[0] - 1.0) < 0.1 and abs(s.velocity[1] - 0.5) < 0.1]
    assert len(tracking) > 50, [tuple(s.velocity) for s in probe.joint_states[-5:]]
    assert max(s.position[0] for s in tracking) > 0.5
    # Commands stop -> the watchdog holds: zero velocity with the hold damping, and a WARN.
    assert wait_until(lambda: probe.statuses('commands') and any(
        s.level == b'\x01' and 'no command' in s.message for s in probe.statuses('commands')), 10.0,
        spin=probe.spin), [s.message for s in probe.statuses('commands')]
    frames = mit_frames(tap.snapshot(), 1)
    decoded = [(f.timestamp, mit.decode_command(bytes(f.data), ranges)) for f in frames
               if mit.special_frame(bytes(f.data)) is None]
    last_command = max(t for t, c in decoded if abs(c.velocity - 1.0) < 0.03)
    holds = [t for t, c in decoded if t > last_command and abs(c.velocity) < 0.03 and abs(c.kd - 1.0) < 0.01]
    assert holds, 'no zero-velocity hold frame after the last command'
    assert holds[0] - last_command >= 0.045            # not before the 50 ms timeout
    assert holds[0] - last_command < 1.0               # and it does stop the motors (bench: the exact gap)
    assert wait_until(lambda: probe.joint_states and abs(probe.joint_states[-1].velocity[0]) < 0.05, 10.0,
                      spin=probe.spin)
    assert driver.poll() is None and emulator.poll() is None
    # Diagnostics per motor: frame and reply rates, reply age, the temperature from the replies.
    assert wait_until(lambda: len(probe.statuses('knee_joint motor')) >= 1, 10.0, spin=probe.spin)
    for joint in ('hip_joint', 'knee_joint'):
        values = values_of(probe.statuses(f'{joint} motor')[-1])
        assert float(values['frame_rate']) > 0.0 and float(values['reply_rate']) > 0.0, values
        assert float(values['reply_age']) < 0.1, values
        assert float(values['temperature']) == 35.0 and values['fault'] == 'none', values


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_shutdown_sends_exit_motor_mode(start_node, probe, tap, bus_port, sig):
    emulator, driver = start_pair(start_node, bus_port)
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([0.2, 0.2], 0.3)
    stopping = time.time()
    assert driver.stop(sig, timeout=15.0) == 0, log_of(driver)
    assert wait_until(lambda: len([f for f in tap.snapshot() if f.timestamp >= stopping
                                   and bytes(f.data) == mit.EXIT_MOTOR_MODE]) >= 2, 5.0)
    exits = [f for f in tap.snapshot() if f.timestamp >= stopping and bytes(f.data) == mit.EXIT_MOTOR_MODE]
    assert sorted(f.arbitration_id for f in exits) == [1, 2], log_of(driver)
    # The bus reader thread publishes /joint_states until on_shutdown() stops it: a publish after the
    # signal shut the context down must not kill it with a traceback.
    assert 'Exception in thread' not in log_of(driver), log_of(driver)
    emulator.stop(signal.SIGINT)
    assert re.search(r'hip_joint:enabled=0.*knee_joint:enabled=0', log_of(emulator)), log_of(emulator)


def test_enable_disable_and_explicit_set_zero(start_node, probe, tap, bus_port):
    emulator, driver = start_pair(start_node, bus_port)
    assert probe.call('/can_motor_driver/enable').success
    refused = probe.call('/can_motor_driver/set_zero')
    assert not refused.success and 'disable first' in refused.message
    assert not [f for f in tap.snapshot() if bytes(f.data) == mit.SET_ZERO]   # never implicitly
    probe.stream([1.0, 1.0], 0.6)                      # move away from zero
    assert probe.call('/can_motor_driver/disable').success
    assert wait_until(lambda: probe.joint_states and probe.joint_states[-1].position[0] > 0.3
                      and abs(probe.joint_states[-1].velocity[0]) < 0.03, 20.0, spin=probe.spin)   # coasted out
    assert probe.call('/can_motor_driver/set_zero').success
    assert wait_until(lambda: sorted(f.arbitration_id for f in tap.snapshot()
                                     if bytes(f.data) == mit.SET_ZERO) == [1, 2], 5.0)
    # Disabled, the driver still polls the motors: the new zero shows in /joint_states.
    assert wait_until(lambda: abs(probe.joint_states[-1].position[0]) < 0.01, 10.0, spin=probe.spin)
    frames = [bytes(f.data) for f in tap.snapshot() if f.arbitration_id == 1]
    assert frames.index(mit.ENTER_MOTOR_MODE) < frames.index(mit.EXIT_MOTOR_MODE) < frames.index(mit.SET_ZERO)
    emulator.stop(signal.SIGINT)
    assert re.search(r'hip_joint:enabled=0.*zeroed=1.*knee_joint:enabled=0.*zeroed=1', log_of(emulator))


def test_silent_motor_is_reported_and_left_out(start_node, probe, bus_port):
    start_pair(start_node, bus_port, driver_extra=['-p', 'diagnostics_period:=0.2'],
               emulator_extra=['--silent', 'knee_joint'])
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([0.3, 0.3], 0.5)
    assert wait_until(lambda: len(probe.joint_states) > 10, 10.0, spin=probe.spin)
    assert all(list(m.name) == ['hip_joint'] for m in probe.joint_states[-5:])
    assert wait_until(lambda: any(s.level == b'\x02' and 'no reply' in s.message
                                  for s in probe.statuses('knee_joint motor')), 10.0, spin=probe.spin)
    assert all(s.level == b'\x00' for s in probe.statuses('hip_joint motor')[-2:])


def test_unknown_ids_error_frames_and_bus_off_never_crash(start_node, probe, bus_port):
    emulator, driver = start_pair(
        start_node, bus_port, driver_extra=['-p', 'diagnostics_period:=0.2', '-p', 'bus.reopen_period:=0.1'],
        emulator_extra=['--unknown-id', 'hip_joint', '--error-frames', '0.05', '--bus-off-frames', '0.5'])
    # While the driver reopens the bus after a bus-off, ~/enable answers success=False (frames not sent).
    assert wait_until(lambda: probe.call('/can_motor_driver/enable').success, 20.0)
    probe.stream([0.0, 0.4], 2.0, topic='velocity')

    def bus_report():
        statuses = probe.statuses(': bus')
        return values_of(statuses[-1]) if statuses else {}

    assert wait_until(lambda: int(bus_report().get('reopens', 0)) >= 1, 10.0, spin=probe.spin), bus_report()
    commands = values_of(probe.statuses('commands')[-1])
    assert int(commands['unknown_replies']) > 10 and int(commands['error_frames']) > 5
    assert int(commands['bus_off_frames']) >= 1
    assert driver.poll() is None and emulator.poll() is None
    probe.stream([0.0, 0.4], 0.5)
    assert wait_until(lambda: probe.joint_states and list(probe.joint_states[-1].name) == ['knee_joint'],
                      10.0, spin=probe.spin)


def test_wrong_length_and_non_finite_commands_rejected(start_node, probe, tap, bus_port):
    emulator, driver = start_pair(start_node, bus_port, driver_extra=['-p', 'diagnostics_period:=0.2'])
    assert probe.call('/can_motor_driver/enable').success
    before = len(tap.snapshot())
    probe.stream([1.0, 2.0, 3.0], 0.3)
    probe.stream([float('nan'), 1.0], 0.3, topic='effort')
    assert wait_until(lambda: probe.statuses('commands') and int(values_of(
        probe.statuses('commands')[-1])['rejected']) > 20, 10.0, spin=probe.spin)
    moved = [f for f in tap.snapshot()[before:] if f.arbitration_id in (1, 2)
             and mit.special_frame(bytes(f.data)) is None
             and abs(mit.decode_command(bytes(f.data), mit.AK80_9).velocity) > 0.05]
    assert moved == []
    assert 'rejected' in driver.output()


def test_odrive_motors_across_processes(start_node, probe, bus_port):
    odrive = ['motors.protocol', '[odrive, odrive]']
    start_pair(start_node, bus_port, driver_extra=['-p', f'{odrive[0]}:={odrive[1]}'],
               emulator_extra=['-p', f'{odrive[0]}={odrive[1]}'])
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([1.5, -0.5], 1.0)
    assert wait_until(lambda: len(probe.joint_states) > 20, 10.0, spin=probe.spin)
    last = probe.joint_states[-1]
    assert list(last.name) == ['hip_joint', 'knee_joint']
    assert last.velocity[0] == pytest.approx(1.5, abs=0.15)


@pytest.mark.parametrize('executable, args, parameter', [
    ('can_motor_driver', ['--ros-args', '-p', 'motors.direction:=[1, 0]'], 'motors.direction'),
    ('can_motor_driver', ['--ros-args', '-p', 'command_timeout:=0.0'], 'command_timeout'),
    ('can_motor_driver', ['--ros-args', '-p', 'bus.interface:=can0'], 'bus.interface'),
    ('can_motor_emulator', ['-p', 'motors.gear_ratio=[1.0, -2.0]'], 'motors.gear_ratio'),
    ('can_motor_emulator', ['-p', 'emulator.inertia=[0.0, 0.1]'], 'emulator.inertia'),
])
def test_bad_parameters_exit_2_naming_the_parameter(start_node, executable, args, parameter):
    process = start_node(executable, *args)
    assert process.wait(timeout=30) == 2, log_of(process)
    assert f"'{parameter}'" in log_of(process) and 'allowed' in log_of(process)
