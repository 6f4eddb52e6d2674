"""The launch files of leg_drop_trials (sim trial, robot).

Where launch_ros is importable (a full ROS 2 install) the test builds each LaunchDescription and checks its
nodes; where it is not (the PyPI wheels here have no launch/launch_ros) it parses the files and checks that
every node they start is an installed executable of the named package and that every parameter they set is
one the node declares (the files build their nodes from ``leg_drop_trials.trial_nodes``, so this also
holds the table drop_trial runs to the nodes' declarations). Either way it prints which check ran (and records it as the ``launch_check``
property), so a run without launch_ros does not pass silently as if the launch had been executed.
"""
from __future__ import annotations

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


class _Recorded:
    """Stands in for a launch / launch_ros class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def nodes_from_source(path: str) -> list[tuple[str, str, dict]]:
    """(package, executable, {parameter: value}) of every Node the file's generate_launch_description
    builds, run with stand-ins for launch / launch_ros (not installable from PyPI here)."""
    import sys
    import types

    stand_ins = {
        'launch': {'LaunchDescription': _Recorded}, 'launch.actions': {'DeclareLaunchArgument': _Recorded},
        'launch.conditions': {'IfCondition': _Recorded, 'UnlessCondition': _Recorded},
        'launch.substitutions': {'LaunchConfiguration': _Recorded, 'PythonExpression': _Recorded},
        'launch_ros': {}, 'launch_ros.actions': {'Node': type('Node', (_Recorded,), {})},
    }
    saved = {name: sys.modules.get(name) for name in stand_ins}
    try:
        for name, members in stand_ins.items():
            module = types.ModuleType(name)
            module.__dict__.update(members)
            sys.modules[name] = module
        spec = importlib.util.spec_from_file_location('launch_under_test', path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        description = module.generate_launch_description()
        node_class = stand_ins['launch_ros.actions']['Node']
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module
    nodes = []
    for entity in description.args[0]:
        if isinstance(entity, node_class):
            params = {}
            for item in entity.kwargs['parameters']:
                if isinstance(item, dict):
                    params.update(item)
            nodes.append((entity.kwargs['package'], entity.kwargs['executable'], params))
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
        record_property('launch_check', 'launch_ros not importable: description built with stand-ins, '
                                        'executables and parameters checked')
        print(f'{name}: launch_ros is NOT importable here; built its description with stand-ins for '
              'launch/launch_ros instead (executables installed, parameters declared by the nodes)')
    nodes = nodes_from_source(path)
    assert {(p, e) for p, e, _ in nodes} == EXPECTED_NODES[name]
    for package, executable, params in nodes:
        entry = console_script(executable)
        assert entry is not None, f'{executable} is not an installed executable'
        assert entry.value.split('.')[0] == package, f'{executable} belongs to {entry.value}, not {package}'
        unknown = set(params) - node_parameters(executable)
        assert not unknown, f'{name}: {executable} does not declare {sorted(unknown)}'


def test_drop_trial_command_lines_come_from_the_same_table():
    """drop_trial's command lines: the table's executables, only parameters the nodes declare."""
    from leg_drop_trials.trial_nodes import SIM_TRIAL_NODES

    launch = {(p, e): params for p, e, params in nodes_from_source(installed_launch_file('sim_trial.launch.py'))}
    for entry in SIM_TRIAL_NODES:
        command = entry.command('vmc', 0.15, ['my_rig.yaml'], {'bag_path': '/tmp/x'}
                                if entry.executable == 'trial_recorder' else None)
        assert command[:2] == [entry.executable, '--ros-args']
        names = {a.split(':=')[0] for a in command[2:] if ':=' in a}
        unknown = names - node_parameters(entry.executable)
        assert not unknown, f'drop_trial sets {sorted(unknown)} on {entry.executable}, which it does not declare'
        # The trial parameters are the launch file's too (same names), and doubles look like doubles.
        assert set(entry.trial('vmc', 0.15)) <= set(launch[(entry.package, entry.executable)])
        assert all(not a.endswith(':=0') for a in command)
