"""can_motor_driver and can_motor_emulator as two processes on a real python-can bus (udp_multicast).

This kernel has no CAN, so the bus is python-can's udp_multicast, which is only safe in a loopback-only
network namespace (``scripts/test`` makes one): every test checks that first. The test process is a
third member of the bus (it sees every frame) and a ROS node (commands in, /joint_states and
/diagnostics out, services).
"""
from __future__ import annotations

import bisect
import math
import os
import re
import signal
import subprocess
import time

import pytest

from leg_common.testing import free_udp_port, wait_until

from can_motor_driver.bus import non_loopback_interfaces_up
from can_motor_driver.bus_tap import BusTap
from can_motor_driver.parameters import load_driver
from can_motor_driver.protocols import mit
from can_motor_driver.protocols import odrive as odrive_codec

# The motors as configured (config/actuator.yaml: the RS04's MIT ranges and velocity-mode gains).
MOTORS = load_driver()[2]
RANGES = MOTORS[0].ranges
VELOCITY_KD, VELOCITY_KP = MOTORS[0].velocity_kd, MOTORS[0].velocity_kp
POSITION_ERROR_LIMIT = MOTORS[0].actuator.position_error_limit     # [rad] both joints, gear 1
GROUP = '239.74.163.2'
EMULATOR_PROBLEM = ('udp_multicast CAN frames must not leave this machine: run the tests through '
                    'scripts/test (a loopback-only network namespace with a multicast route on lo)')


def require_isolated_loopback() -> None:
    others = non_loopback_interfaces_up()
    if others:
        pytest.fail(f'{EMULATOR_PROBLEM}; interfaces up besides lo: {", ".join(others)}')
    routes = subprocess.run(['ip', 'route', 'show', 'table', 'all'], capture_output=True, text=True).stdout
    if '224.0.0.0/4 dev lo' not in routes:
        pytest.fail(f'{EMULATOR_PROBLEM}; no 224.0.0.0/4 route on lo')


@pytest.fixture
def bus_port():
    require_isolated_loopback()
    return free_udp_port()


@pytest.fixture
def tap(bus_port):
    tap = BusTap(GROUP, bus_port)
    yield tap
    tap.close()


def bus_args(port: int) -> list[str]:
    return ['-p', 'bus.interface:=udp_multicast', '-p', f'bus.channel:={GROUP}', '-p', f'bus.port:={port}']


def emulator_args(port: int) -> list[str]:
    return ['-p', 'bus.interface=udp_multicast', '-p', f'bus.channel={GROUP}', '-p', f'bus.port={port}']


# The motors' CAN timeout, on both sides, for these tests: on this shared 2-core machine (load averages
# of 15-27 measured while these tests ran) the emulator stalled for up to 0.46 s, so the robot's 0.1 s
# would trip with nothing wrong. ~/enable's wait for the replies likewise.
FIRMWARE_TIMEOUT = 1.0
ENABLE_TIMEOUT = 1.0


def start_pair(start_node, port, driver_extra=(), emulator_extra=(), control=None):
    emulator = start_node('can_motor_emulator', *emulator_args(port), '-p',
                          f'emulator.firmware_timeout={FIRMWARE_TIMEOUT}', *emulator_extra,
                          *(['--control', control.path] if control else []))
    assert wait_until(lambda: 'ready' in emulator.output() or emulator.poll() is not None, 20.0), \
        emulator.output()
    assert emulator.poll() is None, emulator.output()
    if control:
        control.open(emulator)
    driver = start_node('can_motor_driver', '--ros-args', *bus_args(port), '-p',
                        f'safety.firmware_timeout:={FIRMWARE_TIMEOUT}', '-p', f'safety.enable_timeout:={ENABLE_TIMEOUT}',
                        *driver_extra)
    return emulator, driver


class Control:
    """Fault commands to a running emulator through a FIFO (``can_motor_emulator --control``)."""

    def __init__(self, directory):
        self.path = str(directory / 'emulator-control')
        os.mkfifo(self.path)
        self._stream = None
        self._emulator = None

    def open(self, emulator):
        self._emulator = emulator
        self._stream = open(self.path, 'w', encoding='utf-8', buffering=1)   # the emulator reads already

    def send(self, line: str, answer: str | None = None) -> float:
        """Send one command, wait for the emulator's answer line; returns the (wall) time it was sent,
        the clock of the tap's frame stamps."""
        before = log_of(self._emulator).count(answer or f'ok {line.split()[0]}')
        sent = time.time()
        self._stream.write(line + '\n')
        assert wait_until(lambda: log_of(self._emulator).count(answer or f'ok {line.split()[0]}') > before, 10.0), \
            log_of(self._emulator)
        return sent

    def close(self):
        if self._stream:
            self._stream.close()


@pytest.fixture
def control(tmp_path):
    control = Control(tmp_path)
    yield control
    control.close()


def measured(what: str, seconds: float) -> None:
    """A time to a safe state, for docs/can_motor_driver.md (run with -s to see them)."""
    print(f'MEASURED {what}: {seconds * 1e3:.1f} ms')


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
        self.spin, self.statuses = ros_probe.spin, ros_probe.statuses
        # The driver's services (enable, disable, clear_faults) are idempotent: a lost response is asked again.
        self.call = lambda service, timeout=20.0: ros_probe.call(service, timeout, retry_after=5.0)
        self._message = Float64MultiArray

    def stream(self, values, duration: float, topic: str = 'velocity', period: float = 0.002) -> int:
        publisher = self.velocity if topic == 'velocity' else self.effort
        # A service answering (enable) says nothing of the topics: under load the driver's command
        # subscription can match later than the stream lasts, and every command of it is lost.
        assert wait_until(lambda: publisher.get_subscription_count() > 0, 20.0, spin=self.spin), \
            f'no subscriber on the {topic} commands'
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
    assert probe.stream([1.0, 0.5], 1.2) > 100        # the hip stays short of its braking zone (1.47 rad)
    ranges = RANGES
    # Commands in -> MIT frames for both motors: the actuator's velocity mode, kd = velocity_kd on v_des
    # and kp = velocity_kp on p_des, the command integrated by the driver (it advances at v_des).
    for motor_id, velocity in ((1, 1.0), (2, 0.5)):
        commands = [(f.timestamp, mit.decode_command(bytes(f.data), ranges))
                    for f in mit_frames(tap.snapshot(), motor_id) if mit.special_frame(bytes(f.data)) is None]
        moving = [(t, c) for t, c in commands
                  if abs(c.velocity - velocity) < 0.03 and abs(c.kd - VELOCITY_KD) < 0.05]
        assert len(moving) > 50, (f'motor {motor_id}: {len(moving)} velocity frames',
                                   [(s.name, s.message) for s in probe.statuses('')[-6:]], log_of(driver))
        assert all(abs(c.kp - VELOCITY_KP) < 1.5 for t, c in moving)
        # p_des advances at v_des over every run of command frames (a watchdog hold on this loaded
        # machine ends a run: the reference restarts at the measured position), except where it leads
        # the motor's reported position by the anti-windup limit (peak torque / kp,
        # leg_common.actuator.VelocityReference): an emulator starved of CPU moves its motor slower
        # than commanded, and the reference then follows the motor, not the command.
        replies = [(f.timestamp, mit.decode_reply(bytes(f.data), RANGES, 'tmotor').position)
                   for f in tap.snapshot() if f.arbitration_id == 0 and bytes(f.data)[0] == motor_id]
        reply_times = [t for t, _ in replies]

        def clamped(t, position):
            index = bisect.bisect_right(reply_times, t) - 1
            # Near the limit, not at it: the driver clamps against the reply it had, older than the
            # one the tap saw last (tens of ms, when starved: 30 mrad at 1 rad/s). Tracking, the lead
            # is a few mrad.
            return index >= 0 and position - replies[index][1] > POSITION_ERROR_LIMIT - 0.05
        # Runs of frames at v_des, none held by the limit; only runs of 0.1 s or longer count: the
        # frames' receive times here are not the driver's compute times, and under load the jitter at
        # a run's two ends (a few ms) is a large part of a short run.
        runs, run, held_by_limit = [], [], 0
        for t, c in commands:
            moving = abs(c.velocity - velocity) < 0.03
            limited = moving and clamped(t, c.position)
            held_by_limit += limited
            if moving and not limited:
                run.append((t, c.position))
            else:
                runs.append(run)
                run = []
        runs = [r for r in runs + [run] if len(r) > 1 and r[-1][0] - r[0][0] >= 0.1]
        advanced = sum(r[-1][1] - r[0][1] for r in runs)
        duration = sum(r[-1][0] - r[0][0] for r in runs)
        assert duration > 0.3 and advanced / duration == pytest.approx(velocity, rel=0.15), \
            (advanced, duration, len(runs), held_by_limit)
    # Replies -> /joint_states with both joints tracking the command (while it was streamed: by now
    # the watchdog may have stopped them, which is checked below).
    assert wait_until(lambda: len(probe.joint_states) > 50, 10.0, spin=probe.spin)
    partial = [(s.header.stamp.sec + s.header.stamp.nanosec * 1e-9, list(s.name)) for s in probe.joint_states
               if len(s.name) != 2]
    assert list(probe.joint_states[-1].name) == ['hip_joint', 'knee_joint'], \
        (len(probe.joint_states), partial[-5:], log_of(driver)[-3000:])
    tracking = [s for s in probe.joint_states if len(s.name) == 2
                and abs(s.velocity[0] - 1.0) < 0.1 and abs(s.velocity[1] - 0.5) < 0.1]
    assert len(tracking) > 50, [tuple(s.velocity) for s in probe.joint_states[-5:]]
    assert max(s.position[0] for s in tracking) > 0.5
    # Commands stop -> the watchdog holds: zero velocity with the hold damping, and a WARN.
    assert wait_until(lambda: probe.statuses('commands') and any(
        s.level == b'\x01' and 'no command' in s.message for s in probe.statuses('commands')), 10.0,
        spin=probe.spin), [s.message for s in probe.statuses('commands')]

    def holds_after_the_last_command():
        decoded = [(f.timestamp, mit.decode_command(bytes(f.data), ranges)) for f in mit_frames(tap.snapshot(), 1)
                   if mit.special_frame(bytes(f.data)) is None]
        last = max(t for t, c in decoded if abs(c.velocity - 1.0) < 0.03)
        return last, [(t, c) for t, c in decoded if t > last and is_hold(c)]
    # The tap's reader thread may not have read them yet when the WARN comes (a loaded machine).
    assert wait_until(lambda: holds_after_the_last_command()[1], 5.0, spin=probe.spin), \
        'no zero-velocity hold frame after the last command'
    last_command, holds = holds_after_the_last_command()
    assert holds[0][0] - last_command < 1.0            # it does stop the motors (bench: the exact gap; a
    # motor whose reply is late on this loaded machine is held even earlier: stale, never driven)
    # The hold holds a position (p_des with kp, the same in every frame), not only damping: no creep.
    # A reply gone stale on this loaded machine makes a frame damping only (kp 0), and the hold starts
    # again at the next fresh reply's position: each stretch of kp frames holds one position.
    stretches, stretch = [], []
    for _, c in holds:
        if c.kp > 0.0:
            stretch.append(c.position)
        elif stretch:
            stretches.append(stretch)
            stretch = []
    stretches = [s for s in stretches + [stretch] if s]
    assert stretches and all(max(s) - min(s) < 2e-3 for s in stretches), \
        [[round(p, 4) for p in s[:5]] for s in stretches]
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
    # First the damping phase (safety.shutdown_damping 0.3 s of zero-velocity holds), so the leg does
    # not drop, then exit motor mode.
    exited = min(f.timestamp for f in exits)
    holds = [t for t, c in commands_to(tap, 1, after=stopping) if t < exited and is_hold(c)]
    assert len(holds) > 15 and exited - holds[0] > 0.25, (len(holds), exited - stopping)
    measured(f'driver signal {sig} -> damped (first hold)', holds[0] - stopping)
    measured(f'driver signal {sig} -> exit motor mode (after 0.3 s damping)', exited - stopping)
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


def is_hold(command) -> bool:
    """Zero velocity with the velocity mode's damping (and kp on the held position, when known)."""
    return abs(command.velocity) < 0.01 and abs(command.kd - VELOCITY_KD) < 0.05 and abs(command.torque) < 0.06


def commands_to(tap, motor_id, after=0.0):
    """(stamp, decoded MIT command) of every non-special frame to ``motor_id`` after ``after``."""
    return [(f.timestamp, mit.decode_command(bytes(f.data), RANGES)) for f in mit_frames(tap.snapshot(), motor_id)
            if f.timestamp > after and mit.special_frame(bytes(f.data)) is None]


def test_silent_motor_is_reported_held_and_left_out(start_node, probe, tap, bus_port, control):
    start_pair(start_node, bus_port, driver_extra=['-p', 'diagnostics_period:=0.1'], control=control)
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([0.3, 0.3], 0.3)
    silenced = control.send('silent knee_joint')
    probe.stream([0.3, 0.3], FIRMWARE_TIMEOUT + 0.8)
    assert wait_until(lambda: len(probe.joint_states) > 10, 10.0, spin=probe.spin)
    assert all(list(m.name) == ['hip_joint'] for m in probe.joint_states[-5:])
    assert wait_until(lambda: any(s.level == b'\x02' and 'out of motor mode' in s.message
                                  for s in probe.statuses('knee_joint motor')), 10.0, spin=probe.spin)
    # The silent knee is never driven once its state is stale (reply_timeout 0.1 s): only holds.
    knee = commands_to(tap, 2, after=silenced)
    first_hold = next(t for t, c in knee if is_hold(c))
    late = [c for t, c in knee if t > silenced + 0.1 + 0.5]     # + a frame decided before, sent after a stall
    assert late and all(is_hold(c) for c in late), late[:5]
    # Out of motor mode after the firmware timeout: the fault policy holds the hip too.
    hip = commands_to(tap, 1, after=silenced)
    hip_held = next(t for t, c in hip if t > silenced + FIRMWARE_TIMEOUT - 0.02 and is_hold(c))
    late = [c for t, c in hip if t > silenced + FIRMWARE_TIMEOUT + 0.5]
    assert late and all(is_hold(c) for c in late), late[:5]
    measured('motor silent -> that motor held', first_hold - silenced)
    measured(f'motor silent -> the other joint held (firmware timeout {FIRMWARE_TIMEOUT} s)', hip_held - silenced)


@pytest.mark.parametrize('emulator_extra, reason', [
    (['--silent', 'hip_joint', '--silent', 'knee_joint'], 'hip_joint: no reply from motor 1; knee_joint: no reply'),
    (['-p', 'emulator.start_position=[0.0, 3.0]'], 'rad outside the limits [0.05, 2.6]'),
    (['--fault', 'hip_joint'], 'hip_joint: motor fault over current'),
])
def test_enable_is_verified_and_refused_with_the_reason(start_node, probe, tap, bus_port, control,
                                                        emulator_extra, reason):
    emulator, _ = start_pair(start_node, bus_port, emulator_extra=emulator_extra, control=control)
    reply = probe.call('/can_motor_driver/enable')
    assert not reply.success and reason in reply.message, reply.message
    # Refused: the motors were told to leave motor mode again, and they did.
    assert wait_until(lambda: sorted(f.arbitration_id for f in tap.snapshot()
                                     if bytes(f.data) == mit.EXIT_MOTOR_MODE) == [1, 2], 5.0)
    assert wait_until(lambda: re.search(r'hip_joint:enabled=0.*knee_joint:enabled=0',
                                        emulator_status(control, emulator)), 5.0), log_of(emulator)


def emulator_status(control, emulator) -> str:
    control.send('status', answer='hip_joint:enabled=')
    return [line for line in log_of(emulator).splitlines() if line.startswith('hip_joint:enabled=')][-1]


def test_odrive_enable_clears_errors_and_checks_the_axis_state(start_node, probe, bus_port):
    odrive = ['motors.protocol', '[odrive, odrive]']
    emulator, _ = start_pair(start_node, bus_port, driver_extra=['-p', f'{odrive[0]}:={odrive[1]}'],
                             emulator_extra=['-p', f'{odrive[0]}={odrive[1]}', '--fault', 'hip_joint'])
    reply = probe.call('/can_motor_driver/enable')     # Clear_Errors first, then closed loop confirmed
    assert reply.success, reply.message                # by a heartbeat (every 0.1 s) within 0.2 s
    emulator.stop(signal.SIGINT)
    assert re.search(r'hip_joint:enabled=1.*fault=0.*knee_joint:enabled=1', log_of(emulator)), log_of(emulator)


def test_mode_loss_after_a_bus_off_is_reported_until_enable(start_node, probe, tap, bus_port, control):
    emulator, driver = start_pair(start_node, bus_port, control=control, driver_extra=[
        '-p', 'diagnostics_period:=0.1', '-p', 'bus.error_window:=1.0'])
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([0.2, 0.2], 0.3)
    down = control.send('bus-off 1.5')     # the bus carries nothing for 1.5 s: the motors' timeout trips
    probe.stream([0.2, 0.2], 1.6)
    assert wait_until(lambda: 'timeout' in control_status(control, emulator), 5.0)
    # After the bus is back the motors answer again, limp: the driver says so, holds, publishes no joint.
    probe.stream([0.2, 0.2], 0.5)
    for joint in ('hip_joint', 'knee_joint'):
        status = probe.statuses(f'{joint} motor')[-1]
        assert status.level == b'\x02' and 'out of motor mode' in status.message, status.message
    commands = probe.statuses('commands')[-1]
    assert commands.level == b'\x02' and int(values_of(commands)['ignored_fault']) > 0, commands.message
    recent = [m for m in probe.joint_states if m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 > time.time() - 0.3]
    assert recent == []
    assert all(is_hold(c) for t, c in commands_to(tap, 1, after=down + 1.5 + 0.1))
    # The bus warning clears: errors are counted over bus.error_window (1 s), not for ever.
    assert wait_until(lambda: probe.statuses(': bus') and probe.statuses(': bus')[-1].level == b'\x00', 10.0,
                      spin=probe.spin), probe.statuses(': bus')[-1].message
    assert int(values_of(probe.statuses(': bus')[-1])['reopens']) >= 1
    # Motor mode again only on request.
    assert probe.call('/can_motor_driver/enable').success
    assert wait_until(lambda: probe.statuses('knee_joint motor')[-1].level == b'\x00', 10.0, spin=probe.spin)
    assert 'in motor mode' in probe.statuses('knee_joint motor')[-1].message
    lost = [t for t, c in commands_to(tap, 1, after=down) if is_hold(c)]
    measured('bus-off (bus down 1.5 s) -> held, out of motor mode reported', lost[0] - down if lost else -1)


def control_status(control, emulator) -> str:
    control.send('events', answer='events ')
    return [line for line in log_of(emulator).splitlines() if line.startswith('events ')][-1]


SOFT_STOP_TIMEOUT = 0.2   # [s] command_timeout here: on this loaded machine the keepalive frames (10 ms)
#                           are late, and the joint must reach the braking zone before the watchdog holds


@pytest.mark.parametrize('mode, command, start', [('velocity', [10.0, 0.0], 1.2), ('effort', [5.0, 0.0], 1.475)])
def test_soft_stop_acts_on_every_tick(start_node, probe, tap, bus_port, mode, command, start):
    """ONE command towards the hip's +1.571 rad limit, then none: whatever the driver sends between it
    and the watchdog hold (SOFT_STOP_TIMEOUT later) is the soft stop of the tick, from the replies. The
    command itself is outside the braking zone (velocity) / only just inside (effort: scaled to 4.79 N m)."""
    start_pair(start_node, bus_port, emulator_extra=['-p', f'emulator.start_position=[{start}, 1.0]'],
               driver_extra=['-p', f'command_timeout:={SOFT_STOP_TIMEOUT}'])
    assert probe.call('/can_motor_driver/enable').success
    publisher = probe.velocity if mode == 'velocity' else probe.effort
    assert wait_until(lambda: publisher.get_subscription_count() > 0, 10.0)
    time.sleep(0.2)
    sent = time.time()
    publisher.publish(probe._message(data=command))
    time.sleep(1.0)
    hip = commands_to(tap, 1, after=sent)
    if mode == 'velocity':    # the ramp: velocity frames below the command, after it and before the
        # watchdog's hold (50 ms later; a hold has the same kd and v = 0 as the ramp's end)
        first = next(t for t, c in hip if abs(c.velocity - 10.0) < 0.01)
        braking = [c for t, c in hip if first < t < first + SOFT_STOP_TIMEOUT - 0.01 and c.velocity < 9.9]
    else:                     # torque scaled down further in the braking zone (kd 0)
        braking = [c for t, c in hip if c.kd < 0.01 and 0.0 < c.torque < 4.5]
    assert braking, [(round(c.velocity, 2), round(c.kd, 2), round(c.torque, 3)) for t, c in hip][:30]
    replies = [mit.decode_reply(bytes(f.data), RANGES, 'tmotor').position for f in tap.snapshot()
               if f.arbitration_id == 0 and f.timestamp > sent and bytes(f.data)[0] == 1]
    measured(f'soft stop {mode}: peak past the limit (rad * 1000)', max(replies) - 1.5708)


def test_fault_is_latched_holds_the_other_joint_until_cleared(start_node, probe, tap, bus_port, control):
    start_pair(start_node, bus_port, control=control, driver_extra=['-p', 'diagnostics_period:=0.1'])
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([0.0, 0.3], 0.3)
    faulted = control.send('fault-once hip_joint 2')        # one reply says over current, the next ones not
    probe.stream([0.0, 0.3], 1.0)
    hip = probe.statuses('hip_joint motor')[-1]
    assert hip.level == b'\x02' and 'over current' in hip.message and values_of(hip)['fault'] == 'none', hip.message
    assert int(values_of(hip)['faults']) == 1
    knee = commands_to(tap, 2, after=faulted)
    held = next(t for t, c in knee if is_hold(c))
    assert all(is_hold(c) for t, c in knee if t > held)
    assert not [m for m in probe.joint_states[-10:] if 'hip_joint' in m.name]   # the controller sees it
    reply = probe.call('/can_motor_driver/clear_faults')
    assert reply.success and 'over current' in reply.message, reply.message
    cleared = time.time()
    probe.stream([0.0, 0.3], 0.5)
    assert [c for t, c in commands_to(tap, 2, after=cleared) if abs(c.velocity - 0.3) < 0.03]
    measured('motor faulted -> the other joint held', held - faulted)


def test_fault_policy_disable_all(start_node, probe, tap, bus_port, control):
    start_pair(start_node, bus_port, control=control, driver_extra=['-p', 'safety.fault_policy:=disable_all'])
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([0.0, 0.3], 0.3)
    faulted = control.send('fault-once knee_joint 1')
    probe.stream([0.0, 0.3], 0.5)
    exits = [f for f in tap.snapshot() if f.timestamp > faulted and bytes(f.data) == mit.EXIT_MOTOR_MODE]
    assert sorted(f.arbitration_id for f in exits) == [1, 2]


def test_odrive_non_finite_estimates_are_never_published(start_node, probe, bus_port, control):
    odrive = ['motors.protocol', '[odrive, odrive]']
    start_pair(start_node, bus_port, control=control,
               driver_extra=['-p', f'{odrive[0]}:={odrive[1]}', '-p', 'diagnostics_period:=0.1'],
               emulator_extra=['-p', f'{odrive[0]}={odrive[1]}'])
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([0.5, 0.5], 0.3)
    control.send('nan hip_joint')
    probe.stream([0.5, 0.5], 0.8)
    bad = [m for m in probe.joint_states if not all(math.isfinite(v) for v in (*m.position, *m.velocity, *m.effort))]
    assert bad == [], bad[:3]
    assert wait_until(lambda: probe.joint_states and list(probe.joint_states[-1].name) == ['knee_joint'], 10.0,
                      spin=probe.spin)      # the probe may still be working through a backlog, (probe.joint_states[-1], [(x.name, x.message, values_of(x)) for x in probe.statuses('hip_joint motor')[-1:]])
    hip = probe.statuses('hip_joint motor')[-1]
    assert hip.level == b'\x02' and 'non-finite encoder estimate' in hip.message, hip.message
    assert 'out of motor mode' not in hip.message       # its heartbeats still come: alive, data bad
    assert int(values_of(hip)['decode_errors']) > 50


def test_extended_id_frames_and_mixed_reply_formats(start_node, probe, bus_port, control):
    formats = ['-p', 'motors.reply_format:=[tmotor, cheetah]']
    start_pair(start_node, bus_port, control=control, driver_extra=formats,
               emulator_extra=['-p', formats[1].replace(':=', '=')])
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([0.5, 0.5], 0.3)
    for _ in range(5):          # 29-bit id 0 = the hip's master id, data = a hip reply at 10 rad
        control.send('extended-frame hip_joint 10.0')
        probe.stream([0.5, 0.5], 0.05)
    probe.stream([0.5, 0.5], 0.3)
    assert max(abs(m.position[0]) for m in probe.joint_states) < 2.0
    # Both formats decode on the shared master id 0: tmotor (8 bytes) for the hip, cheetah (6) for the knee.
    both = [m for m in probe.joint_states if list(m.name) == ['hip_joint', 'knee_joint']
            and abs(m.velocity[0] - 0.5) < 0.1 and abs(m.velocity[1] - 0.5) < 0.1]
    assert len(both) > 20, probe.joint_states[-1]


def test_odrive_commands_are_not_capped_by_mit_ranges(start_node, probe, tap, bus_port):
    odrive = ['motors.protocol', '[odrive, odrive]']
    gear = ['motors.gear_ratio', '[3.0, 1.0]']
    start_pair(start_node, bus_port, driver_extra=['-p', f'{odrive[0]}:={odrive[1]}', '-p', f'{gear[0]}:={gear[1]}'],
               emulator_extra=['-p', f'{odrive[0]}={odrive[1]}', '-p', f'{gear[0]}={gear[1]}',
                               '-p', 'emulator.start_position=[-1.5, 1.0]'])
    assert probe.call('/can_motor_driver/enable').success

    def fastest():
        return max([odrive_codec.decode_pair(bytes(f.data))[0] for f in tap.snapshot()
                    if f.arbitration_id == odrive_codec.arbitration_id(1, odrive_codec.SET_INPUT_VEL)], default=0.0)

    # 54 rad/s at the motor, above the MIT v_max (15). Streamed until the frame shows: a driver whose
    # motor state is stale (its replies delayed past reply_timeout on a loaded machine) holds instead of
    # driving, as it must, and a fixed 0.1 s stream then sent nothing but holds (seen under load).
    assert wait_until(lambda: probe.stream([18.0, 0.0], 0.02) and fastest() > 8.0, 20.0), fastest()
    assert fastest() == pytest.approx(54.0 / (2 * math.pi), rel=1e-3)     # 8.59 turn/s, not 2.39 (15 rad/s)


def test_sigkill_leaves_only_the_firmware_timeout(start_node, probe, bus_port, control):
    emulator, driver = start_pair(start_node, bus_port, control=control)
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([0.2, 0.2], 0.3)
    killed = time.monotonic()
    driver.send(signal.SIGKILL)
    assert wait_until(lambda: control_status(control, emulator).count('timeout@') == 2, 5.0)
    events = control_status(control, emulator)
    timeouts = [float(t) for t in re.findall(r'timeout@([0-9.]+)', events)]
    # From the last frame that reached them (the driver may have stalled just before the kill).
    assert all(0.0 < t - killed < FIRMWARE_TIMEOUT + 0.3 for t in timeouts), (killed, events)
    measured(f'driver SIGKILL -> motors out of motor mode (firmware timeout {FIRMWARE_TIMEOUT} s)',
             max(timeouts) - killed)


def test_unknown_ids_error_frames_and_bus_off_never_crash(start_node, probe, bus_port):
    emulator, driver = start_pair(
        start_node, bus_port, driver_extra=['-p', 'diagnostics_period:=0.2', '-p', 'bus.reopen_period:=0.1'],
        emulator_extra=['--unknown-id', 'hip_joint', '--error-frames', '0.05', '--bus-off-frames', '0.5'])
    # Disabled (an enable is refused: the hip never answers on its id), the driver polls the motors.
    def report(name):
        statuses = probe.statuses(name)
        return values_of(statuses[-1]) if statuses else {}

    assert wait_until(lambda: int(report(': bus').get('reopens', 0)) >= 1 and int(
        report('commands').get('unknown_replies', 0)) > 10 and int(report('commands').get('error_frames', 0)) > 5
        and int(report('commands').get('bus_off_frames', 0)) >= 1, 60.0, spin=probe.spin), \
        (report(': bus'), report('commands'))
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
             and abs(mit.decode_command(bytes(f.data), RANGES).velocity) > 0.05]
    assert moved == []
    assert 'rejected' in driver.output()


def test_odrive_motors_across_processes(start_node, probe, bus_port):
    odrive = ['motors.protocol', '[odrive, odrive]']
    start_pair(start_node, bus_port, driver_extra=['-p', f'{odrive[0]}:={odrive[1]}'],
               emulator_extra=['-p', f'{odrive[0]}={odrive[1]}'])
    assert probe.call('/can_motor_driver/enable').success
    probe.stream([1.5, -0.5], 0.8)                    # the hip stays short of its braking zone
    assert wait_until(lambda: len(probe.joint_states) > 20, 10.0, spin=probe.spin)
    tracking = [m for m in probe.joint_states if list(m.name) == ['hip_joint', 'knee_joint']
                and m.velocity[0] == pytest.approx(1.5, abs=0.15) and m.velocity[1] == pytest.approx(-0.5, abs=0.15)]
    assert len(tracking) > 10, probe.joint_states[-1]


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


@pytest.mark.parametrize('args, expected', [
    (['--duration', 'soon'], "argument --duration: expected a number of seconds, got 'soon'"),
    (['-p', 'motors.v_max=[1.0,'], "-p 'motors.v_max=[1.0,': the value is not YAML"),
    (['--no-such-flag'], 'unrecognized arguments: --no-such-flag'),
])
def test_emulator_bad_arguments_exit_2_without_a_traceback(start_node, args, expected):
    process = start_node('can_motor_emulator', *args)
    assert process.wait(timeout=30) == 2, log_of(process)
    assert expected in log_of(process) and 'Traceback' not in log_of(process), log_of(process)


def test_emulator_takes_ros_arguments_as_launch_ros_appends_them(start_node, bus_port, tmp_path):
    params = tmp_path / 'emulator.yaml'
    params.write_text('can_motor_emulator:\n  ros__parameters:\n    emulator:\n      temperature: 41.0\n')
    process = start_node('can_motor_emulator', '--duration', '0.5', '--ros-args', '-r', '__node:=motors',
                         '-r', '__ns:=/robot', *bus_args(bus_port), '-p', 'motors.reply_format:=[cheetah, cheetah]',
                         '--params-file', str(params), '--log-level', 'info')
    assert process.wait(timeout=30) == 0, log_of(process)
    assert 'ready on udp_multicast 239.74.163.2' in log_of(process), log_of(process)
