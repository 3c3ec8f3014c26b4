"""Master → slave mapping between two different manipulators, for tele-cooperative
demonstration (ROS-free): the slave's reference from the master's state, and the way
back, from slave forces to the master, for force feedback.

**Joint space** (:class:`JointMapping`; master with M joints, slave with N, M ≠ N
allowed). Slave joint i follows master joint ``j(i)``, or none (it holds its offset)::

    q_s,i = clip(σ_i · c_i · q_m,j(i) + o_i,  lower_i, upper_i)      (rad)
    q̇_s,i = σ_i · c_i · q̇_m,j(i)                                     (rad/s)

with sign σ_i = ±1, scale c_i > 0 and offset o_i. In matrix form ``q_s = clip(A q_m + o)``
with ``A`` (N, M), ``A[i, j(i)] = σ_i c_i`` and zero elsewhere. Slave efforts (or slave
joint errors weighted as efforts) go back to the master by the transpose,
``τ_m = Aᵀ τ_s`` (N m): the map that keeps power, ``τ_m · q̇_m = τ_s · q̇_s``. A master
joint no slave joint follows gets no feedback.

**Task space** (:class:`PoseMapping`). Master pose ``(p_m, q_m)`` in the master's base,
slave target in the slave's base, ``R`` (quaternion ``q_R``) the rotation of the master
base seen from the slave base, ``S = diag(s)`` the position scaling, ``t`` the offset::

    p_s = clip(R S p_m + t,  workspace_lower, workspace_upper)       (m)
    q_s = q_R ⊗ q_m ⊗ q_tool         orientation "pass"
    q_s = q_fixed                    orientation "fixed"
    (none)                           orientation "ignore"

Quaternions are ``(x, y, z, w)``, Hamilton product. Forces go back by the transpose of
the linear part, ``f_m = (R S)ᵀ f_s = S Rᵀ f_s`` (so a motion scaled up by s is felt s
times stronger: power is kept), torques by ``τ_m = Rᵀ τ_s`` in the "pass" mode (and are
zero otherwise: the orientations are not coupled).

Every input is checked: a wrong shape or a NaN/inf raises ValueError naming the argument,
so nothing non-finite leaves these functions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.inputs import check_per_axis, check_vector

FloatArray = NDArray[np.float64]

__all__ = ["ORIENTATION_MODES", "JointMapping", "PoseMapping", "PoseTarget", "quaternion_multiply",
           "rotation_matrix"]

ORIENTATION_MODES = ("pass", "fixed", "ignore")


def _finite_vector(name: str, value: ArrayLike, size: int) -> FloatArray:
    """``value`` as a float vector (size,), or ValueError naming ``name`` (and the index of
    the first NaN/inf)."""
    return check_vector(name, check_per_axis(name, value, None, low=None), size, copy=False)


def _checked(name: str, result: FloatArray) -> FloatArray:
    """``result`` if finite; else ValueError (finite but huge inputs overflowed)."""
    if not np.isfinite(result).all():
        raise ValueError(f"{name} overflowed: the inputs are too large")
    return result


def _unit_quaternion(name: str, value: ArrayLike) -> FloatArray:
    """``value`` (4,) (x, y, z, w) normalised, or ValueError naming ``name``."""
    quaternion = _finite_vector(name, value, 4)
    norm = float(np.linalg.norm(quaternion))
    if norm < 1e-9:
        raise ValueError(f"{name} = {quaternion.tolist()}: a zero quaternion is no rotation")
    return quaternion / norm


def quaternion_multiply(left: FloatArray, right: FloatArray) -> FloatArray:
    """Hamilton product ``left ⊗ right`` of quaternions (4,) in (x, y, z, w) order."""
    x1, y1, z1, w1 = left
    x2, y2, z2, w2 = right
    return np.array([
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    ])


def rotation_matrix(quaternion: FloatArray) -> FloatArray:
    """Rotation matrix (3, 3) of a unit quaternion (4,) (x, y, z, w): ``R v = q v q*``."""
    x, y, z, w = quaternion
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


@dataclass(frozen=True)
class JointMapping:
    """Joint-space master → slave map (see the module docstring).

    Attributes
    ----------
    n_master_joints : int
        M, the master's joint count.
    master_index : sequence of (int or None), length N
        Per slave joint, the master joint it follows (0 ≤ j < M), or None: the slave joint
        holds its offset. N is the slave's joint count; a master joint may drive several
        slave joints.
    sign : float or sequence of float (N,)
        σ_i, +1 or −1.
    scale : float or sequence of float (N,)
        c_i > 0, slave rad per master rad.
    offset : float or sequence of float (N,)
        o_i, rad (the slave position when the master joint is at zero).
    lower, upper : float or sequence of float (N,)
        Slave joint limits, rad (``-inf`` / ``inf``: none); ``lower ≤ upper``.

    Raises
    ------
    ValueError
        On a bad size or value, naming the field and the index, e.g.
        ``master_index[3] = 9: the master has 6 joints``.
    """

    n_master_joints: int
    master_index: Sequence[int | None]
    sign: float | Sequence[float] = 1.0
    scale: float | Sequence[float] = 1.0
    offset: float | Sequence[float] = 0.0
    lower: float | Sequence[float] = -math.inf
    upper: float | Sequence[float] = math.inf
    _matrix: FloatArray = field(init=False, repr=False, compare=False)
    _offset: FloatArray = field(init=False, repr=False, compare=False)
    _lower: FloatArray = field(init=False, repr=False, compare=False)
    _upper: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n_master = self.n_master_joints
        if isinstance(n_master, bool) or not isinstance(n_master, (int, np.integer)) \
                or n_master < 1:
            raise ValueError(f"n_master_joints must be an integer >= 1, got {n_master!r}")
        indices = tuple(self.master_index)
        object.__setattr__(self, "master_index", indices)  # a tuple: hashable, not shared
        n_slave = len(indices)
        if n_slave < 1:
            raise ValueError("master_index must have one entry per slave joint, got none")
        for i, index in enumerate(indices):
            if index is None:
                continue
            if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
                raise ValueError(f"master_index[{i}] = {index!r}: must be an integer or None")
            if not 0 <= index < n_master:
                raise ValueError(f"master_index[{i}] = {index}: the master has {n_master} "
                                 "joints")
        sign = check_per_axis("sign", self.sign, n_slave, low=None)
        scale = check_per_axis("scale", self.scale, n_slave, low_open=True)
        offset = check_per_axis("offset", self.offset, n_slave, low=None)
        lower = check_per_axis("lower", self.lower, n_slave, low=None, finite=False)
        upper = check_per_axis("upper", self.upper, n_slave, low=None, finite=False)
        for i in range(n_slave):
            if sign[i] not in (1.0, -1.0):
                raise ValueError(f"sign[{i}] = {sign[i]}: must be +1 or -1")
            if lower[i] == math.inf or upper[i] == -math.inf:
                raise ValueError(f"lower[{i}] = {lower[i]}, upper[{i}] = {upper[i]}: limits "
                                 "must be numbers (-inf/inf for none)")
            if lower[i] > upper[i]:
                raise ValueError(f"lower[{i}] = {lower[i]} > upper[{i}] = {upper[i]}")
        matrix = np.zeros((n_slave, n_master))
        for i, index in enumerate(indices):
            if index is not None:
                matrix[i, index] = sign[i] * scale[i]
        object.__setattr__(self, "_matrix", matrix)
        object.__setattr__(self, "_offset", offset)
        object.__setattr__(self, "_lower", lower)
        object.__setattr__(self, "_upper", upper)

    @classmethod
    def from_names(cls, master_joints: Sequence[str], slave_joints: Sequence[str],
                   sources: dict[str, str | None], **per_joint: float | Sequence[float]
                   ) -> JointMapping:
        """A mapping given by joint names.

        Parameters
        ----------
        master_joints, slave_joints : sequence of str
            The two arms' joint names, in their state order.
        sources : dict
            Slave joint name → the master joint name it follows (None: held). Every slave
            joint must be a key.
        **per_joint
            ``sign``, ``scale``, ``offset``, ``lower``, ``upper`` as in the class, in the
            order of ``slave_joints``.

        Raises
        ------
        ValueError
            An unknown name (the message lists the known ones) or a slave joint without
            a source entry.
        """
        master_position = {name: j for j, name in enumerate(master_joints)}
        unknown = sorted(set(sources) - set(slave_joints))
        if unknown:
            raise ValueError(f"slave joint {unknown[0]!r} is not a slave joint (slave joints: "
                             f"{', '.join(slave_joints)})")
        indices: list[int | None] = []
        for name in slave_joints:
            if name not in sources:
                raise ValueError(f"slave joint {name!r} has no source (a master joint name "
                                 "or None)")
            source = sources[name]
            if source is not None and source not in master_position:
                raise ValueError(f"slave joint {name!r} follows {source!r}, which is not a "
                                 f"master joint (master joints: {', '.join(master_joints)})")
            indices.append(None if source is None else master_position[source])
        return cls(len(master_joints), tuple(indices), **per_joint)  # type: ignore[arg-type]

    @property
    def n_slave_joints(self) -> int:
        """N, the slave's joint count."""
        return int(self._matrix.shape[0])

    @property
    def matrix(self) -> FloatArray:
        """``A`` (N, M): ``A[i, j(i)] = σ_i c_i`` (a copy)."""
        return self._matrix.copy()

    @property
    def limits(self) -> tuple[FloatArray, FloatArray]:
        """Slave joint limits ``(lower, upper)``, each (N,), rad (copies)."""
        return self._lower.copy(), self._upper.copy()

    def map(self, master_positions: ArrayLike) -> FloatArray:
        """Slave reference ``q_s = clip(A q_m + o, lower, upper)`` (N,), rad, from the
        master positions ``q_m`` (M,), rad."""
        q_master = _finite_vector("master_positions", master_positions, self.n_master_joints)
        return _checked("the slave reference", np.clip(self._matrix @ q_master + self._offset,
                                                       self._lower, self._upper))

    def map_velocity(self, master_velocities: ArrayLike) -> FloatArray:
        """Slave reference velocity ``q̇_s = A q̇_m`` (N,), rad/s, from ``q̇_m`` (M,), rad/s
        (held joints: zero). The limits are the slave controller's to respect."""
        v_master = _finite_vector("master_velocities", master_velocities,
                                  self.n_master_joints)
        return _checked("the slave velocity", self._matrix @ v_master)

    def at_limit(self, slave_positions: ArrayLike) -> NDArray[np.bool_]:
        """Which slave joints (N,) sit at (or beyond) a limit."""
        q_slave = _finite_vector("slave_positions", slave_positions, self.n_slave_joints)
        return (q_slave <= self._lower) | (q_slave >= self._upper)

    def to_master(self, slave_values: ArrayLike) -> FloatArray:
        """Slave joint efforts (or an effort-weighted slave error) (N,) in master joint
        space: ``τ_m = Aᵀ τ_s`` (M,). A master joint no slave joint follows gets zero."""
        values = _finite_vector("slave_values", slave_values, self.n_slave_joints)
        return _checked("the master effort", self._matrix.T @ values)


class PoseTarget(NamedTuple):
    """A slave pose target from :meth:`PoseMapping.map`.

    Attributes
    ----------
    position : ndarray, shape (3,)
        ``p_s`` in the slave base, m (inside the workspace box).
    orientation : ndarray, shape (4,) or None
        ``q_s`` (x, y, z, w), unit; None in the "ignore" mode.
    clipped : bool
        True when the workspace box changed the position.
    """

    position: FloatArray
    orientation: FloatArray | None
    clipped: bool


@dataclass(frozen=True)
class PoseMapping:
    """Task-space master → slave map (see the module docstring).

    Attributes
    ----------
    position_scale : float or array_like (3,)
        s > 0, slave m per master m, per master axis.
    rotation : array_like (4,)
        ``q_R`` (x, y, z, w): the master base's orientation in the slave base.
    translation : array_like (3,)
        ``t``, m: where the master origin lands in the slave base.
    workspace_lower, workspace_upper : array_like (3,)
        Box the slave target is clipped to, in the slave base, m (``±inf``: free).
    orientation : str
        "pass", "fixed" or "ignore".
    fixed_orientation : array_like (4,)
        ``q_fixed`` for the "fixed" mode.
    tool_rotation : array_like (4,)
        ``q_tool``: the slave tool frame seen from the master's (the two end effectors'
        axes may differ), applied on the right in the "pass" mode.
    """

    position_scale: float | ArrayLike = 1.0
    rotation: ArrayLike = (0.0, 0.0, 0.0, 1.0)
    translation: ArrayLike = (0.0, 0.0, 0.0)
    workspace_lower: ArrayLike = (-math.inf, -math.inf, -math.inf)
    workspace_upper: ArrayLike = (math.inf, math.inf, math.inf)
    orientation: str = "pass"
    fixed_orientation: ArrayLike = (0.0, 0.0, 0.0, 1.0)
    tool_rotation: ArrayLike = (0.0, 0.0, 0.0, 1.0)
    _scale: FloatArray = field(init=False, repr=False, compare=False)
    _rotation: FloatArray = field(init=False, repr=False, compare=False)
    _quaternion: FloatArray = field(init=False, repr=False, compare=False)
    _translation: FloatArray = field(init=False, repr=False, compare=False)
    _lower: FloatArray = field(init=False, repr=False, compare=False)
    _upper: FloatArray = field(init=False, repr=False, compare=False)
    _fixed: FloatArray = field(init=False, repr=False, compare=False)
    _tool: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        scale = check_per_axis("position_scale", self.position_scale, 3, low_open=True)
        if self.orientation not in ORIENTATION_MODES:
            raise ValueError(f"orientation = {self.orientation!r}: must be one of "
                             f"{', '.join(ORIENTATION_MODES)}")
        quaternion = _unit_quaternion("rotation", self.rotation)
        translation = _finite_vector("translation", self.translation, 3)
        lower = np.asarray(self.workspace_lower, dtype=np.float64)
        upper = np.asarray(self.workspace_upper, dtype=np.float64)
        for name, bound in (("workspace_lower", lower), ("workspace_upper", upper)):
            if bound.shape != (3,) or np.isnan(bound).any():
                raise ValueError(f"{name} must be 3 numbers (±inf for free), got "
                                 f"{bound.tolist()}")
        for i in range(3):
            if lower[i] > upper[i]:
                raise ValueError(f"workspace_lower[{i}] = {lower[i]} > workspace_upper[{i}] = "
                                 f"{upper[i]}")
        object.__setattr__(self, "_scale", scale)
        object.__setattr__(self, "_quaternion", quaternion)
        object.__setattr__(self, "_rotation", rotation_matrix(quaternion))
        object.__setattr__(self, "_translation", translation)
        object.__setattr__(self, "_lower", lower.copy())
        object.__setattr__(self, "_upper", upper.copy())
        object.__setattr__(self, "_fixed",
                           _unit_quaternion("fixed_orientation", self.fixed_orientation))
        object.__setattr__(self, "_tool", _unit_quaternion("tool_rotation", self.tool_rotation))

    @property
    def linear_map(self) -> FloatArray:
        """``R S`` (3, 3): master displacement → slave displacement."""
        return self._rotation * self._scale

    def map(self, position: ArrayLike, orientation: ArrayLike | None = None) -> PoseTarget:
        """Slave pose target from the master pose.

        Parameters
        ----------
        position : array_like, shape (3,)
            ``p_m`` in the master base, m.
        orientation : array_like, shape (4,), optional
            ``q_m`` (x, y, z, w), normalised here; required in the "pass" mode only.

        Returns
        -------
        PoseTarget
        """
        p_master = _finite_vector("position", position, 3)
        unclipped = self._rotation @ (self._scale * p_master) + self._translation
        p_slave = _checked("the slave position", np.clip(unclipped, self._lower, self._upper))
        clipped = bool((p_slave != unclipped).any())
        if self.orientation == "ignore":
            return PoseTarget(p_slave, None, clipped)
        if self.orientation == "fixed":
            return PoseTarget(p_slave, self._fixed.copy(), clipped)
        if orientation is None:
            raise ValueError("orientation is required in the 'pass' orientation mode")
        q_master = _unit_quaternion("orientation", orientation)
        q_slave = quaternion_multiply(quaternion_multiply(self._quaternion, q_master),
                                      self._tool)
        return PoseTarget(p_slave, q_slave / np.linalg.norm(q_slave), clipped)

    def map_velocity(self, linear: ArrayLike, angular: ArrayLike | None = None
                     ) -> tuple[FloatArray, FloatArray]:
        """Slave twist from the master twist, both in their bases: ``v_s = R S v_m`` (m/s),
        ``ω_s = R ω_m`` (rad/s) in the "pass" mode, zero otherwise (and when ``angular`` is
        None). Returns ``(v_s, ω_s)``, each (3,)."""
        v_master = _finite_vector("linear", linear, 3)
        v_slave = _checked("the slave velocity", self._rotation @ (self._scale * v_master))
        if self.orientation != "pass" or angular is None:
            return v_slave, np.zeros(3)
        return v_slave, self._rotation @ _finite_vector("angular", angular, 3)

    def to_master_position(self, slave_position: ArrayLike) -> FloatArray:
        """The master position that maps onto ``slave_position`` (3,) (ignoring the
        workspace box): ``p_m = S⁻¹ Rᵀ (p_s − t)``, m — for comparing the two arms in the
        master's space (the coupling error)."""
        p_slave = _finite_vector("slave_position", slave_position, 3)
        return _checked("the master position",
                        (self._rotation.T @ (p_slave - self._translation)) / self._scale)

    def to_master_wrench(self, force: ArrayLike, torque: ArrayLike | None = None
                         ) -> tuple[FloatArray, FloatArray]:
        """A slave wrench (slave base) felt at the master (master base): ``f_m = S Rᵀ f_s``
        (N), ``τ_m = Rᵀ τ_s`` (N m) in the "pass" mode, zero torque otherwise (and when
        ``torque`` is None). Returns ``(f_m, τ_m)``, each (3,)."""
        f_slave = _finite_vector("force", force, 3)
        f_master = _checked("the master force", self._scale * (self._rotation.T @ f_slave))
        if self.orientation != "pass" or torque is None:
            return f_master, np.zeros(3)
        return f_master, self._rotation.T @ _finite_vector("torque", torque, 3)
