import pytest

from leg_common.param_spec import ParameterValidationError

from can_motor_driver.parameters import load_driver, safety_config


def specs_for(**overrides):
    return load_driver(overrides=overrides)[2]


def test_default_config_is_valid(mit_specs):
    assert [s.joint for s in mit_specs] == ['hip_joint', 'knee_joint']
    hip = mit_specs[0]
    assert (hip.protocol, hip.motor_id, hip.master_id, hip.reply_format) == ('mit', 1, 0, 'tmotor')
    assert (hip.ranges.p_max, hip.ranges.v_max, hip.ranges.t_max) == (12.5, 50.0, 18.0)
    assert hip.limits.velocity == 20.0 and hip.limits.effort == 18.0   # min of leg.yaml and can_motor.yaml


@pytest.mark.parametrize('overrides, match', [
    ({'motors.direction': [1, 0]}, r"'motors.direction'\[1\] \(knee_joint\).*\+1 or -1"),
    ({'motors.motor_id': [1, 1]}, r"'motors.motor_id'\[1\].*used by two mit motors"),
    ({'motors.master_id': [1, 0]}, r"'motors.master_id'\[0\].*equals the motor id"),
    ({'motors.protocol': ['odrive', 'mit'], 'motors.motor_id': [64, 2]}, r"'motors.motor_id'\[0\].*0..63"),
    ({'motors.velocity_kd': [6.0, 2.0]}, r"'motors.velocity_kd'\[0\].*above motors.kd_max"),
    ({'motors.protocol': ['can', 'mit']}, r"'motors.protocol'.*'mit', 'odrive'"),
    ({'motors.gear_ratio': [1.0]}, r"'motors.gear_ratio'.*1 elements.*2 elements"),
    ({'command_timeout': 0.0}, r"'command_timeout'.*\[0.005, 5\]"),
    # damiao byte 0 = state << 4 | id: a tmotor #17 on the same master id answers like damiao #1 enabled
    ({'motors.reply_format': ['damiao', 'tmotor'], 'motors.motor_id': [1, 17]},
     r"'motors.reply_format'\[1\].*cannot be told from those of hip_joint"),
    ({'motors.motor_id': [0, 2], 'motors.master_id': [3, 0]}, r"'motors.motor_id'\[0\].*knee_joint replies on"),
    ({'motors.protocol': ['odrive', 'mit'], 'motors.motor_id': [0, 3], 'motors.master_id': [0, 0x7]},
     r"'motors.motor_id'.*replies on"),
])
def test_bad_parameters_name_the_parameter(overrides, match):
    with pytest.raises(ParameterValidationError, match=match):
        specs_for(**overrides)


def test_mixed_reply_formats_on_one_master_id_are_fine_when_distinguishable():
    specs = specs_for(**{'motors.reply_format': ['tmotor', 'cheetah']})
    assert [s.reply_format for s in specs] == ['tmotor', 'cheetah']
    assert specs_for(**{'motors.reply_format': ['damiao', 'tmotor'], 'motors.motor_id': [1, 2]})


def test_periods_below_the_firmware_timeout():
    p = load_driver()[0]
    assert safety_config(p).firmware_timeout == 0.1
    for name in ('bus.reopen_period', 'keepalive_period'):
        with pytest.raises(ParameterValidationError, match=f"'{name}'.*below safety.firmware_timeout"):
            safety_config({**p, name: 0.1})


def test_bus_interface_choices():
    with pytest.raises(ParameterValidationError, match="'bus.interface'.*'socketcan'"):
        load_driver(overrides={'bus.interface': 'can0'})
