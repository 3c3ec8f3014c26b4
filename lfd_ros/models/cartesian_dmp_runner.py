"""One online run of a fitted :class:`~lfd_ros.models.cartesian_dmp.CartesianDMP`.

The run owns the chart it works in — the rotation vector ``ξ = 2 log(g_ref ⊗ q̄)`` relative
to ``g_ref``, the goal orientation when the run starts — its goal pose, and a
:class:`~lfd_ros.models.dmp_runner.DMPRunner` of the model's six-dimensional tangent DMP
on ``(x, y, z, ξx, ξy, ξz)``. A goal change mid-motion moves ``ξ_g`` in that chart
(through the tangent DMP's goal filter); the chart itself stays until the next start.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.base import MotionRunner, StepResult
from lfd_ros.models.cartesian_dmp import (
    angular_velocity,
    check_pose,
    pose_from_tangent,
    pose_velocity,
    tangent_pose,
    tangent_velocity,
)

if TYPE_CHECKING:
    from lfd_ros.models.cartesian_dmp import CartesianDMP

FloatArray = NDArray[np.float64]

__all__ = ["CartesianDMPRunner"]


class CartesianDMPRunner(MotionRunner):
    """The online state of one run of a Cartesian DMP; states are poses
    ``(x, y, z, qx, qy, qz, qw)`` (7,), velocities ``(v, q̇)`` (7,).

    Parameters
    ----------
    model : CartesianDMP
        A fitted model; read, never written.
    """

    __slots__ = ("_goal", "_reference", "_started", "_tangent", "model")

    def __init__(self, model: CartesianDMP) -> None:
        model._check_fitted()
        self.model = model
        self._tangent = model.dmp_.runner()
        self._goal = model.goal_.copy()
        self._reference = model.goal_[3:].copy()  # the chart: g_ref
        self._started = False
        self._tangent.set_goal(tangent_pose(self._reference, self._goal))

    # ------------------------------------------------------------------ state

    @property
    def started(self) -> bool:
        """Whether :meth:`start` was called."""
        return self._started

    @property
    def goal(self) -> FloatArray:
        """Target goal pose of this run, shape (7,)."""
        return self._goal.copy()

    @property
    def tau(self) -> float:
        """Temporal scaling τ, s (see :attr:`DMPRunner.tau
        <lfd_ros.models.dmp_runner.DMPRunner.tau>`)."""
        return self._tangent.tau

    @tau.setter
    def tau(self, value: float) -> None:
        self._tangent.tau = value

    @property
    def phase(self) -> float:
        """Current phase x (1 at start)."""
        return self._tangent.phase

    @property
    def twist(self) -> FloatArray:
        """``(v, ω)`` of the current reference: linear (m/s) and world-frame angular
        (rad/s) velocity, shape (6,)."""
        tangent, rate = self._tangent.position, self._tangent.velocity
        return np.concatenate([rate[:3], angular_velocity(tangent[3:], rate[3:])])

    def set_goal(self, goal: ArrayLike) -> None:
        """Change the goal pose (7,); before :meth:`start` it also becomes the chart's
        reference, mid-motion it is reached through the goal filter (continuously)."""
        pose = check_pose("goal", goal)
        self._goal = pose
        if not self._started:
            self._reference = pose[3:].copy()
        self._tangent.set_goal(tangent_pose(self._reference, pose))

    # ------------------------------------------------------------------ running

    def start(
        self,
        state: ArrayLike,
        velocity: ArrayLike | None = None,
        *,
        goal: ArrayLike | None = None,
        tau: float | None = None,
    ) -> None:
        """Begin the run from the measured pose (7,).

        Parameters
        ----------
        state : array_like, shape (7,)
            Measured pose (quaternion renormalised; refused when far from unit norm).
        velocity : array_like, shape (7,) or (6,), optional
            ``(v, q̇)`` or twist ``(v, ω)``, default zero.
        goal : array_like, shape (7,), optional
            Goal pose (default the current :attr:`goal`).
        tau : float, optional
            Temporal scaling τ, s (default the current :attr:`tau`).
        """
        pose = check_pose("state", state)
        if goal is not None:
            self._goal = check_pose("goal", goal)
        self._reference = self._goal[3:].copy()  # chart of the goal at start
        tangent = tangent_pose(self._reference, pose)
        rate = None if velocity is None else tangent_velocity(pose, tangent[3:], velocity)
        self._tangent.start(
            tangent, rate, goal=tangent_pose(self._reference, self._goal), tau=tau
        )
        self._started = True

    def step(self, state: FloatArray, dt: float) -> StepResult:
        """One control tick from the measured pose (7,); returns the reference pose (7,),
        its velocity ``(v, q̇)`` (7,) and ``done``."""
        if not self._started:
            raise RuntimeError("call start(state) before step()")
        measured = np.asarray(state, dtype=np.float64)
        if measured.shape != (7,):
            raise ValueError(f"state must have shape (7,), got {measured.shape}")
        result = self._tangent.step(tangent_pose(self._reference, measured), dt)
        tangent = result.position
        return StepResult(
            position=pose_from_tangent(self._reference, tangent),
            velocity=pose_velocity(self._reference, tangent, result.velocity),
            done=result.done,
        )

    def velocity_at(self, state: ArrayLike) -> FloatArray:
        """Reference velocity ``(v, q̇)`` (7,) the run commands now (``state`` is only
        checked)."""
        check_pose("state", state)
        return pose_velocity(self._reference, self._tangent.position, self._tangent.velocity)
