"""``leg_foxglove``: a Foxglove WebSocket server with the contract topics, the robot model and TF.

Open Foxglove, connect to ``ws://localhost:8765`` and add a 3D panel (the leg model moves with /tf) and
a plot of /foot_force.wrench.force.z: the leg falls and the force rises, live. The contract topics are
forwarded as received (CDR, schema ``ros2msg``); /tf and /tf_static (tf2_msgs/msg/TFMessage) are made
here from /joint_states (+ /sim/hip_odometry) by ``frames``, and /robot_description is the URDF
generator's, so no tf2_msgs Python package is needed (there is none on PyPI). Latched state
(/tf_static, /robot_description, the phase, the metadata) is sent again to every new subscriber.

Message (log) time: the sim time of the last /clock when one is running (so the timeline and the header
stamps agree under use_sim_time), else the wall clock. The streams are subscribed best effort: a viewer
must never make the control loop's reliable writers resend for it.
"""
from __future__ import annotations

import threading
import time

import foxglove
from foxglove.websocket import ServerListener
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from nav_msgs.msg import Odometry

from leg_common.diagnostics import DiagnosticsPublisher
from leg_common.health import OK, WARN, StatusReport
from leg_common.node_main import make_main
from leg_common.qos import LATCHED_QOS
from leg_common.ros_params import declare_parameters
from leg_drop_trials.cdr import stamp_ns
from leg_drop_trials.recorder_node import message_class

from .description import robot_description
from .frames import Throttle
from .parameters import CONFIG_FILES, FOXGLOVE_NODE, FOXGLOVE_PARAMS, LATCHED_TOPICS, parse_topics
from .ros2_types import (MESSAGE_ENCODING, SCHEMA_ENCODING, STRING, TF_MESSAGE, schema_text,
                         string_cdr, tf_message_cdr)

TF_TOPIC, TF_STATIC_TOPIC, DESCRIPTION_TOPIC = '/tf', '/tf_static', '/robot_description'
JOINT_STATES, HIP_ODOMETRY = '/joint_states', '/sim/hip_odometry'
RESEND_PERIOD = 0.1   # [s] how soon a new subscriber of a latched channel gets its message


class _Resubscribed(ServerListener):
    """Notes (from the server's thread) which latched channels a client just subscribed to."""

    def __init__(self, latched: set[str]):
        self._latched = latched
        self._pending: set[str] = set()
        self._lock = threading.Lock()
        self.clients: set[int] = set()

    def on_subscribe(self, client, channel) -> None:
        with self._lock:
            self.clients.add(client.id)
            if channel.topic in self._latched:
                self._pending.add(channel.topic)

    def on_unsubscribe(self, client, channel) -> None:
        pass

    def take(self) -> set[str]:
        with self._lock:
            pending, self._pending = self._pending, set()
        return pending


def ros2_channel(topic: str, type_name: str, context) -> foxglove.Channel:
    schema = foxglove.Schema(name=type_name, encoding=SCHEMA_ENCODING,
                             data=schema_text(type_name).encode())
    return foxglove.Channel(topic, message_encoding=MESSAGE_ENCODING, schema=schema, context=context)


class LegFoxglove(Node):
    NODE_NAME = FOXGLOVE_NODE

    def __init__(self):
        super().__init__(FOXGLOVE_NODE)
        p = declare_parameters(self, FOXGLOVE_PARAMS, CONFIG_FILES)
        topics = parse_topics(p['topics'])
        urdf, self.frames = robot_description(p['rig_params_file'])
        self._tf_throttle = Throttle(p['tf_period'])
        self._sim_time_ns: int | None = None
        self._odometry: bytes | None = None
        self._latest: dict[str, bytes] = {}
        self._forwarded: dict[str, int] = {topic: 0 for topic, _ in topics}
        self._tf_sent = 0

        self._fox_context = foxglove.Context()
        self._channels = {topic: ros2_channel(topic, type_name, self._fox_context) for topic, type_name in topics}
        self._channels[TF_TOPIC] = ros2_channel(TF_TOPIC, TF_MESSAGE, self._fox_context)
        self._channels[TF_STATIC_TOPIC] = ros2_channel(TF_STATIC_TOPIC, TF_MESSAGE, self._fox_context)
        self._channels[DESCRIPTION_TOPIC] = ros2_channel(DESCRIPTION_TOPIC, STRING, self._fox_context)
        latched = {t for t, _ in topics if t in LATCHED_TOPICS} | {TF_STATIC_TOPIC, DESCRIPTION_TOPIC}
        self._listener = _Resubscribed(latched)
        self._server = foxglove.start_server(name='leg_buffer', host=p['host'], port=p['port'],
                                             context=self._fox_context, server_listener=self._listener)
        self._latest[DESCRIPTION_TOPIC] = string_cdr(urdf)
        self._latest[TF_STATIC_TOPIC] = tf_message_cdr(self.frames.static(), 0)

        self.create_subscription(ClockMessage, '/clock', self._on_clock, qos_profile_sensor_data, raw=True)
        for topic, type_name in topics:
            qos = LATCHED_QOS if topic in LATCHED_TOPICS else qos_profile_sensor_data
            self.create_subscription(message_class(type_name), topic,
                                     lambda data, topic=topic: self._on_message(topic, data), qos, raw=True)
        if JOINT_STATES not in self._channels:
            self.get_logger().warning(f'{JOINT_STATES} is not forwarded: no /tf will be made')
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(RESEND_PERIOD, self._resend_latched, clock=steady)
        self._diagnostics = DiagnosticsPublisher(self, self._health, 1.0)
        print(f'[{FOXGLOVE_NODE}] Foxglove WebSocket server on ws://{p["host"]}:{self._server.port} '
              f'({len(self._channels)} channels)', flush=True)

    # -- time --------------------------------------------------------------------------------------
    def _on_clock(self, data: bytes) -> None:
        self._sim_time_ns = stamp_ns(data)

    def _log_time(self) -> int:
        return self._sim_time_ns if self._sim_time_ns is not None else time.time_ns()

    # -- forwarding --------------------------------------------------------------------------------
    def _on_message(self, topic: str, data: bytes) -> None:
        self._forwarded[topic] += 1
        log_time = self._log_time()
        self._channels[topic].log(data, log_time=log_time)
        if topic in LATCHED_TOPICS:
            self._latest[topic] = data
        elif topic == HIP_ODOMETRY:
            self._odometry = data
        elif topic == JOINT_STATES:
            self._publish_tf(data, log_time)

    def _publish_tf(self, data: bytes, log_time: int) -> None:
        stamp = stamp_ns(data)
        if stamp is None or not self._tf_throttle.due(stamp):
            return
        joints = deserialize_message(data, JointState)
        height = None
        if self._odometry is not None:
            height = deserialize_message(self._odometry, Odometry).pose.pose.position.z
        transforms = self.frames.moving(dict(zip(joints.name, joints.position)), height)
        if transforms is None:
            return
        self._channels[TF_TOPIC].log(tf_message_cdr(transforms, stamp), log_time=log_time)
        self._tf_sent += 1

    def _resend_latched(self) -> None:
        for topic in self._listener.take():
            if topic in self._latest:
                self._channels[topic].log(self._latest[topic], log_time=self._log_time())

    # -- health ------------------------------------------------------------------------------------
    def _health(self) -> list[StatusReport]:
        values = {f'forwarded{topic.replace("/", ".")}': n for topic, n in self._forwarded.items()}
        values.update(tf_messages=self._tf_sent, port=self._server.port,
                      hip_height_source=self.frames.hip_height_source,
                      clients_seen=len(self._listener.clients))
        silent = self._forwarded.get(JOINT_STATES, 0) == 0
        return [StatusReport('live_view', WARN if silent else OK,
                             f'no {JOINT_STATES} yet' if silent else 'forwarding', values)]

    def on_shutdown(self) -> None:
        self._server.stop()


main = make_main(LegFoxglove)
