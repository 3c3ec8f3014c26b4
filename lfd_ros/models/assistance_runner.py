"""One online run of a learned :class:`~lfd_ros.models.assistance.AssistanceModel`: the
phase of the task advancing with time.

The phase starts at 0 with :meth:`AssistanceRunner.start` and advances at the
demonstrated pace, ``φ ← min(1, φ + dt / T)`` (``T`` the mean demonstration duration,
s), so a run lasts as long as the demonstrations did and then holds the end of the
reference (``φ = 1``). Each tick gives the assistance at the new phase
(:meth:`AssistanceRunner.advance`): the reference ``x_ref(φ)``, its velocity
``ẋ_ref(φ) = dx_ref/dφ · dφ/dt`` as learned (units/s), and the stiffness and damping.

As a :class:`~lfd_ros.models.base.MotionRunner` (what the generator node runs) it is a
trajectory: :meth:`step` returns the reference and its velocity, ``done`` once φ = 1. Its
goal is the learned end of the reference and cannot be moved (:meth:`set_goal` raises).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.base import MotionRunner, StepResult
from lfd_ros.models.inputs import check_vector

if TYPE_CHECKING:
    from lfd_ros.models.assistance import Assistance, AssistanceModel

FloatArray = NDArray[np.float64]

__all__ = ["AssistanceRunner"]


class AssistanceRunner(MotionRunner):
    """The phase of one assistance run; see the module docstring.

    Parameters
    ----------
    model : AssistanceModel
        Fitted; read, never written.
    """

    __slots__ = ("_assistance", "_duration", "_phase", "_started", "model")

    def __init__(self, model: AssistanceModel) -> None:
        self.model = model
        self._assistance = model
        self._duration = float(model.mean_duration_)
        self._phase = 0.0
        self._started = False

    @property
    def phase(self) -> float:
        """φ ∈ [0, 1]."""
        return self._phase

    @property
    def started(self) -> bool:
        return self._started

    @property
    def goal(self) -> FloatArray:
        return self.model.goal

    def set_goal(self, goal: ArrayLike) -> None:
        """Refused: the reference is learned as a whole and has no goal to move.

        Raises
        ------
        ValueError
            Always (after checking the shape, so a wrong shape is named first).
        """
        check_vector("goal", goal, self.model.n_dims)
        raise ValueError("an assistance model's reference is learned as a whole; its goal "
                         "cannot be changed")

    def start(self, state: ArrayLike, velocity: ArrayLike | None = None) -> None:
        """Begin at φ = 0 (the state is checked, not used: the reference is learned)."""
        check_vector("state", state, self.model.n_dims)
        self._phase, self._started = 0.0, True

    def restart(self) -> None:
        """Back to φ = 0, started."""
        self._phase, self._started = 0.0, True

    def advance(self, dt: float) -> Assistance:
        """Advance the phase by ``dt`` s (≥ 0) and return the assistance there (each (D,))."""
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be a finite number >= 0 s, got {dt!r}")
        self._started = True
        self._phase = min(1.0, self._phase + dt / self._duration)
        return self._assistance.assistance_at(self._phase)

    def step(self, state: FloatArray, dt: float) -> StepResult:
        check_vector("state", state, self.model.n_dims)
        assistance = self.advance(dt)
        return StepResult(assistance.reference, assistance.reference_velocity,
                          self._phase >= 1.0)

    def velocity_at(self, state: ArrayLike) -> FloatArray:
        check_vector("state", state, self.model.n_dims)
        return np.array(self._assistance.assistance_at(self._phase).reference_velocity)
