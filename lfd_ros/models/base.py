"""The small interface every motion model implements, so the generator node does not care
whether it runs a DMP or a SEDS dynamical system.

A model is fitted offline (``fit``, or loaded with ``from_dict``) and is then read-only:
running it never changes it. Each online run is a :class:`MotionRunner`, made by
:meth:`MotionModel.runner`, that owns the run's state (a DMP's phase, the goal filter, a
goal given mid-motion), one control tick at a time:

>>> runner = model.runner()              # doctest: +SKIP
>>> runner.start(measured_state)         # doctest: +SKIP
>>> while not result.done:               # doctest: +SKIP
...     result = runner.step(measured_state, dt)
...     send(result.velocity)

Two runners of one model are independent; ``model.to_dict()`` is the same before and
after any run.

Conventions: states are 1-D arrays of shape ``(D,)`` in the units of the demonstrations
(rad, m, or quaternion components), velocities in units per second, ``dt`` in seconds.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class StepResult(NamedTuple):
    """Outcome of one control tick (a named tuple: cheap to make in a control loop).

    Attributes
    ----------
    position : ndarray, shape (D,)
        Reference position for the end of the tick (what a position controller tracks).
    velocity : ndarray, shape (D,)
        Commanded velocity for the tick, units per second.
    done : bool
        True once the motion has reached its goal (within the model's tolerance).
    """

    position: FloatArray
    velocity: FloatArray
    done: bool


@dataclass(frozen=True)
class TaskSpace:
    """Where the goal of a model lives when it is not the state's own space: a tool point
    of a robot whose state is its joints (JT-DS). The goal (and ``set_goal``) then has the
    coordinates ``names`` in ``frame``, m, instead of one value per state dimension.

    Attributes
    ----------
    names : tuple of str
        The goal's coordinates (``x, y, z``).
    frame : str
        The frame the goal is given in (the chain's base link).
    position : callable
        The tool point of states (..., D) → (..., len(names)), m (forward kinematics).
    reach : float
        How far from the frame's origin the tool point can get, m (a goal beyond it is
        unreachable).
    """

    names: tuple[str, ...]
    frame: str
    position: Callable[[ArrayLike], FloatArray]
    reach: float

    def beyond_reach(self, point: ArrayLike) -> str | None:
        """Why ``point`` cannot be reached (None: it is within :attr:`reach`)."""
        point = np.asarray(point, dtype=np.float64)
        distance = float(np.linalg.norm(point))
        if distance <= self.reach:
            return None
        return (f"{np.round(point, 4).tolist()} is {distance:.3f} m from {self.frame}, "
                f"beyond the arm's reach ({self.reach:.3f} m)")


class MotionRunner(ABC):
    """The online state of one run of a fitted :class:`MotionModel`.

    Made by :meth:`MotionModel.runner`; it reads the model and never writes to it. A goal
    given with :meth:`set_goal` belongs to this run only.
    """

    __slots__ = ()

    #: The fitted model this runner runs (read, never written).
    model: MotionModel

    @property
    def n_dims(self) -> int:
        """State dimension D."""
        return self.model.n_dims

    @property
    @abstractmethod
    def goal(self) -> FloatArray:
        """Target this run converges to, shape (D,): the model's fitted goal unless
        :meth:`set_goal` changed it."""

    @abstractmethod
    def set_goal(self, goal: ArrayLike) -> None:
        """Change this run's target, shape (D,). Before :meth:`start` it is used as is;
        during a run the model moves to it without a velocity jump.

        Raises
        ------
        ValueError
            Wrong shape, or a NaN/inf value.
        """

    @property
    @abstractmethod
    def started(self) -> bool:
        """Whether :meth:`start` was called (a dynamical system also starts on its first
        :meth:`step`)."""

    @abstractmethod
    def start(self, state: ArrayLike, velocity: ArrayLike | None = None) -> None:
        """Begin the run from a measured state (D,) and velocity (D,) (default zero)."""

    @abstractmethod
    def step(self, state: FloatArray, dt: float) -> StepResult:
        """Advance one control tick of ``dt`` seconds from the measured ``state`` (D,)."""

    @abstractmethod
    def velocity_at(self, state: ArrayLike) -> FloatArray:
        """Velocity the run commands at ``state`` now, shape (D,), units/s (no update)."""


class MotionModel(ABC):
    """Common interface of DMP, Cartesian DMP, SEDS and GMR models (fitted, read-only).

    Fitted state follows scikit-learn naming: attributes ending in ``_`` exist after
    ``fit`` (or ``from_dict``).
    """

    #: Dimension names of the state, e.g. joint names or ``x, y, z, qx, qy, qz, qw``.
    names_: tuple[str, ...]

    #: How the control loop closes around the runner's output (it picks its tracking law,
    #: :mod:`lfd_ros.control.tracking`, from this once per model). True when the step's
    #: velocity is already a function of the measured state (dynamical systems such as
    #: SEDS: ``ẋ = f(x)``); False for trajectory models (DMP), whose velocity is a
    #: reference the loop tracks.
    state_feedback: bool = False

    @property
    def n_dims(self) -> int:
        """State dimension D."""
        return len(self.names_)

    @property
    def task_space(self) -> TaskSpace | None:
        """The space of the goal when it is not the state's (JT-DS: a tool point), else
        None: the goal has one value per state dimension."""
        return None

    @property
    def goal_names(self) -> tuple[str, ...]:
        """The coordinates of :attr:`goal` (and of a runner's ``set_goal``): the state's
        dimensions, or the task space's."""
        task = self.task_space
        return tuple(self.names_) if task is None else task.names

    @property
    @abstractmethod
    def goal(self) -> FloatArray:
        """The fitted (demonstrated) goal, shape (D,) (in the :attr:`task_space` when the
        model has one); read-only — a run's own goal is :attr:`MotionRunner.goal`."""

    @abstractmethod
    def runner(self) -> MotionRunner:
        """A fresh, not yet started run of this model.

        Raises
        ------
        ValueError
            The model is not fitted.
        """

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: ``type``, ``version``, hyperparameters, fitted arrays as lists."""

    @classmethod
    @abstractmethod
    def from_dict(cls, data: dict[str, Any]) -> MotionModel:
        """Inverse of :meth:`to_dict`; raises ValueError naming the bad field."""
