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
        # (one callback per 20 ms turn: at most ~50).
        assert hot > 120 and 0 < other <= 60, (hot, other)
    finally:
        ros_context.try_shutdown()
        loop.join(timeout=5.0)
    assert not loop.is_alive()                                    # the loop ends with the context


def test_kept_from_executor_hides_a_subscriptions_event_handlers_when_asked(ros_context):
    """A hidden subscription's QoS event handlers left in the executor's view put its events into every
    wait set, and those woke the wait as data came for the subscription: an executor turning with a
    timeout spun until the timeout ran out (drop_trial's supervisor with its 1 kHz /clock hidden: a
    whole core). ``with_event_handlers=True`` hides them for the block and gives them back after it."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from leg_common.take import kept_from_executor, take_pending

    node = rclpy.create_node('hidden_clock_test', context=ros_context)
    peer = rclpy.create_node('hidden_clock_peer', context=ros_context)
    subscription = node.create_subscription(Clock, '/hidden_clock', lambda m: None,
                                            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    publisher = peer.create_publisher(Clock, '/hidden_clock', 10)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    handlers = list(subscription.event_handlers)
    assert handlers and all(h in list(node.waitables) for h in handlers)
    added = []
    for handler in handlers:
        original = handler.add_to_wait_set
        handler.add_to_wait_set = lambda wait_set, original=original: (added.append(1), original(wait_set))
    assert wait_until(lambda: publisher.get_subscription_count() > 0, 10.0)
    with kept_from_executor(node, [subscription], with_event_handlers=True):
        assert not any(h in list(node.waitables) for h in handlers)
        publisher.publish(Clock())
        time.sleep(0.2)
        executor.spin_once(timeout_sec=0.1)           # data waits on the hidden subscription meanwhile
        assert added == []                             # its events were in no wait set
        assert len(list(take_pending(subscription))) == 1   # still there for its owner to take
    assert all(h in list(node.waitables) for h in handlers)     # given back: destroy_node destroys them
    assert subscription in list(node.subscriptions)
