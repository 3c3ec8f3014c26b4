"""One online run of a fitted dynamical-system model (SEDS, GMR): ``ẋ = f(x − a)`` with an
attractor ``a`` that follows the run's goal.

The run's state is its goal ``g`` and the attractor ``a``: after a goal change during the
motion, ``a`` moves to ``g`` as ``a ← g + (a − g) e^{−dt/τ_g}`` (``τ_g`` the model's
``goal_time_constant``, 0 moves it at once), so the commanded velocity changes
continuously instead of jumping. Each tick is a safe Euler step
(:func:`~lfd_ros.models.dynamical_system.safe_step`): it cannot overshoot the attractor.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.base import MotionRunner, StepResult
from lfd_ros.models.dynamical_system import safe_step
from lfd_ros.models.inputs import check_vector

if TYPE_CHECKING:
    from lfd_ros.models.dynamical_system import DynamicalSystemModel

FloatArray = NDArray[np.float64]

__all__ = ["DynamicalSystemRunner"]

#: The attractor has reached the goal once within this fraction of the goal tolerance.
SETTLED_FRACTION = 1e-6


class DynamicalSystemRunner(MotionRunner):
    """The online state of one run of a DS model.

    The attractor is the goal array itself (``a is g``) once settled, so the tick tests
    identity instead of comparing arrays.

    Parameters
    ----------
    model : DynamicalSystemModel
        A fitted model; read, never written (its ``goal_tolerance_`` and
        ``goal_time_constant`` are read once, here).
    """

    __slots__ = ("_attractor", "_field", "_goal", "_metric", "_running", "_time_constant",
                 "_tolerance", "model")

    def __init__(self, model: DynamicalSystemModel) -> None:
        self.model = model
        self._field = model._field  # f(r) at one point, r = x − a
        self._metric = model.step_metric  # the safe step's distance (None: Euclidean)
        self._tolerance = model.goal_tolerance_
        self._time_constant = model.goal_time_constant
        self._goal = model.target_.copy()
        self._attractor = self._goal  # `is` the goal: settled
        self._running = False

    @property
    def started(self) -> bool:
        """Whether the run has started (:meth:`start`, or the first :meth:`step`)."""
        return self._running

    @property
    def goal(self) -> FloatArray:
        """Target this run converges to, shape (D,)."""
        return self._goal.copy()

    @property
    def attractor(self) -> FloatArray:
        """Current attractor ``a`` of the field, shape (D,) (the goal once settled)."""
        return self._attractor.copy()

    def set_goal(self, goal: ArrayLike) -> None:
        """Move the target (D,); during the motion the attractor follows with the model's
        ``goal_time_constant`` (before it, or with 0, it moves at once)."""
        new = check_vector("goal", goal, self.model.n_dims)
        self._goal = new
        if not self._running or self._time_constant == 0:
            self._attractor = new  # the goal itself: settled

    def start(self, state: ArrayLike, velocity: ArrayLike | None = None) -> None:
        """Begin the run from ``state`` (D,). A first-order DS ignores ``velocity`` (only
        checked)."""
        d = self.model.n_dims
        check_vector("state", state, d, copy=False)
        if velocity is not None:
            check_vector("velocity", velocity, d, copy=False)
        self._attractor = self._goal  # settled on the goal (step() never writes into it)
        self._running = True

    def velocity_at(self, state: ArrayLike) -> FloatArray:
        """``f(x − a)`` at ``state`` (D,) for the current attractor ``a``, shape (D,),
        units/s."""
        x = check_vector("state", state, self.model.n_dims, copy=False)
        return self._field(x - self._attractor)

    def step(self, state: FloatArray, dt: float) -> StepResult:
        """One tick from the measured ``state`` (D,): a safe Euler step of ``dt`` s.

        Returns the reference position ``x + s v``, the velocity ``(s / dt) v`` and
        ``done`` once that position is within ``goal_tolerance_`` of the goal (and the
        attractor has reached the goal). Starts the run if :meth:`start` was not called.

        Raises
        ------
        ValueError
            A state of the wrong shape or with NaN/inf, or ``dt`` not a finite number > 0.
        """
        # Control-loop hot path: scalar checks, and the attractor filter only while it moves.
        x = check_vector("state", state, self.model.n_dims, copy=False)
        if not 0.0 < dt < math.inf or isinstance(dt, bool):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        if not self._running:
            self.start(x)
        goal = self._goal
        tolerance = self._tolerance
        if self._attractor is not goal:  # moving towards a new goal (see set_goal)
            tau = self._time_constant
            lag = (self._attractor - goal) * (math.exp(-dt / tau) if tau > 0 else 0.0)
            if float(lag.dot(lag)) <= (SETTLED_FRACTION * tolerance) ** 2:
                self._attractor = goal  # arrived: shared, so `is` tells it has settled
            else:
                self._attractor = goal + lag
        relative = x - self._attractor
        velocity = self._field(relative)
        s = safe_step(relative, velocity, dt, self._metric)
        position = x + s * velocity
        error = position - goal
        done = float(error.dot(error)) <= tolerance * tolerance
        if done and self._attractor is not goal:
            lag = self._attractor - goal
            done = float(lag.dot(lag)) <= tolerance * tolerance
        return StepResult(position=position, velocity=velocity * (s / dt), done=done)
