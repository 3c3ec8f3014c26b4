"""The one small interface every motion model implements, so the generator node does not
care whether it runs a DMP or a SEDS dynamical system.

A model is fitted offline (``fit``), then run online, one control tick at a time:

>>> model.start(measured_state)          # doctest: +SKIP
>>> while not result.done:               # doctest: +SKIP
...     result = model.step(measured_state, dt)
...     send(result.velocity)

Conventions: states are 1-D arrays of shape ``(D,)`` in the units of the demonstrations
(rad, m, or quaternion components), velocities in units per second, ``dt`` in seconds.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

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


class MotionModel(ABC):
    """Common interface of DMP, Cartesian DMP, SEDS and GMR models.

    Fitted state follows scikit-learn naming: attributes ending in ``_`` exist after
    ``fit`` (or ``from_dict``).
    """

    #: Dimension names of the state, e.g. joint names or ``x, y, z, qx, qy, qz, qw``.
    names_: tuple[str, ...]

    #: True when :meth:`step`'s velocity is already a function of the measured state
    #: (dynamical systems such as SEDS: ``ẋ = f(x)``); False for trajectory models (DMP),
    #: whose velocity is a reference the generator closes the loop around.
    state_feedback: bool = False

    @property
    def n_dims(self) -> int:
        """State dimension D."""
        return len(self.names_)

    @property
    @abstractmethod
    def goal(self) -> FloatArray:
        """Target the motion converges to, shape (D,)."""

    @abstractmethod
    def set_goal(self, goal: FloatArray) -> None:
        """Change the target, also in the middle of a motion (without a velocity jump)."""

    @abstractmethod
    def start(self, state: FloatArray, velocity: FloatArray | None = None) -> None:
        """Begin an online run from a measured state (and velocity, default zero)."""

    @abstractmethod
    def step(self, state: FloatArray, dt: float) -> StepResult:
        """Advance one control tick of ``dt`` seconds from the measured ``state``."""

    @abstractmethod
    def velocity_at(self, state: FloatArray) -> FloatArray:
        """Velocity the model commands at ``state`` now, shape (D,) (no internal update)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: ``type``, ``version``, hyperparameters, fitted arrays as lists."""

    @classmethod
    @abstractmethod
    def from_dict(cls, data: dict[str, Any]) -> MotionModel:
        """Inverse of :meth:`to_dict`; raises ValueError naming the bad field."""
