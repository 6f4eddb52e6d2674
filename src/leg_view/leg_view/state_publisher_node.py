"""``leg_state_publisher``: robot_description (latched) and, where tf2_msgs exists, /tf and /tf_static.

The robot_description is the URDF generator's (leg_sim_bridge.urdf, with the rail, foot and
foot_load_cell frames), std_msgs/String on /robot_description, transient-local like
robot_state_publisher's. The transforms come from /joint_states (+ /sim/hip_odometry) through
``frames``. tf2_msgs has no PyPI wheel: with the wheels of this project there is no Python type to
publish /tf with, so the node says so once and publishes the description only; the live view
(leg_foxglove) carries /tf and /tf_static to Foxglove itself. On a full Jazzy install (tf2_msgs
present) it publishes both, and RViz shows the leg (robot_state_publisher with the same URDF works too).
"""
from __future__ import annotations

from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from leg_common.node_main import make_main
from leg_common.ros_params import declare_parameters

from .description import robot_description
from .frames import FrameTransform, Throttle
from .parameters import COMMON_PARAMS, CONFIG_FILES, STATE_PUBLISHER_NODE

# tf2_ros' static broadcaster profile: reliable, transient local, keep last 1 (one message, all frames).
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

try:   # a full ROS 2 install; no wheel on PyPI
    from tf2_msgs.msg import TFMessage
except ImportError:   # pragma: no cover - depends on the installation
    TFMessage = None


def to_message(transform: FrameTransform, stamp) -> TransformStamped:
    message = TransformStamped()
    message.header.stamp = stamp
    message.header.frame_id, message.child_frame_id = transform.parent, transform.child
    t, r = message.transform.translation, message.transform.rotation
    t.x, t.y, t.z = transform.translation
    r.x, r.y, r.z, r.w = transform.rotation
    return message


class LegStatePublisher(Node):
    NODE_NAME = STATE_PUBLISHER_NODE

    def __init__(self):
        super().__init__(STATE_PUBLISHER_NODE)
        p = declare_parameters(self, COMMON_PARAMS, CONFIG_FILES)
        urdf, self.frames = robot_description(p['rig_params_file'])
        self._description = self.create_publisher(String, '/robot_description', LATCHED)
        self._description.publish(String(data=urdf))
        self._throttle = Throttle(p['tf_period'])
        self._odometry_height: float | None = None
        if TFMessage is None:
            self.get_logger().warning(
                'tf2_msgs is not installed (no PyPI wheel): publishing /robot_description only; '
                'leg_foxglove carries /tf and /tf_static to Foxglove')
            return
        self._tf = self.create_publisher(TFMessage, '/tf', 100)
        static = self.create_publisher(TFMessage, '/tf_static', LATCHED)
        now = self.get_clock().now().to_msg()
        static.publish(TFMessage(transforms=[to_message(t, now) for t in self.frames.static()]))
        self._static = static
        self.create_subscription(JointState, '/joint_states', self._on_joints, qos_profile_sensor_data)
        self.create_subscription(Odometry, '/sim/hip_odometry', self._on_odometry, qos_profile_sensor_data)

    def _on_odometry(self, message: Odometry) -> None:
        self._odometry_height = message.pose.pose.position.z

    def _on_joints(self, message: JointState) -> None:
        stamp_ns = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        if not self._throttle.due(stamp_ns):
            return
        transforms = self.frames.moving(dict(zip(message.name, message.position)), self._odometry_height)
        if transforms is not None:
            self._tf.publish(TFMessage(transforms=[to_message(t, message.header.stamp) for t in transforms]))


main = make_main(LegStatePublisher)
