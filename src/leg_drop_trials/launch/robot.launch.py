"""The node set on the robot (or the bench): load-cell driver, buffer controller, CAN motor driver and
the trial recorder, on the wall clock. With a full ROS 2 install:

    ros2 launch leg_drop_trials robot.launch.py strategy:=velocity_planning drop_height:=0.1 \\
        params_file:=my_robot.yaml
    ros2 service call /can_motor_driver/enable std_srvs/srv/Trigger
    ros2 service call /buffer_controller/arm std_srvs/srv/Trigger   # or let the free fall arm it

The nodes and their trial parameters come from ``leg_drop_trials.trial_nodes.ROBOT_NODES``. The bag
(trials/<UTC>_<strategy>_<height>mm) has no /sim ground truth; ``trial_report BAG`` analyses it from
/foot_force and the joint states. ``emulate:=true`` adds can_motor_emulator for a dry run.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from leg_drop_trials.trial_nodes import ROBOT_EMULATOR, ROBOT_NODES


def generate_launch_description():
    strategy = LaunchConfiguration('strategy')
    height = LaunchConfiguration('drop_height')
    params_file = LaunchConfiguration('params_file')
    has_file = PythonExpression(["'", params_file, "' != ''"])

    def node(entry, condition=None):
        with_file = IfCondition(PythonExpression([has_file, ' and ', condition or 'True']))
        without = IfCondition(PythonExpression(['not ', has_file, ' and ', condition or 'True']))
        parameters = entry.parameters(strategy, height)
        return [
            Node(package=entry.package, executable=entry.executable, name=entry.executable, output='screen',
                 parameters=[params_file, parameters], condition=with_file),
            Node(package=entry.package, executable=entry.executable, name=entry.executable, output='screen',
                 parameters=[parameters], condition=without),
        ]

    emulate = LaunchConfiguration('emulate')
    return LaunchDescription([
        DeclareLaunchArgument('strategy', default_value='velocity_planning'),
        DeclareLaunchArgument('drop_height', default_value='0.1', description='[m] (metadata, fallback speed)'),
        DeclareLaunchArgument('params_file', default_value='', description='params file overriding config/'),
        DeclareLaunchArgument('emulate', default_value='false', description='also run can_motor_emulator'),
        *(n for entry in ROBOT_NODES for n in node(entry)),
        *node(ROBOT_EMULATOR, condition=PythonExpression(["'", emulate, "' == 'true'"])),
    ])
