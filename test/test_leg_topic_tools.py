"""leg_echo and leg_hz as processes against a publisher of this test (the topic tools without ros2cli)."""
from __future__ import annotations

import re

from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from leg_common.qos import LATCHED_QOS, stream_qos
from leg_common.testing import wait_until


def _publisher(context):
    node = Node('tools_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return node, executor


def test_echo_prints_the_field_and_stops_after_n(ros_context, start_node):
    node, executor = _publisher(ros_context)
    force = node.create_publisher(WrenchStamped, '/foot_force', stream_qos())
    phase = node.create_publisher(String, '/buffer_controller/phase', LATCHED_QOS)
    phase.publish(String(data='BUFFERING'))
    echo = start_node('leg_echo', '/foot_force', '--field', 'wrench.force.z', '-n', '3')
    message = WrenchStamped()
    message.wrench.force.z = 311.5

    def three_printed():
        force.publish(message)
        executor.spin_once(timeout_sec=0.02)
        return echo.poll() is not None
    assert wait_until(three_printed, 30), echo.output()
    assert echo.poll() == 0, echo.output()
    assert echo.output().split('\n---\n')[:3] == ['311.5'] * 3
    # Latched state published before the tool started is still printed.
    latched = start_node('leg_echo', '/buffer_controller/phase', '-n', '1')
    assert wait_until(lambda: executor.spin_once(timeout_sec=0.02) or latched.poll() is not None, 30)
    assert "data: 'BUFFERING'" in latched.output()


def test_hz_reports_a_rate(ros_context, start_node):
    node, executor = _publisher(ros_context)
    force = node.create_publisher(WrenchStamped, '/foot_force', stream_qos())
    hz = start_node('leg_hz', '/foot_force', '--period', '0.5')

    def reported():
        force.publish(WrenchStamped())
        executor.spin_once(timeout_sec=0.01)
        return re.search(r'/foot_force: [0-9.]+ Hz .*\(n=\d+\)', hz.output()) is not None
    assert wait_until(reported, 30), hz.output()
    assert hz.stop() == 0, hz.output()[-3000:]
    missing = start_node('leg_hz', '/nothing', '--wait', '0.5')
    assert missing.wait(30) == 1
    assert 'no publisher of /nothing' in missing.output()
