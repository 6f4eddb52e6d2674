"""Byte-exact vectors and round trips at the range edges for the MIT and ODrive CANSimple codecs."""
import math
import struct

import pytest

from can_motor_driver.protocols import mit, odrive

AK = mit.AK80_9


def test_mit_all_zero_command_vector():
    assert mit.encode_command(mit.MitCommand(), AK).hex(' ') == '7f ff 7f f0 00 00 07 ff'


def test_mit_velocity_damping_vector():
    frame = mit.encode_command(mit.MitCommand(velocity=1.0, kd=2.0), AK)
    assert frame.hex(' ') == '7f ff 82 80 00 66 67 ff'


def test_mit_range_edges_saturate_fields():
    top = mit.MitCommand(position=12.5, velocity=50.0, kp=500.0, kd=5.0, torque=18.0)
    assert mit.encode_command(top, AK).hex(' ') == 'ff ff ff ff ff ff ff ff'
    bottom = mit.MitCommand(position=-12.5, velocity=-50.0, kp=0.0, kd=0.0, torque=-18.0)
    assert mit.encode_command(bottom, AK).hex(' ') == '00 00 00 00 00 00 00 00'
    beyond = mit.MitCommand(position=99.0, velocity=-99.0, kp=1e4, kd=-1.0, torque=1e3)
    assert mit.encode_command(beyond, AK) == mit.encode_command(
        mit.MitCommand(position=12.5, velocity=-50.0, kp=500.0, kd=0.0, torque=18.0), AK)


@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
def test_mit_rejects_non_finite(value):
    with pytest.raises(mit.MitCodecError, match='non-finite'):
        mit.encode_command(mit.MitCommand(velocity=value), AK)


@pytest.mark.parametrize('command', [
    mit.MitCommand(12.5, 50.0, 500.0, 5.0, 18.0), mit.MitCommand(-12.5, -50.0, 0.0, 0.0, -18.0),
    mit.MitCommand(0.1234, -3.21, 12.0, 0.75, 4.5), mit.MitCommand(-12.49, 49.9, 499.0, 4.99, -17.9)])
def test_mit_command_round_trip(command):
    back = mit.decode_command(mit.encode_command(command, AK), AK)
    step = mit.quantum(AK)
    for field in ('position', 'velocity', 'kp', 'kd', 'torque'):
        assert abs(getattr(back, field) - getattr(command, field)) <= step[field] + 1e-12, field


def test_mit_special_frames():
    assert mit.ENTER_MOTOR_MODE.hex(' ') == 'ff ff ff ff ff ff ff fc'
    assert mit.EXIT_MOTOR_MODE.hex(' ') == 'ff ff ff ff ff ff ff fd'
    assert mit.SET_ZERO.hex(' ') == 'ff ff ff ff ff ff ff fe'
    assert mit.special_frame(mit.ENTER_MOTOR_MODE) == 'enter'
    assert mit.special_frame(mit.EXIT_MOTOR_MODE) == 'exit'
    assert mit.special_frame(mit.SET_ZERO) == 'zero'
    assert mit.special_frame(mit.encode_command(mit.MitCommand(), AK)) is None


def test_mit_reply_vectors():
    # id 1 at zero position, zero velocity, zero torque.
    zero = mit.MitReply(1, 0.0, 0.0, 0.0, temperature=35.0, error=0)
    assert mit.encode_reply(zero, AK, 'cheetah').hex(' ') == '01 7f ff 7f f7 ff'
    assert mit.encode_reply(zero, AK, 'tmotor').hex(' ') == '01 7f ff 7f f7 ff 23 00'
    damiao = mit.MitReply(3, 0.0, 0.0, 0.0, temperature=40.0, error=1, mos_temperature=30.0)
    assert mit.encode_reply(damiao, AK, 'damiao').hex(' ') == '13 7f ff 7f f7 ff 1e 28'
    decoded = mit.decode_reply(bytes.fromhex('13 7f ff 7f f7 ff 1e 28'), AK, 'damiao')
    assert (decoded.motor_id, decoded.error, decoded.mos_temperature, decoded.temperature) == (3, 1, 30.0, 40.0)
    cold = mit.decode_reply(bytes.fromhex('02 7f ff 7f f7 ff ec 05'), AK, 'tmotor')
    assert (cold.motor_id, cold.temperature, cold.error) == (2, -20.0, 5)


@pytest.mark.parametrize('reply_format', mit.REPLY_FORMATS)
@pytest.mark.parametrize('state', [(12.5, 50.0, 18.0), (-12.5, -50.0, -18.0), (1.0, -2.0, 3.0)])
def test_mit_reply_round_trip(reply_format, state):
    reply = mit.MitReply(5, *state, temperature=41.0, error=1, mos_temperature=33.0)
    back = mit.decode_reply(mit.encode_reply(reply, AK, reply_format), AK, reply_format)
    step = mit.quantum(AK)
    assert back.motor_id == 5
    assert abs(back.position - state[0]) <= step['position']
    assert abs(back.velocity - state[1]) <= step['velocity']
    assert abs(back.torque - state[2]) <= step['torque']
    if reply_format != 'cheetah':
        assert back.temperature == 41.0 and back.error == 1


def test_mit_short_reply_rejected():
    with pytest.raises(mit.MitCodecError, match='needs 8 bytes'):
        mit.decode_reply(b'\x01\x02\x03\x04\x05\x06', AK, 'tmotor')
    assert mit.reply_motor_id(b'\x01', 'cheetah') is None


def test_odrive_set_input_vel_vector():
    assert odrive.arbitration_id(1, odrive.SET_INPUT_VEL) == 0x02D
    assert odrive.encode_set_input_vel(-2.5, 0.25).hex(' ') == '00 00 20 c0 00 00 80 3e'


def test_odrive_ids_and_payloads():
    assert odrive.split_id(0x02D) == (1, odrive.SET_INPUT_VEL)
    assert odrive.arbitration_id(63, odrive.GET_TORQUES) == 0x7FC
    with pytest.raises(odrive.OdriveCodecError, match='node id 64'):
        odrive.arbitration_id(64, odrive.HEARTBEAT)
    assert odrive.encode_set_axis_state(odrive.AXIS_STATE_CLOSED_LOOP_CONTROL).hex(' ') == '08 00 00 00'
    assert odrive.encode_set_controller_mode(odrive.CONTROL_MODE_VELOCITY).hex(' ') == \
        '02 00 00 00 01 00 00 00'
    assert odrive.encode_set_input_torque(1.0).hex(' ') == '00 00 80 3f'
    beat = odrive.Heartbeat(axis_error=0x800, axis_state=8, procedure_result=0, trajectory_done=1)
    assert odrive.encode_heartbeat(beat).hex(' ') == '00 08 00 00 08 00 01 00'
    assert odrive.decode_heartbeat(odrive.encode_heartbeat(beat)) == beat
    assert odrive.decode_pair(struct.pack('<ff', 1.5, -0.25)) == (1.5, -0.25)
    with pytest.raises(odrive.OdriveCodecError, match='non-finite'):
        odrive.encode_set_input_vel(math.nan)
    with pytest.raises(odrive.OdriveCodecError, match='8 bytes'):
        odrive.decode_pair(b'\x00' * 4)
