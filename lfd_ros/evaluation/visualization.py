"""Geometry of the generator's RViz markers (ROS-free: arrays of 3-D points; the messages
are built in :mod:`lfd_ros.nodes.markers`).

Markers are drawn for models whose dimensions include Cartesian positions (``x``, ``y``,
optionally ``z``: planar or pose models), and for a joint-space model whose goal is a tool
point (JT-DS: its :attr:`~lfd_ros.models.base.MotionModel.task_space`), drawn as the tool
point's path through the forward kinematics (:func:`to_view`); other joint-space models
get none (joint angles are not places in RViz's world). A :class:`MarkerScene` holds:

- ``demonstrations``: one (T, 3) polyline per demonstration;
- ``path``: the planned path from the current state, (T, 3);
- ``goal``: (3,);
- ``arrows``: for a dynamical system (SEDS, GMR) whose dimensions are only positions
  (x, y or x, y, z), a sparse grid of arrows of its velocity field ``ẋ = f(x)`` around
  the demonstrations, the path and the goal: ``starts`` and ``ends`` (N, 3), each arrow
  along the field, the longest as long as ``arrow_fraction`` of the grid spacing.

Dimensions the model lacks are 0 (a planar model lies in z = 0).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.base import MotionModel
from lfd_ros.models.dynamical_system import DynamicalSystemModel

FloatArray = NDArray[np.float64]

__all__ = ["POSITION_NAMES", "MarkerScene", "draws_markers", "field_arrows", "has_field",
           "to_points", "to_view", "view_names"]

POSITION_NAMES = ("x", "y", "z")


def draws_markers(names: Sequence[str]) -> bool:
    """Whether a model of dimensions ``names`` gets markers: it has x and y."""
    return {"x", "y"} <= set(names)


def view_names(model: MotionModel) -> tuple[str, ...]:
    """The coordinates ``model`` is drawn in: its task space's (the tool point of JT-DS),
    else its state's."""
    return model.goal_names


def to_view(model: MotionModel, states: ArrayLike) -> FloatArray:
    """States of ``model`` (T, D) or (D,) in the coordinates of :func:`view_names`: the
    tool point through the task space's forward kinematics, else the states as they are."""
    values = np.asarray(states, dtype=np.float64)
    task = model.task_space
    return values if task is None else np.asarray(task.position(values), dtype=np.float64)


def has_field(model: MotionModel) -> bool:
    """Whether the model's velocity field can be drawn as arrows: a dynamical system on
    x, y or x, y, z only."""
    names = tuple(model.names_)
    return (isinstance(model, DynamicalSystemModel) and draws_markers(names)
            and set(names) <= set(POSITION_NAMES))


def to_points(values: ArrayLike, names: Sequence[str]) -> FloatArray:
    """Model-space values (T, D) or (D,) → 3-D points (T, 3) or (3,) (x, y, z; 0 where
    the model lacks a dimension)."""
    array = np.asarray(values, dtype=np.float64)
    flat = array.reshape(-1, array.shape[-1])
    points = np.zeros((len(flat), 3))
    for axis, name in enumerate(POSITION_NAMES):
        if name in names:
            points[:, axis] = flat[:, list(names).index(name)]
    return points.reshape(*array.shape[:-1], 3)


def field_arrows(model: MotionModel, around: Sequence[ArrayLike], *, per_axis: int = 9,
                 margin: float = 0.15, arrow_fraction: float = 0.8,
                 min_fraction: float = 0.05, min_extent: float = 0.1
                 ) -> tuple[FloatArray, FloatArray]:
    """Arrows of the model's velocity field on a ``per_axis``-per-axis grid over the box
    around the model-space points ``around`` (each (T, D) or (D,)), grown by ``margin``
    of its largest extent (at least ``min_extent``, units of the model: around a lone
    goal).

    Returns
    -------
    starts, ends : ndarray, shape (N, 3)
        Arrow tails at the grid points, heads along ``f(x)``; lengths proportional to the
        speed, the fastest ``arrow_fraction`` of the grid spacing; arrows slower than
        ``min_fraction`` of the fastest (at the goal) are left out.

    Raises
    ------
    ValueError
        The model has no drawable field (:func:`has_field`), or nothing is ``around``.
    """
    if not has_field(model):
        raise ValueError(f"{type(model).__name__} on {list(model.names_)}: no drawable "
                         "velocity field (a dynamical system on x, y(, z) only)")
    assert isinstance(model, DynamicalSystemModel)
    points = [np.asarray(p, dtype=np.float64).reshape(-1, model.n_dims) for p in around]
    if not points:
        raise ValueError("field_arrows needs points to draw the field around")
    cloud = np.vstack(points)
    cloud = cloud[np.isfinite(cloud).all(axis=1)]
    if not len(cloud):
        raise ValueError("field_arrows: no finite point to draw the field around")
    low, high = cloud.min(axis=0), cloud.max(axis=0)
    extent = float((high - low).max())
    half = np.maximum(0.5 * (high - low) + margin * extent, 0.5 * min_extent)
    center = 0.5 * (low + high)
    low, high = center - half, center + half
    axes = [np.linspace(a, b, per_axis) for a, b in zip(low, high)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, model.n_dims)
    velocities = model.velocity_field(grid)
    speeds = np.linalg.norm(velocities, axis=1)
    fastest = float(speeds.max()) if len(speeds) else 0.0
    keep = np.isfinite(speeds) & (speeds > min_fraction * fastest) & (fastest > 0)
    spacing = float(np.min((high - low) / max(per_axis - 1, 1)))
    scale = arrow_fraction * spacing / fastest if fastest > 0 else 0.0
    names = tuple(model.names_)
    starts = grid[keep]
    ends = starts + scale * velocities[keep]
    return to_points(starts, names), to_points(ends, names)


@dataclass
class MarkerScene:
    """What the generator draws, as 3-D points (see the module docstring)."""

    demonstrations: list[FloatArray] = field(default_factory=list)
    path: FloatArray | None = None
    goal: FloatArray | None = None
    arrow_starts: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    arrow_ends: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))

    @classmethod
    def static(cls, model: MotionModel, demonstrations: Sequence[ArrayLike] = (),
               goal: ArrayLike | None = None, arrows: bool = True, per_axis: int = 9,
               around: Sequence[ArrayLike] = ()) -> MarkerScene:
        """The latched part for ``model``: its demonstrations (model-space (T, D) each,
        drawn in :func:`view_names`), its goal (default the model's), and the field's
        arrows (when ``arrows`` and the model has a drawable field) around both and the
        model-space points ``around`` (e.g. the current state)."""
        names = view_names(model)
        goal_values = np.asarray(model.goal if goal is None else goal, dtype=np.float64)
        scene = cls([to_points(to_view(model, d), names) for d in demonstrations],
                    goal=to_points(goal_values, names))
        if arrows and has_field(model):
            scene.arrow_starts, scene.arrow_ends = field_arrows(
                model, [*demonstrations, *around, goal_values], per_axis=per_axis)
        return scene

    def with_path(self, path: ArrayLike, names: Sequence[str],
                  goal: ArrayLike | None = None) -> MarkerScene:
        """This scene with the planned ``path`` (model-space (T, D)) and, when given, the
        ``goal`` (D,) it leads to."""
        return dataclasses.replace(
            self, path=to_points(path, names),
            goal=self.goal if goal is None else to_points(goal, names))
