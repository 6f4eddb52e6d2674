import pytest

from leg_common.param_spec import ParameterValidationError

from can_motor_driver.parameters import load_driver, safety_config


def specs_for(**overrides):
    return load_driver(overrides=overrides)[2]


def test_default_config_is_valid(mit_specs):
    assert [s.joint for s in mit_specs] == ['hip_joint', 'knee_joint']
    hip = mit_specs[0]
    assert (hip.protocol, hip.motor_id, hip.master_id, hip.reply_format) == ('mit', 1, 0, 'tmotor')


def test_the_motors_are_the_one_actuator_definition(mit_specs):
    """MIT ranges, torque limit and velocity gains come from config/actuator.yaml (the file the sim
    reads too), read here independently of the parameter code."""
    import yaml

    from leg_common.params_file import config_path

    with open(config_path('actuator.yaml'), encoding='utf-8') as stream:
        actuator = yaml.safe_load(stream)['/**']['ros__parameters']['actuator']
    for i, spec in enumerate(mit_specs):
        assert (spec.ranges.p_max, spec.ranges.v_max, spec.ranges.t_max, spec.ranges.kp_max,
                spec.ranges.kd_max) == tuple(actuator['mit'][k][i] for k in ('p_max', 'v_max', 't_max', 'kp_max',
                                                                               'kd_max'))
        assert (spec.velocity_kd, spec.velocity_kp) == (actuator['velocity_kd'][i], actuator['velocity_kp'][i])
        assert spec.actuator.name == actuator['name'] and spec.actuator.peak_torque == actuator['peak_torque'][i]
        assert spec.limits.effort == actuator['peak_torque'][i]  # below joints.effort_limit (leg.yaml)
    assert mit_specs[0].limits.velocity == 20.0
    changed = specs_for(**{'actuator.peak_torque': [60.0, 120.0], 'actuator.mit.t_max': [60.0, 120.0]})
    assert changed[0].limits.effort == 60.0 and changed[0].ranges.t_max == 60.0


@pytest.mark.parametrize('overrides, match', [
    ({'motors.direction': [1, 0]}, r"'motors.direction'\[1\] \(knee_joint\).*\+1 or -1"),
    ({'motors.motor_id': [1, 1]}, r"'motors.motor_id'\[1\].*used by two mit motors"),
    ({'motors.master_id': [1, 0]}, r"'motors.master_id'\[0\].*equals the motor id"),
    ({'motors.protocol': ['odrive', 'mit'], 'motors.motor_id': [64, 2]}, r"'motors.motor_id'\[0\].*0..63"),
    ({'actuator.velocity_kd': [101.0, 40.0]}, r"'actuator.velocity_kd'\[0\].*above actuator.mit.kd_max"),
    ({'actuator.velocity_kp': [400.0, 6000.0]}, r"'actuator.velocity_kp'\[1\].*above actuator.mit.kp_max"),
    ({'actuator.corner_speed': [30.0, 9.95]}, r"actuator: .*corner_speed"),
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
    for name in ('bus.reopen_period', 'keepalive_period', 'watchdog_period'):
        with pytest.raises(ParameterValidationError, match=f"'{name}'.*below 'safety.firmware_timeout'"):
            load_driver(overrides={name: 0.1})


def test_bus_interface_choices():
    with pytest.raises(ParameterValidationError, match="'bus.interface'.*'socketcan'"):
        load_driver(overrides={'bus.interface': 'can0'})
