"""A bad params file stops every node at start-up: exit code 2, the parameter named, nothing
published on any topic of the interface contract.

(-p overrides per node are tested next to each node: test_buffer_controller_node.py,
test_force_sensor_driver_node.py, test_leg_sim_bridge_node.py, test_can_motor_driver.py,
test_trial_recorder.py.) /rosout and /parameter_events are rclpy's own and not checked.
"""
from __future__ import annotations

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
