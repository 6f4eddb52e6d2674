"""leg_state_publisher as its own process: the robot_description reaches a subscriber that comes late."""
from __future__ import annotations

from rcl_interfaces.srv import ListParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from leg_common.testing import wait_until
from leg_view.state_publisher_node import LATCHED


def test_robot_description_is_latched(ros_context, start_node):
    process = start_node('leg_state_publisher')
    node = Node('description_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    spin = lambda: executor.spin_once(timeout_sec=0.05)   # noqa: E731
    assert wait_until(lambda: node.count_publishers('/robot_description') > 0, 20, spin), process.output()
    received: list[String] = []
    # Subscribed after the one publication: only a transient-local publisher can deliver it.
    node.create_subscription(String, '/robot_description', received.append, LATCHED)
    assert wait_until(lambda: bool(received), 10, spin), process.output()
    urdf = received[0].data
    for link in ('world', 'rail', 'hip', 'thigh', 'shank', 'foot', 'foot_load_cell'):
        assert f'<link name="{link}"' in urdf
    # Stop it only once it spins (a parameter service answers), not while it still starts up.
    client = node.create_client(ListParameters, '/leg_state_publisher/list_parameters')
    assert client.wait_for_service(timeout_sec=10)
    future = client.call_async(ListParameters.Request())
    assert wait_until(future.done, 10, spin)
    assert 'tf_period' in future.result().result.names
    assert process.stop() == 0
