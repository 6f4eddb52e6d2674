"""The launch files of leg_drop_trials (sim trial, robot), run against a minimal stand-in of launch/launch_ros.

The PyPI wheels here have no launch/launch_ros, so this file brings a small interpreter of the part of
their API the files use (launch arguments, LaunchConfiguration / PythonExpression substitutions,
If/UnlessCondition, launch_ros Node, RegisterEventHandler + OnProcessExit, LogInfo, Shutdown) and
*executes* each description as ``ros2 launch`` would: arguments declared and given, conditions evaluated,
each started Node turned into the command line launch_ros runs (``<exe> [arguments] --ros-args -r
__node:=<name> --params-file <file>`` with the dict parameters written to a params file, as launch_ros
does). Then it checks that every executable is an installed console script of the named package, every
parameter file exists and holds values the node accepts (the node's own specs and rules, through
leg_common.config), and that the node's own argument parsing takes the command line (rclpy's for the
nodes, argparse for can_motor_emulator and leg_drop). Process exits are simulated to check the start
order of sim_trial.launch.py (drop_trial's waves). Where launch_ros is importable (a full ROS 2 install)
the real LaunchDescription is built too. The ``launch_check`` property says which ran.
"""
from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import sys
import types

import pytest
import yaml

LAUNCH_FILES = ('sim_trial.launch.py', 'robot.launch.py')


# --- the stand-in ------------------------------------------------------------------------------------
class Context:
    def __init__(self, given: dict[str, str]):
        self.given = dict(given)
        self.arguments: dict[str, str] = {}
        self.declared: set[str] = set()


def resolve(value, context: Context) -> str:
    """launch's rules: a substitution performs, a list of them concatenates, text is itself."""
    if isinstance(value, Substitution):
        return value.perform(context)
    if isinstance(value, (list, tuple)):
        return ''.join(resolve(v, context) for v in value)
    return str(value)


class Substitution:
    def perform(self, context: Context) -> str:
        raise NotImplementedError


class LaunchConfiguration(Substitution):
    def __init__(self, name, default=None):
        self.name, self.default = name, default

    def perform(self, context):
        if self.name not in context.arguments:
            assert self.default is not None, f'launch argument {self.name!r} used but never declared'
            return resolve(self.default, context)
        return context.arguments[self.name]


class PythonExpression(Substitution):
    def __init__(self, expression):
        self.expression = expression

    def perform(self, context):
        import math
        return str(eval(resolve(self.expression, context), {'math': math}))   # noqa: S307 - launch does this


class _Condition:
    def __init__(self, predicate):
        self.predicate = predicate

    def holds(self, context) -> bool:
        text = resolve(self.predicate, context).strip().lower()
        assert text in ('true', 'false', '1', '0'), f'a condition evaluated to {text!r}'
        return text in ('true', '1')


class IfCondition(_Condition):
    def evaluate(self, context):
        return self.holds(context)


class UnlessCondition(_Condition):
    def evaluate(self, context):
        return not self.holds(context)


class Action:
    def __init__(self, *args, condition=None, **kwargs):
        self.args, self.kwargs, self.condition = args, kwargs, condition


class LaunchDescription(Action):
    pass


class DeclareLaunchArgument(Action):
    pass


class LogInfo(Action):
    pass


class Shutdown(Action):
    pass


class RegisterEventHandler(Action):
    pass


class OnProcessExit:
    def __init__(self, target_action, on_exit):
        self.target_action, self.on_exit = target_action, on_exit


class OnProcessStart:
    def __init__(self, target_action, on_start):
        self.target_action, self.on_start = target_action, on_start


class Node(Action):
    pass


STAND_INS = {
    'launch': {'LaunchDescription': LaunchDescription},
    'launch.actions': {'DeclareLaunchArgument': DeclareLaunchArgument, 'LogInfo': LogInfo,
                       'RegisterEventHandler': RegisterEventHandler, 'Shutdown': Shutdown},
    'launch.conditions': {'IfCondition': IfCondition, 'UnlessCondition': UnlessCondition},
    'launch.event_handlers': {'OnProcessExit': OnProcessExit, 'OnProcessStart': OnProcessStart},
    'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration, 'PythonExpression': PythonExpression},
    'launch_ros': {}, 'launch_ros.actions': {'Node': Node},
}


def _substituted(value) -> bool:
    return isinstance(value, Substitution) or (
        isinstance(value, (list, tuple)) and any(isinstance(v, Substitution) for v in value))


class Started:
    """A node the launch started: its entity, the command line launch_ros builds, its params files."""

    def __init__(self, entity: Node, context: Context, tmp_dir):
        kw = entity.kwargs
        self.entity, self.package, self.executable = entity, kw['package'], kw['executable']
        self.name = kw.get('name') or self.executable
        self.arguments = [resolve(a, context) for a in kw.get('arguments') or []]
        self.params_files: list[str] = []
        self.values: dict = {}
        for index, item in enumerate(kw.get('parameters') or []):
            if isinstance(item, dict):
                # launch_ros: a substitution is performed and its text read as YAML (the type)
                values = {k: yaml.safe_load(resolve(v, context)) if _substituted(v) else v
                          for k, v in item.items()}
                path = os.path.join(tmp_dir, f'{self.name}_{index}_{len(os.listdir(tmp_dir))}.yaml')
                with open(path, 'w', encoding='utf-8') as stream:
                    yaml.safe_dump({'/**': {'ros__parameters': values}}, stream)
                self.values.update(values)
                self.params_files.append(path)
            else:
                path = resolve(item, context)
                assert os.path.isfile(path), f'{self.executable}: parameter file {path!r} does not exist'
                self.params_files.append(path)
        self.command = [self.executable, *self.arguments, '--ros-args', '-r', f'__node:={self.name}',
                        *(a for path in self.params_files for a in ('--params-file', path))]


class LaunchRun:
    """Executes a LaunchDescription of the stand-ins: ``started`` nodes, ``exit(node, code)`` fires the
    OnProcessExit handlers of that node, ``shutdown`` the Shutdown actions reached."""

    def __init__(self, description: LaunchDescription, given: dict[str, str], tmp_dir):
        self.context = Context(given)
        self.tmp_dir = str(tmp_dir)
        self.started: list[Started] = []
        self.handlers: list[OnProcessExit] = []
        self.shutdown: list[Shutdown] = []
        self.logged: list[str] = []
        (entities,) = description.args
        self.visit(entities)
        unknown = set(given) - self.context.declared
        assert not unknown, f'launch arguments {sorted(unknown)} are not declared by the file'

    def visit(self, entities) -> None:
        for entity in entities or ():
            if entity.condition is not None and not entity.condition.evaluate(self.context):
                continue
            if isinstance(entity, DeclareLaunchArgument):
                (name,) = entity.args
                self.context.declared.add(name)
                self.context.arguments[name] = self.context.given.get(name, entity.kwargs.get('default_value'))
                assert self.context.arguments[name] is not None, f'launch argument {name!r} has no default'
            elif isinstance(entity, Node):
                self.started.append(Started(entity, self.context, self.tmp_dir))
            elif isinstance(entity, RegisterEventHandler):
                (handler,) = entity.args
                assert isinstance(handler, OnProcessExit), handler
                self.handlers.append(handler)
            elif isinstance(entity, Shutdown):
                self.shutdown.append(entity)
            elif isinstance(entity, LogInfo):
                self.logged.append(resolve(entity.kwargs.get('msg', ''), self.context))
            else:
                raise AssertionError(f'the stand-in does not know {type(entity).__name__}')

    def exit(self, started: Started, returncode: int) -> None:
        event = types.SimpleNamespace(returncode=returncode, action=started.entity)
        for handler in self.handlers:
            if handler.target_action is started.entity:
                actions = handler.on_exit(event, self.context) if callable(handler.on_exit) else handler.on_exit
                self.visit(actions)

    def executables(self) -> list[str]:
        return [s.executable for s in self.started]

    def one(self, executable: str) -> Started:
        (found,) = [s for s in self.started if s.executable == executable]
        return found


def installed_launch_file(name: str) -> str:
    from ament_index_python.packages import get_package_share_directory

    path = os.path.join(get_package_share_directory('leg_drop_trials'), 'launch', name)
    assert os.path.isfile(path), f'{name} is not installed in share/leg_drop_trials/launch'
    return path


def description_of(name: str) -> LaunchDescription:
    saved = {module: sys.modules.get(module) for module in STAND_INS}
    try:
        for module, members in STAND_INS.items():
            stand_in = types.ModuleType(module)
            stand_in.__dict__.update(members)
            sys.modules[module] = stand_in
        spec = importlib.util.spec_from_file_location('launch_under_test', installed_launch_file(name))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.generate_launch_description()
    finally:
        for module, previous in saved.items():
            if previous is None:
                sys.modules.pop(module, None)
            else:
                sys.modules[module] = previous


def launch(name: str, tmp_path, **given) -> LaunchRun:
    folder = tmp_path / f'launch_{len(list(tmp_path.iterdir()))}'
    folder.mkdir()
    return LaunchRun(description_of(name), given, folder)


# --- what a started node must accept -----------------------------------------------------------------
def console_script(executable: str):
    scripts = {e.name: e for e in importlib.metadata.entry_points(group='console_scripts')}
    return scripts.get(executable)


def node_specs(executable: str):
    """(ParameterSet, node name in the params files, installed config files) of a node."""
    if executable == 'trial_recorder':
        from leg_drop_trials.parameters import RECORDER_PARAMS
        return RECORDER_PARAMS, 'trial_recorder', ('trial_recorder.yaml',)
    if executable == 'force_sensor_driver':
        from force_sensor_driver.parameters import CONFIG_FILES, DRIVER_PARAMS, NODE_NAME
        from leg_common.leg_config import LEG_PARAMS
        return LEG_PARAMS + DRIVER_PARAMS, NODE_NAME, CONFIG_FILES
    if executable == 'buffer_controller':
        from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS, CONFIG_FILES, NODE_NAME
        return BUFFER_CONTROLLER_PARAMS, NODE_NAME, CONFIG_FILES
    if executable == 'leg_sim_bridge':
        from leg_common.leg_config import LEG_PARAMS
        from leg_sim_bridge.parameters import BRIDGE_PARAMS, CONFIG_FILES, NODE_NAME, SIM_PARAMS
        return LEG_PARAMS + SIM_PARAMS + BRIDGE_PARAMS, NODE_NAME, CONFIG_FILES
    if executable == 'can_motor_driver':
        from can_motor_driver.parameters import ALL_DRIVER_PARAMS, CONFIG_FILES, NODE_NAME
        return ALL_DRIVER_PARAMS, NODE_NAME, CONFIG_FILES
    raise KeyError(executable)


def check_started(started: Started) -> None:
    """The executable exists in its package; its command line and parameter files are ones it takes."""
    entry = console_script(started.executable)
    assert entry is not None, f'{started.executable} is not an installed executable'
    assert entry.value.split('.')[0] == started.package, \
        f'{started.executable} belongs to {entry.value}, not {started.package}'
    if started.executable == 'can_motor_emulator':
        from can_motor_driver import emulator
        args = emulator.parse_args(started.command[1:])       # argparse: exit 2 on what it does not take
        emulator.load(args)                                   # the params files' values, validated
        return
    if started.executable == 'leg_drop':
        from leg_drop_trials.leg_drop import parse_args
        parse_args(started.command)
        return
    from leg_common.config import load_config

    specs, node_name, config_files = node_specs(started.executable)
    unknown = set(started.values) - set(specs.names) - {'use_sim_time'}
    assert not unknown, f'{started.executable} does not declare {sorted(unknown)}'
    # Every value as the node resolves it (installed config, then the launch's files): specs and rules.
    load_config(specs, node_name, config_files, started.params_files)
    # rcl parses the command line and every params file (what the node's rclpy.init does).
    import rclpy
    context = rclpy.Context()
    rclpy.init(args=started.command, context=context)
    context.try_shutdown()


# --- the tests ---------------------------------------------------------------------------------------
@pytest.fixture
def rig_file(tmp_path):
    path = tmp_path / 'my_rig.yaml'
    path.write_text('/**:\n  ros__parameters:\n    leg:\n      hip_mass: 10.0\n'
                    'buffer_controller:\n  ros__parameters:\n    contact:\n      force_threshold: 60.0\n')
    return str(path)


def test_sim_trial_starts_drop_trials_waves_in_order(tmp_path, rig_file, record_property):
    from leg_drop_trials.trial_nodes import RESYNC_QUIET, SIM_TRIAL_NODES

    record_property('launch_check', 'stand-in launch/launch_ros: description executed, start order simulated')
    run = launch('sim_trial.launch.py', tmp_path, strategy='vmc', drop_height='0.15', params_file=rig_file)
    first = [n.executable for n in SIM_TRIAL_NODES if n.wave == 0]
    # Wave 0 and the waiter at once; the bridge not yet: it waits for them to listen.
    assert sorted(run.executables()) == sorted([*first, 'leg_drop'])
    waiter = run.one('leg_drop')
    assert waiter.arguments[:2] == ['--wait-listening', ','.join(first)]
    run.exit(run.one('trial_recorder'), 0)            # an unrelated exit starts nothing
    assert 'leg_sim_bridge' not in run.executables()
    run.exit(waiter, 0)
    assert run.executables()[-1] == 'leg_sim_bridge' and not run.shutdown
    bridge = run.one('leg_sim_bridge')
    assert bridge.values['lockstep.resync_quiet'] == RESYNC_QUIET and bridge.values['drop.height'] == 0.15
    assert rig_file in bridge.params_files
    assert run.one('buffer_controller').values['strategy'] == 'vmc'
    for started in run.started:
        check_started(started)
    # The waiter failed (a node did not come up): no bridge, the launch shuts down.
    failed = launch('sim_trial.launch.py', tmp_path)
    failed.exit(failed.one('leg_drop'), 1)
    assert 'leg_sim_bridge' not in failed.executables() and failed.shutdown
    assert not any(p == rig_file for s in failed.started for p in s.params_files)   # params_file not given


def test_sim_trial_without_a_params_file_uses_the_installed_config(tmp_path):
    run = launch('sim_trial.launch.py', tmp_path)
    run.exit(run.one('leg_drop'), 0)
    assert sorted(run.executables()) == sorted(['trial_recorder', 'force_sensor_driver', 'buffer_controller',
                                                'leg_drop', 'leg_sim_bridge'])
    for started in run.started:
        check_started(started)


@pytest.mark.parametrize('emulate', ['true', 'false'])
def test_robot_launch_with_and_without_the_emulator(tmp_path, rig_file, emulate):
    """emulate:=true starts can_motor_emulator with the ROS arguments launch_ros appends (its argparse
    once exited 2 on them)."""
    run = launch('robot.launch.py', tmp_path, emulate=emulate, params_file=rig_file, strategy='vmc')
    expected = {'trial_recorder', 'force_sensor_driver', 'buffer_controller', 'can_motor_driver'}
    assert set(run.executables()) == expected | ({'can_motor_emulator'} if emulate == 'true' else set())
    assert len(run.executables()) == len(set(run.executables()))      # each node once
    for started in run.started:
        check_started(started)
    if emulate == 'true':
        assert '--ros-args' in run.one('can_motor_emulator').command


def test_the_stand_in_catches_what_it_checks(tmp_path):
    """The checks fail on the defects they guard: an undeclared argument, a missing parameter file, an
    executable that is not installed, a parameter the node does not declare."""
    with pytest.raises(AssertionError, match='not declared'):
        launch('sim_trial.launch.py', tmp_path, no_such_argument='1')
    with pytest.raises(AssertionError, match='does not exist'):
        launch('sim_trial.launch.py', tmp_path, params_file=str(tmp_path / 'missing.yaml'))
    run = launch('sim_trial.launch.py', tmp_path)
    recorder = run.one('trial_recorder')
    recorder.executable = 'no_such_node'
    with pytest.raises(AssertionError, match='not an installed executable'):
        check_started(recorder)
    controller = run.one('buffer_controller')
    controller.values['no.such.parameter'] = 1.0
    with pytest.raises(AssertionError, match='does not declare'):
        check_started(controller)


@pytest.mark.skipif(importlib.util.find_spec('launch_ros') is None,
                    reason='launch_ros is not installed (PyPI wheels): the stand-in tests above ran instead')
@pytest.mark.parametrize('name', LAUNCH_FILES)
def test_launch_file_with_the_real_launch_ros(name, record_property):
    record_property('launch_check', 'launch_ros: LaunchDescription built')
    from launch import LaunchDescription as Real
    spec = importlib.util.spec_from_file_location('launch_under_test', installed_launch_file(name))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert isinstance(module.generate_launch_description(), Real)


def test_drop_trial_command_lines_come_from_the_same_table(tmp_path):
    """drop_trial's command lines: the table's executables, only parameters the nodes declare, the same
    trial parameters as the launch file's."""
    from leg_drop_trials.trial_nodes import ATTACHED_TRIAL_NODES, SIM_TRIAL_NODES

    run = launch('sim_trial.launch.py', tmp_path, strategy='vmc', drop_height='0.15')
    run.exit(run.one('leg_drop'), 0)
    for entry in (*SIM_TRIAL_NODES, *ATTACHED_TRIAL_NODES):
        command = entry.command('vmc', 0.15, ['my_rig.yaml'], {'bag_path': '/tmp/x'}
                                if entry.executable == 'trial_recorder' else None)
        assert command[:2] == [entry.executable, '--ros-args']
        names = {a.split(':=')[0] for a in command[2:] if ':=' in a and not a.startswith('__')}
        specs, _, _ = node_specs(entry.executable)
        unknown = names - set(specs.names) - {'use_sim_time'}
        assert not unknown, f'drop_trial sets {sorted(unknown)} on {entry.executable}, which it does not declare'
        launched = run.one(entry.executable).values
        assert {k: launched[k] for k in entry.trial('vmc', 0.15)} == entry.trial('vmc', 0.15)
        assert all(not a.endswith(':=0') for a in command)
    assert '__node:=leg_drop_recorder' in ATTACHED_TRIAL_NODES[0].command('vmc', 0.15)
