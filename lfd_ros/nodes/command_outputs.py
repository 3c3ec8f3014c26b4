"""The generator's six output formats, each built from a command vector (or, for
``trajectory``, a horizon of the model's rollout) and published.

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
``trajectory``          JointTrajectory, ``trajectory_topic``       the model's rollout from
                                                                    the measured state
                                                                    (:class:`TrajectoryOutput`)
======================  ==========================================  ==========================

Each output keeps one message for the model's dimensions (:meth:`CommandOutputs.bind`),
with its float64 arrays preallocated and written in place through numpy views, and
refills and publishes it every tick (``publish`` serialises it at once, so reusing it is
safe). Velocity-type outputs (``velocity_commands``, ``twist``) always publish; the
position-type ones (``position_commands``, ``pose``, ``joint_state``) need a reference and
stay silent without one. ``trajectory`` is not sent every tick: the generator sends a
horizon at ``trajectory_rate_hz`` and a holding point when it holds
(:class:`TrajectoryOutput`).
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
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from lfd_ros.control.horizon import Horizon
from lfd_ros.data import conversions as conv
from lfd_ros.data import quaternion
from lfd_ros.errors import LfdError
from lfd_ros.evaluation.rollout import reproduce
from lfd_ros.models.base import MotionModel
from lfd_ros.nodes.qos import COMMAND_QOS

FloatArray = NDArray[np.float64]

__all__ = ["OUTPUT_TYPES", "CommandOutputs", "TrajectoryOutput", "path_preview",
           "planned_path"]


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


class TrajectoryOutput:
    """``trajectory``: a :class:`~lfd_ros.control.horizon.Horizon` as a
    ``trajectory_msgs/JointTrajectory`` for joint_trajectory_controller's
    ``~/joint_trajectory`` (stamped now; positions, velocities, ``time_from_start``).

    Joints are in ``joint_names`` order (the model's when empty): it must hold every model
    joint; its other joints (the controller's, not the model's) are held at the positions
    the caller measured (:meth:`extra_joints`), with zero velocity. Joint-space models only:
    a model with pose dimensions (x, y, z, quaternion) is refused.
    """

    def __init__(self, publisher: Any, joint_names: tuple[str, ...], clock: Any) -> None:
        self.publisher, self.joint_names, self._clock = publisher, tuple(joint_names), clock
        self.joints: tuple[str, ...] = ()
        self.extra_joints: tuple[str, ...] = ()

    def check(self, names: tuple[str, ...], available: tuple[str, ...] | None = None) -> None:
        """Refuse a model of dimensions ``names`` this output cannot send (``available``:
        the state's joint names, when known, for the joints the model lacks).

        Raises
        ------
        LfdError
            Pose dimensions, model joints missing from ``trajectory_joint_names``, or joints
            of ``trajectory_joint_names`` neither in the model nor in the state.
        """
        pose = [n for n in names if n in conv.POSE_NAMES]
        if pose:
            raise LfdError(f"output trajectory is for joint-space models; {pose} are pose "
                           "dimensions (use twist or pose)")
        if not self.joint_names:
            return
        missing = [n for n in names if n not in self.joint_names]
        if missing:
            raise LfdError(f"trajectory_joint_names {list(self.joint_names)} lack the model "
                           f"joints {missing}")
        if len(set(self.joint_names)) != len(self.joint_names):
            raise LfdError(f"trajectory_joint_names {list(self.joint_names)} repeat a joint")
        extra = [j for j in self.joint_names if j not in names]
        if available is not None and extra:
            unknown = [j for j in extra if j not in available]
            if unknown:
                raise LfdError(f"trajectory_joint_names {unknown} are neither model joints "
                               f"nor in the robot state")

    def bind(self, names: tuple[str, ...]) -> None:
        """Use the model's dimension ``names`` (after :meth:`check`)."""
        self.joints = self.joint_names or tuple(names)
        self.extra_joints = tuple(j for j in self.joints if j not in names)
        self._slots = np.array([i for i, j in enumerate(self.joints) if j in names], np.intp)
        self._sources = np.array([names.index(j) for j in self.joints if j in names], np.intp)
        self._extra_slots = np.array([i for i, j in enumerate(self.joints) if j not in names],
                                     np.intp)

    def message(self, horizon: Horizon, extra: FloatArray | None = None) -> JointTrajectory:
        """The trajectory of ``horizon`` (model order), with :attr:`extra_joints` held at
        ``extra`` (their measured positions, required when there are any)."""
        n_points = len(horizon.times)
        positions = np.zeros((n_points, len(self.joints)))
        velocities = np.zeros_like(positions)
        positions[:, self._slots] = horizon.positions[:, self._sources]
        velocities[:, self._slots] = horizon.velocities[:, self._sources]
        if len(self._extra_slots):
            if extra is None or not np.isfinite(extra).all():
                raise LfdError(f"no finite measured position of {list(self.extra_joints)}")
            positions[:, self._extra_slots] = extra
        if not (np.isfinite(positions).all() and np.isfinite(velocities).all()):
            raise LfdError("the trajectory has NaN/inf")
        message = JointTrajectory(joint_names=list(self.joints))
        message.header.stamp = self._clock.now().to_msg()
        for t, p, v in zip(horizon.times.tolist(), positions.tolist(), velocities.tolist()):
            point = JointTrajectoryPoint(positions=p, velocities=v)
            nanoseconds = round(t * 1e9)
            point.time_from_start.sec, point.time_from_start.nanosec = divmod(nanoseconds,
                                                                              10**9)
            message.points.append(point)
        return message

    def publish(self, horizon: Horizon, extra: FloatArray | None = None) -> None:
        """Send :meth:`message`."""
        self.publisher.publish(self.message(horizon, extra))


#: Output name → (message type, topic parameter).
OUTPUT_TYPES: dict[str, tuple[type, str]] = {
    "velocity_commands": (Float64MultiArray, "command_topic"),
    "position_commands": (Float64MultiArray, "position_command_topic"),
    "twist": (TwistStamped, "twist_topic"),
    "pose": (PoseStamped, "pose_topic"),
    "joint_state": (JointState, "joint_state_topic"),
    "trajectory": (JointTrajectory, "trajectory_topic"),
}


class CommandOutputs:
    """The outputs chosen by the ``outputs`` parameter, with their publishers.

    Parameters
    ----------
    node : rclpy.node.Node
        Creates the publishers (lifecycle publishers on a lifecycle node: they send only
        while it is active); its clock stamps the stamped outputs.
    values : dict
        The generator's parameter values (``outputs``, the topics, ``controller_joints``,
        ``twist_frame``, ``pose_frame``, ``trajectory_joint_names``).

    Attributes
    ----------
    trajectory : TrajectoryOutput or None
        The ``trajectory`` output (not among the outputs :meth:`publish` fills each tick).
    publishers : list
        Every command publisher, the trajectory's included.
    """

    def __init__(self, node: Node, values: dict[str, Any]) -> None:
        self.controller_joints = tuple(values["controller_joints"])
        self._clock = node.get_clock()
        # A lifecycle node's command publishers send only while it is active.
        make = getattr(node, "create_lifecycle_publisher", node.create_publisher)
        self.publishers: list[Any] = []

        def create(kind: Any, topic: str) -> Any:
            publisher = make(kind, topic, COMMAND_QOS)
            self.publishers.append(publisher)
            return publisher

        self.trajectory: TrajectoryOutput | None = None
        if "trajectory" in values["outputs"]:
            self.trajectory = TrajectoryOutput(
                create(JointTrajectory, values["trajectory_topic"]),
                tuple(values.get("trajectory_joint_names", ())), self._clock)
        self.names = tuple(n for n in values["outputs"] if n != "trajectory")
        self._frames = {"twist": values["twist_frame"], "pose": values["pose_frame"]}
        self._outputs: list[Any] = []
        for name in self.names:
            kind, topic = OUTPUT_TYPES[name]
            publisher = create(kind, values[topic])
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
        if self.trajectory is not None:
            self.trajectory.check(names)

    def bind(self, names: tuple[str, ...]) -> None:
        """Build the messages for a model of dimensions ``names`` (after :meth:`check`)."""
        for name, output in zip(self.names, self._outputs):
            output.bind(names, self._frames.get(name, ""))
        if self.trajectory is not None:
            self.trajectory.bind(names)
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


def planned_path(model: MotionModel, state: FloatArray, period: float,
                 goal: FloatArray | None = None) -> FloatArray:
    """The motion ``model`` plans from ``state`` (D,) towards ``goal`` (default its own),
    rolled out at ``period`` (at least 20 ms) for up to 30 s: positions (T, D)."""
    _, positions, _ = reproduce(model, state, max(period, 0.02), max_duration=30.0,
                                goal=goal)
    return positions


def path_preview(model: MotionModel, state: FloatArray, period: float, frame: str,
                 stamp: Any, max_poses: int = 500, goal: FloatArray | None = None,
                 positions: FloatArray | None = None,
                 names: tuple[str, ...] | None = None) -> Path:
    """``~/path``: the motion ``model`` plans from ``state`` (D,) towards ``goal``
    (:func:`planned_path`, unless its ``positions`` are given, in the coordinates
    ``names``, default the model's) as a ``nav_msgs/Path`` of at most about ``max_poses``
    poses in ``frame``, for a model with x/y(/z) dimensions (or a tool point's)."""
    if positions is None:
        positions = planned_path(model, state, period, goal)
    slots = _PoseSlots(names or tuple(model.names_), "~/path")
    message = Path()
    message.header.stamp, message.header.frame_id = stamp, frame
    for position in positions[:: max(1, len(positions) // max_poses)]:
        pose = PoseStamped()
        pose.header.frame_id = frame
        conv.fill_pose(pose.pose, slots.place(position))
        message.poses.append(pose)
    return message
