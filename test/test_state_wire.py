"""The generator reads JointState and PoseStamped from their CDR bytes
(:mod:`lfd_ros.nodes.state_wire`): the same values as rclpy's own deserialization, for
every alignment the variable-length fields produce."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from lfd_ros.nodes.state_wire import (
    JointStateDecoder,
    WireFormatError,
    decode_joint_state,
    decode_pose_stamped,
)

ARM = [f"panda_joint{i}" for i in range(1, 8)]


@pytest.mark.parametrize(("names", "positions", "velocities", "frame"), [
    (ARM, [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8], [], ""),
    (ARM, [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8], [0.5] * 7, "base_link"),
    (ARM, [0.1, -0.7, 0.0, -2.3, 0.0], [], "b"),  # fewer positions than names
    ([], [], [], "ab"),
    (["j"], [], [2.0], "abc"),  # an empty sequence before a full one
    (["é", "joint_with_a_long_name"], [1.0, float("nan")], [3.0], "abcd"),
])
def test_joint_state_reads_as_rclpy_deserializes_it(names: list[str], positions: list[float],
                                                     velocities: list[float],
                                                     frame: str) -> None:
    msg = JointState(name=names, position=positions, velocity=velocities)
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_000, 250_000_000
    wire = decode_joint_state(serialize_message(msg))
    assert wire.name == names
    np.testing.assert_array_equal(wire.position, positions)
    np.testing.assert_array_equal(wire.velocity, velocities)
    assert wire.stamp == pytest.approx(1_700_000_000.25)


@pytest.mark.parametrize("frame", ["", "a", "base_link", "map12"])
def test_pose_stamped_reads_as_rclpy_deserializes_it(frame: str) -> None:
    msg = PoseStamped()
    msg.header.frame_id = frame
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = 0.5, -0.25, 1.0, 0.0, 0.6, 0.0, 0.8
    wire = decode_pose_stamped(serialize_message(msg))
    np.testing.assert_array_equal(wire.pose, [0.5, -0.25, 1.0, 0.0, 0.6, 0.0, 0.8])
    assert wire.stamp == 0.0  # unset


def test_big_endian_cdr_is_read_too() -> None:
    # JointState, stamp 3 s, frame "", names ["a"], positions [1.5], no velocities.
    data = (b"\x00\x00\x00\x00" + struct.pack(">iI", 3, 0) + struct.pack(">I", 1) + b"\x00"
            + b"\x00" * 3 + struct.pack(">I", 1) + struct.pack(">I", 2) + b"a\x00"
            + b"\x00" * 2 + struct.pack(">I", 1) + struct.pack(">d", 1.5)  # 8-aligned at 32
            + struct.pack(">I", 0) + struct.pack(">I", 0))
    wire = decode_joint_state(data)
    assert wire.name == ["a"] and wire.stamp == 3.0
    np.testing.assert_array_equal(wire.position, [1.5])


def test_other_encodings_and_truncated_bytes_are_refused() -> None:
    data = serialize_message(JointState(name=ARM, position=[0.0] * 7))
    with pytest.raises(WireFormatError, match="not plain CDR"):
        decode_joint_state(b"\x00\x07" + data[2:])  # XCDR2: deserialize the ordinary way
    with pytest.raises(WireFormatError):
        decode_joint_state(data[:60])
    with pytest.raises(WireFormatError):
        decode_pose_stamped(serialize_message(PoseStamped())[:30])


def test_a_decoder_keeps_the_names_of_a_publisher_that_keeps_its_joints() -> None:
    decoder = JointStateDecoder()
    first = decoder(serialize_message(JointState(name=ARM, position=[0.0] * 7)))
    second = decoder(serialize_message(JointState(name=ARM, position=[1.0] * 7)))
    assert second.name is first.name  # not decoded again
    np.testing.assert_array_equal(second.position, [1.0] * 7)
    renamed = decoder(serialize_message(JointState(name=ARM[::-1], position=[2.0] * 7)))
    assert renamed.name == ARM[::-1] and renamed.name is not first.name
    msg = JointState(name=ARM, position=[3.0] * 7)
    msg.header.frame_id = "longer_frame"  # the names move: decoded again
    moved = decoder(serialize_message(msg))
    assert moved.name == ARM
    np.testing.assert_array_equal(moved.position, [3.0] * 7)
