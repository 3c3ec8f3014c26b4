"""Impedance and admittance laws for robotic assistance along a reference (ROS-free).

**Impedance** (effort output), D axes (Cartesian, N and m; or joints, N m and rad)::

    F = sat( g · [ K(t) (x_ref − x) + D(t) (ẋ_ref − ẋ) ] )

with the stiffness ``K(t)`` (N/m) and damping ``D(t)`` (N s/m) given per call (a learned
assistance varies them along the task), each a scalar, one value per axis (D,) or a
full symmetric positive semi-definite matrix (D, D); ``g ∈ [0, 1]`` the
``assistance_gain`` (0: no help at all, exactly zero force; fading the help as the user
improves). ``sat`` scales the whole vector by one factor ``min(1, F_max / ‖F‖,
min_i F_max,i / |F_i|)``, so the force keeps its direction.

**Admittance** (velocity output, for a velocity-controlled robot)::

    v = sat( D_adm⁻¹ F ),    D_adm = diag(d_adm) > 0   (N s/m)

the velocity with which a damper ``D_adm`` would yield to ``F``, saturated the same way.

Inputs are checked: a wrong shape or a NaN/inf raises ValueError naming the argument.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.inputs import check_limit, check_per_axis, check_vector

FloatArray = NDArray[np.float64]

__all__ = [
    "AdmittanceOutput",
    "AdmittanceSettings",
    "ImpedanceOutput",
    "ImpedanceSettings",
    "admittance_velocity",
    "gain_matrix",
    "impedance_force",
    "nearest_positive_semidefinite",
    "saturate",
]


def gain_matrix(name: str, value: float | ArrayLike, n_dims: int) -> FloatArray:
    """A stiffness or damping as a symmetric positive semi-definite matrix (D, D).

    Parameters
    ----------
    name : str
        For the error message.
    value : float, array_like (D,) or array_like (D, D)
        ``k`` (``k I``), per-axis values (``diag``) ≥ 0, or a full matrix (symmetric up to
        rounding, eigenvalues ≥ 0 up to rounding).
    n_dims : int
        D.

    Raises
    ------
    ValueError
        A negative, non-finite, non-symmetric or indefinite value, naming ``name``.
    """
    array = np.asarray(value, dtype=np.float64)
    if not np.isfinite(array).all():
        raise ValueError(f"{name} has NaN/inf: {array.tolist()}")
    if array.ndim == 0 or array.shape == (n_dims,):
        return np.diag(check_per_axis(name, array, n_dims))
    if array.shape != (n_dims, n_dims):
        raise ValueError(f"{name} must be a number, ({n_dims},) or ({n_dims}, {n_dims}), "
                         f"got shape {array.shape}")
    size = max(1.0, float(np.abs(array).max()))
    if not np.allclose(array, array.T, rtol=0.0, atol=1e-9 * size):
        raise ValueError(f"{name} must be a symmetric matrix")
    symmetric = 0.5 * (array + array.T)
    lowest = float(np.linalg.eigvalsh(symmetric).min())
    if lowest < -1e-9 * size:
        raise ValueError(f"{name} must be positive semi-definite (its lowest eigenvalue is "
                         f"{lowest:.3g})")
    return symmetric


def nearest_positive_semidefinite(matrix: ArrayLike) -> FloatArray:
    """The symmetric positive semi-definite matrix (D, D) nearest to ``matrix`` (D, D) in
    the Frobenius norm: the symmetric part with its negative eigenvalues set to zero (for
    a stiffness that regression returned slightly indefinite)."""
    array = np.asarray(matrix, dtype=np.float64)
    if array.ndim != 2 or array.shape[0] != array.shape[1]:
        raise ValueError(f"matrix must be square, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError("matrix has NaN/inf")
    values, vectors = np.linalg.eigh(0.5 * (array + array.T))
    return (vectors * np.maximum(values, 0.0)) @ vectors.T


def saturate(vector: FloatArray, max_norm: float | None = None,
             max_per_axis: float | ArrayLike | None = None) -> tuple[FloatArray, bool]:
    """``vector`` (D,) scaled by ``min(1, max_norm / ‖v‖, min_i max_i / |v_i|)`` (one
    factor: the direction is kept); returns ``(scaled, whether it was scaled)``."""
    ratio = 0.0
    if max_norm is not None:
        ratio = float(np.linalg.norm(vector)) / max_norm
    if max_per_axis is not None:
        bound = np.broadcast_to(np.asarray(max_per_axis, dtype=np.float64), vector.shape)
        ratio = max(ratio, float(np.max(np.abs(vector) / bound)))
    if ratio > 1.0:
        return vector / ratio, True
    return vector, False


@dataclass(frozen=True)
class ImpedanceSettings:
    """Gain and limits of :func:`impedance_force`.

    Attributes
    ----------
    assistance_gain : float
        g in [0, 1].
    max_force : float, optional
        Limit on ‖F‖, N (None: none).
    max_force_per_axis : float or array_like (D,), optional
        Limit on each |F_i|, N (None: none).
    """

    assistance_gain: float = 1.0
    max_force: float | None = None
    max_force_per_axis: float | ArrayLike | None = None

    def __post_init__(self) -> None:
        gain = self.assistance_gain
        if not (isinstance(gain, (int, float, np.floating)) and 0.0 <= gain <= 1.0):
            raise ValueError(f"assistance_gain must be in [0, 1], got {gain!r}")
        check_limit("max_force", self.max_force)
        check_limit("max_force_per_axis", self.max_force_per_axis)


class ImpedanceOutput(NamedTuple):
    """``force`` (D,), N (finite), and whether the limits ``saturated`` it."""

    force: FloatArray
    saturated: bool


def impedance_force(settings: ImpedanceSettings, reference: ArrayLike,
                    reference_velocity: ArrayLike, position: ArrayLike, velocity: ArrayLike,
                    stiffness: float | ArrayLike, damping: float | ArrayLike
                    ) -> ImpedanceOutput:
    """The assistance force of the module docstring.

    Parameters
    ----------
    settings : ImpedanceSettings
    reference, reference_velocity : array_like, shape (D,)
        ``x_ref`` (m) and ``ẋ_ref`` (m/s).
    position, velocity : array_like, shape (D,)
        The measured ``x`` and ``ẋ``.
    stiffness : float, array_like (D,) or (D, D)
        ``K(t)`` ≥ 0, N/m.
    damping : float, array_like (D,) or (D, D)
        ``D(t)`` ≥ 0, N s/m.

    Returns
    -------
    ImpedanceOutput
    """
    x = np.asarray(position, dtype=np.float64)
    n_dims = x.size if x.ndim == 1 else -1
    if n_dims < 1:
        raise ValueError(f"position must be a vector, got shape {x.shape}")
    x = check_vector("position", x, n_dims, copy=False)
    x_ref = check_vector("reference", reference, n_dims, copy=False)
    v_ref = check_vector("reference_velocity", reference_velocity, n_dims, copy=False)
    v = check_vector("velocity", velocity, n_dims, copy=False)
    k = gain_matrix("stiffness", stiffness, n_dims)
    d = gain_matrix("damping", damping, n_dims)
    if settings.assistance_gain == 0.0:
        return ImpedanceOutput(np.zeros(n_dims), False)
    force = settings.assistance_gain * (k @ (x_ref - x) + d @ (v_ref - v))
    if not np.isfinite(force).all():
        raise ValueError("the impedance force overflowed")
    force, saturated = saturate(force, settings.max_force, settings.max_force_per_axis)
    return ImpedanceOutput(force, saturated)


@dataclass(frozen=True)
class AdmittanceSettings:
    """Parameters of :func:`admittance_velocity`.

    Attributes
    ----------
    damping : float or array_like (D,)
        d_adm > 0, N s/m (N m s/rad for joints).
    max_velocity : float, optional
        Limit on ‖v‖, m/s (None: none).
    max_velocity_per_axis : float or array_like (D,), optional
        Limit on each |v_i| (None: none).
    """

    damping: float | ArrayLike
    max_velocity: float | None = None
    max_velocity_per_axis: float | ArrayLike | None = None

    def __post_init__(self) -> None:
        check_per_axis("damping", self.damping, None, low_open=True)
        check_limit("max_velocity", self.max_velocity)
        check_limit("max_velocity_per_axis", self.max_velocity_per_axis)


class AdmittanceOutput(NamedTuple):
    """``velocity`` (D,) to command (finite), and whether the limits ``saturated`` it."""

    velocity: FloatArray
    saturated: bool


def admittance_velocity(settings: AdmittanceSettings, force: ArrayLike) -> AdmittanceOutput:
    """``v = sat(D_adm⁻¹ F)`` (D,) for a force ``F`` (D,), N (see the module docstring)."""
    f = np.asarray(force, dtype=np.float64)
    if f.ndim != 1 or f.size < 1:
        raise ValueError(f"force must be a vector, got shape {f.shape}")
    f = check_vector("force", f, f.size, copy=False)
    damping = check_per_axis("damping", settings.damping, f.size, low_open=True)
    velocity, saturated = saturate(f / damping, settings.max_velocity,
                                   settings.max_velocity_per_axis)
    return AdmittanceOutput(velocity, saturated)
