"""leg_foxglove as its own process, watched by a real WebSocket client (Foxglove's protocol) on loopback.

A test node publishes one message of every contract topic; the client subscribes to every advertised
channel and must receive each, decodable with mcap_ros2 (an independent CDR reader) from the schema the
server advertised, with the values sent; /tf must follow the joint states, /tf_static and
/robot_description must reach a client that connects after they were made (latched).
"""
from __future__ import annotations

import json
import math
import re
import struct

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, Vector3, Vector3Stamped, WrenchStamped
from mcap_ros2._dynamic import generate_dynamic
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, String

from websockets.sync.client import connect

from leg_common.qos import LATCHED_QOS
from leg_common.testing import wait_until

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01   # server -> client binary opcode: subscription id, log time, payload
RAIL, HIP, KNEE = 0.42, -0.5, 1.0


class Publisher:
    """One publisher per contract topic, latched where the contract says so."""

    def __init__(self, context):
        self.node = Node('foxglove_probe', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        make = self.node.create_publisher
        sensor = qos_profile_sensor_data
        self.streams = {
            '/foot_load_cell/voltage': (make(Vector3Stamped, '/foot_load_cell/voltage', sensor),
                                        Vector3Stamped(vector=Vector3(z=1.25))),
            '/foot_force': (make(WrenchStamped, '/foot_force', sensor), self._wrench()),
            '/joint_states': (make(JointState, '/joint_states', sensor), self._joints()),
            '/imu': (make(Imu, '/imu', sensor), Imu()),
            '/leg_velocity_controller/commands': (
                make(Float64MultiArray, '/leg_velocity_controller/commands', sensor),
                Float64MultiArray(data=[0.5, -1.5])),
            '/leg_effort_controller/commands': (
                make(Float64MultiArray, '/leg_effort_controller/commands', sensor),
                Float64MultiArray(data=[2.0, 3.0])),
            '/buffer_controller/plan': (make(TwistStamped, '/buffer_controller/plan', sensor), TwistStamped()),
            '/diagnostics': (make(DiagnosticArray, '/diagnostics', sensor), DiagnosticArray()),
            '/sim/foot_contact_wrench': (make(WrenchStamped, '/sim/foot_contact_wrench', sensor), self._wrench()),
            '/sim/hip_odometry': (make(Odometry, '/sim/hip_odometry', sensor), Odometry()),
        }
        self.clock = make(Clock, '/clock', 10)
        self.phase = make(String, '/buffer_controller/phase', LATCHED_QOS)
        self.metadata = make(String, '/trial_recorder/metadata', LATCHED_QOS)
        self.stamp_sec = 7

    @staticmethod
    def _wrench():
        message = WrenchStamped()
        message.header.frame_id = 'foot_load_cell'
        message.wrench.force.z = 123.5
        return message

    def _joints(self):
        message = JointState(name=['rail_joint', 'hip_joint', 'knee_joint'], position=[RAIL, HIP, KNEE],
                             velocity=[0.0] * 3, effort=[0.0] * 3)
        return message

    def latch(self):
        self.phase.publish(String(data='FALLING'))
        self.metadata.publish(String(data='{"strategy": "none"}'))

    def publish_all(self):
        self.stamp_sec += 1
        clock = Clock()
        clock.clock.sec = self.stamp_sec
        self.clock.publish(clock)
        for publisher, message in self.streams.values():
            if hasattr(message, 'header'):
                message.header.stamp.sec = self.stamp_sec
            publisher.publish(message)
        self.executor.spin_once(timeout_sec=0.0)


class FoxgloveClient:
    """The Foxglove app's side of the protocol: read the advertisement, subscribe, collect messages."""

    def __init__(self, port: int):
        self._connection = connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL], open_timeout=10)
        self.socket = self._connection.__enter__()
        self.channels: dict[int, dict] = {}
        self.server_info: dict = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = {}
        self._topic_of_subscription: dict[int, str] = {}

    def poll(self, timeout: float = 0.02) -> None:
        try:
            frame = self.socket.recv(timeout=timeout)
        except TimeoutError:
            return
        if isinstance(frame, str):
            operation = json.loads(frame)
            if operation.get('op') == 'serverInfo':
                self.server_info = operation
            if operation.get('op') == 'advertise':
                for channel in operation['channels']:
                    self.channels[channel['id']] = channel
            return
        assert frame[0] == MESSAGE_DATA, f'unexpected binary opcode {frame[0]}'
        subscription, log_time = struct.unpack_from('<IQ', frame, 1)
        topic = self._topic_of_subscription[subscription]
        self.messages.setdefault(topic, []).append((log_time, bytes(frame[13:])))

    def subscribe_all(self) -> None:
        subscriptions = []
        for channel_id, channel in self.channels.items():
            subscription = len(self._topic_of_subscription) + 1
            self._topic_of_subscription[subscription] = channel['topic']
            subscriptions.append({'id': subscription, 'channelId': channel_id})
        self.socket.send(json.dumps({'op': 'subscribe', 'subscriptions': subscriptions}))

    def decode(self, topic: str, index: int = -1):
        channel = next(c for c in self.channels.values() if c['topic'] == topic)
        assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
        decoder = generate_dynamic(channel['schemaName'], channel['schema'])[channel['schemaName']]
        return decoder(self.messages[topic][index][1])

    def close(self):
        self._connection.__exit__(None, None, None)


def _port(process, timeout=20.0) -> int:
    found = []

    def ready():
        match = re.search(r'server on ws://127\.0\.0\.1:(\d+)', process.output())
        if match:
            found.append(int(match.group(1)))
        return bool(found) or process.poll() is not None
    assert wait_until(ready, timeout), 'leg_foxglove did not start'
    assert found, f'leg_foxglove exited: {process.output()}'
    return found[0]


CONTRACT_TOPICS = {'/foot_load_cell/voltage', '/foot_force', '/joint_states', '/imu',
                   '/leg_velocity_controller/commands', '/leg_effort_controller/commands',
                   '/buffer_controller/phase', '/buffer_controller/plan', '/diagnostics',
                   '/sim/foot_contact_wrench', '/sim/hip_odometry', '/trial_recorder/metadata'}


def test_every_advertised_channel_delivers(ros_context, start_node):
    process = start_node('leg_foxglove', '--ros-args', '-p', 'port:=0', '-p', 'tf_period:=0.0')
    port = _port(process)
    publisher = Publisher(ros_context)
    publisher.latch()
    client = FoxgloveClient(port)
    try:
        assert wait_until(lambda: len(client.channels) >= len(CONTRACT_TOPICS) + 3, 10, client.poll)
        topics = {c['topic'] for c in client.channels.values()}
        assert topics == CONTRACT_TOPICS | {'/tf', '/tf_static', '/robot_description'}
        # A viewer only: a Foxglove client cannot publish (e.g. commands) through the server.
        assert 'clientPublish' not in client.server_info['capabilities'], client.server_info
        client.subscribe_all()

        def every_channel_delivered():
            publisher.publish_all()
            for _ in range(20):
                client.poll(0.005)
            return topics <= set(client.messages)
        assert wait_until(every_channel_delivered, 30), \
            f'no message on {sorted(topics - set(client.messages))}'

        assert client.decode('/foot_force').wrench.force.z == 123.5
        assert client.decode('/foot_force').header.frame_id == 'foot_load_cell'
        assert list(client.decode('/leg_velocity_controller/commands').data) == [0.5, -1.5]
        assert client.decode('/buffer_controller/phase').data == 'FALLING'
        transforms = {t.child_frame_id: t for t in client.decode('/tf').transforms}
        assert set(transforms) == {'hip', 'thigh', 'shank'}
        assert transforms['hip'].header.frame_id == 'rail'
        assert transforms['hip'].transform.translation.z == pytest.approx(RAIL)
        assert transforms['thigh'].transform.rotation.y == pytest.approx(math.sin(HIP / 2))
        assert transforms['shank'].transform.rotation.y == pytest.approx(math.sin(KNEE / 2))
        assert transforms['shank'].header.stamp.sec == client.decode('/joint_states').header.stamp.sec
        static = {t.child_frame_id: t.header.frame_id for t in client.decode('/tf_static').transforms}
        assert static == {'rail': 'world', 'foot': 'shank', 'foot_load_cell': 'shank'}
        assert '<link name="foot_load_cell"/>' in client.decode('/robot_description').data
        # Under a running /clock the log time is the sim time (seconds of our stamps, not 2026).
        assert client.messages['/foot_force'][-1][0] < 10_000 * 1_000_000_000
    finally:
        client.close()

    # A viewer that connects later still gets the latched state.
    late = FoxgloveClient(port)
    try:
        assert wait_until(lambda: len(late.channels) >= len(topics), 10, late.poll)
        late.subscribe_all()
        latched = {'/robot_description', '/tf_static', '/buffer_controller/phase', '/trial_recorder/metadata'}
        assert wait_until(lambda: latched <= set(late.messages), 10, late.poll), \
            f'not re-sent: {sorted(latched - set(late.messages))}'
    finally:
        late.close()
    assert process.stop() == 0
