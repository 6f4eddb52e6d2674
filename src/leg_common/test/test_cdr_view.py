"""cdr_view: the decoded fields equal rclpy's deserialisation of the same bytes."""
from __future__ import annotations

from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from leg_common import cdr_view


def test_views_match_the_messages():
    joints = JointState(name=['hip_joint', 'knee', 'rail_joint_x'], position=[1.0, -2.5, 0.3],
                        velocity=[0.1, 0.2, 0.3], effort=[])
    joints.header.stamp.sec, joints.header.stamp.nanosec = 7, 123456789
    joints.header.frame_id = 'abc'
    view = cdr_view.joint_state(serialize_message(joints))
    assert (view.header.stamp.sec, view.header.stamp.nanosec, view.header.frame_id) == (7, 123456789, 'abc')
    assert view.name == list(joints.name)
    assert list(view.position) == [1.0, -2.5, 0.3] and list(view.velocity) == [0.1, 0.2, 0.3]
    assert len(view.effort) == 0

    imu = Imu()
    imu.header.frame_id = 'hip'
    imu.orientation.w = 1.0
    imu.linear_acceleration_covariance = [0.5] * 9
    imu.angular_velocity.x, imu.linear_acceleration.x, imu.linear_acceleration.z = 0.25, -1.5, 9.81
    view = cdr_view.imu(serialize_message(imu))
    assert (view.linear_acceleration.x, view.linear_acceleration.z) == (-1.5, 9.81)
    assert view.angular_velocity.x == 0.25 and view.orientation == (0.0, 0.0, 0.0, 1.0)

    voltage = Vector3Stamped()
    voltage.header.stamp.sec = 3
    voltage.header.frame_id = 'foot_load_cell'
    voltage.vector.z = 4.125
    view = cdr_view.vector3_stamped(serialize_message(voltage))
    assert view.vector.z == 4.125 and view.header.stamp.sec == 3

    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = 12, 5
    assert cdr_view.clock(serialize_message(clock)) == clock


def test_float64_multi_array_with_and_without_a_layout():
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    plain = Float64MultiArray(data=[0.5, -2.0])
    view = cdr_view.float64_multi_array(serialize_message(plain))
    assert list(view.data) == [0.5, -2.0] and view.layout.dim == [] and view.layout.data_offset == 0
    # A layout's labels (strings of odd lengths: the doubles after them must still be aligned)
    laid_out = Float64MultiArray(data=[1.0, 2.0, 3.0])
    laid_out.layout.dim = [MultiArrayDimension(label='joints', size=3, stride=3),
                           MultiArrayDimension(label='x', size=1, stride=1)]
    laid_out.layout.data_offset = 7
    view = cdr_view.float64_multi_array(serialize_message(laid_out))
    assert list(view.data) == [1.0, 2.0, 3.0] and view.layout.data_offset == 7
    assert [(d.label, d.size, d.stride) for d in view.layout.dim] == [('joints', 3, 3), ('x', 1, 1)]
    assert list(cdr_view.float64_multi_array(serialize_message(Float64MultiArray())).data) == []
