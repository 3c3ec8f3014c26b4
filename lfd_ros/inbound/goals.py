"""Goals given as a point or a pose (``geometry_msgs/PointStamped``, ``PoseStamped``):
their coordinates, by name, in the order of the model's goal, in the frame the goal is
taken in.

A point gives ``x, y, z``; a pose also ``qx, qy, qz, qw`` (checked and normalised by
:func:`~lfd_ros.inbound.geometry.check_pose`). A model whose goal is a tool point (JT-DS:
``x, y, z``) takes either; a pose model (``x … qw``) a pose; a joint-space model neither.
The header's ``frame_id`` must be the frame goals are taken in, or empty (that frame
assumed): a goal in another frame would be reached in the wrong place.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from lfd_ros.data.conversions import POSE_NAMES
from lfd_ros.errors import InputError
from lfd_ros.inbound.geometry import check_pose
from lfd_ros.inbound.vectors import check_vector

FloatArray = NDArray[np.float64]

__all__ = ["point_coordinates", "pose_coordinates", "stamped_goal"]


def point_coordinates(x: float, y: float, z: float) -> dict[str, float]:
    """A point's coordinates by name (unchecked)."""
    return {"x": x, "y": y, "z": z}


def pose_coordinates(pose: Sequence[float], source: str) -> dict[str, float]:
    """A pose (7,) ``x y z qx qy qz qw`` by name, the quaternion checked and normalised.

    Raises
    ------
    InputError
        A NaN/inf position or a quaternion that is not a unit one.
    """
    return dict(zip(POSE_NAMES, check_pose(pose, source).tolist(), strict=True))


def stamped_goal(coordinates: Mapping[str, float], frame_id: str, names: Sequence[str],
                 frame: str, source: str) -> FloatArray:
    """The goal (len(names),) of a point or pose message, in the order of ``names``.

    Parameters
    ----------
    coordinates : mapping
        The message's coordinates by name (:func:`point_coordinates`,
        :func:`pose_coordinates`).
    frame_id : str
        Its ``header.frame_id``.
    names : sequence of str
        The model's goal coordinates.
    frame : str
        The frame goals are taken in.
    source : str
        The topic, for the message.

    Raises
    ------
    InputError
        Another frame, a coordinate the goal needs that the message does not have, or a
        NaN/inf value.
    """
    if frame_id and frame_id.lstrip("/") != frame.lstrip("/"):
        raise InputError(source, "header.frame_id",
                         f"is {frame_id!r}; goals are taken in {frame!r} (or leave it empty)")
    missing = [name for name in names if name not in coordinates]
    if missing:
        raise InputError(source, "goal", f"gives {', '.join(coordinates)}; the model's goal "
                         f"needs {', '.join(names)}")
    return check_vector([coordinates[name] for name in names], source, names, field="goal")
