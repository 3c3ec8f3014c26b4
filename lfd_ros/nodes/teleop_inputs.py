"""The newest state of each arm for the ``teleop_mapping`` node: a ``sensor_msgs/JointState``
(joints by name) or a ``geometry_msgs/PoseStamped``, with its arrival time.

Messages arrive by subscription callbacks (the tick reads the newest); a message that does
not hold the arm's joints keeps the previous state, says why in ``problem`` and still
counts as arrived (the arm is alive, its message is wrong: the node holds with that
reason). Values are taken as they come, NaN included: the control core refuses them.
"""

from __future__ import annotations

import math
import time

import numpy as np
from geometry_msgs.msg import PoseStamped
from numpy.typing import NDArray
from sensor_msgs.msg import JointState

from lfd_ros.data import conversions as conv
from lfd_ros.errors import LfdError

FloatArray = NDArray[np.float64]

__all__ = ["JointStateInput", "PoseInput"]


class JointStateInput:
    """The joints ``names`` of one arm: ``position`` (J,), ``velocity`` (J,) or None (the
    message had none), ``received_at`` (``time.monotonic``, -inf before one), ``problem``.
    """

    def __init__(self, names: list[str], where: str) -> None:
        self.names = tuple(names)
        self._select = conv.JointStateSelector(self.names, where)
        self.position: FloatArray | None = None
        self.velocity: FloatArray | None = None
        self.received_at = -math.inf
        self.problem = ""

    def take(self, msg: JointState) -> None:
        """Read ``msg`` (see the module docstring)."""
        self.received_at = time.monotonic()
        try:
            position, velocity = self._select(msg)
        except LfdError as err:
            self.problem = str(err)
            return
        self.position, self.velocity, self.problem = position, velocity, ""

    def age(self, now: float) -> float:
        """Seconds since the last message (inf before one)."""
        return now - self.received_at


class PoseInput:
    """One arm's pose: ``pose`` (7,) x y z qx qy qz qw, ``velocity`` (3,) the finite
    difference of the last two positions over their arrival times (None before two),
    ``received_at``, ``problem`` (always "": every PoseStamped holds a pose)."""

    #: Arrivals closer than this (s) do not update the velocity (a burst of messages).
    MIN_INTERVAL = 1e-4

    def __init__(self) -> None:
        self.pose: FloatArray | None = None
        self.velocity: FloatArray | None = None
        self.received_at = -math.inf
        self.problem = ""

    def take(self, msg: PoseStamped) -> None:
        """Read ``msg``."""
        now = time.monotonic()
        pose = conv.pose_to_array(msg.pose)
        if self.pose is not None and now - self.received_at > self.MIN_INTERVAL:
            self.velocity = (pose[:3] - self.pose[:3]) / (now - self.received_at)
        self.pose, self.received_at = pose, now

    def age(self, now: float) -> float:
        """Seconds since the last message (inf before one)."""
        return now - self.received_at
