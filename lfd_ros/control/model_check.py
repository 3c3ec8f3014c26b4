"""Checks a model must pass before it may drive a robot: a goal inside the configured
bounds, and a dry run (start plus a few ticks, on fresh runners: the model is not
changed) whose references and velocities are finite and of a plausible size.

A model file is data from outside — a typo, a corrupted transfer or a fit gone wrong
(τ = 1e-300, weights of 1e300) must be refused when it arrives, with the reason, not
discovered tick by tick on the robot.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.errors import LfdError
from lfd_ros.models.base import MotionModel

FloatArray = NDArray[np.float64]

__all__ = ["ModelCheckError", "check_goal", "check_model_goal", "dry_run", "model_starts"]

#: Largest magnitude a dry run's reference or velocity may reach (units, units/s): far
#: beyond any robot's joint or Cartesian range, so only a broken model exceeds it.
PLAUSIBLE_MAGNITUDE = 1e4


class ModelCheckError(LfdError, ValueError):
    """A model or goal is refused; the message says which value and why."""


def check_goal(goal: ArrayLike, names: tuple[str, ...], lower: FloatArray,
               upper: FloatArray, what: str = "goal") -> None:
    """Raise :class:`ModelCheckError` unless ``goal`` (D,) is finite, within
    :data:`PLAUSIBLE_MAGNITUDE` and inside ``[lower, upper]`` (D,) each, ``±inf`` where a
    dimension is free — the workspace bounds of
    :class:`lfd_ros.control.safety.SafetyFilter`)."""
    g = np.asarray(goal, dtype=np.float64)
    if g.shape != (len(names),) or not np.isfinite(g).all():
        raise ModelCheckError(f"{what} needs {len(names)} finite values "
                              f"({', '.join(names)}), got {g.tolist()}")
    huge = np.flatnonzero(np.abs(g) > PLAUSIBLE_MAGNITUDE)
    if huge.size:  # no robot reaches it, and a model run towards it overflows
        i = int(huge[0])
        raise ModelCheckError(f"{what}: {names[i]} = {g[i]:.4g} is beyond "
                              f"{PLAUSIBLE_MAGNITUDE:g} (no robot's range)")
    outside = (g < lower) | (g > upper)
    if outside.any():
        details = ", ".join(f"{names[i]} = {g[i]:.4g} not in [{lower[i]:.4g}, {upper[i]:.4g}]"
                            for i in np.flatnonzero(outside))
        raise ModelCheckError(f"{what} is outside the workspace bounds: {details}")


def check_model_goal(model: MotionModel, goal: ArrayLike, lower: FloatArray,
                     upper: FloatArray, task_lower: ArrayLike | None = None,
                     task_upper: ArrayLike | None = None, what: str = "goal") -> FloatArray:
    """The goal of ``model`` (its own, or one given for a run), checked; returned as an
    array.

    A goal in the state's space (one value per dimension) must lie inside the workspace
    bounds ``[lower, upper]`` (D,) (:func:`check_goal`). A goal in the model's
    :attr:`~lfd_ros.models.base.MotionModel.task_space` (JT-DS: the tool point x, y, z in
    the base frame, m) must lie inside the task-space bounds ``[task_lower, task_upper]``
    (each None: unbounded) and within the arm's reach.

    Raises
    ------
    ModelCheckError
        Wrong length, NaN/inf, outside the bounds or beyond the reach; the message names
        the coordinate and the bound.
    """
    task = model.task_space
    if task is None:
        check_goal(goal, tuple(model.names_), lower, upper, what)
        return np.asarray(goal, dtype=np.float64)
    n = len(task.names)
    low = np.full(n, -np.inf) if task_lower is None else np.asarray(task_lower, dtype=float)
    high = np.full(n, np.inf) if task_upper is None else np.asarray(task_upper, dtype=float)
    check_goal(goal, task.names, low, high, f"{what} (a task-space point in {task.frame})")
    point = np.asarray(goal, dtype=np.float64)
    unreachable = task.beyond_reach(point)
    if unreachable is not None:
        raise ModelCheckError(f"{what} {unreachable}")
    return point


def dry_run(model: MotionModel, starts: list[FloatArray], dt: float, ticks: int = 50) -> None:
    """Start a fresh runner of ``model`` (:meth:`MotionModel.runner`) from each state of
    ``starts`` and step it ``ticks`` times by ``dt`` s (open loop: the state is the
    previous reference). The model itself is not changed.

    Raises
    ------
    ModelCheckError
        The model raised, or produced a NaN/inf or a value beyond
        :data:`PLAUSIBLE_MAGNITUDE`; the message names the tick and the start.
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a finite number > 0 s, got {dt!r}")
    for start in starts:
        state = np.asarray(start, dtype=np.float64).copy()
        where = f"from {np.round(state, 4).tolist()}"
        try:
            trial = model.runner()
            trial.start(state)
            for tick in range(1, ticks + 1):
                result = trial.step(state, dt)
                values = np.concatenate([result.position, result.velocity])
                if not np.isfinite(values).all():
                    raise ModelCheckError(f"dry run {where}: NaN/inf at tick {tick}")
                if np.abs(values).max() > PLAUSIBLE_MAGNITUDE:
                    raise ModelCheckError(
                        f"dry run {where}: |value| {np.abs(values).max():.3g} at tick {tick} "
                        f"exceeds {PLAUSIBLE_MAGNITUDE:g} (a broken model)")
                if result.done:
                    break
                state = np.asarray(result.position, dtype=np.float64)
        except ModelCheckError:
            raise
        except Exception as err:  # any failure of a model from outside is a refusal
            raise ModelCheckError(
                f"dry run {where} failed: {type(err).__name__}: {err}") from err


def model_starts(model: MotionModel, state: FloatArray | None) -> list[FloatArray]:
    """Where to dry-run ``model``: its own start (trajectory models), the current state
    (when known), or else next to its goal."""
    starts = []
    own = getattr(model, "start_", None)
    if own is not None:
        starts.append(np.asarray(own, dtype=np.float64))
    if state is not None and np.isfinite(state).all():
        starts.append(np.asarray(state, dtype=np.float64))
    if not starts:
        goal = np.asarray(model.goal, dtype=np.float64)
        starts.append(goal + 0.01 * (1.0 + np.abs(goal)))
    return starts
