"""ROS 2 message types without their Python packages: schemas and CDR bytes from rosbags' Jazzy store.

tf2_msgs has no PyPI wheel, so ``tf2_msgs/msg/TFMessage`` cannot be published through rclpy here.
rosbags carries the Jazzy message definitions (the same RIHS01 hashes as rclpy's) and serialises any
of them to CDR, byte-compatible with what a Jazzy node sends: that is how /tf and /tf_static reach
Foxglove. The schema text is the concatenated ``ros2msg`` definition MCAP and Foxglove expect.
"""
from __future__ import annotations

from functools import lru_cache

from rosbags.typesys import Stores, get_typestore

from .frames import FrameTransform

TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
STRING = 'std_msgs/msg/String'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'


@lru_cache(maxsize=1)
def typestore():
    return get_typestore(Stores.ROS2_JAZZY)


@lru_cache(maxsize=None)
def schema_text(type_name: str) -> str:
    """The ``ros2msg`` schema of a type (its definition followed by every nested one)."""
    text, _ = typestore().generate_msgdef(type_name, ros_version=2)
    return text


def type_hash(type_name: str) -> str:
    """The type's RIHS01 hash (as in rosbag2 metadata)."""
    return typestore().hash_rihs01(type_name)


def tf_message_cdr(transforms: list[FrameTransform], stamp_ns: int) -> bytes:
    """A tf2_msgs/msg/TFMessage of ``transforms``, all stamped ``stamp_ns``, as CDR bytes."""
    types = typestore().types
    time = types['builtin_interfaces/msg/Time'](sec=stamp_ns // 1_000_000_000,
                                               nanosec=stamp_ns % 1_000_000_000)
    header, stamped = types['std_msgs/msg/Header'], types['geometry_msgs/msg/TransformStamped']
    vector, quaternion = types['geometry_msgs/msg/Vector3'], types['geometry_msgs/msg/Quaternion']
    transform = types['geometry_msgs/msg/Transform']
    message = types[TF_MESSAGE](transforms=[
        stamped(header=header(stamp=time, frame_id=t.parent), child_frame_id=t.child,
                transform=transform(translation=vector(*t.translation),
                                    rotation=quaternion(*t.rotation)))
        for t in transforms])
    return bytes(typestore().serialize_cdr(message, TF_MESSAGE))


def string_cdr(text: str) -> bytes:
    return bytes(typestore().serialize_cdr(typestore().types[STRING](data=text), STRING))


def decode(data: bytes, type_name: str):
    """CDR bytes -> a rosbags message object (tests, leg_echo on bags)."""
    return typestore().deserialize_cdr(data, type_name)
