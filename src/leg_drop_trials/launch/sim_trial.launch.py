"""A simulated drop trial with a full ROS 2 install: the four nodes drop_trial starts, as a launch file.

    ros2 launch leg_drop_trials sim_trial.launch.py strategy:=vmc drop_height:=0.15 params_file:=my_rig.yaml
    ros2 service call /leg_sim_bridge/drop std_srvs/srv/Trigger     # release the leg; Ctrl-C closes the bag

The nodes, their order and their trial parameters come from ``leg_drop_trials.trial_nodes`` (the table
drop_trial's supervisor and the in-process path use). Every node reads its defaults from the installed
config/*.yaml; ``params_file`` (same format) overrides any rig, sensor or controller value.
``drop_trial`` does the same without ros2 launch and analyses the bag.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from leg_buffer_control.parameters import STRATEGIES
from leg_drop_trials.trial_nodes import SIM_TRIAL_NODES


def generate_launch_description():
    strategy = LaunchConfiguration('strategy')
    height = LaunchConfiguration('drop_height')
    params_file = LaunchConfiguration('params_file')
    output_dir = LaunchConfiguration('output_dir')
    has_file = PythonExpression(["'", params_file, "' != ''"])

    def node(entry):
        """The node twice, with and without the user's params file (launch cannot add it optionally)."""
        parameters = entry.parameters(strategy, height, {'output_dir': output_dir}
                                      if entry.executable == 'trial_recorder' else None)
        return [
            Node(package=entry.package, executable=entry.executable, name=entry.executable, output='screen',
                 parameters=[params_file, parameters], condition=IfCondition(has_file)),
            Node(package=entry.package, executable=entry.executable, name=entry.executable, output='screen',
                 parameters=[parameters], condition=UnlessCondition(has_file)),
        ]

    return LaunchDescription([
        DeclareLaunchArgument('strategy', default_value='velocity_planning',
                              description=' | '.join(STRATEGIES)),
        DeclareLaunchArgument('drop_height', default_value='0.1', description='[m]'),
        DeclareLaunchArgument('params_file', default_value='', description='params file overriding config/'),
        DeclareLaunchArgument('output_dir', default_value='trials', description='bag folder parent'),
        *(n for entry in SIM_TRIAL_NODES for n in node(entry)),
    ])
