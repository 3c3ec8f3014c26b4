"""Cartesian DMP: position plus orientation as a unit quaternion, state
``(x, y, z, qx, qy, qz, qw)`` (ROS ``geometry_msgs/Pose`` order).

Position: three discrete DMPs (:class:`~lfd_ros.models.dmp.DMP`).

Orientation: the quaternion DMP of Ude, Nemec, Petrič & Morimoto (2014, ICRA),
``τ η̇ = α_z (β_z 2 log(g ⊗ q̄) − η) + f(x)``, ``τ q̇ = ½ η ⊗ q``, written in the
logarithmic chart of the goal (the formulation of Koutras & Doulgeri 2019, "A correct
formulation for the orientation DMPs"): with the rotation vector

    ξ = 2 log(g_ref ⊗ q̄)   ⇔   q = exp(−ξ / 2) ⊗ g_ref

the orientation error ``2 log(g ⊗ q̄)`` of Ude et al. becomes ``ξ_g − ξ`` and the
orientation system is a linear three-dimensional DMP on ξ, with the same forcing term,
gains, phase, fitting and exact discretisation as the position. Differences from Ude et
al.'s integration: none for rotations about a fixed axis; in general the chart is exact
(no integration error, the goal is reached exactly), ``q`` is unit by construction
(``exp`` of a pure vector times a unit quaternion, renormalised against rounding), and the
motion must stay within 180° of the goal (the chart's domain; larger demonstrations raise).
``g_ref`` is the goal when the run starts; a goal change mid-motion moves ``ξ_g`` in that
chart, through the same goal filter as positions. A run (its chart, goal and tangent DMP
run) is a :class:`~lfd_ros.models.cartesian_dmp_runner.CartesianDMPRunner`
(:meth:`CartesianDMP.runner`).

Velocities are reported as ``(ẋ, ẏ, ż, q̇x, q̇y, q̇z, q̇w)`` (shape (7,), like the state);
the runner's ``twist`` gives ``(v, ω)`` with the world-frame angular velocity
``ω = 2 q̇ ⊗ q̄ = −J_l(−ξ) ξ̇`` (``J_l`` the left Jacobian of SO(3)).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data import quaternion
from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.errors import DemonstrationError
from lfd_ros.models.base import MotionModel
from lfd_ros.models.dmp import DMP, DMPHyperparameters
from lfd_ros.models.dmp import TYPE as DMP_TYPE
from lfd_ros.models.inputs import DemonstrationsLike, as_demonstration_set, check_vector

if TYPE_CHECKING:
    from lfd_ros.models.cartesian_dmp_runner import CartesianDMPRunner

FloatArray = NDArray[np.float64]

TYPE = "cartesian_dmp"  # its registry name (files before it said "CartesianDMP")
VERSION = 1
POSE_NAMES = ("x", "y", "z", "qx", "qy", "qz", "qw")
TANGENT_NAMES = ("x", "y", "z", "rx", "ry", "rz")
#: Quaternions whose norm is further than this from 1 are rejected (not renormalised).
NORM_TOLERANCE = 0.1


def _hemisphere(q: FloatArray) -> FloatArray:
    """``q`` with ``w ≥ 0`` (same rotation), shape (..., 4)."""
    return np.where(q[..., 3:] < 0.0, -q, q)


def rotation_vector(reference: FloatArray, q: FloatArray) -> FloatArray:
    """``ξ = 2 log(reference ⊗ q̄)``, shortest rotation, shape (..., 3), rad."""
    relative = _hemisphere(quaternion.multiply(reference, quaternion.conjugate(q)))
    return 2.0 * quaternion.log(relative)


def from_rotation_vector(reference: FloatArray, xi: FloatArray) -> FloatArray:
    """``q = exp(−ξ/2) ⊗ reference``, unit norm, shape (..., 4)."""
    return quaternion.normalize(quaternion.multiply(quaternion.exp(-0.5 * xi), reference))


def _left_jacobian(phi: FloatArray) -> FloatArray:
    """Left Jacobian of SO(3) at rotation vectors ``phi`` (..., 3), shape (..., 3, 3)."""
    theta = np.linalg.norm(phi, axis=-1)[..., None, None]
    skew = np.zeros((*phi.shape[:-1], 3, 3))
    skew[..., 0, 1], skew[..., 0, 2] = -phi[..., 2], phi[..., 1]
    skew[..., 1, 0], skew[..., 1, 2] = phi[..., 2], -phi[..., 0]
    skew[..., 2, 0], skew[..., 2, 1] = -phi[..., 1], phi[..., 0]
    small = theta < 1e-4
    t = np.where(small, 1.0, theta)
    a = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(t)) / t**2)
    b = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (t - np.sin(t)) / t**3)
    return np.eye(3) + a * skew + b * (skew @ skew)


def angular_velocity(xi: FloatArray, xi_dot: FloatArray) -> FloatArray:
    """World-frame ω (rad/s) of ``q = exp(−ξ/2) ⊗ g_ref`` moving with ``ξ̇``, shape (..., 3)."""
    return -np.einsum("...ij,...j->...i", _left_jacobian(-xi), xi_dot)


def quaternion_rate(q: FloatArray, omega: FloatArray) -> FloatArray:
    """``q̇ = ½ (ω, 0) ⊗ q``, shape (..., 4)."""
    pure = np.concatenate([omega, np.zeros((*omega.shape[:-1], 1))], axis=-1)
    return 0.5 * quaternion.multiply(pure, q)


def tangent_pose(reference: FloatArray, pose: FloatArray) -> FloatArray:
    """``(p, ξ)`` of poses (..., 7) in the chart of the ``reference`` orientation (4,),
    shape (..., 6)."""
    return np.concatenate([pose[..., :3], rotation_vector(reference, pose[..., 3:])], axis=-1)


def pose_from_tangent(reference: FloatArray, tangent: FloatArray) -> FloatArray:
    """Inverse of :func:`tangent_pose`: poses (..., 7) from ``(p, ξ)`` (..., 6)."""
    q = from_rotation_vector(reference, tangent[..., 3:])
    return np.concatenate([tangent[..., :3], q], axis=-1)


def pose_velocity(reference: FloatArray, tangent: FloatArray, rate: FloatArray) -> FloatArray:
    """``(v, q̇)`` (..., 7) from tangent position ``(p, ξ)`` and velocity ``(ṗ, ξ̇)``
    (..., 6) in the chart of ``reference`` (4,)."""
    q = from_rotation_vector(reference, tangent[..., 3:])
    omega = angular_velocity(tangent[..., 3:], rate[..., 3:])
    return np.concatenate([rate[..., :3], quaternion_rate(q, omega)], axis=-1)


def tangent_velocity(pose: FloatArray, xi: FloatArray, velocity: ArrayLike) -> FloatArray:
    """``(ṗ, ξ̇)`` (6,) at the unit pose (7,) with rotation vector ``ξ`` (3,), from
    ``(v, q̇)`` (7,) or a twist ``(v, ω)`` (6,): ``ξ̇ = −J_l(−ξ)⁻¹ ω``, ``ω = 2 q̇ ⊗ q̄``.

    Raises
    ------
    ValueError
        Neither shape (7,) nor (6,), or a NaN/inf value.
    """
    v = np.asarray(velocity, dtype=np.float64)
    if v.shape == (7,):
        omega = 2.0 * quaternion.multiply(
            check_vector("velocity", v, 7)[3:], quaternion.conjugate(pose[3:])
        )[:3]
    elif v.shape == (6,):
        omega = check_vector("velocity", v, 6)[3:]
    else:
        raise ValueError(f"velocity must have shape (7,) or (6,), got {v.shape}")
    xi_dot = -np.linalg.solve(_left_jacobian(-xi), omega)
    return np.concatenate([v[:3], xi_dot])


def check_pose(name: str, value: ArrayLike) -> FloatArray:
    """``value`` as a pose (7,) with its quaternion renormalised; ValueError naming
    ``name`` for a wrong shape, NaN/inf, or a quaternion norm further than
    ``NORM_TOLERANCE`` from 1."""
    pose = check_vector(name, value, 7)
    norm = float(np.linalg.norm(pose[3:]))
    if abs(norm - 1.0) > NORM_TOLERANCE:
        raise ValueError(f"{name}: quaternion (qx, qy, qz, qw) has norm {norm:.3g}, not 1")
    pose[3:] /= norm
    return pose


def _mean_quaternion(qs: FloatArray) -> FloatArray:
    """Mean of unit quaternions (n, 4) in the chart of the first one."""
    reference = qs[0]
    return from_rotation_vector(reference, rotation_vector(reference, qs).mean(axis=0))


class CartesianDMP(DMPHyperparameters, MotionModel):
    """DMP of a pose ``(x, y, z, qx, qy, qz, qw)``.

    Parameters are those of :class:`~lfd_ros.models.dmp.DMP`, applied to the three
    position and three rotation-vector dimensions (orientation units: rad).

    Attributes
    ----------
    names_ : tuple of str
        The seven dimension names (those of the demonstrations).
    start_, goal_ : ndarray, shape (7,)
        Mean start and goal pose (unit quaternions).
    tau_ : float
        Mean demonstrated duration, s.
    dmp_ : DMP
        The six-dimensional DMP on ``(x, y, z, ξx, ξy, ξz)`` (ξ relative to the goal).
    """

    # ------------------------------------------------------------------ fitting

    def fit(
        self, demonstrations: DemonstrationsLike, positions: ArrayLike | None = None
    ) -> CartesianDMP:
        """Learn from pose demonstrations, shape (T, 7) each (see :meth:`DMP.fit` for the
        accepted inputs).

        Raises
        ------
        ValueError
            Not 7 dimensions, quaternions far from unit norm, an orientation more than
            180° from the goal, or any error of :meth:`DMP.fit`.
        """
        demos = as_demonstration_set(demonstrations, positions)
        if demos.n_dims != 7:
            raise DemonstrationError(
                f"a Cartesian DMP needs 7 dimensions {POSE_NAMES}, got {demos.n_dims}: "
                f"{list(demos.names)}"
            )
        tangent = DemonstrationSet(self._to_tangent_demo(demo) for demo in demos)
        inner = DMP(**self.get_params()).fit(tangent)
        starts = np.array([self._unit(demo, 0) for demo in demos])
        goals = np.array([self._unit(demo, -1) for demo in demos])
        start = np.concatenate([starts[:, :3].mean(axis=0), _mean_quaternion(starts[:, 3:])])
        goal = np.concatenate([goals[:, :3].mean(axis=0), _mean_quaternion(goals[:, 3:])])
        self._set_fitted(demos.names, inner, start, goal)
        self.velocity_source_ = inner.velocity_source_
        return self

    @staticmethod
    def _unit(demo: Demonstration, index: int) -> FloatArray:
        pose = demo.positions[index].copy()
        pose[3:] /= np.linalg.norm(pose[3:])
        return pose

    @staticmethod
    def _to_tangent_demo(demo: Demonstration) -> Demonstration:
        q = demo.positions[:, 3:]
        norms = np.linalg.norm(q, axis=1)
        bad = np.abs(norms - 1.0) > NORM_TOLERANCE
        if bad.any():
            sample = int(np.argmax(bad))
            raise DemonstrationError(
                f"{demo.label}: quaternion norm {norms[sample]:.3g} at sample {sample} is not 1"
            )
        q = q / norms[:, None]
        # Relative rotations to the goal, followed continuously back from the goal
        # (identity there): beyond 180° their scalar part turns negative.
        relative = quaternion.multiply(q[-1], quaternion.conjugate(q))
        relative = quaternion.make_continuous(relative[::-1])[::-1]
        relative *= np.sign(relative[-1, 3]) or 1.0
        xi = 2.0 * quaternion.log(relative)
        if (relative[:, 3] < -1e-12).any():
            raise DemonstrationError(
                f"{demo.label}: the orientation goes more than 180° from the goal, outside "
                "the domain of the Cartesian DMP's logarithmic chart"
            )
        return Demonstration(
            times=demo.times,
            positions=np.column_stack([demo.positions[:, :3], xi]),
            names=TANGENT_NAMES,
            label=demo.label,
        )

    def _set_fitted(
        self, names: tuple[str, ...], inner: DMP, start: FloatArray, goal: FloatArray
    ) -> None:
        self.names_ = tuple(names)
        self.dmp_ = inner
        self.start_ = np.asarray(start, dtype=np.float64)
        self.goal_ = np.asarray(goal, dtype=np.float64)
        self.tau_ = inner.tau_

    def _check_fitted(self) -> None:
        if not hasattr(self, "dmp_"):
            raise ValueError("this CartesianDMP is not fitted: call fit() or from_dict()")

    @property
    def weights_(self) -> FloatArray:
        """Weights of the six tangent DMPs, shape (N, 6)."""
        self._check_fitted()
        return self.dmp_.weights_

    # ------------------------------------------------------------------ open loop

    def rollout(
        self,
        times: ArrayLike | None = None,
        *,
        dt: float | None = None,
        duration: float | None = None,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        tau: float | None = None,
    ) -> Demonstration:
        """Open-loop reproduction (see :meth:`DMP.rollout`); poses (T, 7) and velocities
        ``(v, q̇)`` (T, 7); start and goal are poses (7,)."""
        self._check_fitted()
        start_pose = self.start_ if start is None else check_pose("start", start)
        goal_pose = self.goal_ if goal is None else check_pose("goal", goal)
        reference = goal_pose[3:]  # the chart of the goal
        inner = self.dmp_.rollout(
            times, dt=dt, duration=duration, tau=tau,
            start=tangent_pose(reference, start_pose), goal=tangent_pose(reference, goal_pose),
        )
        poses = pose_from_tangent(reference, inner.positions)
        velocities = pose_velocity(reference, inner.positions, inner.velocities)
        return Demonstration(
            times=inner.times, positions=poses, names=self.names_, velocities=velocities,
            label="Cartesian DMP rollout",
        )

    # ------------------------------------------------------------------ online

    @property
    def goal(self) -> FloatArray:
        """The demonstrated goal pose ``goal_``, shape (7,) (a copy; a run's goal is its
        runner's)."""
        self._check_fitted()
        return self.goal_.copy()

    def runner(self) -> CartesianDMPRunner:
        """A fresh online run of this model
        (:class:`~lfd_ros.models.cartesian_dmp_runner.CartesianDMPRunner`); running it
        leaves the model unchanged.

        Raises
        ------
        ValueError
            The model is not fitted.
        """
        from lfd_ros.models.cartesian_dmp_runner import CartesianDMPRunner  # imports this

        return CartesianDMPRunner(self)

    # ------------------------------------------------------------------ serialization

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: type, version, hyperparameters, names, start/goal poses, and the
        tangent DMP's own dict."""
        self._check_fitted()
        return {
            "type": TYPE,
            "version": VERSION,
            "hyperparameters": self.json_params(),
            "names": list(self.names_),
            "start": self.start_.tolist(),
            "goal": self.goal_.tolist(),
            "tau": self.tau_,
            "dmp": self.dmp_.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CartesianDMP:
        """Inverse of :meth:`to_dict`; ValueError names the bad field."""
        if not isinstance(data, dict):
            raise ValueError(f"CartesianDMP data must be a dict, got {type(data).__name__}")
        for key in ("type", "version", "hyperparameters", "names", "start", "goal", "dmp"):
            if key not in data:
                raise ValueError(f"{key}: missing field")
        if data["type"] != TYPE:
            raise ValueError(f"type: expected {TYPE!r}, got {data['type']!r}")
        if data["version"] != VERSION:
            raise ValueError(f"version: expected {VERSION}, got {data['version']!r}")
        hyper = data["hyperparameters"]
        if not isinstance(hyper, dict) or set(hyper) - set(DMP._PARAM_NAMES):
            raise ValueError("hyperparameters: must be a dict of DMP hyperparameters")
        names = data["names"]
        if not isinstance(names, list) or len(names) != 7:
            raise ValueError("names: must be a list of 7 strings")
        try:
            nested = data["dmp"]
            if isinstance(nested, dict) and nested.get("type") == "DMP":  # a file before the
                nested = {**nested, "type": DMP_TYPE}                      # registry
            inner = DMP.from_dict(nested)
        except ValueError as error:
            raise ValueError(f"dmp.{error}") from error
        if inner.n_dims != 6:
            raise ValueError(f"dmp: expected 6 dimensions, got {inner.n_dims}")
        model = cls(**hyper)
        model._set_fitted(
            tuple(str(n) for n in names), inner,
            check_pose("start", data["start"]), check_pose("goal", data["goal"]),
        )
        return model
