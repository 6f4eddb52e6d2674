"""A simulated drop trial with a full ROS 2 install: the four nodes drop_trial starts, in drop_trial's order.

    ros2 launch leg_drop_trials sim_trial.launch.py strategy:=vmc drop_height:=0.15 params_file:=my_rig.yaml
    ros2 run leg_drop_trials leg_drop        # reset, drop, record and analyse one trial; again for the next
    # Ctrl-C stops the nodes and closes the session bag of trial_recorder

The nodes, their start waves and their trial parameters come from ``leg_drop_trials.trial_nodes`` (the
table drop_trial's supervisor and the in-process path use). As in drop_trial, the bridge starts last:
``leg_drop --wait-listening`` waits until the nodes of the earlier wave subscribe their inputs and exits 0,
and only then (OnProcessExit) does the next wave start; if it fails the launch shuts down. The bridge gets
drop_trial's lockstep settings (the table's ``supervised`` values: ``lockstep.resync_quiet``, the
diagnostics period). Every node reads its defaults from the installed config/*.yaml; ``params_file``
(same format) overrides any rig, sensor or controller value.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, RegisterEventHandler, Shutdown
from launch.conditions import IfCondition, UnlessCondition
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from leg_buffer_control.parameters import STRATEGIES
from leg_drop_trials.trial_nodes import SIM_TRIAL_NODES

# What drop_trial sets per trial on top of the table's supervised values, not a launch's business.
RUN_ONLY = ('mode', 'realtime_priority')


def generate_launch_description():
    strategy = LaunchConfiguration('strategy')
    height = LaunchConfiguration('drop_height')
    params_file = LaunchConfiguration('params_file')
    output_dir = LaunchConfiguration('output_dir')
    has_file = PythonExpression(["'", params_file, "' != ''"])

    def node(entry):
        """The node twice, with and without the user's params file (launch cannot add it optionally)."""
        extra = {k: v for k, v in entry.supervised.items() if k not in RUN_ONLY}
        if entry.executable == 'trial_recorder':
            extra['output_dir'] = output_dir
        parameters = entry.parameters(strategy, height, extra)
        return [
            Node(package=entry.package, executable=entry.executable, name=entry.executable, output='screen',
                 parameters=[params_file, parameters], condition=IfCondition(has_file)),
            Node(package=entry.package, executable=entry.executable, name=entry.executable, output='screen',
                 parameters=[parameters], condition=UnlessCondition(has_file)),
        ]

    waves = sorted({entry.wave for entry in SIM_TRIAL_NODES})

    def from_wave(index):
        """Wave ``index``'s nodes; then a waiter for every node so far, whose clean exit starts the rest."""
        actions = [n for entry in SIM_TRIAL_NODES if entry.wave == waves[index] for n in node(entry)]
        if index + 1 == len(waves):
            return actions
        before = [entry.executable for entry in SIM_TRIAL_NODES if entry.wave <= waves[index]]
        waiter = Node(package='leg_drop_trials', executable='leg_drop', name=f'leg_drop_wait_{index}',
                      output='screen', arguments=['--wait-listening', ','.join(before), '--timeout', '60'])

        def on_exit(event, context):
            if event.returncode == 0:
                return from_wave(index + 1)
            return [LogInfo(msg=f'{", ".join(before)} did not start listening: not starting the next wave'),
                    Shutdown(reason='the node set did not come up')]
        return [*actions, waiter, RegisterEventHandler(OnProcessExit(target_action=waiter, on_exit=on_exit))]

    return LaunchDescription([
        DeclareLaunchArgument('strategy', default_value='velocity_planning',
                              description=' | '.join(STRATEGIES)),
        DeclareLaunchArgument('drop_height', default_value='0.1', description='[m]'),
        DeclareLaunchArgument('params_file', default_value='', description='params file overriding config/'),
        DeclareLaunchArgument('output_dir', default_value='trials', description='bag folder parent'),
        *from_wave(0),
    ])
