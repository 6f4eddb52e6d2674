"""leg_common.hot_loop.spin_hot: the hot inputs served outside the executor, decoded by cdr_view where it
has the type; the hot timers called by the loop when due, the others left to the executor's turns; services
still answered by those turns; the loop ends when the context shuts down."""
from __future__ import annotations

import threading
import time
from types import SimpleNamespace

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from leg_common.testing import wait_until


def test_spin_hot_serves_inputs_periodic_calls_and_services(ros_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from leg_common.hot_loop import spin_hot

    node = rclpy.create_node('hot_loop_test', context=ros_context)
    peer = rclpy.create_node('hot_loop_peer', context=ros_context)
    joints, commands, periodic, timer_calls, threads = [], [], [], [], set()

    def on_joints(message):
        joints.append(message)
        threads.add(threading.get_ident())

    joint_sub = node.create_subscription(JointState, '/hot_joints', on_joints, 10)
    command_sub = node.create_subscription(Float64MultiArray, '/hot_commands',
                                           lambda m: commands.append(list(m.data)), 10)
    hot_timer = node.create_timer(0.005, lambda: periodic.append(threading.get_ident()))
    node.create_timer(0.005, lambda: timer_calls.append(threading.get_ident()))

    def ping(request, response):
        response.success, response.message = True, 'pong'
        return response

    node.create_service(Trigger, '~/ping', ping)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    loop = threading.Thread(target=spin_hot, args=(node, executor, [joint_sub, command_sub]),
                            kwargs={'timers': [hot_timer]}, daemon=True)
    loop.start()
    peer_executor = SingleThreadedExecutor(context=ros_context)
    peer_executor.add_node(peer)
    try:
        joint_pub = peer.create_publisher(JointState, '/hot_joints', 10)
        command_pub = peer.create_publisher(Float64MultiArray, '/hot_commands', 10)
        assert wait_until(lambda: joint_pub.get_subscription_count() and command_pub.get_subscription_count(),
                          10.0, spin=lambda: peer_executor.spin_once(timeout_sec=0.01))
        state = JointState(name=['hip_joint', 'knee_joint'], position=[0.1, 0.2], velocity=[1.0, 2.0])
        state.header.stamp.sec, state.header.stamp.nanosec = 7, 5000
        joint_pub.publish(state)
        command_pub.publish(Float64MultiArray(data=[1.5, -2.5]))
        assert wait_until(lambda: joints and commands, 10.0, spin=lambda: peer_executor.spin_once(timeout_sec=0.01))
        taken = joints[0]
        assert isinstance(taken, SimpleNamespace)                # cdr_view's decoding, not an rclpy message
        assert list(taken.name) == ['hip_joint', 'knee_joint'] and list(taken.position) == [0.1, 0.2]
        assert (taken.header.stamp.sec, taken.header.stamp.nanosec) == (7, 5000)
        assert commands == [[1.5, -2.5]]                          # no decoder: the rclpy message
        assert threads == {loop.ident}                            # served in the loop's thread
        client = peer.create_client(Trigger, '/hot_loop_test/ping')
        assert wait_until(lambda: client.wait_for_service(timeout_sec=0.05), 10.0)
        future = client.call_async(Trigger.Request())
        assert wait_until(future.done, 10.0, spin=lambda: peer_executor.spin_once(timeout_sec=0.01))
        assert future.result().message == 'pong'                  # the executor's turns answer services
        hot, other = len(periodic), len(timer_calls)
        time.sleep(1.0)
        hot, other = len(periodic) - hot, len(timer_calls) - other
        # The hot timer when due (every 5 ms: ~200 in 1 s); an ordinary one only in the executor's turns
        # (one callback per turn, every hot_loop.SERVICE_PERIOD = 0.1 s: at most ~10).
        assert hot > 120 and 0 < other <= 15, (hot, other)
    finally:
        ros_context.try_shutdown()
        loop.join(timeout=5.0)
    assert not loop.is_alive()                                    # the loop ends with the context


def test_a_request_or_a_stop_guard_does_not_wait_for_the_executor_s_period(ros_context):
    """A service request brings the executor's turn forward and a node's own guard condition (the stop
    signals') is called by the loop: with a 30 s period both are served long before the next turn (a
    drop_trial reset or drop waited up to a period each; a SIGINT would have too)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from leg_common.hot_loop import spin_hot

    node = rclpy.create_node('hot_loop_wake_test', context=ros_context)
    peer = rclpy.create_node('hot_loop_wake_peer', context=ros_context)
    answered, guarded = [], []

    def ping(request, response):
        answered.append(time.monotonic())
        response.success, response.message = True, 'pong'
        return response

    node.create_service(Trigger, '~/ping', ping)
    stop_guard = node.create_guard_condition(lambda: guarded.append(threading.get_ident()))
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    loop = threading.Thread(target=spin_hot, args=(node, executor, []), kwargs={'service_period': 30.0},
                            daemon=True)
    loop.start()
    peer_executor = SingleThreadedExecutor(context=ros_context)
    peer_executor.add_node(peer)
    try:
        client = peer.create_client(Trigger, '/hot_loop_wake_test/ping')
        assert wait_until(lambda: client.wait_for_service(timeout_sec=0.05), 10.0)
        time.sleep(0.2)                               # the loop's first turn (at its start) is over
        for _ in range(3):
            future = client.call_async(Trigger.Request())
            assert wait_until(future.done, 10.0, spin=lambda: peer_executor.spin_once(timeout_sec=0.01))
            assert future.result().message == 'pong'
        assert len(answered) == 3
        stop_guard.trigger()
        assert wait_until(lambda: guarded, 10.0)
        assert guarded == [loop.ident]                # once, from the loop's thread
    finally:
        ros_context.try_shutdown()
        loop.join(timeout=5.0)
    assert not loop.is_alive()


def test_an_executor_turn_serves_everything_ready(ros_context):
    """rclpy's spin_once serves one callback; the hot loop's turn serves all that are ready (up to its
    limit), so a burst of requests is not spread over several periods."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from leg_common.hot_loop import executor_turn

    node = rclpy.create_node('hot_loop_turn_test', context=ros_context)
    calls = []
    timers = [node.create_timer(0.001, lambda k=k: calls.append(k)) for k in range(3)]
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    time.sleep(0.05)                                  # every timer due
    assert executor_turn(executor) == 3 and sorted(calls) == [0, 1, 2]
    for timer in timers:
        timer.cancel()
    assert executor_turn(executor) == 0               # nothing ready: an empty turn
    assert executor_turn(executor, limit=1) == 0
    executor.shutdown()
