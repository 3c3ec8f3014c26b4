"""The trajectory horizon the generator sends to a trajectory controller
(joint_trajectory_controller's ``~/joint_trajectory``): a short open-loop rollout of the
model from the measured state, and the holding trajectory sent while the generator holds.

ROS-free: arrays in, arrays out; :mod:`lfd_ros.nodes.command_outputs` builds the
``trajectory_msgs/JointTrajectory``.

The rollout is the one :func:`lfd_ros.evaluation.rollout.reproduce` makes (each tick
stepped from the previous reference), cut to ``n_points`` ticks of ``dt``: point ``k``
(0-based) is the reference after ``k + 1`` ticks, at ``time_from_start = (k + 1) dt``,
with the velocity the runner commanded for that tick. Its runner is:

- for a dynamical system (SEDS, GMR: ``ẋ = f(x)``), a fresh runner started at the
  measured state — exactly ``reproduce`` from it;
- for a trajectory model (DMP), a copy of the running run (:func:`continuation`), stepped
  on from the measured state: a DMP restarted at every re-send would replay its first
  instants (zero velocity, the start of its forcing term) again and again and drift; the
  copy continues the phase. Right after the run starts, the two are the same.

The fitted model and the running run (the control step's) are not disturbed.
"""

from __future__ import annotations

import copy
import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.base import MotionModel, MotionRunner

FloatArray = NDArray[np.float64]

__all__ = ["Horizon", "continuation", "hold", "rollout_horizon"]


class Horizon(NamedTuple):
    """Points of a trajectory, in the model's dimension order.

    Attributes
    ----------
    times : ndarray, shape (N,)
        ``time_from_start`` of each point, s, increasing, the first > 0.
    positions : ndarray, shape (N, D)
    velocities : ndarray, shape (N, D)
        Units/s; zero at a point where the model reported its goal reached.
    """

    times: FloatArray
    positions: FloatArray
    velocities: FloatArray


def rollout_horizon(model: MotionModel, state: ArrayLike, dt: float, n_points: int,
                    goal: ArrayLike | None = None,
                    runner: MotionRunner | None = None) -> Horizon:
    """The first ``n_points`` ticks of ``dt`` s of the model's open-loop rollout from
    ``state`` (D,) towards ``goal`` (default the model's own); fewer points when the model
    reaches its goal sooner (that point then has zero velocity).

    The rollout is a fresh runner of ``model`` started at ``state``, or ``runner``: a
    started run (e.g. :func:`continuation` of the running one, with its phase), stepped
    on from ``state`` as it is (``goal`` is then ignored) — it is advanced.

    Raises
    ------
    ValueError
        ``dt`` not > 0, ``n_points`` < 1, or the rollout produced NaN/inf (a trajectory
        must never carry them).
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a finite number > 0 s, got {dt!r}")
    if n_points < 1:
        raise ValueError(f"n_points must be >= 1, got {n_points}")
    position = np.asarray(state, dtype=np.float64).copy()
    if runner is None:
        runner = model.runner()
        if goal is not None:
            runner.set_goal(goal)
        runner.start(position)
    positions = np.empty((n_points, position.size))
    velocities = np.empty((n_points, position.size))
    count = 0
    for count in range(1, n_points + 1):
        result = runner.step(position, dt)
        position = np.asarray(result.position, dtype=np.float64)
        positions[count - 1] = position
        velocities[count - 1] = result.velocity
        if result.done:
            velocities[count - 1] = 0.0
            break
    positions, velocities = positions[:count], velocities[:count]
    if not (np.isfinite(positions).all() and np.isfinite(velocities).all()):
        raise ValueError("the model's rollout produced NaN/inf")
    return Horizon(dt * np.arange(1, count + 1), positions, velocities)


def continuation(runner: MotionRunner) -> MotionRunner | None:
    """A copy of a started ``runner`` (sharing its read-only model) that steps on from
    where it is, for a trajectory model (DMP: its phase, reference and goal filter) whose
    rollout depends on the run so far; None for a dynamical system (its rollout from a
    state does not: a fresh runner is the same) or a runner not started yet.

    Stepping the copy leaves ``runner`` as it was.
    """
    if runner.model.state_feedback or not runner.started:
        return None
    return copy.deepcopy(runner, {id(runner.model): runner.model})


def hold(position: ArrayLike, time_from_start: float) -> Horizon:
    """A single point at ``position`` (D,) with zero velocity at ``time_from_start`` s:
    the trajectory that makes a trajectory controller hold still.

    Raises
    ------
    ValueError
        ``position`` has NaN/inf.
    """
    point = np.asarray(position, dtype=np.float64).reshape(1, -1)
    if not np.isfinite(point).all():
        raise ValueError("cannot hold a NaN/inf position")
    return Horizon(np.array([float(time_from_start)]), point.copy(), np.zeros_like(point))
