"""The generator's five output formats, each built from a command vector and published.

======================  ==========================================  ==========================
name                    message, topic parameter                    built from
======================  ==========================================  ==========================
``velocity_commands``   Float64MultiArray, ``command_topic``        the command, in
                                                                    ``controller_joints`` order
                                                                    (0 for joints the model
                                                                    lacks)
``position_commands``   Float64MultiArray,                          the reference, in
                        ``position_command_topic``                  ``controller_joints`` order
``twist``               TwistStamped, ``twist_topic``               the command: x, y, z and
                                                                    ``ω = 2 q̇ ⊗ q̄``
``pose``                PoseStamped, ``pose_topic``                 the reference
``joint_state``         JointState, ``joint_state_topic``           reference and command
======================  ==========================================  ==========================

Each output keeps one message for the model's dimensions (:meth:`CommandOutputs.bind`),
with its float64 arrays preallocated and written in place through numpy views, and
refills and publishes it every tick (``publish`` serialises it at once, so reusing it is
safe). Velocity-type outputs (``velocity_commands``, ``twist``) always publish; the
position-type ones (``position_commands``, ``pose``, ``joint_state``) need a reference and
stay silent without one.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Path
from numpy.typing import NDArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from lfd_ros.data import conversions as conv
from lfd_ros.data import quaternion
from lfd_ros.errors import LfdError
from lfd_ros.evaluation.rollout import reproduce
from lfd_ros.models.base import MotionModel
from lfd_ros.nodes.qos import COMMAND_QOS

FloatArray = NDArray[np.float64]

__all__ = ["OUTPUT_TYPES", "CommandOutputs", "path_preview"]


def _float64_field(message: Any, field: str, size: int) -> FloatArray:
    """Set the float64[] ``field`` of ``message`` to ``size`` zeros and return a writable
    numpy view of the array the message holds (its setter copies what it is given)."""
    setattr(message, field, array.array("d", bytes(8 * size)))
    return np.frombuffer(getattr(message, field), dtype=np.float64)


class _InControllerOrder:
    """Writes a model vector into a (J,) view in controller-joint order (0 for joints the
    model lacks; the model's order when there are no controller joints)."""

    def __init__(self, names: tuple[str, ...], controller_joints: tuple[str, ...]) -> None:
        joints = controller_joints or names
        self.size = len(joints)
        self.identity = tuple(joints) == tuple(names)
        self.slots = np.array([i for i, j in enumerate(joints) if j in names], dtype=np.intp)
        self.sources = np.array([names.index(j) for j in joints if j in names], dtype=np.intp)

    def write(self, values: FloatArray, out: FloatArray) -> None:
        if self.identity:
            out[:] = values
        else:
            out[self.slots] = values[self.sources]


class _MultiArrayOutput:
    """``velocity_commands`` (the command) or ``position_commands`` (the reference)."""

    def __init__(self, publisher: Any, controller_joints: tuple[str, ...],
                 from_reference: bool) -> None:
        self.publisher, self.controller_joints = publisher, controller_joints
        self.needs_reference = from_reference

    def bind(self, names: tuple[str, ...], frame: str) -> None:
        self.order = _InControllerOrder(names, self.controller_joints)
        self.message = Float64MultiArray()
        self.view = _float64_field(self.message, "data", self.order.size)

    def publish(self, reference: FloatArray | None, command: FloatArray, stamp: Any) -> None:
        values = reference if self.needs_reference else command
        assert values is not None
        self.order.write(values, self.view)
        self.publisher.publish(self.message)


class _PoseSlots:
    """The model's values placed in a (7,) pose ``(x, y, z, qx, qy, qz, qw)`` (0 position,
    identity orientation for dimensions the model lacks)."""

    def __init__(self, names: tuple[str, ...], where: str = "outputs twist/pose") -> None:
        self.slots = np.array(conv.pose_index(names, where), dtype=np.intp)
        self.has_quaternion = set(conv.QUATERNION_NAMES) <= set(names)
        self.pose = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])

    def place(self, values: FloatArray) -> FloatArray:
        self.pose[self.slots] = values
        return self.pose


class _TwistOutput:
    """``twist``: linear from x, y, z; angular ``ω = 2 q̇ ⊗ q̄`` at the reference
    orientation (zero without one)."""

    needs_reference = False

    def __init__(self, publisher: Any) -> None:
        self.publisher = publisher

    def bind(self, names: tuple[str, ...], frame: str) -> None:
        self.reference_pose = _PoseSlots(names)
        self.rates = np.zeros(7)
        self.message = TwistStamped()
        self.message.header.frame_id = frame

    def publish(self, reference: FloatArray | None, command: FloatArray, stamp: Any) -> None:
        message, rates = self.message, self.rates
        message.header.stamp = stamp
        rates[self.reference_pose.slots] = command
        linear, angular = message.twist.linear, message.twist.angular
        linear.x, linear.y, linear.z = rates[:3].tolist()
        if reference is not None and self.reference_pose.has_quaternion:
            q = self.reference_pose.place(reference)[3:]
            omega = 2.0 * quaternion.multiply(rates[3:], quaternion.conjugate(q))[:3]
            angular.x, angular.y, angular.z = omega.tolist()  # base frame
        else:
            angular.x = angular.y = angular.z = 0.0
        self.publisher.publish(message)


class _PoseOutput:
    """``pose``: the reference pose."""

    needs_reference = True

    def __init__(self, publisher: Any) -> None:
        self.publisher = publisher

    def bind(self, names: tuple[str, ...], frame: str) -> None:
        self.reference_pose = _PoseSlots(names)
        self.message = PoseStamped()
        self.message.header.frame_id = frame

    def publish(self, reference: FloatArray | None, command: FloatArray, stamp: Any) -> None:
        assert reference is not None
        message = self.message
        message.header.stamp = stamp
        position, orientation = message.pose.position, message.pose.orientation
        (position.x, position.y, position.z,
         orientation.x, orientation.y, orientation.z, orientation.w) = (
            self.reference_pose.place(reference).tolist())
        self.publisher.publish(message)


class _JointStateOutput:
    """``joint_state``: the reference as positions and the command as velocities."""

    needs_reference = True

    def __init__(self, publisher: Any) -> None:
        self.publisher = publisher

    def bind(self, names: tuple[str, ...], frame: str) -> None:
        self.message = JointState(name=list(names))
        self.positions = _float64_field(self.message, "position", len(names))
        self.velocities = _float64_field(self.message, "velocity", len(names))

    def publish(self, reference: FloatArray | None, command: FloatArray, stamp: Any) -> None:
        self.message.header.stamp = stamp
        self.positions[:] = reference
        self.velocities[:] = command
        self.publisher.publish(self.message)


#: Output name → (message type, topic parameter).
OUTPUT_TYPES: dict[str, tuple[type, str]] = {
    "velocity_commands": (Float64MultiArray, "command_topic"),
    "position_commands": (Float64MultiArray, "position_command_topic"),
    "twist": (TwistStamped, "twist_topic"),
    "pose": (PoseStamped, "pose_topic"),
    "joint_state": (JointState, "joint_state_topic"),
}


class CommandOutputs:
    """The outputs chosen by the ``outputs`` parameter, with their publishers.

    Parameters
    ----------
    node : rclpy.node.Node
        Creates the publishers; its clock stamps the stamped outputs.
    values : dict
        The generator's parameter values (``outputs``, the topics, ``controller_joints``,
        ``twist_frame``, ``pose_frame``).
    """

    def __init__(self, node: Node, values: dict[str, Any]) -> None:
        self.names = tuple(values["outputs"])
        self.controller_joints = tuple(values["controller_joints"])
        self._clock = node.get_clock()
        self._frames = {"twist": values["twist_frame"], "pose": values["pose_frame"]}
        self._outputs: list[Any] = []
        for name in self.names:
            kind, topic = OUTPUT_TYPES[name]
            publisher = node.create_publisher(kind, values[topic], COMMAND_QOS)
            if name in ("velocity_commands", "position_commands"):
                output: Any = _MultiArrayOutput(publisher, self.controller_joints,
                                                from_reference=name == "position_commands")
            else:
                output = {"twist": _TwistOutput, "pose": _PoseOutput,
                          "joint_state": _JointStateOutput}[name](publisher)
            self._outputs.append(output)
        self._stamped = bool({"twist", "pose", "joint_state"} & set(self.names))
        self._velocity_outputs = [o for o in self._outputs if not o.needs_reference]
        self._bound = False

    def check(self, names: tuple[str, ...]) -> None:
        """Refuse a model whose dimensions these outputs cannot carry.

        Raises
        ------
        LfdError
            ``position_commands`` has controller joints the model lacks, or ``twist`` /
            ``pose`` are chosen and the model's dimensions are not pose components.
        """
        if "position_commands" in self.names and self.controller_joints:
            missing = [j for j in self.controller_joints if j not in names]
            if missing:
                raise LfdError(f"controller joints {missing} are not dimensions of the model")
        if {"twist", "pose"} & set(self.names):
            conv.pose_index(names, "outputs twist/pose")

    def bind(self, names: tuple[str, ...]) -> None:
        """Build the messages for a model of dimensions ``names`` (after :meth:`check`)."""
        for name, output in zip(self.names, self._outputs):
            output.bind(names, self._frames.get(name, ""))
        self._bound = True

    def publish(self, reference: FloatArray | None, command: FloatArray,
                velocity_only: bool = False) -> None:
        """Publish ``command`` (D,) on every output, and ``reference`` (D,) on the
        position-type ones (not when ``velocity_only`` or without a reference)."""
        if not self._bound:
            return
        stamp = self._clock.now().to_msg() if self._stamped else None
        outputs = (self._velocity_outputs if velocity_only or reference is None
                   else self._outputs)
        for output in outputs:
            output.publish(reference, command, stamp)


def path_preview(model: MotionModel, state: FloatArray, period: float, frame: str,
                 stamp: Any, max_poses: int = 500, goal: FloatArray | None = None) -> Path:
    """``~/path``: the motion ``model`` plans from ``state`` (D,) towards ``goal`` (default
    its own; rolled out at ``period``, at least 20 ms, up to 30 s) as a ``nav_msgs/Path`` of
    at most about ``max_poses`` poses in ``frame``, for a model with x/y(/z) dimensions."""
    _, positions, _ = reproduce(model, state, max(period, 0.02), max_duration=30.0,
                                goal=goal)
    slots = _PoseSlots(tuple(model.names_), "~/path")
    message = Path()
    message.header.stamp, message.header.frame_id = stamp, frame
    for position in positions[:: max(1, len(positions) // max_poses)]:
        pose = PoseStamped()
        pose.header.frame_id = frame
        conv.fill_pose(pose.pose, slots.place(position))
        message.poses.append(pose)
    return message
