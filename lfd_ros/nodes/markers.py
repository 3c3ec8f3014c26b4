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
"""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from lfd_ros.evaluation.visualization import MarkerScene

__all__ = ["NAMESPACES", "marker_array"]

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
