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
    _turns: FloatArray = field(init=False, repr=False, compare=False)
    _turn_skew: FloatArray = field(init=False, repr=False, compare=False)
    _turn_skew_squared: FloatArray = field(init=False, repr=False, compare=False)
    _shift_axis: FloatArray = field(init=False, repr=False, compare=False)
    _shift_axis_list: list[Any] = field(init=False, repr=False, compare=False)
    _revolute_list: list[bool] = field(init=False, repr=False, compare=False)
    _tip_shift_list: list[float] = field(init=False, repr=False, compare=False)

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
        # The one-configuration path of a control tick: joint i's frame after its motion
        # is R_{i-1} T_i (I + sin q_i K_i + (1 - cos q_i) K_i²) = R_{i-1} (A_i + sin q_i B_i
        # + (1 - cos q_i) C_i), with A = T, B = T K, C = T K² fixed (B = C = 0 for a
        # prismatic joint), so all the joints' motions come from one vectorised sum.
        turns = np.ascontiguousarray(self.origins[:, :3, :3])
        moving = revolute[:, None, None]
        fixed = {"_turns": turns, "_turn_skew": np.where(moving, turns @ skew, 0.0),
                 "_turn_skew_squared": np.where(moving, turns @ (skew @ skew), 0.0),
                 # per joint, the shift to it and its axis in its parent's frame: (n, 3, 2)
                 "_shift_axis": np.stack([self.origins[:, :3, 3],
                                          np.einsum("nij,nj->ni", turns, axes)], axis=-1)}
        for name, value in fixed.items():
            value = np.ascontiguousarray(value)
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        for name, value in (("_shift_axis_list", fixed["_shift_axis"].tolist()),
                            ("_revolute_list", revolute.tolist()),
                            ("_tip_shift_list", self.tip[:3, 3].tolist())):
            object.__setattr__(self, name, value)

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
        # Plain floats from here: at 7 joints, numpy's per-call overhead on 3-vectors and
        # 3 × 3 matrices costs 3× the arithmetic (63 µs against 23 µs).
        motions = (self._turns + np.sin(q)[:, None, None] * self._turn_skew
                   + (1.0 - np.cos(q))[:, None, None] * self._turn_skew_squared).tolist()
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
        px = py = pz = 0.0
        axes, points = [], []
        for (shift_axis, revolute, motion, qi) in zip(self._shift_axis_list, self._revolute_list,
                                                      motions, q.tolist(), strict=True):
            (sx, ax), (sy, ay), (sz, az) = shift_axis
            px += r0 * sx + r1 * sy + r2 * sz
            py += r3 * sx + r4 * sy + r5 * sz
            pz += r6 * sx + r7 * sy + r8 * sz
            zx, zy, zz = r0 * ax + r1 * ay + r2 * az, r3 * ax + r4 * ay + r5 * az, \
                r6 * ax + r7 * ay + r8 * az
            axes.append((zx, zy, zz))
            points.append((px, py, pz))
            if not revolute:
                px, py, pz = px + qi * zx, py + qi * zy, pz + qi * zz
            (m0, m1, m2), (m3, m4, m5), (m6, m7, m8) = motion
            r0, r1, r2, r3, r4, r5, r6, r7, r8 = (
                r0 * m0 + r1 * m3 + r2 * m6, r0 * m1 + r1 * m4 + r2 * m7,
                r0 * m2 + r1 * m5 + r2 * m8, r3 * m0 + r4 * m3 + r5 * m6,
                r3 * m1 + r4 * m4 + r5 * m7, r3 * m2 + r4 * m5 + r5 * m8,
                r6 * m0 + r7 * m3 + r8 * m6, r6 * m1 + r7 * m4 + r8 * m7,
                r6 * m2 + r7 * m5 + r8 * m8)
        tx, ty, tz = self._tip_shift_list
        x, y, z = (px + r0 * tx + r1 * ty + r2 * tz, py + r3 * tx + r4 * ty + r5 * tz,
                   pz + r6 * tx + r7 * ty + r8 * tz)
        columns = []  # z × (tip − joint) for a revolute joint, z for a prismatic one
        for (zx, zy, zz), (qx, qy, qz), revolute in zip(axes, points, self._revolute_list,
                                                        strict=True):
            if revolute:
                lx, ly, lz = x - qx, y - qy, z - qz
                columns.append((zy * lz - zz * ly, zz * lx - zx * lz, zx * ly - zy * lx))
            else:
                columns.append((zx, zy, zz))
        return np.array((x, y, z)), np.array(columns).T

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
