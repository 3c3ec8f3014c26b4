"""Running any :class:`~lfd_ros.models.base.MotionModel` open loop, through a runner's
``start``/``step`` calls as the control loop makes them, and scoring reproductions
(paths thinned by :func:`lfd_ros.metrics.paths.thin`, also importable from here).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.metrics import dtw_distance
from lfd_ros.metrics.paths import thin
from lfd_ros.models.base import MotionModel

FloatArray = NDArray[np.float64]


def reproduce(
    model: MotionModel,
    start: ArrayLike,
    dt: float,
    *,
    max_duration: float = 60.0,
    goal: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray, bool]:
    """Open-loop run from ``start``: each tick the state is the previous reference.

    The run is a fresh runner of ``model`` (:meth:`MotionModel.runner`): neither the
    model nor any other run of it is disturbed.

    Parameters
    ----------
    model : MotionModel
        Fitted model.
    start : array_like, shape (D,)
    dt : float
        Tick, s.
    max_duration : float
        Stop after this long (s) even if the model does not report done.
    goal : array_like, shape (D,), optional
        Goal of the run (default the model's fitted goal), e.g. a control step's
        :attr:`~lfd_ros.control.step.ControlStep.goal`.

    Returns
    -------
    times : ndarray, shape (T,)
        s from the start (0 first).
    positions : ndarray, shape (T, D)
        ``start`` first, then the reference position after each tick.
    done : bool
        Whether the model reported reaching its goal.
    """
    if not dt > 0:
        raise ValueError(f"dt must be > 0 s, got {dt}")
    runner = model.runner()
    if goal is not None:
        runner.set_goal(goal)
    state = np.asarray(start, dtype=np.float64).copy()
    runner.start(state)
    positions = [state]
    done = False
    for _ in range(int(np.ceil(max_duration / dt))):
        result = runner.step(state, dt)
        state = np.asarray(result.position, dtype=np.float64)
        positions.append(state)
        if result.done:
            done = True
            break
    path = np.asarray(positions)
    return np.arange(len(path)) * dt, path, done


def reproduction_error(model: MotionModel, demos: DemonstrationSet, *, most: int = 200) -> float:
    """Mean over demonstrations of the DTW distance between the reproduction from the
    demonstration's start and the demonstration, divided by the number of aligned samples
    (both thinned to at most ``most`` samples): a mean distance, units of the state."""
    errors = []
    for demo in demos:
        _, path, _ = reproduce(model, demo.start, demo.duration / (demo.n_samples - 1),
                               max_duration=3.0 * demo.duration)
        a, b = thin(path, most), thin(demo.positions, most)
        errors.append(dtw_distance(a, b) / max(len(a), len(b)))
    return float(np.mean(errors))
