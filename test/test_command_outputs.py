"""The generator's output formats (:mod:`lfd_ros.nodes.command_outputs`): what each message
carries for a command vector, and that the preallocated messages are refilled in place."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from lfd_ros.errors import LfdError
from lfd_ros.nodes.command_outputs import CommandOutputs
from lfd_ros.nodes.harness import RosHarness

VALUES = {
    "command_topic": "/test/velocity", "position_command_topic": "/test/position",
    "twist_topic": "/test/twist", "pose_topic": "/test/pose",
    "joint_state_topic": "/test/joint_state", "twist_frame": "tool_base",
    "pose_frame": "world", "controller_joints": [],
}


def outputs_of(ros: RosHarness, outputs: list[str], **values: Any) -> tuple[CommandOutputs,
                                                                            dict[str, list]]:
    """CommandOutputs on a harness node, and the messages each topic received."""
    received: dict[str, list] = {}
    listener = ros.node("listener")
    kinds = {"command_topic": Float64MultiArray, "position_command_topic": Float64MultiArray,
             "twist_topic": TwistStamped, "pose_topic": PoseStamped,
             "joint_state_topic": JointState}
    for parameter, kind in kinds.items():
        topic = VALUES[parameter]
        received[topic] = []
        listener.create_subscription(kind, topic, received[topic].append, 10)
    node: Node = ros.node("outputs")
    group = CommandOutputs(node, {**VALUES, "outputs": outputs, **values})
    return group, received


def publish_until(ros: RosHarness, group: CommandOutputs, condition: Callable[[], bool],
                  reference: Any, command: Any, velocity_only: bool = False) -> None:
    """Publish again and again until ``condition()`` holds (discovery takes a moment, and
    messages sent before it may still arrive)."""
    def sent() -> bool:
        group.publish(None if reference is None else np.asarray(reference, float),
                      np.asarray(command, float), velocity_only)
        return condition()
    assert ros.spin_until(sent, 30)


def last(received: list, field: str = "data") -> list[float] | None:
    """The ``field`` values of the newest message in ``received`` (None before one)."""
    return list(getattr(received[-1], field)) if received else None


def test_velocity_commands_follow_the_controller_joint_order(ros: RosHarness) -> None:
    group, received = outputs_of(ros, ["velocity_commands", "position_commands"],
                                 controller_joints=["b", "a", "c"])
    with pytest.raises(LfdError, match="controller joints"):
        group.check(("a", "b"))  # position_commands needs every controller joint
    group, received = outputs_of(ros, ["velocity_commands"], controller_joints=["b", "x", "a"])
    group.check(("a", "b"))
    group.bind(("a", "b"))
    velocity = received["/test/velocity"]
    # 0 for the joint the model lacks; then refilled in place with the new values.
    publish_until(ros, group, lambda: last(velocity) == [0.2, 0.0, 0.1], [1.0, 2.0], [0.1, 0.2])
    publish_until(ros, group, lambda: last(velocity) == [0.4, 0.0, 0.3], None, [0.3, 0.4])


def test_position_type_outputs_need_a_reference(ros: RosHarness) -> None:
    group, received = outputs_of(ros, ["velocity_commands", "position_commands", "joint_state"])
    group.bind(("a", "b"))
    velocity, position = received["/test/velocity"], received["/test/position"]
    joint_states = received["/test/joint_state"]
    publish_until(ros, group, lambda: (last(position) == [1.0, 2.0]
                                       and last(joint_states, "velocity") == [0.1, 0.2]
                                       and last(velocity) == [0.1, 0.2]), [1.0, 2.0], [0.1, 0.2])
    assert joint_states[-1].name == ["a", "b"]
    assert list(joint_states[-1].position) == [1.0, 2.0]
    ros.spin_for(0.2)  # what is still on its way
    counts = len(position), len(joint_states)
    publish_until(ros, group, lambda: last(velocity) == [0.0, 0.0], None, [0.0, 0.0])
    publish_until(ros, group, lambda: last(velocity) == [0.0, 0.5], [1.0, 2.0], [0.0, 0.5],
                  velocity_only=True)
    ros.spin_for(0.2)
    assert (len(position), len(joint_states)) == counts  # silent without a reference


def test_twist_and_pose_from_a_pose_model(ros: RosHarness) -> None:
    group, received = outputs_of(ros, ["twist", "pose"])
    names = ("x", "y", "z", "qx", "qy", "qz", "qw")
    group.check(names)
    group.bind(names)
    half = np.sqrt(0.5)
    reference = [0.1, 0.2, 0.3, 0.0, 0.0, half, half]  # 90° about z
    # q̇ of a rotation at 1 rad/s about z at that orientation: ½ ω ⊗ q.
    q_rate = [0.0, 0.0, 0.5 * half, -0.5 * half]
    twists, poses = received["/test/twist"], received["/test/pose"]
    publish_until(ros, group, lambda: bool(twists and poses), reference,
                  [0.5, 0.0, -0.5, *q_rate])
    assert twists[-1].header.frame_id == "tool_base"
    linear, angular = twists[-1].twist.linear, twists[-1].twist.angular
    assert (linear.x, linear.y, linear.z) == (0.5, 0.0, -0.5)
    np.testing.assert_allclose([angular.x, angular.y, angular.z], [0.0, 0.0, 1.0], atol=1e-12)
    assert poses[-1].header.frame_id == "world"
    p, q = poses[-1].pose.position, poses[-1].pose.orientation
    np.testing.assert_allclose([p.x, p.y, p.z, q.x, q.y, q.z, q.w], reference)
    # A zero without a reference: no rotation either.
    publish_until(ros, group, lambda: twists[-1].twist.linear.x == 0.0, None, [0.0] * 7)
    assert twists[-1].twist.angular.z == 0.0


def test_twist_of_a_planar_model_and_refusal_of_other_dimensions(ros: RosHarness) -> None:
    group, received = outputs_of(ros, ["twist"])
    with pytest.raises(LfdError, match="not a pose dimension"):
        group.check(("x", "gripper"))
    group.bind(("x", "y"))
    twists = received["/test/twist"]
    publish_until(ros, group, lambda: bool(twists), [0.0, 0.0], [0.2, -0.1])
    linear = twists[-1].twist.linear
    assert (linear.x, linear.y, linear.z) == (0.2, -0.1, 0.0)
