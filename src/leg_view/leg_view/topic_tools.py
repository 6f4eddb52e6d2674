"""``leg_echo`` and ``leg_hz``: print a topic's messages or rates (there is no ros2cli with the wheels).

    leg_echo /foot_force                      # every message, YAML-like
    leg_echo /foot_force --field wrench.force.z -n 10
    leg_hz /foot_force /joint_states          # rate and period statistics once a second

The type comes from the graph (or ``--type pkg/msg/Type``). The QoS matches the publishers: best
effort (it receives from reliable and best-effort writers and never makes a reliable writer resend),
transient-local when every publisher is (latched state such as /buffer_controller/phase).
Both accept ``--ros-args`` (remapping, a domain set by ROS_DOMAIN_ID as usual).
"""
from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from leg_common.stop_signals import install_stop_signals
from leg_drop_trials.recorder_node import message_class

from .rates import RateWindow, format_message, to_plain

EXIT_NO_TOPIC = 1


def subscriber_qos(node: Node, topic: str, depth: int = 100) -> QoSProfile:
    publishers = node.get_publishers_info_by_topic(topic)
    latched = bool(publishers) and all(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if latched else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def wait_for_type(node: Node, executor, topic: str, given: str | None, timeout: float) -> str | None:
    """The topic's type (given, or the graph's once a publisher appears); None after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        types = dict(node.get_topic_names_and_types()).get(topic)
        if types and node.get_publishers_info_by_topic(topic):
            return given or types[0]
        if time.monotonic() > deadline:
            return None
        executor.spin_once(timeout_sec=0.05)


def _start(name: str, argv: list[str] | None):
    argv = sys.argv if argv is None else argv
    rclpy.init(args=argv)
    node = Node(name, start_parameter_services=False)
    # SIGINT/SIGTERM end the spin between two callbacks, as in the nodes (leg_common.stop_signals), which
    # removes both ways rclpy's default handling can fail a stop: a KeyboardInterrupt inside a pybind call,
    # an RCLError from a wait after the handler shut the context down. leg_hz exited 1 on SIGINT once in
    # a full suite (test_hz_reports_a_rate, 2026-12-25; its output was not kept, and 25 SIGINTs at random
    # moments afterwards all stopped cleanly), so which of the two it was is not known.
    install_stop_signals(node)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    return node, executor, remove_ros_args(argv)[1:]


def echo_main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog='leg_echo', description='print the messages of a topic')
    parser.add_argument('topic')
    parser.add_argument('--type', help='pkg/msg/Type (default: from the graph)')
    parser.add_argument('--field', default='', help='dotted field path, e.g. wrench.force.z')
    parser.add_argument('-n', '--count', type=int, default=0, help='stop after this many (0 = never)')
    parser.add_argument('--wait', type=float, default=10.0, help='seconds to wait for a publisher')
    node, executor, args = _start('leg_echo', argv)
    options = parser.parse_args(args)
    printed = 0
    try:
        type_name = wait_for_type(node, executor, options.topic, options.type, options.wait)
        if type_name is None:
            print(f'[leg_echo] no publisher of {options.topic} within {options.wait:g} s', file=sys.stderr)
            sys.exit(EXIT_NO_TOPIC)

        def show(message):
            nonlocal printed
            if options.count and printed >= options.count:
                return
            print(format_message(to_plain(message), options.field) + '\n---', flush=True)
            printed += 1
        node.create_subscription(message_class(type_name), options.topic, show,
                                 subscriber_qos(node, options.topic))
        while rclpy.ok() and not (options.count and printed >= options.count):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def hz_main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog='leg_hz', description='message rates of topics')
    parser.add_argument('topics', nargs='+')
    parser.add_argument('--window', type=float, default=2.0, help='statistics window [s]')
    parser.add_argument('--period', type=float, default=1.0, help='print every [s]')
    parser.add_argument('--duration', type=float, default=0.0, help='stop after [s] (0 = never)')
    parser.add_argument('--wait', type=float, default=10.0, help='seconds to wait for publishers')
    node, executor, args = _start('leg_hz', argv)
    options = parser.parse_args(args)
    windows = {topic: RateWindow(options.window) for topic in options.topics}
    try:
        for topic in options.topics:
            type_name = wait_for_type(node, executor, topic, None, options.wait)
            if type_name is None:
                print(f'[leg_hz] no publisher of {topic} within {options.wait:g} s', file=sys.stderr)
                sys.exit(EXIT_NO_TOPIC)
            # Raw: the bytes are not deserialised, only counted.
            node.create_subscription(message_class(type_name), topic,
                                     lambda _data, w=windows[topic]: w.add(time.monotonic()),
                                     subscriber_qos(node, topic, depth=1000), raw=True)
        start = next_print = time.monotonic()
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.01)
            now = time.monotonic()
            if now >= next_print + options.period:
                next_print = now
                for topic, window in windows.items():
                    print(window.figures().line(topic), flush=True)
            if options.duration and now - start >= options.duration:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
