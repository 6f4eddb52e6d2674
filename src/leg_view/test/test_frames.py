"""The TF tree against Eq. 1 (leg_buffer_control's kinematics), the URDF's own joints and rclpy's CDR."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from leg_buffer_control.kinematics import LegKinematics
from leg_sim_bridge.sim_config import load_rig_config
from leg_sim_bridge.urdf import build_urdf
from leg_view.frames import (FOOT, FOOT_LOAD_CELL, HIP, SHANK, FrameTransform, LegFrames, Throttle,
                             about_y, compose)
from leg_view.ros2_types import STRING, TF_MESSAGE, decode, string_cdr, tf_message_cdr, type_hash

POSES = [(-0.5236, 1.0472), (0.0, 0.0), (0.3, 0.9), (-1.1, 2.2)]


@pytest.fixture(scope='module')
def rig():
    return load_rig_config()


def _chain(frames: LegFrames, q1, q2, rail):
    return frames.static() + frames.moving({'rail_joint': rail, 'hip_joint': q1, 'knee_joint': q2})


@pytest.mark.parametrize('q', POSES)
def test_foot_is_where_eq1_puts_it(rig, q):
    leg, sim = rig
    frames = LegFrames.from_config(leg, sim)
    rail = 0.75
    (x, y, z), _ = compose(_chain(frames, *q, rail), FOOT)
    x1, x2 = LegKinematics.from_leg(leg).forward(q)
    # Paper frame: x1 = -x (opposite the direction of travel), x2 = -z (down from the hip).
    assert (x, y, z) == pytest.approx((-x1, 0.0, rail - x2), abs=1e-12)
    (cx, _, cz), rotation = compose(_chain(frames, *q, rail), FOOT_LOAD_CELL)
    # The load cell sits on the shank axis, one foot radius above the foot, +z up the shank.
    # The shank points from knee to foot along (-sin, -cos)(q1 + q2) in (x, z); up the shank is minus that.
    up_the_shank = np.array([math.sin(q[0] + q[1]), math.cos(q[0] + q[1])])
    assert np.array([cx - x, cz - z]) == pytest.approx(sim.foot_radius * up_the_shank, abs=1e-12)
    assert rotation == pytest.approx(about_y(q[0] + q[1]), abs=1e-12)


def _urdf_chain(urdf: str, positions: dict) -> list[FrameTransform]:
    """The transforms the URDF's joints give (what robot_state_publisher would publish)."""
    chain = []
    for joint in ElementTree.fromstring(urdf).iter('joint'):
        origin = joint.find('origin')
        xyz = tuple(float(v) for v in origin.get('xyz').split())
        assert origin.get('rpy') == '0 0 0'
        parent, child = joint.find('parent').get('link'), joint.find('child').get('link')
        kind, value = joint.get('type'), positions.get(joint.get('name'), 0.0)
        axis = tuple(float(v) for v in joint.find('axis').get('xyz').split()) if kind != 'fixed' else None
        if kind == 'prismatic':
            assert axis == (0.0, 0.0, 1.0)
            chain.append(FrameTransform(parent, child, (xyz[0], xyz[1], xyz[2] + value)))
        elif kind == 'revolute':
            assert axis == (0.0, 1.0, 0.0)
            chain.append(FrameTransform(parent, child, xyz, about_y(value)))
        else:
            chain.append(FrameTransform(parent, child, xyz))
    return chain


@pytest.mark.parametrize('q', POSES)
def test_urdf_description_has_the_same_frames(rig, q):
    leg, sim = rig
    urdf = build_urdf(leg, sim, frames=True)
    positions = {'rail_joint': 0.6, 'hip_joint': q[0], 'knee_joint': q[1]}
    from_urdf = _urdf_chain(urdf, positions)
    ours = LegFrames.from_config(leg, sim)
    ours_chain = ours.static() + ours.moving(positions)
    assert {(t.parent, t.child) for t in from_urdf} == {(t.parent, t.child) for t in ours_chain}
    for frame in (HIP, SHANK, FOOT, FOOT_LOAD_CELL):
        expected, expected_rotation = compose(from_urdf, frame)
        got, rotation = compose(ours_chain, frame)
        assert got == pytest.approx(expected, abs=1e-12)
        assert rotation == pytest.approx(expected_rotation, abs=1e-12)


def test_rig_urdf_keeps_its_three_joints(rig):
    """PyBullet loads the plain URDF: the named frames must not add links (1 kg each) or joints."""
    leg, sim = rig
    plain = ElementTree.fromstring(build_urdf(leg, sim))
    assert [j.get('name') for j in plain.iter('joint')] == ['rail_joint', 'hip_joint', 'knee_joint']
    described = ElementTree.fromstring(build_urdf(leg, sim, frames=True))
    links = [link.get('name') for link in described.iter('link')]
    assert {'world', 'rail', 'hip', 'thigh', 'shank', 'foot', 'foot_load_cell'} == set(links)
    massless = {link.get('name') for link in described.iter('link') if link.find('inertial') is None}
    assert massless == {'world', 'rail', 'foot', 'foot_load_cell'}


def test_hip_height_sources(rig):
    leg, sim = rig
    frames = LegFrames.from_config(leg, sim)
    q = {'hip_joint': -0.5236, 'knee_joint': 1.0472}
    assert frames.moving({**q, 'rail_joint': 0.5})[0].translation[2] == 0.5
    assert frames.hip_height_source == 'rail_joint'
    assert frames.moving(q, odometry_height=0.4)[0].translation[2] == 0.4
    assert frames.hip_height_source == 'odometry'
    on_ground = frames.moving(q)
    (_, _, foot_z), _ = compose(frames.static() + on_ground, FOOT)
    assert foot_z == pytest.approx(sim.foot_radius)      # foot sphere resting on z = 0
    assert frames.moving({'hip_joint': 0.1}) is None
    assert frames.moving({**q, 'knee_joint': math.nan}) is None


def test_throttle():
    throttle = Throttle(0.005)
    assert [throttle.due(t * 1_000_000) for t in range(12)] == [
        True, False, False, False, False, True, False, False, False, False, True, False]
    assert throttle.due(2_000_000)            # time went back: a new trial
    assert all(Throttle(0.0).due(t) for t in (1, 1, 2))


def test_tf_message_cdr_is_what_rclpy_sends():
    """rosbags' CDR is rclpy's for the types both have, and an independent reader (mcap_ros2) decodes
    the TFMessage from its schema text."""
    from geometry_msgs.msg import TransformStamped
    from mcap_ros2._dynamic import generate_dynamic
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    from leg_view.ros2_types import schema_text, typestore
    element = TransformStamped()
    element.header.stamp.sec, element.header.stamp.nanosec = 8, 250_000_000
    element.header.frame_id, element.child_frame_id = 'rail', 'hip'
    element.transform.translation.z = 0.42
    element.transform.rotation.y, element.transform.rotation.w = math.sin(-0.25), math.cos(-0.25)
    types = typestore().types
    ours = types['geometry_msgs/msg/TransformStamped'](
        header=types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=8, nanosec=250_000_000), frame_id='rail'),
        child_frame_id='hip', transform=types['geometry_msgs/msg/Transform'](
            translation=types['geometry_msgs/msg/Vector3'](0.0, 0.0, 0.42),
            rotation=types['geometry_msgs/msg/Quaternion'](0.0, math.sin(-0.25), 0.0, math.cos(-0.25))))
    # rclpy's own bytes carry uninitialised padding: compare what rclpy reads from ours instead.
    assert deserialize_message(bytes(typestore().serialize_cdr(ours, 'geometry_msgs/msg/TransformStamped')),
                               TransformStamped) == element

    transforms = [FrameTransform('rail', 'hip', (0.0, 0.0, 0.42)),
                  FrameTransform('hip', 'thigh', (0.0, 0.0, 0.0), about_y(-0.5))]
    data = tf_message_cdr(transforms, 8_250_000_000)
    decoded = generate_dynamic(TF_MESSAGE, schema_text(TF_MESSAGE))[TF_MESSAGE](data)
    assert [(t.header.frame_id, t.child_frame_id) for t in decoded.transforms] == [('rail', 'hip'),
                                                                                   ('hip', 'thigh')]
    assert decoded.transforms[0].header.stamp.nanosec == 250_000_000
    assert decoded.transforms[0].transform.translation.z == 0.42
    assert decoded.transforms[1].transform.rotation.y == pytest.approx(math.sin(-0.25))
    assert decode(data, TF_MESSAGE).transforms[1].child_frame_id == 'thigh'
    assert type_hash(TF_MESSAGE).startswith('RIHS01_')
    assert deserialize_message(string_cdr('<robot/>'), String).data == '<robot/>'
    assert decode(string_cdr('x'), STRING).data == 'x'
