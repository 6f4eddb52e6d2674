"""MonotonicStamper: a sample handled before its step's /clock callback still gets the step's time."""
from __future__ import annotations

import time

from leg_common.testing import wait_until


def test_stamp_takes_the_pending_clock_instead_of_repeating_the_last_time(ros_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from leg_common.sim_clock import MonotonicStamper

    node = rclpy.create_node('stamper_test', context=ros_context,
                             parameter_overrides=[Parameter('use_sim_time', value=True)])
    source = rclpy.create_node('clock_source', context=ros_context)
    clock = source.create_publisher(Clock, '/clock', 10)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    stamper = MonotonicStamper(node)

    def publish(ns):
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(ns, 10**9)
        clock.publish(message)

    assert wait_until(lambda: clock.get_subscription_count() > 0, 10.0)
    publish(1_000_000_000)
    assert wait_until(lambda: node.get_clock().now().nanoseconds == 1_000_000_000, 10.0,
                      spin=lambda: executor.spin_once(timeout_sec=0.01))
    assert stamper.now().nanoseconds == 1_000_000_000
    # The next step's /clock reaches DDS, but the executor has not run its callback yet:
    publish(1_001_000_000)
    time.sleep(0.05)
    assert node.get_clock().now().nanoseconds == 1_000_000_000      # the race, as the executor sees it
    assert stamper.now().nanoseconds == 1_001_000_000               # the stamper takes the pending clock
    # No newer clock at all (e.g. the bridge re-publishing after a reset): the old time, after a short wait.
    started = time.monotonic()
    assert stamper.now().nanoseconds == 1_001_000_000
    assert time.monotonic() - started < 1.0
    executor.shutdown()
    node.destroy_node()
    source.destroy_node()
