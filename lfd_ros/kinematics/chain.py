"""A serial kinematic chain: forward kinematics and the geometric Jacobian, vectorised.

The chain is a list of moving joints between a base link and a tip link. Joint ``i`` has
a fixed transform :math:`{}^{i-1}T_i^0` from the frame after joint ``i-1`` (the base for
``i = 0``) to its own frame at zero displacement (a URDF joint ``origin``, with the fixed
joints in between folded in), a unit axis :math:`a_i` in that frame, and a motion
:math:`M_i(q_i)`: a rotation by :math:`q_i` about :math:`a_i` (revolute) or a
translation by :math:`q_i a_i` (prismatic). The tip pose in the base frame is

.. math::  T(q) = \\prod_{i=0}^{n-1} \\big({}^{i-1}T_i^0\\, M_i(q_i)\\big)\\; T_{tip}

and the geometric Jacobian :math:`J = [J_v; J_\\omega]` (6 × n, base frame) has, with
:math:`z_i` the world axis of joint ``i`` and :math:`p_i` its frame's origin,
:math:`J_{v,i} = z_i \\times (p - p_i)`, :math:`J_{\\omega,i} = z_i` for a revolute joint
and :math:`J_{v,i} = z_i`, :math:`J_{\\omega,i} = 0` for a prismatic one, :math:`p` the
tip position. Units: m and rad; :math:`J_v` in m/rad (m/m for prismatic joints).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.errors import RobotDescriptionError

__all__ = ["JointKind", "SerialChain", "rotation_about"]

FloatArray = NDArray[np.float64]
_EYE3 = np.eye(3)
_EYE3.setflags(write=False)


class JointKind(str, Enum):
    """How a moving joint moves."""

    REVOLUTE = "revolute"
    PRISMATIC = "prismatic"


def rotation_about(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rotation matrices about the unit ``axis`` (3,) by ``angle`` (...,) rad, shape
    (..., 3, 3) (Rodrigues: :math:`R = I + \\sin\\theta\\,[a]_\\times + (1-\\cos\\theta)\\,
    [a]_\\times^2`)."""
    x, y, z = axis
    skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    angle = np.asarray(angle, dtype=float)[..., None, None]
    return np.eye(3) + np.sin(angle) * skew + (1.0 - np.cos(angle)) * (skew @ skew)


@dataclass(frozen=True)
class SerialChain:
    """The moving joints from ``base_link`` to ``tip_link``; see the module docstring.

    Attributes
    ----------
    names : tuple of str
        The moving joints, base to tip (n).
    kinds : tuple of JointKind
        How each moves.
    origins : ndarray, shape (n, 4, 4)
        Each joint's frame at zero displacement in the frame after the joint before it.
    axes : ndarray, shape (n, 3)
        Unit joint axes, each in its joint's frame.
    tip : ndarray, shape (4, 4)
        The tip link's frame in the frame after the last joint.
    lower, upper : ndarray, shape (n,)
        Position limits, rad or m (±inf: none, a continuous joint).
    velocity : ndarray, shape (n,)
        Velocity limits, rad/s or m/s (inf: none given).
    base_link, tip_link : str
        The links the chain runs between.
    """

    names: tuple[str, ...]
    kinds: tuple[JointKind, ...]
    origins: FloatArray
    axes: FloatArray
    tip: FloatArray
    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    base_link: str = "base"
    tip_link: str = "tip"
    _revolute: NDArray[np.bool_] = field(init=False, repr=False, compare=False)
    _skew: FloatArray = field(init=False, repr=False, compare=False)
    _skew_squared: FloatArray = field(init=False, repr=False, compare=False)
    _single: tuple[tuple[FloatArray, ...], ...] = field(init=False, repr=False, compare=False)
    _tip_shift: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.names)
        if n == 0:
            raise RobotDescriptionError(
                f"chain {self.base_link} → {self.tip_link}: no moving joint")
        if len(set(self.names)) != n:
            raise RobotDescriptionError(
                f"chain {self.base_link} → {self.tip_link}: a joint is named twice "
                f"({list(self.names)})")
        shapes = {"origins": (n, 4, 4), "axes": (n, 3), "tip": (4, 4), "lower": (n,),
                  "upper": (n,), "velocity": (n,)}
        for name, shape in shapes.items():
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise RobotDescriptionError(
                    f"chain {self.base_link} → {self.tip_link}: {name} has shape "
                    f"{value.shape}, needs {shape}")
            finite = np.isfinite(value) if name not in ("lower", "upper", "velocity") \
                else ~np.isnan(value)
            if not finite.all():
                raise RobotDescriptionError(
                    f"chain {self.base_link} → {self.tip_link}: {name} is not finite")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        norms = np.linalg.norm(self.axes, axis=1)
        if np.any(norms < 1e-9):
            bad = self.names[int(np.argmin(norms))]
            raise RobotDescriptionError(
                f"chain {self.base_link} → {self.tip_link}: joint {bad!r} has a zero axis")
        axes = self.axes / norms[:, None]
        axes.setflags(write=False)
        object.__setattr__(self, "axes", axes)
        if np.any(self.lower > self.upper):
            bad = self.names[int(np.argmax(self.lower > self.upper))]
            raise RobotDescriptionError(
                f"chain {self.base_link} → {self.tip_link}: joint {bad!r}: lower limit above "
                "the upper")
        try:
            kinds = tuple(JointKind(k) for k in self.kinds)
        except ValueError as err:
            raise RobotDescriptionError(
                f"chain {self.base_link} → {self.tip_link}: {err} (revolute or prismatic)"
            ) from None
        object.__setattr__(self, "kinds", kinds)
        if len(self.kinds) != n:
            raise RobotDescriptionError(
                f"chain {self.base_link} → {self.tip_link}: {len(self.kinds)} joint kinds "
                f"for {n} joints")
        revolute = np.array([k is JointKind.REVOLUTE for k in self.kinds])
        x, y, z = axes.T
        zero = np.zeros_like(x)
        skew = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                         np.stack([-y, x, zero], -1)], -2)  # (n, 3, 3): [a]×
        for name, value in (("_revolute", revolute), ("_skew", skew),
                            ("_skew_squared", skew @ skew)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        # Per joint, contiguous, for the one-configuration path of a control tick.
        single = tuple((np.ascontiguousarray(o[:3, :3]), np.ascontiguousarray(o[:3, 3]),
                        np.ascontiguousarray(a), np.ascontiguousarray(k),
                        np.ascontiguousarray(k2))
                       for o, a, k, k2 in zip(self.origins, axes, skew, self._skew_squared,
                                              strict=True))
        object.__setattr__(self, "_single", single)
        object.__setattr__(self, "_tip_shift", np.ascontiguousarray(self.tip[:3, 3]))

    @property
    def n_joints(self) -> int:
        """Number of moving joints n."""
        return len(self.names)

    def _check(self, q: ArrayLike) -> FloatArray:
        q = np.asarray(q, dtype=float)
        if q.ndim == 0 or q.shape[-1] != self.n_joints:
            raise ValueError(f"joint positions of shape {q.shape}: the chain "
                             f"{self.base_link} → {self.tip_link} has {self.n_joints} joints "
                             f"({', '.join(self.names)})")
        return q

    def _joint_frames(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Each joint's frame before its motion (..., n, 4, 4) and the tip's (..., 4, 4)."""
        batch = q.shape[:-1]
        flat = q.reshape(-1, self.n_joints)
        # All the joints' motions at once: Rodrigues for the revolute ones, a shift along
        # the axis for the prismatic ones.
        angle = np.where(self._revolute, flat, 0.0)[..., None, None]
        motions = np.zeros((len(flat), self.n_joints, 4, 4))
        motions[..., :3, :3] = np.eye(3) + np.sin(angle) * self._skew \
            + (1.0 - np.cos(angle)) * self._skew_squared
        motions[..., :3, 3] = np.where(self._revolute[:, None], 0.0,
                                       flat[..., None] * self.axes)
        motions[..., 3, 3] = 1.0
        frames = np.empty((len(flat), self.n_joints, 4, 4))
        current = np.broadcast_to(np.eye(4), (len(flat), 4, 4))
        for i in range(self.n_joints):
            current = current @ self.origins[i]
            frames[:, i] = current
            current = current @ motions[:, i]
        tip = current @ self.tip
        return frames.reshape(*batch, self.n_joints, 4, 4), tip.reshape(*batch, 4, 4)

    def forward(self, q: ArrayLike) -> FloatArray:
        """Tip pose in the base frame, homogeneous, shape (..., 4, 4) for ``q`` (..., n)."""
        return self._joint_frames(self._check(q))[1]

    def position(self, q: ArrayLike) -> FloatArray:
        """Tip position H(q) in the base frame, m; shape (..., 3) for ``q`` (..., n)."""
        return self.forward(q)[..., :3, 3]

    def _columns(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The tip position (..., 3), the world joint axes z_i (..., n, 3) and the linear
        Jacobian columns (..., n, 3) for a batch ``q`` (..., n)."""
        frames, tip = self._joint_frames(q)
        z = np.einsum("...ij,...j->...i", frames[..., :3, :3], self.axes)
        lever = tip[..., None, :3, 3] - frames[..., :3, 3]
        linear = np.where(self._revolute[:, None], np.cross(z, lever), z)
        return tip[..., :3, 3], z, linear

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """Geometric Jacobian in the base frame, linear rows first: shape (..., 6, n)."""
        _, z, linear = self._columns(self._check(q))
        angular = np.where(self._revolute[:, None], z, 0.0)
        return np.concatenate([linear, angular], axis=-1).swapaxes(-1, -2)

    def position_jacobian(self, q: ArrayLike) -> FloatArray:
        """∂H/∂q, the linear rows of :meth:`jacobian`: shape (..., 3, n), m/rad."""
        return self.position_and_jacobian(q)[1]

    def position_and_jacobian(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """H(q) (..., 3) and ∂H/∂q (..., 3, n) from one pass over the chain (what a control
        tick needs); one configuration (n,) takes a path without batch overhead."""
        q = self._check(q)
        if q.ndim > 1:
            tip, _, linear = self._columns(q)
            return tip, linear.swapaxes(-1, -2)
        sines, versines = np.sin(q), 1.0 - np.cos(q)
        rotation, point = _EYE3, np.zeros(3)
        axes, points = [], []
        for i, (turn, shift, axis, skew, skew_squared) in enumerate(self._single):
            point = point + rotation @ shift
            rotation = rotation @ turn
            axes.append(rotation @ axis)
            points.append(point)
            if self._revolute[i]:
                rotation = rotation @ (_EYE3 + sines[i] * skew + versines[i] * skew_squared)
            else:
                point = point + q[i] * axes[-1]
        tip = point + rotation @ self._tip_shift
        z, lever = np.array(axes), tip - np.array(points)
        linear = np.empty_like(z)  # z × lever, written out (np.cross costs ~10 µs here)
        linear[:, 0] = z[:, 1] * lever[:, 2] - z[:, 2] * lever[:, 1]
        linear[:, 1] = z[:, 2] * lever[:, 0] - z[:, 0] * lever[:, 2]
        linear[:, 2] = z[:, 0] * lever[:, 1] - z[:, 1] * lever[:, 0]
        linear[~self._revolute] = z[~self._revolute]
        return tip, linear.T

    @property
    def reach(self) -> float:
        """An upper bound of the tip's distance from the base origin, m: the lengths of the
        fixed offsets between the joints summed (plus the prismatic strokes)."""
        strokes = np.where(self._revolute, 0.0, np.maximum(np.abs(self.lower),
                                                           np.abs(self.upper)))
        return float(np.linalg.norm(self.origins[:, :3, 3], axis=1).sum()
                     + np.linalg.norm(self.tip[:3, 3]) + strokes.sum())

    def within_limits(self, q: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
        """Whether every joint of ``q`` (..., n) is within its limits shrunk by ``margin``."""
        q = self._check(q)
        return np.all((q >= self.lower + margin) & (q <= self.upper - margin), axis=-1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the chain as data (for a model file)."""
        def finite_or_none(values: FloatArray) -> list[float | None]:
            return [float(v) if np.isfinite(v) else None for v in values]

        return {"base_link": self.base_link, "tip_link": self.tip_link,
                "names": list(self.names), "kinds": [k.value for k in self.kinds],
                "origins": self.origins.tolist(), "axes": self.axes.tolist(),
                "tip": self.tip.tolist(), "lower": finite_or_none(self.lower),
                "upper": finite_or_none(self.upper), "velocity": finite_or_none(self.velocity)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SerialChain:
        """Inverse of :meth:`to_dict` (``None`` limits: none)."""
        def limits(values: list[float | None], missing: float) -> FloatArray:
            return np.array([missing if v is None else float(v) for v in values])

        try:
            return cls(names=tuple(str(n) for n in data["names"]), kinds=tuple(data["kinds"]),
                       origins=np.array(data["origins"], dtype=float),
                       axes=np.array(data["axes"], dtype=float),
                       tip=np.array(data["tip"], dtype=float),
                       lower=limits(data["lower"], -np.inf),
                       upper=limits(data["upper"], np.inf),
                       velocity=limits(data["velocity"], np.inf),
                       base_link=str(data["base_link"]), tip_link=str(data["tip_link"]))
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, RobotDescriptionError):
                raise
            raise RobotDescriptionError(f"robot chain: {type(err).__name__}: {err}") from err
