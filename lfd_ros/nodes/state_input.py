"""The generator's robot state: the newest sample of ``joint_state``, ``pose`` or ``tf``,
with its arrival and measurement times, as a vector in a model's dimensions.

``joint_state`` and ``pose`` are *taken* at tick time (:func:`~lfd_ros.nodes.latest_message.
take_latest`) from a subscription of a helper node that no executor spins: no callback per
state message competes with the control tick (at 1 kHz state that halves the period
jitter), and every tick uses the newest sample (depth 1). The bytes are read by
:mod:`lfd_ros.nodes.state_wire` (no Python message is built); ``tf`` looks the transform
up in the node's :class:`~lfd_ros.nodes.tf_listener.TransformListener`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from numpy.typing import NDArray
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from lfd_ros.data import conversions as conv
from lfd_ros.errors import LfdError
from lfd_ros.inbound import JointSelector, StampCheck, check_pose
from lfd_ros.nodes.latest_message import take_latest
from lfd_ros.nodes.qos import STATE_QOS
from lfd_ros.nodes.state_wire import (
    JointStateDecoder,
    JointStateWire,
    PoseWire,
    WireFormatError,
    decode_pose_stamped,
)
from lfd_ros.nodes.tf_listener import TransformListener

FloatArray = NDArray[np.float64]
#: Message (decoded bytes) → state vector (D,) in a model's dimensions (a new array).
Extractor = Callable[[Any], FloatArray]

__all__ = ["StateInput"]


def _wire(data: bytes, kind: type, decode: Callable[[bytes], Any]) -> JointStateWire | PoseWire:
    """The state message ``decode`` reads from ``data``; bytes that are not plain CDR go
    the ordinary way."""
    try:
        return decode(data)  # type: ignore[no-any-return]
    except WireFormatError:
        msg = deserialize_message(data, kind)
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if kind is JointState:
            return JointStateWire(stamp, list(msg.name), np.asarray(msg.position, float),
                                  np.asarray(msg.velocity, float))
        return PoseWire(stamp, conv.pose_to_array(msg.pose))


class StateInput:
    """The newest robot state of ``node``, read when asked (never by a callback).

    Parameters
    ----------
    node : rclpy.node.Node
        The generator (its name, namespace and context; ``tf`` listens through it).
    source : str
        ``joint_state``, ``pose`` or ``tf``.
    topic : str
        The JointState or PoseStamped topic (not used for ``tf``).
    base_frame, tip_frame : str
        ``tf``: the pose of ``tip_frame`` in ``base_frame`` is the state.

    Attributes
    ----------
    message : JointStateWire or PoseWire or None
        The newest state message (None before one; always None for ``tf``).
    received_at : float
        time.monotonic() of its arrival, s (-inf before one).
    measured_at : float
        When it was measured on that clock: its header stamp where the clocks agree
        (:class:`lfd_ros.inbound.StampCheck`, whose decision is logged when it changes),
        else its arrival, s.
    problem : str
        Why the newest message was refused by :meth:`read` ("" when it was not).
    """

    def __init__(self, node: Node, source: str, topic: str, base_frame: str = "",
                 tip_frame: str = "") -> None:
        self.source, self.topic = source, topic
        self.base_frame, self.tip_frame = base_frame, tip_frame
        self.message: JointStateWire | PoseWire | None = None
        self.received_at = self.measured_at = -np.inf
        self.problem = ""
        self._logger = node.get_logger()
        self.stamps = StampCheck(topic)
        self._tf: TransformListener | None = None
        self._reader: Node | None = None
        if source == "tf":
            self._tf = TransformListener(node)
            return
        self._kind = JointState if source == "joint_state" else PoseStamped
        self._decode = JointStateDecoder() if source == "joint_state" else decode_pose_stamped
        self._reader = rclpy.create_node(
            f"{node.get_name()}_state_reader", namespace=node.get_namespace(),
            context=node.context, start_parameter_services=False)
        self._subscription = self._reader.create_subscription(
            self._kind, topic, lambda _msg: None, STATE_QOS)  # taken, never called back

    def poll(self) -> None:
        """Take the newest state message waiting, if any (``tf``: the newest transform)."""
        if self._tf is not None:
            self.received_at = self.measured_at = self._tf.received_at
            return
        taken = take_latest(self._subscription, raw=True)
        if taken is None:
            return
        data, received_wall = taken
        message = _wire(data, self._kind, self._decode)
        age = time.time() - received_wall
        received_at = time.monotonic() - (age if age > 0.0 else 0.0)
        self.message, self.received_at = message, received_at
        self.measured_at = self.stamps.measured_at(received_at, received_wall, message.stamp)
        if self.stamps.changed:
            self._logger.info(self.stamps.describe())

    def names(self) -> tuple[str, ...] | None:
        """Dimension names the state offers (None: no joint state yet)."""
        self.poll()
        if self.source != "joint_state":
            return conv.POSE_NAMES
        return None if self.message is None else tuple(self.message.name)  # type: ignore[union-attr]

    def extractor(self, names: tuple[str, ...]) -> Extractor:
        """Message → state vector in the dimensions ``names`` (joints by name, or pose
        components), through the inbound checks (:mod:`lfd_ros.inbound`: a JointState that
        names a joint twice, a NaN position, a pose without a unit quaternion are refused
        with an :class:`~lfd_ros.errors.InputError` naming the topic and field).

        Raises
        ------
        LfdError
            ``names`` are not pose dimensions (``pose``, ``tf``).
        """
        if self.source == "joint_state":
            return JointSelector(names, self.topic).positions
        index: Any = conv.pose_index(names, f"state_source {self.source}")
        if index == list(range(index[0], index[-1] + 1)):
            index = slice(index[0], index[-1] + 1)  # a view, e.g. x, y → [0:2]
        if self._tf is None:
            topic = self.topic
            return lambda msg: check_pose(msg.pose, topic)[index]
        tf, base, tip = self._tf, self.base_frame, self.tip_frame
        return lambda _msg: tf.lookup(base, tip)[index]

    def read(self, extract: Extractor) -> FloatArray | None:
        """The newest state through ``extract`` (any age); None when there is none or it
        does not hold the model's dimensions (then :attr:`problem` says why)."""
        self.poll()
        if self.message is None and self._tf is None:
            return None
        try:
            position = extract(self.message)
        except LfdError as err:
            self.problem = f"robot state refused: {err}"
            return None
        self.problem = ""
        return position

    def close(self) -> None:
        """Destroy the helper node (``joint_state``, ``pose``)."""
        if self._reader is not None:
            self._reader.destroy_node()
            self._reader = None
