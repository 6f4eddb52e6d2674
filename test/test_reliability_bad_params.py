"""A bad params file stops every node at start-up: exit code 2, the parameter named, nothing
published on any topic of the interface contract. A params file that is not one (malformed YAML,
tabs, not a mapping, missing) or a ``-p`` without a value: exit code 2 naming the file and line or
the argument, no traceback (rclpy.init raised an RCLError, exit 1). A section for no node (a
misspelled node name) is warned about by the nodes and refused by drop_trial.

(-p overrides per node are tested next to each node: test_buffer_controller_node.py,
test_force_sensor_driver_node.py, test_leg_sim_bridge_node.py, test_can_motor_driver.py,
test_trial_recorder.py.) /rosout and /parameter_events are rclpy's own and not checked.
"""
from __future__ import annotations

import subprocess
import time

import pytest
import yaml

from leg_common.qos import LATCHED_QOS, stream_qos
from leg_common.testing import wait_until

CASES = [
    ('leg_sim_bridge', {'leg_sim_bridge': {'physics': {'time_step': 0.5}}}, 'physics.time_step'),
    ('force_sensor_driver', {'force_sensor_driver': {'input_timeout': -1.0}}, 'input_timeout'),
    ('buffer_controller', {'buffer_controller': {'contact': {'debounce_samples': 0}}},
     'contact.debounce_samples'),
    ('buffer_controller', {'/**': {'joints': {'velocity_limit': [10.0]}}}, 'joints.velocity_limit'),
    ('trial_recorder', {'trial_recorder': {'checkpoint_period': -1.0}}, 'checkpoint_period'),
    ('can_motor_driver', {'can_motor_driver': {'command_timeout': 0.0}}, 'command_timeout'),
    ('can_motor_emulator', {'can_motor_driver': {'motors': {'gear_ratio': [1.0, -2.0]}}},
     'motors.gear_ratio'),
    # Two joints of one name: the sim bridge's URDF had two joints of that name (PyBullet segfaulted,
    # rc 139), the controller ran with one joint indexed twice.
    ('leg_sim_bridge', {'/**': {'joints': {'names': ['hip_joint', 'hip_joint']}}}, 'joints.names'),
    ('buffer_controller', {'/**': {'joints': {'names': ['knee_joint', 'knee_joint']}}}, 'joints.names'),
    ('can_motor_driver', {'/**': {'joints': {'names': ['hip_joint', 'hip_joint']}}}, 'joints.names'),
]


def write_params(path, sections):
    path.write_text(yaml.safe_dump({name: {'ros__parameters': values} for name, values in sections.items()}))


class TopicWatch:
    """Counts every message on the contract's topics."""

    def __init__(self, context):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped, WrenchStamped
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from geometry_msgs.msg import Vector3Stamped
        from std_msgs.msg import Float64MultiArray, String

        self.node = rclpy.create_node('bad_params_watch', context=context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.counts = {}
        topics = {'/clock': Clock, '/joint_states': JointState, '/imu': Imu,
                  '/foot_load_cell/voltage': Vector3Stamped, '/foot_force': WrenchStamped,
                  '/leg_velocity_controller/commands': Float64MultiArray,
                  '/leg_effort_controller/commands': Float64MultiArray,
                  '/buffer_controller/plan': TwistStamped, '/diagnostics': DiagnosticArray,
                  '/sim/foot_contact_wrench': WrenchStamped, '/sim/hip_odometry': Odometry}
        for topic, msg_type in topics.items():
            self.node.create_subscription(msg_type, topic, self._counter(topic), stream_qos())
        for topic in ('/buffer_controller/phase', '/trial_recorder/metadata'):
            self.node.create_subscription(String, topic, self._counter(topic), LATCHED_QOS)

    def _counter(self, topic):
        def count(_):
            self.counts[topic] = self.counts.get(topic, 0) + 1
        return count

    def spin(self):
        self.executor.spin_once(timeout_sec=0.02)


@pytest.fixture
def watch(ros_context):
    w = TopicWatch(ros_context)
    yield w
    w.node.destroy_node()


@pytest.mark.parametrize('executable, sections, parameter', CASES,
                         ids=[f'{c[0]}-{c[2]}' for c in CASES])
def test_bad_params_file_refused_naming_the_parameter(start_node, watch, tmp_path, executable, sections,
                                                     parameter):
    params = tmp_path / 'bad.yaml'
    write_params(params, sections)
    if executable == 'can_motor_emulator':       # plain python-can tool, argparse options
        process = start_node(executable, '--params-file', str(params))
    else:
        process = start_node(executable, '--ros-args', '--params-file', str(params))
    assert wait_until(lambda: process.poll() is not None, 60.0, spin=watch.spin), 'still running'
    end = time.monotonic() + 0.5                 # anything in flight would arrive by now
    while time.monotonic() < end:
        watch.spin()
    assert process.poll() == 2, process.output()
    output = process.output()
    assert f"'{parameter}'" in output and f'[{executable}] refusing to start' in output, output
    assert watch.counts == {}, watch.counts


def test_the_watch_sees_a_good_node(start_node, watch):
    """Control: the same watch does see a node that starts (so an empty count above means something)."""
    process = start_node('force_sensor_driver', '--ros-args', '-p', 'diagnostics_period:=0.2')
    assert wait_until(lambda: watch.counts.get('/diagnostics', 0) > 0, 30.0, spin=watch.spin), process.output()


# -- files that are not params files, arguments rcl cannot parse -----------------------------------
NOT_PARAMS_FILES = {
    # name: (content or None for a file that does not exist, what the message says)
    'malformed': ('buffer_controller:\n  ros__parameters:\n    contact: [1,\n', 'line 4, column 1: not valid YAML'),
    'tab_indented': ('buffer_controller:\n\tros__parameters:\n\t\tstrategy: none\n',
                     'line 2, column 1: not valid YAML: found character that cannot start any token (a tab'),
    'not_a_mapping': ('- buffer_controller\n- ros__parameters\n',
                      'line 1: the top level must map node names to ros__parameters, found a list'),
    'parameters_not_a_mapping': ('/**:\n  ros__parameters:\n    - strategy\n',
                                 "line 3: '/**.ros__parameters' must be a mapping, found a list"),
    'missing': (None, 'cannot read params file'),
}
# Each kind of file against another node (the check is the shared entry point's, node_main)
NODE_FOR_KIND = {'malformed': 'leg_sim_bridge', 'tab_indented': 'buffer_controller',
                 'not_a_mapping': 'force_sensor_driver', 'parameters_not_a_mapping': 'trial_recorder',
                 'missing': 'leg_sim_bridge'}


def refused(process, watch):
    assert wait_until(lambda: process.poll() is not None, 60.0, spin=watch.spin), 'still running'
    end = time.monotonic() + 0.5                 # anything in flight would arrive by now
    while time.monotonic() < end:
        watch.spin()
    output = process.output()
    assert process.poll() == 2, output
    assert 'Traceback' not in output and 'RCLError' not in output, output
    assert watch.counts == {}, watch.counts
    return output


@pytest.mark.parametrize('kind', NOT_PARAMS_FILES)
def test_a_file_that_is_not_a_params_file_is_refused_naming_file_and_line(start_node, watch, tmp_path, kind):
    content, message = NOT_PARAMS_FILES[kind]
    executable = NODE_FOR_KIND[kind]
    params = tmp_path / f'{kind}.yaml'
    if content is not None:
        params.write_text(content)
    output = refused(start_node(executable, '--ros-args', '--params-file', str(params)), watch)
    assert f'[{executable}] refusing to start' in output and str(params) in output and message in output, output


@pytest.mark.parametrize('arguments, message', [
    (['-p', 'strategy'], "-p 'strategy': expected NAME:=VALUE"),
    (['-p', 'strategy:=[none,'], "-p 'strategy:=[none,': the value is not YAML"),
    (['--params-file'], '--params-file at the end of the ROS arguments'),
    (['--no-such-flag'], "unknown ROS arguments ['--no-such-flag']"),
], ids=['no_value', 'value_not_yaml', 'params_file_without_file', 'unknown_flag'])
def test_ros_arguments_rcl_cannot_parse_are_refused_naming_them(start_node, watch, arguments, message):
    output = refused(start_node('buffer_controller', '--ros-args', *arguments), watch)
    assert '[buffer_controller] refusing to start' in output and message in output, output


def test_a_value_only_rcl_refuses_is_still_exit_2_naming_the_file(start_node, watch, tmp_path):
    """rcl's own YAML rules (one type per array) are stricter than YAML: its refusal, as a message."""
    params = tmp_path / 'mixed.yaml'
    params.write_text('buffer_controller:\n  ros__parameters:\n    joints:\n      names: [hip_joint, 2]\n')
    output = refused(start_node('buffer_controller', '--ros-args', '--params-file', str(params)), watch)
    assert 'the ROS arguments were refused' in output and str(params) in output and 'line_num 4' in output, output


def test_a_misspelled_section_and_an_unknown_key_are_warned_about_by_the_node(start_node, tmp_path):
    params = tmp_path / 'typo.yaml'
    params.write_text('buffer_controler:\n  ros__parameters:\n    strategy: none\n'
                      'buffer_controller:\n  ros__parameters:\n    contact:\n      force_treshold: 50.0\n')
    process = start_node('buffer_controller', '--ros-args', '--params-file', str(params))
    assert wait_until(lambda: 'strategy=' in process.output() or process.poll() is not None, 60.0), \
        process.output()
    output = process.output()
    assert process.poll() is None, output                       # a warning, the node runs
    assert (f"params file {params}, line 1: section 'buffer_controler' is for no node of this project "
            "(did you mean 'buffer_controller'?)") in output, output
    assert "'contact.force_treshold' is not used by buffer_controller" in output, output
    assert 'strategy=velocity_planning' in output, output       # the misspelled section's value is not used


# -- drop_trial: the same files, refused before anything starts ------------------------------------
@pytest.mark.parametrize('content, message', [
    ('buffer_controler:\n  ros__parameters:\n    strategy: none\n',
     "line 1: section 'buffer_controler' is for no node of this project (did you mean 'buffer_controller'?)"),
    ('/**:\n  ros__parameters:\n    leg:\n      hip_mas: 10.0\n',
     "line 1: 'leg.hip_mas' in section '/**' is not a parameter of any node (did you mean 'leg.hip_mass'?)"),
    ('leg_sim_bridge:\n  ros__parameters:\n    contact:\n      stifness: 1.0e5\n',
     "'contact.stifness' in section 'leg_sim_bridge' is not a parameter of leg_sim_bridge "
     "(did you mean 'contact.stiffness'?)"),
    (NOT_PARAMS_FILES['tab_indented'][0], NOT_PARAMS_FILES['tab_indented'][1]),
    (NOT_PARAMS_FILES['not_a_mapping'][0], NOT_PARAMS_FILES['not_a_mapping'][1]),
], ids=['misspelled_section', 'unknown_shared_key', 'unknown_key', 'tab_indented', 'not_a_mapping'])
def test_drop_trial_refuses_a_params_file_no_node_would_read(tmp_path, content, message):
    params = tmp_path / 'rig.yaml'
    params.write_text(content)
    result = subprocess.run(['drop_trial', '--params-file', str(params), '--output', str(tmp_path / 'runs')],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stdout[-2000:] + result.stderr[-2000:]
    assert message in result.stderr and str(params) in result.stderr, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    assert not (tmp_path / 'runs').exists()                     # nothing started, no run folder
