"""The generator's ``~/markers`` (``visualization_msgs/MarkerArray``) from a
:class:`~lfd_ros.evaluation.visualization.MarkerScene` (the geometry is ROS-free).

==================  ===========  ======================================================
namespace           type         what
==================  ===========  ======================================================
``demonstrations``  LINE_STRIP   one per demonstration (id = its index), blue
``planned_path``    LINE_STRIP   the path planned from the current state, red
``goal``            SPHERE       the goal, green
``velocity_field``  ARROW        the field of a 2-D/3-D dynamical system, one per grid
                                 point (start and end points), grey
==================  ===========  ======================================================

Every message carries the whole scene (a ``DELETEALL`` first, so markers of an earlier
model go away), on a latched (transient-local) topic: a late subscriber, RViz started
after the generator, or a bag recorder still gets everything.

:class:`MarkerPublisher` publishes them for the generator, for models with x/y(/z)
dimensions (none for a joint-space model): on each new model the latched scene —
demonstrations from ``demonstration_bags`` (read as the learner reads them for the model's
type, once per type and dimensions), the goal, the velocity field's arrows of a 2-D/3-D
dynamical system (``marker_arrows_per_axis``) — then, whenever the path is planned again,
the scene with the planned path. Markers are a view: their failure is logged, never
refuses a model. docs/rviz.md shows them in RViz.

The bags are read on a worker thread, never in the callback that accepted the model: the
generator's control tick runs on the same executor, and a large bag would otherwise hold
it (and leave the last command standing) for as long as the read takes. The scene goes out
at once without the demonstrations; when they have been read (checked every
:data:`POLL_PERIOD` s) it goes out again with them, the planned path kept.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np
from geometry_msgs.msg import Point
from numpy.typing import ArrayLike, NDArray
from rclpy.node import Node
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from lfd_ros.control.step import ControlStep, StateSample
from lfd_ros.evaluation.visualization import MarkerScene, draws_markers, view_names
from lfd_ros.models import registry
from lfd_ros.models.base import MotionModel
from lfd_ros.nodes.qos import MODEL_QOS

__all__ = ["NAMESPACES", "POLL_PERIOD", "MarkerPublisher", "marker_array"]

#: How often the publisher looks whether demonstrations being read are there, s.
POLL_PERIOD = 0.2
Demonstrations = list[NDArray[np.float64]]

NAMESPACES = ("demonstrations", "planned_path", "goal", "velocity_field")
_COLOURS = {
    "demonstrations": (0.25, 0.55, 1.0, 0.8),
    "planned_path": (1.0, 0.25, 0.2, 1.0),
    "goal": (0.2, 0.9, 0.3, 1.0),
    "velocity_field": (0.8, 0.8, 0.8, 0.8),
}


def _points(points: np.ndarray) -> list[Point]:
    return [Point(x=x, y=y, z=z) for x, y, z in np.asarray(points, dtype=float).tolist()]


def _marker(namespace: str, number: int, kind: int, frame: str, stamp: Any) -> Marker:
    marker = Marker(ns=namespace, id=number, type=kind, action=Marker.ADD)
    marker.header.frame_id, marker.header.stamp = frame, stamp
    marker.pose.orientation.w = 1.0
    marker.color = ColorRGBA(**dict(zip("rgba", _COLOURS[namespace])))
    return marker


def marker_array(scene: MarkerScene, frame: str, stamp: Any, line_width: float = 0.003,
                 goal_diameter: float = 0.015, arrow_shaft: float = 0.002) -> MarkerArray:
    """The markers of ``scene`` in ``frame`` at ``stamp`` (sizes in the frame's units, m)."""
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id, clear.header.stamp = frame, stamp
    markers = [clear]
    for number, demonstration in enumerate(scene.demonstrations):
        line = _marker("demonstrations", number, Marker.LINE_STRIP, frame, stamp)
        line.scale.x = line_width
        line.points = _points(demonstration)
        markers.append(line)
    if scene.path is not None and len(scene.path) > 1:
        path = _marker("planned_path", 0, Marker.LINE_STRIP, frame, stamp)
        path.scale.x = 2 * line_width
        path.points = _points(scene.path)
        markers.append(path)
    if scene.goal is not None:
        goal = _marker("goal", 0, Marker.SPHERE, frame, stamp)
        goal.pose.position = _points(np.reshape(scene.goal, (1, 3)))[0]
        goal.scale.x = goal.scale.y = goal.scale.z = goal_diameter
        markers.append(goal)
    for number, (start, end) in enumerate(zip(scene.arrow_starts, scene.arrow_ends)):
        arrow = _marker("velocity_field", number, Marker.ARROW, frame, stamp)
        arrow.points = _points(np.stack([start, end]))
        arrow.scale.x, arrow.scale.y, arrow.scale.z = arrow_shaft, 2 * arrow_shaft, 3 * arrow_shaft
        markers.append(arrow)
    return MarkerArray(markers=markers)


class MarkerPublisher:
    """``node``'s latched ``~/markers``; see the module docstring. ``values``: the node's
    (read-only) marker parameters, ``pose_frame`` among them.

    Public state: ``scene`` (the markers' geometry, or None: no model, or one not drawn).
    """

    def __init__(self, node: Node, values: Mapping[str, Any]) -> None:
        self._node = node
        self._frame = str(values["marker_frame"] or values["pose_frame"])
        self._bags = tuple(b for b in values["demonstration_bags"] if b)
        self._topic = values["demonstration_topic"] or None
        self._arrows_per_axis = int(values["marker_arrows_per_axis"])
        self.scene: MarkerScene | None = None
        self._reads: dict[tuple[str, tuple[str, ...]], Future[Demonstrations]] = {}
        self._reader: ThreadPoolExecutor | None = None
        #: The last publish_static call while its demonstrations were still being read.
        self._redraw: tuple[Any, ...] | None = None
        self._publisher = node.create_publisher(MarkerArray, "~/markers", MODEL_QOS)
        if self._bags:
            node.create_timer(POLL_PERIOD, self._poll)

    def _demonstrations_of(self, model: MotionModel) -> Demonstrations | None:
        """The demonstrations of ``demonstration_bags`` in the model's dimensions, read as
        the learner reads them for its model type (once per type and dimensions, on the
        worker thread); None while they are being read."""
        if not self._bags:
            return []
        model_type = registry.for_class(type(model))
        kind = model_type.name if model_type is not None else registry.DEFAULT_MODEL
        key = (kind, tuple(model.names_))
        if key not in self._reads:
            if self._reader is None:
                self._reader = ThreadPoolExecutor(1, thread_name_prefix="marker_bags")
            self._reads[key] = self._reader.submit(self._read, key)
        read = self._reads[key]
        return read.result() if read.done() else None

    def _read(self, key: tuple[str, tuple[str, ...]]) -> Demonstrations:
        """(Worker thread.) Read the bags for ``key`` (model type, dimensions); [] with the
        reason logged when they cannot be read."""
        from lfd_ros.pipeline import FitConfig, read

        try:
            demos = read(FitConfig(bags=self._bags, topic=self._topic, dims=key[1],
                                   model=key[0]))
            return [d.positions for d in demos]
        except Exception as err:  # a view: say why, draw none
            self._node.get_logger().error(f"demonstration_bags: {err}; none drawn")
            return []

    def _poll(self) -> None:
        """Redraw the scene once the demonstrations it waited for have been read."""
        if self._redraw is not None and self._demonstrations_of(self._redraw[0]) is not None:
            self.publish_static(*self._redraw, planned=self.scene)

    def close(self) -> None:
        """Stop the worker: a waiting read is dropped, one under way is waited for (it logs
        through the node, which must not be destroyed meanwhile)."""
        if self._reader is not None:
            self._reader.shutdown(wait=True, cancel_futures=True)
            self._reader = None

    def publish_static(self, model: MotionModel | None, control: ControlStep | None,
                       sample: Callable[[], StateSample | None],
                       planned: MarkerScene | None = None) -> None:
        """The latched markers of a new model (none for a joint-space model); ``sample``
        gives the state the arrows are drawn around; ``planned``: a scene of the same model
        whose planned path (and goal) to keep. Never raises."""
        self._redraw = None
        if model is None or control is None or not draws_markers(view_names(model)):
            self.scene = None
            return
        try:
            demonstrations = self._demonstrations_of(model)
            if demonstrations is None:  # being read: draw without them, redraw later
                self._redraw = (model, control, sample)
            state = sample()
            around = [] if state is None else [state.position]
            self.scene = MarkerScene.static(
                model, demonstrations or [], goal=control.goal,
                arrows=self._arrows_per_axis > 1, per_axis=max(2, self._arrows_per_axis),
                around=around)
            if planned is not None and planned.path is not None:
                self.scene = dataclasses.replace(self.scene, path=planned.path,
                                                 goal=planned.goal)
            self._publish()
        except Exception as err:  # markers are a view: never refuse a model for them
            self._node.get_logger().error(f"markers: {type(err).__name__}: {err}")

    def update_path(self, positions: ArrayLike, names: Sequence[str],
                    goal: ArrayLike | None) -> None:
        """The scene with the path planned again (``positions`` in ``names``), if drawn."""
        if self.scene is not None:
            self.scene = self.scene.with_path(positions, tuple(names), goal)
            self._publish()

    def _publish(self) -> None:
        if self.scene is not None:
            self._publisher.publish(
                marker_array(self.scene, self._frame, self._node.get_clock().now().to_msg()))
