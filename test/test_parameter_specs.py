"""Each node's parameter spec and the installed config/*.yaml agree key by key.

The YAML value is the default (docs/architecture.md): every spec parameter must have a value in the
node's config files, and every key of those files must be some node's parameter, so a typo or a
stale key in a params file, or a spec without a value, fails here and not on the robot.
"""
import pytest

from leg_common.params_file import config_path, load_params_file, node_parameters


def node_specs():
    from can_motor_driver import parameters as can_motor
    from force_sensor_driver import parameters as sensor
    from leg_buffer_control import parameters as controller
    from leg_common.leg_config import LEG_PARAMS
    from leg_drop_trials.parameters import RECORDER_PARAMS
    from leg_sim_bridge import parameters as sim
    return {
        controller.NODE_NAME: (controller.BUFFER_CONTROLLER_PARAMS, controller.CONFIG_FILES),
        sensor.NODE_NAME: (sensor.DRIVER_PARAMS, sensor.CONFIG_FILES),
        sim.NODE_NAME: (LEG_PARAMS + sim.SIM_PARAMS + sim.BRIDGE_PARAMS, sim.CONFIG_FILES),
        'trial_recorder': (RECORDER_PARAMS, ('trial_recorder.yaml',)),
        can_motor.NODE_NAME: (tuple(can_motor.ALL_DRIVER_PARAMS), can_motor.CONFIG_FILES),
        can_motor.EMULATOR_NAME: (tuple(can_motor.EMULATOR_PARAMS), can_motor.CONFIG_FILES),
    }


@pytest.mark.parametrize('node', sorted(node_specs()))
def test_every_spec_parameter_has_a_yaml_value(node):
    specs, files = node_specs()[node]
    values = node_parameters([config_path(name) for name in files], node)
    missing = [spec.name for spec in specs if spec.name not in values]
    assert not missing, f'{node}: no value in {files} for {missing}'


def test_every_yaml_key_is_a_parameter_of_a_node_that_reads_it():
    specs = node_specs()
    readers: dict[str, list[str]] = {}
    for node, (_, files) in specs.items():
        for name in files:
            readers.setdefault(name, []).append(node)
    stray = []
    for file_name, nodes in sorted(readers.items()):
        for section, params in load_params_file(config_path(file_name)).items():
            wanted = [n for n in nodes if section in ('/**', '**') or section.lstrip('/') == n]
            assert wanted, f'{file_name}: section {section!r} is read by no node'
            known = set().union(*({spec.name for spec in specs[n][0]} for n in wanted))
            stray += [f'{file_name} {section}: {key}' for key in params if key not in known]
    assert not stray, f'YAML keys without a parameter spec: {stray}'


@pytest.mark.parametrize('node', ['buffer_controller', 'force_sensor_driver', 'leg_sim_bridge', 'trial_recorder'])
def test_topic_names_are_not_parameters(node):
    # Names come from leg_common.interfaces and are remapped, as ROS names are (docs/interfaces.md).
    specs, _ = node_specs()[node]
    assert not [spec.name for spec in specs if spec.name.endswith('_topic')]
