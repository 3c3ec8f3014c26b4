"""How the control loop turns a runner's step into a velocity: the tracking law, chosen
once per model (:func:`tracking_law`) so that no model-type test runs in the tick.

With ``σ`` the speed factor, ``K_eff`` the delay-bounded gain and ``x̂`` the predicted
state (:mod:`lfd_ros.control.step`):

* :class:`ReferenceTracking` — trajectory models (DMP, Cartesian DMP), whose step gives a
  reference ``(y_ref, ẏ_ref)`` that runs on its own phase:
  ``v = σ ẏ_ref + K_eff (y_ref − x̂)`` (quaternion components compared on the near
  hemisphere: q and −q are one orientation);
* :class:`StateFeedback` — dynamical systems (SEDS, GMR), whose step velocity is already
  the field at the measured state: ``v = σ f(x̂)``.

A model declares which one it needs with
:attr:`~lfd_ros.models.base.MotionModel.state_feedback`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from lfd_ros.models.base import MotionModel, StepResult

FloatArray = NDArray[np.float64]

__all__ = ["ReferenceTracking", "StateFeedback", "TrackingLaw", "tracking_law"]


class TrackingLaw(ABC):
    """The velocity command of one tick from the runner's step."""

    __slots__ = ()

    @abstractmethod
    def velocity(self, result: StepResult, state: FloatArray, speed: float,
                 gain: float) -> FloatArray:
        """Velocity to command, shape (D,), units/s.

        Parameters
        ----------
        result : StepResult
            The runner's step at ``state`` over ``speed · dt``.
        state : ndarray, shape (D,)
            Predicted state ``x̂``.
        speed : float
            Speed factor σ in (0, 1].
        gain : float
            Effective tracking gain K_eff, 1/s.
        """


class StateFeedback(TrackingLaw):
    """``v = σ f(x̂)``: the step's velocity is already feedback on the state."""

    __slots__ = ()

    def velocity(self, result: StepResult, state: FloatArray, speed: float,
                 gain: float) -> FloatArray:
        return result.velocity * speed if speed != 1.0 else result.velocity


class ReferenceTracking(TrackingLaw):
    """``v = σ ẏ_ref + K_eff (y_ref − x̂)``.

    Parameters
    ----------
    quaternion : list of int, optional
        Indices of ``qx, qy, qz, qw`` in the state: when ``x̂`` and ``y_ref`` lie on
        opposite hemispheres (``q_x̂ · q_ref < 0``) the error is taken to ``−q_x̂``.
    """

    __slots__ = ("quaternion",)

    def __init__(self, quaternion: list[int] | None = None) -> None:
        self.quaternion = quaternion

    def velocity(self, result: StepResult, state: FloatArray, speed: float,
                 gain: float) -> FloatArray:
        reference = result.position
        error = reference - state
        q = self.quaternion
        if q is not None and float(state[q].dot(reference[q])) < 0.0:
            error[q] = reference[q] + state[q]  # q and −q: the near hemisphere
        feedforward = result.velocity * speed if speed != 1.0 else result.velocity
        return feedforward + gain * error


def tracking_law(model: MotionModel, quaternion: list[int] | None = None) -> TrackingLaw:
    """The law ``model`` declares (:attr:`~lfd_ros.models.base.MotionModel.state_feedback`),
    with the state's quaternion indices for reference tracking."""
    if model.state_feedback:
        return StateFeedback()
    return ReferenceTracking(quaternion)
