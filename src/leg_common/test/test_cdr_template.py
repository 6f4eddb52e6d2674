"""CdrTemplate: the patched bytes equal what rclpy serialises for the same values."""
from __future__ import annotations

import pytest
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from leg_common.cdr_template import STAMP_FIELDS, CdrTemplate


def test_joint_state_bytes_equal_rclpy_serialisation():
    message = JointState(name=['hip_joint', 'knee_joint', 'rail_joint'], position=[0.0] * 3,
                         velocity=[0.0] * 3, effort=[0.0] * 3)
    fields = STAMP_FIELDS + tuple((f'{a}[{i}]', 'float64') for a in ('position', 'velocity', 'effort')
                                  for i in range(3))
    template = CdrTemplate(message, fields)
    for k, values in enumerate(([12, 345, -0.5, 1.0, 0.25, 3.0, -2.0, 0.0, 150.0, -150.0, 0.0],
                                [0, 999_999_999, 1e-300, -1e300, 7.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0])):
        data = template.fill(*values)
        expected = JointState(name=list(message.name), position=values[2:5], velocity=values[5:8],
                              effort=values[8:11])
        expected.header.stamp.sec, expected.header.stamp.nanosec = values[0], values[1]
        assert data == serialize_message(expected), k
        back = deserialize_message(data, JointState)
        assert list(back.velocity) == values[5:8]


def test_odometry_and_voltage_keep_their_constant_fields():
    odometry = Odometry()
    odometry.header.frame_id, odometry.child_frame_id = 'world', 'hip'
    odometry.pose.pose.orientation.w = 1.0
    template = CdrTemplate(odometry, STAMP_FIELDS + (('pose.pose.position.z', 'float64'),
                                                     ('twist.twist.linear.z', 'float64')))
    back = deserialize_message(template.fill(3, 5000, 0.123, -1.39), Odometry)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (3, 5000)
    assert (back.pose.pose.position.z, back.twist.twist.linear.z) == (0.123, -1.39)
    assert (back.header.frame_id, back.child_frame_id, back.pose.pose.orientation.w) == ('world', 'hip', 1.0)
    voltage = CdrTemplate(Vector3Stamped(), STAMP_FIELDS + (('vector.z', 'float64'),))
    assert deserialize_message(voltage.fill(1, 2, 4.5), Vector3Stamped).vector.z == 4.5


def test_unknown_kind_is_refused():
    with pytest.raises(KeyError):
        CdrTemplate(Vector3Stamped(), (('vector.z', 'float32'),))
