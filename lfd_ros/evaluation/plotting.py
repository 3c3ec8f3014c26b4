"""Figures: demonstrations, a reproduction, and the learned vector field of a 2-D
dynamical-system model; the generator's RViz markers (``~/markers``) as RViz shows them
from above, rendered headless from a bag (matplotlib, imported when a figure is drawn)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.errors import LfdError
from lfd_ros.models.base import MotionModel
from lfd_ros.models.dynamical_system import DynamicalSystemModel


def plot_planar(
    path: str | Path,
    demos: DemonstrationSet,
    reproduction: ArrayLike,
    model: MotionModel | None = None,
    *,
    title: str = "",
    grid: int = 40,
) -> Path:
    """Save a PNG: demonstrations (x, y), a reproduction (T, 2), and — for a model whose
    velocity depends on the state (SEDS, GMR) — streamlines of ``ẋ = f(x)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reproduction = np.asarray(reproduction, dtype=np.float64)
    points = np.vstack([*(d.positions[:, :2] for d in demos), reproduction[:, :2]])
    low, high = points.min(axis=0), points.max(axis=0)
    margin = 0.15 * (high - low).max()
    low, high = low - margin, high + margin
    figure, axes = plt.subplots(figsize=(6.5, 6))
    if isinstance(model, DynamicalSystemModel):  # a field to draw
        xs, ys = np.linspace(low[0], high[0], grid), np.linspace(low[1], high[1], grid)
        mesh = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        field = model.velocity_field(mesh).reshape(grid, grid, 2)
        axes.streamplot(xs, ys, field[..., 0], field[..., 1], color="0.75", density=1.2,
                        linewidth=0.7, arrowsize=0.8)
    for number, demo in enumerate(demos):
        axes.plot(demo.positions[:, 0], demo.positions[:, 1], color="tab:blue", lw=1.2,
                  alpha=0.7, label="demonstrations" if number == 0 else None)
    axes.plot(reproduction[:, 0], reproduction[:, 1], color="tab:red", lw=2.2,
              label="robot (closed loop)")
    axes.plot(*reproduction[0, :2], "o", color="tab:red", ms=7, label="start")
    axes.plot(*demos[0].goal[:2], "k*", ms=14, label="target")
    axes.set_xlim(low[0], high[0])
    axes.set_ylim(low[1], high[1])
    axes.set_aspect("equal")
    axes.set_xlabel(f"{demos.names[0]} [m]")
    axes.set_ylabel(f"{demos.names[1]} [m]")
    axes.set_title(title)
    axes.legend(loc="best", fontsize=8)
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


#: visualization_msgs/Marker types drawn by :func:`plot_markers`.
_ARROW, _SPHERE, _LINE_STRIP, _DELETEALL = 0, 2, 4, 3


def read_marker_arrays(bag: str | Path, topic: str) -> list[Any]:
    """Every ``visualization_msgs/MarkerArray`` of ``topic`` in ``bag`` (rosbags messages,
    in recording order)."""
    from lfd_ros.data import bags

    with bags.open_bag(bag) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            raise LfdError(f"{bag}: no topic {topic}")
        return [reader.deserialize(raw, connection.msgtype)
                for connection, _, raw in reader.messages(connections)]


def _latest_markers(arrays: Sequence[Any]) -> dict[tuple[str, int], Any]:
    """The markers standing after ``arrays`` were received in order (ADD replaces the
    marker of the same namespace and id; DELETEALL clears), as RViz keeps them."""
    standing: dict[tuple[str, int], Any] = {}
    for array in arrays:
        for marker in array.markers:
            if marker.action == _DELETEALL:
                standing.clear()
            elif marker.action == 0:  # ADD / MODIFY
                standing[(marker.ns, marker.id)] = marker
            else:  # DELETE
                standing.pop((marker.ns, marker.id), None)
    return standing


def plot_markers(path: str | Path, arrays: Sequence[Any], *, title: str = "") -> Path:
    """Save a PNG of the markers standing after ``arrays`` (MarkerArray messages, rclpy
    or rosbags) seen from above (x right, y up), in RViz's colours on its dark background:
    LINE_STRIPs as lines, SPHEREs as discs, ARROWs from their first to their second point."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    standing = _latest_markers(arrays)
    if not standing:
        raise LfdError("no markers to draw")
    figure, axes = plt.subplots(figsize=(6.5, 6))
    figure.patch.set_facecolor("#303030")
    axes.set_facecolor("#303030")
    labels: set[str] = set()
    frames = sorted({m.header.frame_id for m in standing.values()})

    def label(ns: str) -> str | None:
        if ns in labels:
            return None
        labels.add(ns)
        return ns

    for (ns, _), marker in sorted(standing.items(), key=lambda item: item[1].type):
        colour = (marker.color.r, marker.color.g, marker.color.b, marker.color.a or 1.0)
        points = np.array([[p.x, p.y] for p in marker.points]).reshape(-1, 2)
        if marker.type == _LINE_STRIP and len(points) > 1:
            width = 2.2 if ns == "planned_path" else 1.2
            axes.plot(points[:, 0], points[:, 1], color=colour, lw=width, label=label(ns),
                      zorder=3 if ns == "planned_path" else 2)
        elif marker.type == _ARROW and len(points) == 2:
            axes.annotate("", xy=points[1], xytext=points[0], zorder=1,
                          arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 0.9,
                                      "mutation_scale": 8})
            axes.plot([], [], color=colour, label=label(ns))
        elif marker.type == _SPHERE:
            position = marker.pose.position
            axes.plot(position.x, position.y, "o", color=colour, ms=11, label=label(ns),
                      zorder=4)
    every = np.array([[p.x, p.y] for m in standing.values() for p in m.points]
                     + [[m.pose.position.x, m.pose.position.y] for m in standing.values()
                        if m.type == _SPHERE])
    low, high = every.min(axis=0), every.max(axis=0)
    margin = 0.08 * float((high - low).max() or 1.0)
    axes.set_xlim(low[0] - margin, high[0] + margin)
    axes.set_ylim(low[1] - margin, high[1] + margin)
    axes.set_aspect("equal")
    axes.grid(color="#a0a0a0", lw=0.5, alpha=0.5)
    for side in axes.spines.values():
        side.set_color("#a0a0a0")
    axes.tick_params(colors="#d0d0d0")
    axes.set_xlabel(f"x [m] (frame {', '.join(frames)})", color="#d0d0d0")
    axes.set_ylabel("y [m]", color="#d0d0d0")
    axes.set_title(title, color="#e0e0e0")
    legend = axes.legend(loc="best", fontsize=8, facecolor="#404040", edgecolor="#a0a0a0")
    for text in legend.get_texts():
        text.set_color("#e0e0e0")
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110, facecolor=figure.get_facecolor())
    plt.close(figure)
    return path
