"""Message ⇄ numpy conversions, in one place.

The readers take any object with the ROS message attributes: messages deserialised by
``rosbags`` and rclpy messages alike. The builders make messages from arrays with the
message classes of a ``types`` mapping (``rosbags`` typestore ``.types``, keyed by
``"pkg/msg/Name"``), so the same code writes ROS 2 and ROS 1 bags.

Pose vectors are ``(x, y, z, qx, qy, qz, qw)``: metres and a unit quaternion in ROS order.
"""

from __future__ import annotations

import array
import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.errors import InputError, MissingNameError

FloatArray = NDArray[np.float64]
MessageTypes = Mapping[str, Any]

POINT_NAMES: tuple[str, ...] = ("x", "y", "z")
QUATERNION_NAMES: tuple[str, ...] = ("qx", "qy", "qz", "qw")
POSE_NAMES: tuple[str, ...] = POINT_NAMES + QUATERNION_NAMES

JOINT_STATE = "sensor_msgs/msg/JointState"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POINT_STAMPED = "geometry_msgs/msg/PointStamped"
PATH = "nav_msgs/msg/Path"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
BOOL = "std_msgs/msg/Bool"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"


# --------------------------------------------------------------------------- reading


def stamp_to_seconds(stamp: Any) -> float:
    """``builtin_interfaces/Time`` → seconds (float)."""
    return stamp.sec + stamp.nanosec * 1e-9


def point_to_array(point: Any) -> FloatArray:
    """``geometry_msgs/Point`` (or ``Vector3``) → shape (3,), metres."""
    return np.array([point.x, point.y, point.z], dtype=np.float64)


def quaternion_to_array(quaternion: Any) -> FloatArray:
    """``geometry_msgs/Quaternion`` → shape (4,), ``(x, y, z, w)``."""
    return np.array(
        [quaternion.x, quaternion.y, quaternion.z, quaternion.w], dtype=np.float64
    )


def pose_to_array(pose: Any) -> FloatArray:
    """``geometry_msgs/Pose`` → shape (7,), ``(x, y, z, qx, qy, qz, qw)``."""
    p, q = pose.position, pose.orientation
    return np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=np.float64)


def transform_to_array(transform: Any) -> FloatArray:
    """``geometry_msgs/Transform`` → shape (7,), translation then rotation ``(x, y, z, w)``."""
    return np.concatenate(
        [point_to_array(transform.translation), quaternion_to_array(transform.rotation)]
    )


def multi_array_to_array(msg: Any) -> FloatArray:
    """``std_msgs/Float64MultiArray`` → its data, shape (D,) (after ``data_offset``)."""
    return np.asarray(msg.data, dtype=np.float64)[msg.layout.data_offset :]


def check_names(names: Sequence[str], source: str) -> None:
    """Refuse a joint name list that names a joint twice (nothing tells which of its two
    values is true).

    Raises
    ------
    InputError
        ``name[i]`` repeats an earlier name (both indices named).
    """
    if len(set(names)) == len(names):
        return
    first: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in first:
            raise InputError(source, "name", f"{name!r} is named twice (also at "
                             f"{first[name]}): nothing tells which value is true", index=i)
        first[name] = i


def pose_index(names: Sequence[str], where: str = "pose") -> list[int]:
    """Positions of ``names`` in :data:`POSE_NAMES` (a planar model uses ``x, y``)."""
    missing = [n for n in names if n not in POSE_NAMES]
    if missing:
        raise MissingNameError(
            f"{where}: {', '.join(missing)} is not a pose dimension "
            f"({', '.join(POSE_NAMES)})"
        )
    return [POSE_NAMES.index(n) for n in names]


def float64_sequence(values: ArrayLike) -> array.array[float]:
    """Values as ``array.array('d')``: what rclpy takes fastest for a float64[] field."""
    return array.array("d", np.asarray(values, dtype=np.float64).tobytes())


def fill_pose(pose: Any, vector: ArrayLike) -> None:
    """Write a (7,) pose vector into a ``geometry_msgs/Pose`` in place."""
    x, y, z, qx, qy, qz, qw = (float(v) for v in np.asarray(vector, dtype=np.float64))
    pose.position.x, pose.position.y, pose.position.z = x, y, z
    pose.orientation.x, pose.orientation.y = qx, qy
    pose.orientation.z, pose.orientation.w = qz, qw


def fill_vector3(vector3: Any, xyz: ArrayLike) -> None:
    """Write (3,) values into a ``geometry_msgs/Vector3`` (or Point) in place."""
    vector3.x, vector3.y, vector3.z = (float(v) for v in np.asarray(xyz, dtype=np.float64))


# --------------------------------------------------------------------------- building


def _make(types: MessageTypes, msgtype: str, /, **fields: Any) -> Any:
    cls = types[msgtype]
    if dataclasses.is_dataclass(cls):  # rosbags types take every field
        names = {f.name for f in dataclasses.fields(cls)}
        if "seq" in names and "seq" not in fields:  # ROS 1 headers
            fields["seq"] = 0
    return cls(**fields)


def seconds_to_stamp(types: MessageTypes, seconds: float) -> Any:
    """Seconds → ``builtin_interfaces/Time`` (rounded to the nanosecond)."""
    total = round(seconds * 1e9)
    return _make(types, "builtin_interfaces/msg/Time", sec=total // 10**9, nanosec=total % 10**9)


def make_header(types: MessageTypes, seconds: float, frame_id: str) -> Any:
    """``std_msgs/Header`` with the stamp in seconds."""
    return _make(
        types, "std_msgs/msg/Header", stamp=seconds_to_stamp(types, seconds), frame_id=frame_id
    )


def make_point(types: MessageTypes, xyz: ArrayLike, name: str = "geometry_msgs/msg/Point") -> Any:
    """Shape (3,) → ``geometry_msgs/Point`` (or ``Vector3`` with that ``name``)."""
    x, y, z = (float(v) for v in np.asarray(xyz, dtype=np.float64))
    return _make(types, name, x=x, y=y, z=z)


def make_quaternion(types: MessageTypes, xyzw: ArrayLike) -> Any:
    """Shape (4,) ``(x, y, z, w)`` → ``geometry_msgs/Quaternion``."""
    x, y, z, w = (float(v) for v in np.asarray(xyzw, dtype=np.float64))
    return _make(types, "geometry_msgs/msg/Quaternion", x=x, y=y, z=z, w=w)


def make_pose(types: MessageTypes, pose: ArrayLike) -> Any:
    """Shape (7,) → ``geometry_msgs/Pose``."""
    pose = np.asarray(pose, dtype=np.float64)
    return _make(
        types,
        "geometry_msgs/msg/Pose",
        position=make_point(types, pose[:3]),
        orientation=make_quaternion(types, pose[3:]),
    )


def make_pose_stamped(types: MessageTypes, seconds: float, frame_id: str, pose: ArrayLike) -> Any:
    """Shape (7,) pose at a time → ``geometry_msgs/PoseStamped``."""
    return _make(
        types,
        POSE_STAMPED,
        header=make_header(types, seconds, frame_id),
        pose=make_pose(types, pose),
    )


def make_point_stamped(
    types: MessageTypes, seconds: float, frame_id: str, xyz: ArrayLike
) -> Any:
    """Shape (3,) point at a time → ``geometry_msgs/PointStamped``."""
    return _make(
        types,
        POINT_STAMPED,
        header=make_header(types, seconds, frame_id),
        point=make_point(types, xyz),
    )


def make_path(
    types: MessageTypes, times: ArrayLike, frame_id: str, poses: ArrayLike
) -> Any:
    """Times (T,) and poses (T, 7) → ``nav_msgs/Path`` stamped at the first time."""
    times = np.asarray(times, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    return _make(
        types,
        PATH,
        header=make_header(types, float(times[0]), frame_id),
        poses=[make_pose_stamped(types, float(t), frame_id, p) for t, p in zip(times, poses)],
    )


def make_joint_state(
    types: MessageTypes,
    seconds: float,
    names: Sequence[str],
    positions: ArrayLike,
    velocities: ArrayLike | None = None,
    efforts: ArrayLike | None = None,
) -> Any:
    """Joint names and arrays (J,) → ``sensor_msgs/JointState`` (empty arrays if None)."""

    def array(values: ArrayLike | None) -> FloatArray:
        return np.empty(0) if values is None else np.asarray(values, dtype=np.float64)

    return _make(
        types,
        JOINT_STATE,
        header=make_header(types, seconds, ""),
        name=list(names),
        position=array(positions),
        velocity=array(velocities),
        effort=array(efforts),
    )


def make_multi_array(types: MessageTypes, values: ArrayLike, label: str = "") -> Any:
    """Shape (D,) → ``std_msgs/Float64MultiArray`` with a one-dimensional layout."""
    data = np.asarray(values, dtype=np.float64).ravel()
    dim = _make(
        types, "std_msgs/msg/MultiArrayDimension", label=label, size=data.size, stride=data.size
    )
    layout = _make(types, "std_msgs/msg/MultiArrayLayout", dim=[dim], data_offset=0)
    return _make(types, FLOAT64_MULTI_ARRAY, layout=layout, data=data)


def make_twist_stamped(
    types: MessageTypes, seconds: float, frame_id: str, twist: ArrayLike
) -> Any:
    """Shape (6,) linear (m/s) then angular (rad/s) velocity → ``geometry_msgs/TwistStamped``."""
    twist = np.asarray(twist, dtype=np.float64)
    body = _make(
        types,
        "geometry_msgs/msg/Twist",
        linear=make_point(types, twist[:3], "geometry_msgs/msg/Vector3"),
        angular=make_point(types, twist[3:], "geometry_msgs/msg/Vector3"),
    )
    return _make(types, TWIST_STAMPED, header=make_header(types, seconds, frame_id), twist=body)


def make_transform_stamped(
    types: MessageTypes, seconds: float, parent: str, child: str, transform: ArrayLike
) -> Any:
    """Shape (7,) translation + rotation → ``geometry_msgs/TransformStamped``."""
    transform = np.asarray(transform, dtype=np.float64)
    body = _make(
        types,
        "geometry_msgs/msg/Transform",
        translation=make_point(types, transform[:3], "geometry_msgs/msg/Vector3"),
        rotation=make_quaternion(types, transform[3:]),
    )
    return _make(
        types,
        "geometry_msgs/msg/TransformStamped",
        header=make_header(types, seconds, parent),
        child_frame_id=child,
        transform=body,
    )


def make_tf_message(types: MessageTypes, transforms: Sequence[Any]) -> Any:
    """TransformStamped messages → ``tf2_msgs/TFMessage``."""
    return _make(types, TF_MESSAGE, transforms=list(transforms))


def make_bool(types: MessageTypes, value: bool) -> Any:
    """``std_msgs/Bool`` (demonstration start/stop marker)."""
    return _make(types, BOOL, data=bool(value))
