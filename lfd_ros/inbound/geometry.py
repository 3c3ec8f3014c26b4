"""Geometry messages in: poses, transforms, twists and wrenches, finite, with unit
quaternions.

A quaternion ``q`` is accepted when ``| ‖q‖ − 1 | ≤`` :data:`QUATERNION_TOLERANCE` and
returned normalised, ``q / ‖q‖`` (float32 pipelines and rounding leave it slightly off);
one farther from unit length — the all-zero orientation of an unset field among them — is
refused, since no rotation is meant by it.

Messages are duck-typed: ``pose.position.{x,y,z}``, ``pose.orientation.{x,y,z,w}`` (rclpy or
rosbags messages), or a vector already read from the bytes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.errors import InputError

FloatArray = NDArray[np.float64]

__all__ = ["QUATERNION_TOLERANCE", "check_pose", "check_quaternion", "check_twist",
           "check_wrench", "pose_vector", "twist_vector", "wrench_vector"]

#: Largest ``| ‖q‖ − 1 |`` normalised instead of refused.
QUATERNION_TOLERANCE = 0.05

_AXES = ("x", "y", "z")


def _finite(values: FloatArray, source: str, field: str, labels: tuple[str, ...]) -> None:
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise InputError(source, f"{field}.{labels[i]}", f"is {values[i]}")


def check_quaternion(q: ArrayLike, source: str, field: str = "orientation") -> FloatArray:
    """``(x, y, z, w)`` finite and of unit length within :data:`QUATERNION_TOLERANCE`,
    normalised.

    Raises
    ------
    InputError
        A NaN/inf component, or a norm too far from 1 (zero included).
    """
    quaternion = np.asarray(q, dtype=np.float64)
    _finite(quaternion, source, field, ("x", "y", "z", "w"))
    norm = math.sqrt(float(quaternion.dot(quaternion)))
    if not abs(norm - 1.0) <= QUATERNION_TOLERANCE:
        raise InputError(source, field, f"not a unit quaternion (norm {norm:.6g}; "
                         f"{1 - QUATERNION_TOLERANCE:g}–{1 + QUATERNION_TOLERANCE:g} is "
                         f"normalised)")
    return quaternion / norm


def pose_vector(pose: Any) -> FloatArray:
    """``geometry_msgs/Pose`` → (7,) ``x y z qx qy qz qw``, unchecked."""
    p, q = pose.position, pose.orientation
    return np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=np.float64)


def check_pose(pose: ArrayLike, source: str, field: str = "pose") -> FloatArray:
    """A pose (7,) ``x y z qx qy qz qw`` with a finite position and a unit quaternion
    (normalised; see the module docstring), as a new array.

    Raises
    ------
    InputError
        Naming ``field.position.<axis>`` or ``field.orientation``.
    """
    vector = np.array(pose, dtype=np.float64)
    if vector.shape != (7,):
        raise InputError(source, field, f"needs 7 values (x y z qx qy qz qw), got "
                         f"{vector.size}")
    _finite(vector[:3], source, f"{field}.position", _AXES)
    vector[3:] = check_quaternion(vector[3:], source, f"{field}.orientation")
    return vector


def _pair(first: Any, second: Any) -> FloatArray:
    return np.array([first.x, first.y, first.z, second.x, second.y, second.z],
                    dtype=np.float64)


def twist_vector(twist: Any) -> FloatArray:
    """``geometry_msgs/Twist`` → (6,) linear then angular, unchecked."""
    return _pair(twist.linear, twist.angular)


def wrench_vector(wrench: Any) -> FloatArray:
    """``geometry_msgs/Wrench`` → (6,) force then torque, unchecked."""
    return _pair(wrench.force, wrench.torque)


def _check_pair(vector: FloatArray, source: str, field: str, halves: tuple[str, str]
                ) -> FloatArray:
    _finite(vector[:3], source, f"{field}.{halves[0]}", _AXES)
    _finite(vector[3:], source, f"{field}.{halves[1]}", _AXES)
    return vector


def check_twist(twist: Any, source: str, field: str = "twist") -> FloatArray:
    """``geometry_msgs/Twist`` → (6,) ``vx vy vz wx wy wz`` (m/s, rad/s), all finite.

    Raises
    ------
    InputError
        Naming ``field.linear.<axis>`` or ``field.angular.<axis>``.
    """
    return _check_pair(twist_vector(twist), source, field, ("linear", "angular"))


def check_wrench(wrench: Any, source: str, field: str = "wrench") -> FloatArray:
    """``geometry_msgs/Wrench`` → (6,) ``fx fy fz tx ty tz`` (N, N m), all finite.

    Raises
    ------
    InputError
        Naming ``field.force.<axis>`` or ``field.torque.<axis>``.
    """
    return _check_pair(wrench_vector(wrench), source, field, ("force", "torque"))
