"""The launch files of leg_drop_trials (sim trial, robot).

Where launch_ros is importable (a full ROS 2 install) the test builds each LaunchDescription and checks its
nodes; where it is not (the PyPI wheels here have no launch/launch_ros) it parses the files and checks that
every node they start is an installed executable of the named package and that every parameter they set is
one the node declares. Either way it prints which check ran (and records it as the ``launch_check``
property), so a run without launch_ros does not pass silently as if the launch had been executed.
"""
from __future__ import annotations

import ast
import importlib.metadata
import importlib.util
import os

import pytest

LAUNCH_FILES = ('sim_trial.launch.py', 'robot.launch.py')
EXPECTED_NODES = {
    'sim_trial.launch.py': {('leg_drop_trials', 'trial_recorder'), ('force_sensor_driver', 'force_sensor_driver'),
                            ('leg_buffer_control', 'buffer_controller'), ('leg_sim_bridge', 'leg_sim_bridge')},
    'robot.launch.py': {('leg_drop_trials', 'trial_recorder'), ('force_sensor_driver', 'force_sensor_driver'),
                        ('leg_buffer_control', 'buffer_controller'), ('can_motor_driver', 'can_motor_driver'),
                        ('can_motor_driver', 'can_motor_emulator')},
}


def node_parameters(executable: str) -> set[str]:
    """Names a node declares (its ParamSpecs) plus use_sim_time."""
    if executable == 'trial_recorder':
        from leg_drop_trials.parameters import RECORDER_PARAMS as specs
    elif executable == 'force_sensor_driver':
        from force_sensor_driver.parameters import DRIVER_PARAMS as specs
    elif executable == 'buffer_controller':
        from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS as specs
    elif executable == 'leg_sim_bridge':
        from leg_sim_bridge.parameters import BRIDGE_PARAMS, SIM_PARAMS
        specs = SIM_PARAMS + BRIDGE_PARAMS
    elif executable == 'can_motor_driver':
        from can_motor_driver.parameters import ALL_DRIVER_PARAMS as specs
    else:
        from can_motor_driver.parameters import EMULATOR_PARAMS as specs
    return {spec.name for spec in specs} | {'use_sim_time'}


def installed_launch_file(name: str) -> str:
    from ament_index_python.packages import get_package_share_directory

    path = os.path.join(get_package_share_directory('leg_drop_trials'), 'launch', name)
    assert os.path.isfile(path), f'{name} is not installed in share/leg_drop_trials/launch'
    return path


def console_script(executable: str):
    scripts = {e.name: e for e in importlib.metadata.entry_points(group='console_scripts')}
    return scripts.get(executable)


def nodes_from_source(path: str) -> list[tuple[str, str, dict]]:
    """(package, executable, {parameter: value-or-None}) of every node(...) the file starts."""
    tree = ast.parse(open(path, encoding='utf-8').read(), path)
    nodes = []
    for call in ast.walk(tree):
        if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == 'node'):
            continue
        package, executable = (ast.literal_eval(a) for a in call.args[:2])
        params = call.args[2] if len(call.args) > 2 else ast.Dict(keys=[], values=[])
        assert isinstance(params, ast.Dict), f'{path}: parameters of {executable} must be a dict literal'
        nodes.append((package, executable, {ast.literal_eval(k): None for k in params.keys}))
    return nodes


def launch_ros_available() -> bool:
    return importlib.util.find_spec('launch_ros') is not None


@pytest.mark.parametrize('name', LAUNCH_FILES)
def test_launch_file(name, record_property):
    path = installed_launch_file(name)
    if launch_ros_available():
        record_property('launch_check', 'launch_ros: LaunchDescription built and inspected')
        print(f'{name}: launch_ros importable, building the LaunchDescription')
        from launch_ros.actions import Node
        spec = importlib.util.spec_from_file_location('launch_under_test', path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        description = module.generate_launch_description()
        found = {(n.node_package, n.node_executable) for n in description.entities if isinstance(n, Node)}
        assert found == EXPECTED_NODES[name]
    else:
        record_property('launch_check', 'launch_ros not importable: parsed, executables and parameters checked')
        print(f'{name}: launch_ros is NOT importable here; checked the file statically instead '
              '(parsed, executables installed, parameters declared by the nodes)')
    nodes = nodes_from_source(path)
    assert {(p, e) for p, e, _ in nodes} == EXPECTED_NODES[name]
    for package, executable, params in nodes:
        entry = console_script(executable)
        assert entry is not None, f'{executable} is not an installed executable'
        assert entry.value.split('.')[0] == package, f'{executable} belongs to {entry.value}, not {package}'
        unknown = set(params) - node_parameters(executable)
        assert not unknown, f'{name}: {executable} does not declare {sorted(unknown)}'
