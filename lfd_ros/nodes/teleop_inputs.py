"""The newest state of each arm for the ``teleop_mapping`` node: a ``sensor_msgs/JointState``
(joints by name) or a ``geometry_msgs/PoseStamped``, with its arrival time.

Messages arrive by subscription callbacks (the tick reads the newest) and pass the inbound
checks (:mod:`lfd_ros.inbound`: unique joint names, one finite position per name, unit
quaternions); a refused message keeps the previous state, says why in ``problem`` and
still counts as arrived (the arm is alive, its message is wrong: the node holds with that
reason).
"""

from __future__ import annotations

import math
import time

import numpy as np
from geometry_msgs.msg import PoseStamped
from numpy.typing import NDArray
from sensor_msgs.msg import JointState

from lfd_ros.errors import LfdError
from lfd_ros.inbound import JointSelector, check_pose
from lfd_ros.inbound.geometry import pose_vector

FloatArray = NDArray[np.float64]

__all__ = ["JointStateInput", "PoseInput"]


class JointStateInput:
    """The joints ``names`` of one arm: ``position`` (J,), ``velocity`` (J,) or None (the
    message had none), ``received_at`` (``time.monotonic``, -inf before one), ``problem``.
    """

    def __init__(self, names: list[str], where: str) -> None:
        self.names = tuple(names)
        self.where = where
        self._select = JointSelector(self.names, where)
        self.position: FloatArray | None = None
        self.velocity: FloatArray | None = None
        self.received_at = -math.inf
        self.problem = ""

    def take(self, msg: JointState) -> None:
        """Read ``msg`` (see the module docstring)."""
        self.received_at = time.monotonic()
        try:
            reading = self._select(msg)
        except LfdError as err:
            self.problem = str(err)
            return
        self.position, self.velocity, self.problem = reading.position, reading.velocity, ""

    def age(self, now: float) -> float:
        """Seconds since the last message (inf before one)."""
        return now - self.received_at


class PoseInput:
    """One arm's pose: ``pose`` (7,) x y z qx qy qz qw, ``velocity`` (3,) the finite
    difference of the last two positions over their arrival times (None before two),
    ``received_at``, ``problem`` (why the last message was refused, "" when it was not)."""

    #: Arrivals closer than this (s) do not update the velocity (a burst of messages).
    MIN_INTERVAL = 1e-4

    def __init__(self, where: str = "pose") -> None:
        self.where = where
        self.pose: FloatArray | None = None
        self.velocity: FloatArray | None = None
        self.received_at = -math.inf
        self.problem = ""

    def take(self, msg: PoseStamped) -> None:
        """Read ``msg``."""
        now = time.monotonic()
        try:
            pose = check_pose(pose_vector(msg.pose), self.where, "pose")
        except LfdError as err:
            self.received_at, self.problem = now, str(err)
            return
        self.problem = ""
        if self.pose is not None and now - self.received_at > self.MIN_INTERVAL:
            self.velocity = (pose[:3] - self.pose[:3]) / (now - self.received_at)
        self.pose, self.received_at = pose, now

    def age(self, now: float) -> float:
        """Seconds since the last message (inf before one)."""
        return now - self.received_at
