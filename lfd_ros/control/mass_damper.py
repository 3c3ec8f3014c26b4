"""A mass–damper plant per joint or Cartesian axis, for simulating effort-driven arms
(ROS-free, simulated time).

Per axis, mass ``m > 0`` (kg, or kg m² for a joint), viscous damping ``b ≥ 0`` (N s/m),
effort ``u`` and external force ``f`` (N, held constant over a step of ``dt`` s)::

    m ẍ = u + f − b ẋ

**Exact discretisation** for the constant input, with ``a = (u + f) / m`` and
``λ = b / m``::

    v⁺ = v e^{−λ dt} + a φ₁,            φ₁ = (1 − e^{−λ dt}) / λ          (→ dt for λ → 0)
    x⁺ = x + v φ₁ + a φ₂,               φ₂ = (dt − φ₁) / λ                 (→ dt²/2)

(``x⁺`` is the integral of ``v`` over the step; φ₁ is computed with ``expm1`` and φ₂ by its
series for small ``λ dt``, so neither loses digits.) The terminal velocity is ``(u + f) /
b``.

**Position limits**: a step that ends beyond ``lower`` / ``upper`` stops at the limit, and
the velocity into the limit is set to zero (an inelastic end stop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.inputs import check_per_axis, check_vector

FloatArray = NDArray[np.float64]

__all__ = ["MassDamper", "MassDamperSettings", "MassDamperState"]


@dataclass(frozen=True)
class MassDamperSettings:
    """Parameters of :class:`MassDamper`; scalars apply to every axis.

    Attributes
    ----------
    mass : float or array_like (D,)
        m > 0, kg (kg m² for joints).
    damping : float or array_like (D,)
        b ≥ 0, N s/m (N m s/rad).
    lower, upper : float or array_like (D,)
        Position limits (``-inf`` / ``inf``: none), ``lower ≤ upper``.
    """

    mass: float | ArrayLike = 1.0
    damping: float | ArrayLike = 0.0
    lower: float | ArrayLike = -math.inf
    upper: float | ArrayLike = math.inf

    def __post_init__(self) -> None:
        check_per_axis("mass", self.mass, None, low_open=True)
        check_per_axis("damping", self.damping, None)
        check_per_axis("lower", self.lower, None, low=None, finite=False)
        check_per_axis("upper", self.upper, None, low=None, finite=False)


class MassDamperState(NamedTuple):
    """``position`` (D,) and ``velocity`` (D,) (copies)."""

    position: FloatArray
    velocity: FloatArray


class MassDamper:
    """The plant of the module docstring, D axes.

    Parameters
    ----------
    settings : MassDamperSettings
    position : array_like, shape (D,)
        Initial position, inside the limits.
    velocity : array_like, shape (D,), optional
        Initial velocity (default zero).
    """

    def __init__(self, settings: MassDamperSettings, position: ArrayLike,
                 velocity: ArrayLike | None = None) -> None:
        start = np.asarray(position, dtype=np.float64)
        if start.ndim != 1 or start.size < 1:
            raise ValueError(f"position must be a vector, got shape {start.shape}")
        n_dims = start.size
        self.n_dims = n_dims
        self.settings = settings
        self._mass = check_per_axis("mass", settings.mass, n_dims, low_open=True)
        self._damping = check_per_axis("damping", settings.damping, n_dims)
        self._lower = check_per_axis("lower", settings.lower, n_dims, low=None, finite=False)
        self._upper = check_per_axis("upper", settings.upper, n_dims, low=None, finite=False)
        bad = np.flatnonzero(self._lower > self._upper)
        if bad.size:
            raise ValueError(f"lower[{bad[0]}] = {self._lower[bad[0]]} > upper[{bad[0]}] = "
                             f"{self._upper[bad[0]]}")
        self._position = check_vector("position", start, n_dims)
        outside = np.flatnonzero((self._position < self._lower)
                                 | (self._position > self._upper))
        if outside.size:
            raise ValueError(f"position[{outside[0]}] = {self._position[outside[0]]} is "
                             "outside the limits")
        self._velocity = (np.zeros(n_dims) if velocity is None
                          else check_vector("velocity", velocity, n_dims))
        #: Simulated time, s (the sum of the steps).
        self.time = 0.0

    @property
    def state(self) -> MassDamperState:
        """Current position and velocity."""
        return MassDamperState(self._position.copy(), self._velocity.copy())

    @property
    def position(self) -> FloatArray:
        """Current position (D,) (a copy)."""
        return self._position.copy()

    @property
    def velocity(self) -> FloatArray:
        """Current velocity (D,) (a copy)."""
        return self._velocity.copy()

    def step(self, effort: ArrayLike | None, external_force: ArrayLike | None,
             dt: float) -> MassDamperState:
        """Advance ``dt`` s with ``effort`` (D,) and ``external_force`` (D,) (None: zero)
        held constant; returns the new state.

        Raises
        ------
        ValueError
            ``dt`` not a finite number > 0, or an input of the wrong shape or with NaN/inf;
            the state is left unchanged.
        """
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        n_dims = self.n_dims
        effort_total = (np.zeros(n_dims) if effort is None
                        else check_vector("effort", effort, n_dims, copy=False))
        force_total = (np.zeros(n_dims) if external_force is None
                       else check_vector("external_force", external_force, n_dims, copy=False))
        with np.errstate(over="ignore", invalid="ignore"):  # checked below
            acceleration = (effort_total + force_total) / self._mass
            rate = self._damping / self._mass  # λ, 1/s
            rate_dt = rate * dt
            small = rate_dt < 1e-4
            safe_rate = np.where(small, 1.0, rate)
            phi1 = np.where(small, dt * (1.0 - rate_dt / 2.0 + rate_dt**2 / 6.0),
                            -np.expm1(-rate_dt) / safe_rate)
            phi2 = np.where(small, dt * dt * (0.5 - rate_dt / 6.0 + rate_dt**2 / 24.0),
                            (dt - phi1) / safe_rate)
            velocity = self._velocity * np.exp(-rate_dt) + acceleration * phi1
            position = self._position + self._velocity * phi1 + acceleration * phi2
        if not (np.isfinite(position).all() and np.isfinite(velocity).all()):
            raise ValueError("the mass-damper state overflowed (effort or dt too large)")
        above = position >= self._upper
        below = position <= self._lower
        position = np.clip(position, self._lower, self._upper)
        velocity = np.where((above & (velocity > 0)) | (below & (velocity < 0)), 0.0, velocity)
        self._position, self._velocity = position, velocity
        self.time += float(dt)
        return self.state
