"""The driver core against the emulator core, in-process (frames passed by hand, no bus)."""
import math

import pytest

from leg_common.health import ERROR, OK, WARN

from can_motor_driver.driver_core import DriverCore
from can_motor_driver.emulator_core import EmulatorCore
from can_motor_driver.frames import Frame
from leg_common.joint_command import CommandRejected
from can_motor_driver.parameters import load_driver, load_emulator
from can_motor_driver.protocols import mit, odrive


def enabled_core(specs, **overrides):
    """A core in motor mode whose motors have just replied (at joint position 0) through the emulator."""
    loop = Loop(specs)
    loop.core.safety = loop.core.safety.replace(**overrides)
    loop.deliver(loop.core.enable(0.0))
    return loop.core


class Loop:
    """Driver core and emulator core wired back to back; ``run`` steps time like the real processes."""

    def __init__(self, specs, **emulator_overrides):
        self.core = DriverCore(specs, command_timeout=0.05, keepalive_period=0.01, reply_timeout=0.1)
        self.emulator = EmulatorCore(specs, load_emulator(overrides=emulator_overrides))
        self.now = 0.0
        self.on_bus: list[tuple[float, Frame]] = []

    def deliver(self, frames):
        for frame in frames:
            self.on_bus.append((self.now, frame))
            for reply in self.emulator.handle(frame, self.now):
                self.core.on_frame(reply, self.now)

    def run(self, duration, command=None, period=0.001):
        end = self.now + duration
        while self.now < end - 1e-12:
            self.now += period
            if command is not None:
                self.deliver(self.core.command(*command, self.now))
            self.deliver(self.core.tick(self.now))
            for frame in self.emulator.tick(self.now):
                self.core.on_frame(frame, self.now)


def test_velocity_command_frames_carry_the_integrated_reference(mit_specs):
    """MIT velocity mode of the actuator law: kd = velocity_kd on v_des, kp = velocity_kp on p_des = the
    commanded velocity integrated from the measured position (config/actuator.yaml)."""
    loop = Loop(mit_specs)
    core = loop.core
    loop.deliver(core.enable(0.0))
    hip_spec = mit_specs[0]
    assert hip_spec.velocity_kd == 40.0 and hip_spec.velocity_kp > 0.0
    frames = core.command('velocity', [1.0, 0.5], 0.001)
    assert [f.arbitration_id for f in frames] == [1, 2]
    hip = mit.decode_command(frames[0].data, hip_spec.ranges)
    knee = mit.decode_command(frames[1].data, mit_specs[1].ranges)
    assert hip.kd == pytest.approx(40.0, abs=0.03) and hip.kp == pytest.approx(hip_spec.velocity_kp, abs=1.3)
    assert hip.velocity == pytest.approx(1.0, abs=0.01) and knee.velocity == pytest.approx(0.5, abs=0.01)
    assert hip.position == pytest.approx(0.0, abs=1e-3)                  # starts at the measured 0 rad
    assert knee.position == pytest.approx(1.0, abs=1e-3)
    for k in range(2, 12):                       # 10 ms later: 10 ms x 1 rad/s on (16-bit position:
        frames = core.command('velocity', [1.0, 0.5], k * 0.001)       # 0.38 mrad steps)
    assert mit.decode_command(frames[0].data, hip_spec.ranges).position == pytest.approx(0.010, abs=4e-4)
    assert mit.decode_command(frames[1].data, mit_specs[1].ranges).position == pytest.approx(1.005, abs=4e-4)


def test_velocity_reference_is_bounded_and_restarts_on_a_mode_change(mit_specs):
    core = enabled_core(mit_specs)
    hip = core.motors[0]
    bound = mit_specs[0].actuator.position_error_limit
    assert bound == pytest.approx(mit_specs[0].actuator.peak_torque / mit_specs[0].velocity_kp)
    core.command('velocity', [10.0, 0.0], 0.001)
    frames = core.command('velocity', [10.0, 0.0], 0.05)   # 49 ms of 10 rad/s, the joint (no new reply) at 0
    assert bound < 0.49
    assert mit.decode_command(frames[0].data, mit_specs[0].ranges).position == pytest.approx(bound, abs=1e-3)
    core.command('effort', [0.0, 0.0], 0.051)
    hip.position = 0.25                                    # a reply: the joint moved
    frames = core.command('velocity', [0.0, 0.0], 0.052)
    assert mit.decode_command(frames[0].data, mit_specs[0].ranges).position == pytest.approx(0.25, abs=1e-3)


def test_effort_command_is_torque_feed_forward(mit_specs):
    core = enabled_core(mit_specs)
    frames = core.command('effort', [3.0, 30.0], 0.001)
    assert core.clamped == 0
    hip = mit.decode_command(frames[0].data, mit_specs[0].ranges)
    knee = mit.decode_command(frames[1].data, mit_specs[1].ranges)
    assert (hip.kp, hip.kd, hip.velocity) == (0.0, 0.0, pytest.approx(0.0, abs=0.025))
    assert hip.torque == pytest.approx(3.0, abs=0.06)                  # one 12-bit step of +-120 N m
    effort_limit = mit_specs[1].limits.effort        # the actuator's peak torque (or joints.effort_limit)
    assert core.command('effort', [3.0, 1e4], 0.002) and core.clamped == 1
    knee = mit.decode_command(core.command('effort', [3.0, 1e4], 0.003)[1].data, mit_specs[1].ranges)
    assert knee.torque == pytest.approx(effort_limit, abs=0.06)        # clamped to the effort limit


@pytest.mark.parametrize('values, match', [([1.0], '1 values, expected 2'), ([1.0, 2.0, 3.0], '3 values'),
                                           ([math.nan, 0.0], 'not finite'), ([0.0, math.inf], 'not finite')])
def test_bad_commands_rejected_and_counted(mit_specs, values, match):
    core = DriverCore(mit_specs)
    core.enable(0.0)
    with pytest.raises(CommandRejected, match=match):
        core.command('velocity', values, 0.001)
    assert core.rejected == 1 and core.accepted == 0 and core.last_rejection


def test_commands_while_disabled_send_nothing(mit_specs):
    core = DriverCore(mit_specs)
    assert core.command('velocity', [1.0, 1.0], 0.0) == []
    assert core.ignored_disabled == 1


def test_velocity_limit_and_direction_gear_offset():
    specs = load_driver(overrides={'motors.direction': [-1, 1], 'motors.gear_ratio': [2.0, 1.0],
                                   'motors.zero_offset': [0.3, 0.0]})[2]
    core = enabled_core(specs)
    frames = core.command('velocity', [100.0, 0.0], 0.001)               # 100 rad/s -> 20 rad/s limit
    hip = mit.decode_command(frames[0].data, specs[0].ranges)
    assert hip.velocity == pytest.approx(-specs[0].ranges.v_max, abs=0.01)   # -1 * 20 * gear 2 = -40,
    #                                                                     within the frame's +-v_max
    assert core.clamped == 1


def test_watchdog_holds_after_command_timeout(mit_specs):
    loop = Loop(mit_specs)
    core = loop.core
    loop.deliver(core.enable(0.0))
    loop.run(0.1, command=('velocity', [0.2, 0.2]))                     # the last command at 0.100
    repeated = core.tick(0.149)                       # keepalive: the last command again, every 10 ms
    assert core.mode == 'velocity' and [f.arbitration_id for f in repeated] == [1, 2]
    assert mit.decode_command(repeated[0].data, mit_specs[0].ranges).velocity == pytest.approx(0.2, abs=0.025)
    frames = core.tick(0.151)
    assert core.timed_out and core.mode == 'hold' and core.watchdog_trips == 1
    for frame, spec, motor in zip(frames, mit_specs, core.motors):
        held = mit.decode_command(frame.data, spec.ranges)
        # The hold: zero velocity and the position where it began (no drift under a load).
        assert held.kp == pytest.approx(spec.velocity_kp, abs=1.3) and held.velocity == pytest.approx(0.0, abs=0.01)
        assert held.position == pytest.approx(motor.position, abs=1e-3)
        assert held.kd == pytest.approx(spec.velocity_kd, abs=0.03) and held.torque == pytest.approx(0.0, abs=0.06)
    assert core.reports(0.151)[0].level == WARN
    assert core.tick(0.1555) == []
    assert len(core.tick(0.1605)) == 2          # keepalive holds continue, every 10 ms on a 5 ms tick even
    assert core.tick(0.1655) == []              # when the tick comes a little early (not every 15 ms)
    assert len(core.tick(0.1705)) == 2
    core.command('velocity', [1.0, 1.0], 0.172)
    assert not core.timed_out and core.reports(0.172)[0].level == OK


def test_enable_disable_and_zero_frames(mit_specs):
    core = DriverCore(mit_specs)
    frames = core.enable(0.0)
    assert frames[0].data == mit.ENTER_MOTOR_MODE and frames[2].data == mit.ENTER_MOTOR_MODE
    with pytest.raises(CommandRejected, match='refused in motor mode'):
        core.set_zero(0.1)
    assert [f.data for f in core.disable(0.2)] == [mit.EXIT_MOTOR_MODE] * 2
    assert [f.data for f in core.set_zero(0.3)] == [mit.SET_ZERO] * 2


def test_closed_loop_with_emulator_reports_joint_states(mit_specs):
    loop = Loop(mit_specs)
    loop.deliver(loop.core.enable(0.0))
    loop.run(0.5, command=('velocity', [1.0, 1.0]))
    sample = loop.core.joint_state(loop.now)
    assert sample.names == ['hip_joint', 'knee_joint']
    assert sample.velocity[0] == pytest.approx(1.0, abs=0.05)
    assert sample.position[0] == pytest.approx(0.5, abs=0.05)
    reports = loop.core.reports(loop.now)
    assert all(r.level == OK for r in reports)
    assert loop.emulator.motors[0].commands >= 490
    # Per motor: frame and reply rates, reply age, the temperature the T-Motor reply carries, no fault.
    for report in reports[1:]:
        values = report.values
        assert values['frame_rate'] >= 450.0 and values['reply_rate'] >= 450.0, values
        assert 0.0 <= values['reply_age'] <= 0.002, values
        assert values['temperature'] == 35.0 and values['fault'] == 'none', values
    assert reports[0].values['command_rate'] >= 450.0 and reports[0].values['accepted'] == 500


def test_firmware_timeout_releases_the_motor(mit_specs):
    loop = Loop(mit_specs, **{'emulator.firmware_timeout': 0.02})
    loop.deliver(loop.core.enable(0.0))
    loop.core.disable(0.0)        # the driver forgets, frames never sent: the motor sees nothing more
    loop.core.safety = loop.core.safety.replace(keepalive_period=10.0)
    loop.run(0.05)
    assert loop.emulator.motors[0].timeouts == 1 and not loop.emulator.motors[0].enabled


def test_silent_motor_is_reported_and_left_out(mit_specs):
    loop = Loop(mit_specs)
    loop.deliver(loop.core.enable(0.0))
    loop.run(0.2, command=('velocity', [0.5, 0.5]))
    loop.emulator.control('silent knee_joint')
    loop.run(0.2, command=('velocity', [0.5, 0.5]))
    sample = loop.core.joint_state(loop.now)
    assert sample.names == ['hip_joint']
    knee = [r for r in loop.core.reports(loop.now) if r.name == 'knee_joint motor'][0]
    assert knee.level == ERROR and 'no reply' in knee.message
    loop.emulator.control('resume knee_joint')
    loop.run(0.05, command=('velocity', [0.5, 0.5]))
    # Silent for longer than the firmware timeout: the knee has left motor mode; replying again is not
    # enough, it stays out (and the hip is held) until ~/enable.
    knee = [r for r in loop.core.reports(loop.now) if r.name == 'knee_joint motor'][0]
    assert knee.level == ERROR and 'out of motor mode' in knee.message
    assert loop.core.joint_state(loop.now).names == ['hip_joint']
    assert loop.core.mode == 'hold' and loop.core.ignored_fault > 0
    loop.deliver(loop.core.enable(loop.now))
    loop.run(0.05, command=('velocity', [0.5, 0.5]))
    assert loop.core.joint_state(loop.now).names == ['hip_joint', 'knee_joint']


def test_unknown_ids_error_frames_and_garbage_never_crash(mit_specs):
    core = DriverCore(mit_specs)
    core.enable(0.0)
    assert core.on_frame(Frame(0, bytes.fromhex('09 7f ff 7f f7 ff 23 00')), 0.01) is None   # motor 9
    assert core.unknown_replies == 1
    assert core.on_frame(Frame(0, b'\x01\x02'), 0.01) is None                                # too short
    assert core.on_frame(Frame(0x04, bytes(8), is_error_frame=True), 0.01) is None
    assert core.on_frame(Frame(0x40, bytes(8), is_error_frame=True), 0.01) == 'bus_off'
    assert core.on_frame(Frame(0x120, b'\x00\x01'), 0.01) is None                            # other device
    assert core.on_frame(Frame(1, bytes(8)), 0.01) is None                                   # our own echo
    assert core.error_frames == 2 and core.bus_off_frames == 1
    assert core.reports(0.01)[0].level == WARN
    loop = Loop(mit_specs)
    loop.deliver(loop.core.enable(0.0))
    loop.emulator.control('unknown-id hip_joint')
    loop.run(0.2, command=('effort', [0.1, 0.1]))
    assert loop.core.joint_state(loop.now).names == ['knee_joint']
    assert loop.core.unknown_replies > 50


def test_odrive_frames_and_cyclic_feedback(odrive_specs):
    loop = Loop(odrive_specs)
    enable = loop.core.enable(0.0)
    assert enable[0] == Frame(odrive.arbitration_id(1, odrive.CLEAR_ERRORS), bytes(1))
    assert enable[1] == Frame(odrive.arbitration_id(1, odrive.SET_CONTROLLER_MODE),
                              odrive.encode_set_controller_mode(odrive.CONTROL_MODE_VELOCITY))
    assert enable[3] == Frame(odrive.arbitration_id(1, odrive.SET_AXIS_STATE),
                              odrive.encode_set_axis_state(odrive.AXIS_STATE_CLOSED_LOOP_CONTROL))
    loop.deliver(enable)
    loop.run(0.01)                                   # the cyclic encoder estimates: the state is fresh
    frames = loop.core.command('velocity', [-2.5 * 2 * math.pi, 0.0], loop.now)
    assert frames[0] == Frame(0x02D, bytes.fromhex('00 00 20 c0 00 00 00 00'))   # -2.5 turn/s
    loop.deliver(frames)
    switch = loop.core.command('effort', [0.25, 0.0], loop.now)
    assert switch[0].arbitration_id == odrive.arbitration_id(1, odrive.SET_CONTROLLER_MODE)
    assert switch[1] == Frame(odrive.arbitration_id(1, odrive.SET_INPUT_TORQUE), bytes.fromhex('00 00 80 3e'))
    loop.deliver(switch)
    loop.run(0.3, command=('velocity', [1.0, -1.0]))
    sample = loop.core.joint_state(loop.now)
    assert sample.names == ['hip_joint', 'knee_joint']
    assert sample.velocity[0] == pytest.approx(1.0, abs=0.05)
    assert loop.core.motors[0].temperature == 35.0 and loop.core.motors[0].fault == ''
    assert [f.arbitration_id for f in loop.core.disable(1.0)] == [0x027, 0x047]


def test_soft_stop_acts_between_commands_from_the_replies(mit_specs):
    loop = Loop(mit_specs, **{'emulator.start_position': [1.2, 1.0]})
    loop.deliver(loop.core.enable(0.0))
    loop.run(0.01)
    loop.deliver(loop.core.command('velocity', [10.0, 0.0], loop.now))     # one command, then only ticks
    peak = 0.0
    for _ in range(45):
        loop.run(0.001)
        peak = max(peak, loop.core.motors[0].position)
    assert loop.core.mode == 'velocity' and loop.core.soft_stops > 0
    assert peak < mit_specs[0].limits.position_max + 0.01, peak          # 10 rad/s for 45 ms: +0.08 rad


def test_stale_motor_is_held_not_driven(mit_specs):
    loop = Loop(mit_specs)
    loop.core.safety = loop.core.safety.replace(firmware_timeout=0.5)   # stale (0.1 s), not yet out of mode
    loop.deliver(loop.core.enable(0.0))
    loop.run(0.05, command=('velocity', [0.5, 0.5]))
    loop.emulator.control('silent knee_joint')
    loop.run(0.15, command=('velocity', [0.5, 0.5]))
    knee = mit.decode_command(loop.core.command('velocity', [0.5, 0.5], loop.now)[1].data, mit_specs[1].ranges)
    # Held with damping only: no position to hold it at (kp 0).
    assert knee.velocity == pytest.approx(0.0, abs=0.01) and knee.kp == 0.0
    assert knee.kd == pytest.approx(mit_specs[1].velocity_kd, abs=0.03)


def test_enable_is_verified(mit_specs):
    loop = Loop(mit_specs)
    loop.emulator.control('silent knee_joint')
    loop.deliver(loop.core.enable(0.0))
    loop.run(0.05)
    assert loop.core.enable_problem(loop.now) == 'knee_joint: no reply from motor 2'
    loop.emulator.control('resume knee_joint')
    loop.emulator.control('fault hip_joint 1')
    loop.deliver(loop.core.enable(loop.now))
    loop.run(0.05)
    assert loop.core.enable_problem(loop.now) == 'hip_joint: motor fault over temperature'
    loop.emulator.control('clear hip_joint')
    loop.deliver(loop.core.enable(loop.now))
    loop.run(0.05)
    assert loop.core.enable_problem(loop.now) == ''


def test_fault_is_latched_and_holds_every_joint_until_cleared(mit_specs):
    loop = Loop(mit_specs)
    loop.deliver(loop.core.enable(0.0))
    loop.run(0.05, command=('velocity', [0.0, 0.5]))
    loop.emulator.control('fault-once hip_joint 2')
    loop.run(0.1, command=('velocity', [0.0, 0.5]))
    hip = loop.core.motors[0]
    assert hip.fault == '' and hip.latched_fault == 'over current' and hip.faults == 1
    assert loop.core.mode == 'hold' and loop.core.ignored_fault > 50
    assert loop.core.command('velocity', [0.0, 0.5], loop.now) == []
    assert loop.core.joint_state(loop.now).names == ['knee_joint']
    assert loop.core.clear_faults(loop.now) == 'hip_joint (over current)'
    assert len(loop.core.command('velocity', [0.0, 0.5], loop.now)) == 2


def test_mode_loss_from_a_reply_gap_until_enable(mit_specs):
    loop = Loop(mit_specs)
    loop.deliver(loop.core.enable(0.0))
    loop.run(0.05, command=('velocity', [0.1, 0.1]))
    gap_end = loop.now + 0.15                   # nothing on the bus for 150 ms (> firmware timeout 0.1 s)
    loop.core.tick(gap_end)
    assert all(m.mode_lost for m in loop.core.motors)
    loop.now = gap_end
    loop.run(0.05, command=('velocity', [0.1, 0.1]))
    assert all(m.mode_lost for m in loop.core.motors) and loop.core.joint_state(loop.now) is None


def test_extended_ids_mixed_formats_and_odrive_ranges():
    specs = load_driver(overrides={'motors.reply_format': ['tmotor', 'cheetah']})[2]
    core = DriverCore(specs)
    core.enable(0.0)
    hip_reply = mit.encode_reply(mit.MitReply(1, 1.0, 0.0, 0.0, temperature=30.0), specs[0].ranges, 'tmotor')
    knee_reply = mit.encode_reply(mit.MitReply(2, 0.5, 0.0, 0.0), specs[1].ranges, 'cheetah')
    assert core.on_frame(Frame(0, hip_reply, is_extended_id=True), 0.01) is None     # 29-bit: not ours
    assert core.motors[0].position is None and core.foreign_frames == 1
    assert core.on_frame(Frame(0, hip_reply), 0.01) == 'state'
    assert core.on_frame(Frame(0, knee_reply), 0.01) == 'state'
    assert core.motors[0].position == pytest.approx(1.0, abs=1e-3)
    assert core.motors[1].position == pytest.approx(0.5, abs=1e-3)
    odrive_specs = load_driver(overrides={'motors.protocol': ['odrive', 'odrive'], 'motors.gear_ratio': [3.0, 1.0]})[2]
    loop = Loop(odrive_specs)
    loop.deliver(loop.core.enable(0.0))
    loop.run(0.01)
    frames = loop.core.command('velocity', [18.0, 0.0], loop.now)        # 54 rad/s motor side > MIT v_max 50
    assert odrive.decode_pair(frames[0].data)[0] == pytest.approx(54.0 / (2 * math.pi), rel=1e-6)


def test_odrive_non_finite_estimates_are_decode_errors(odrive_specs):
    loop = Loop(odrive_specs)
    loop.deliver(loop.core.enable(0.0))
    loop.run(0.05, command=('velocity', [0.5, 0.5]))
    loop.emulator.control('nan hip_joint')
    loop.run(0.2, command=('velocity', [0.5, 0.5]))
    hip = loop.core.motors[0]
    assert hip.decode_errors > 100 and 'non-finite' in hip.last_decode_error and not hip.mode_lost
    assert loop.core.joint_state(loop.now).names == ['knee_joint']


def test_after_a_stall_past_the_reply_timeout_the_state_is_published_whole(mit_specs):
    """A driver stalled longer than reply_timeout (a loaded machine) finds every motor stale until it has
    read the replies queued meanwhile: the first one read must not make a joint_states of that joint alone
    (it did: counting only the fresh motors, the hip's reply 'completed' the update); the knee's, read
    next, completes it with both joints."""
    # Motors and driver with a 1 s CAN timeout: the stall is past the reply timeout, not the firmware's.
    loop = Loop(mit_specs, **{'emulator.firmware_timeout': 1.0})
    core = loop.core
    core.safety = core.safety.replace(firmware_timeout=1.0)
    loop.deliver(core.enable(0.0))
    core.joint_state(0.0)                                  # published: nothing pending
    stalled = 0.3                                          # 300 ms later, past reply_timeout (0.1 s)
    hip_frames, knee_frames = [], []
    for frame in core.tick(stalled):
        target = hip_frames if frame.arbitration_id == 1 else knee_frames
        target.extend(loop.emulator.handle(frame, stalled))
    assert hip_frames and knee_frames
    for reply in hip_frames:
        core.on_frame(reply, stalled)
    assert not core.complete_update(stalled)               # the knee's reply is still to be read
    # Nor may the periodic publish, if it falls between the two replies (it did, under load: a
    # joint_states of the hip alone in test_can_motor_driver.py): the hip's news waits its grace.
    assert not core.pending_update(stalled + 0.001, grace=0.01)
    for reply in knee_frames:
        core.on_frame(reply, stalled)
    assert core.complete_update(stalled)
    assert core.joint_state(stalled).names == ['hip_joint', 'knee_joint']


def test_a_motor_that_went_silent_is_left_out_at_the_period(mit_specs):
    # Motors and driver with a 1 s CAN timeout: the stall is past the reply timeout, not the firmware's.
    loop = Loop(mit_specs, **{'emulator.firmware_timeout': 1.0})
    core = loop.core
    core.safety = core.safety.replace(firmware_timeout=1.0)
    loop.deliver(core.enable(0.0))
    core.joint_state(0.0)
    later = 0.5
    for frame in core.tick(later):
        if frame.arbitration_id == 1:                      # the knee does not answer any more
            for reply in loop.emulator.handle(frame, later):
                core.on_frame(reply, later)
    assert not core.complete_update(later) and not core.pending_update(later, grace=0.01)
    assert core.pending_update(later + 0.01, grace=0.01)   # the hip's news waited its grace
    assert core.joint_state(later + 0.01).names == ['hip_joint']
