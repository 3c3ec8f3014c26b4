"""A small TF listener on :mod:`lfd_ros.data.tf_tree`: subscribes to ``/tf`` and ``/tf_static``
and answers the newest pose of a tip frame in a base frame, composed along the chain.

tf2_ros and tf2_msgs are not on PyPI: under a ROS installation this listener works as is;
in the PyPI-wheel virtual environment ``tf2_msgs`` is missing and creating the listener
raises :class:`~lfd_ros.errors.LfdError` saying so (use ``state_source: pose`` there).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from lfd_ros.data import conversions as conv
from lfd_ros.data.tf_tree import TransformSeries, TransformTree
from lfd_ros.errors import InputError, LfdError
from lfd_ros.inbound import check_pose
from lfd_ros.nodes.condition_logger import ConditionLogger

TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
TF_STATIC_QOS = QoSProfile(
    depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


class LatestTransforms:
    """The newest transform of every TF edge; :meth:`lookup` composes a chain.

    Takes ``tf2_msgs/TFMessage``-like messages (rclpy's, or any object with the same
    fields), so it is testable without tf2_msgs.
    """

    def __init__(self) -> None:
        self._tree = TransformTree()
        #: time.monotonic() of the newest dynamic transform received.
        self.received_at = -np.inf
        #: Why the last refused transform was refused ("" when none was).
        self.problem = ""

    def add(self, msg: Any, static: bool) -> None:
        """Store every transform of a TF message (``static``: from ``/tf_static``) that
        passes the inbound checks (frames named and distinct, finite translation, unit
        rotation: :func:`lfd_ros.inbound.check_pose`); a refused one is skipped and
        :attr:`problem` says why."""
        topic = "/tf_static" if static else "/tf"
        self.problem = ""
        for i, transform in enumerate(msg.transforms):
            parent, child = transform.header.frame_id, transform.child_frame_id
            try:
                if not parent or not child or parent == child:
                    raise InputError(topic, f"transforms[{i}]", f"frames {parent!r} → "
                                     f"{child!r}: both must be named and differ")
                vector = check_pose(conv.transform_to_array(transform.transform), topic,
                                    f"transforms[{i}].transform")
            except InputError as err:
                self.problem = str(err)
                continue
            stamp = conv.stamp_to_seconds(transform.header.stamp)
            self._tree.add(TransformSeries(parent, child, np.array([stamp]),
                                           vector[None, :], static))
        if not static:
            self.received_at = time.monotonic()

    def lookup(self, base_frame: str, tip_frame: str) -> NDArray[np.float64]:
        """Newest pose (7,) of ``tip_frame`` in ``base_frame``; MissingNameError if the
        frames are unknown or not connected."""
        _, transforms = self._tree.lookup(base_frame, tip_frame, np.array([0.0]))
        return transforms[0]


class TransformListener(LatestTransforms):
    """:class:`LatestTransforms` fed by subscriptions to ``/tf`` and ``/tf_static``."""

    def __init__(self, node: Node) -> None:
        super().__init__()
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError as err:
            raise LfdError(
                "state_source tf needs the tf2_msgs package of a ROS 2 installation; it is "
                "not among the PyPI wheels (use state_source pose with a PoseStamped topic)"
            ) from err
        self._log = ConditionLogger(node)
        node.create_subscription(TFMessage, "/tf", lambda m: self._take(m, False), TF_QOS)
        node.create_subscription(TFMessage, "/tf_static", lambda m: self._take(m, True),
                                 TF_STATIC_QOS)

    def _take(self, msg: Any, static: bool) -> None:
        self.add(msg, static)
        self._log.update("tf", f"transform refused: {self.problem}" if self.problem else None)
