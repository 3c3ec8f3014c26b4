"""Figures: demonstrations, a reproduction, and the learned vector field of a 2-D
dynamical-system model (matplotlib, imported when a figure is drawn)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from lfd_ros.data.demonstration import DemonstrationSet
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
