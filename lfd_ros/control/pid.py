"""A PID controller per axis (vector form) for the slave's tracking loop (ROS-free).

Per axis, with error ``e = r − y`` (reference r, measurement y), tick ``dt`` (s) and an
optional feedforward ``u_ff``::

    P = k_p e
    I ← I + k_i e dt                          (the integral of k_i e, so a gain change
                                               does not bump the output)
    ḋ τ + d = ẏ   →   d ← (τ d + (y − y_prev)) / (τ + dt)     (backward Euler; τ = 0: Δy/dt)
    D = −k_d d                                (derivative on the *measurement*: a step of
                                               the reference gives no derivative kick)
    u = clip(u_ff + P + I + D,  lower, upper)

**Anti-windup: conditional integration (clamping).** Where the output would pass a
limit and the increment ``k_i e dt`` pushes it further that way, the integrator is only
allowed to grow up to the value that just reaches the limit, and never beyond its
previous value: per axis, for an increment > 0, ``I ← max(I, min(I + k_i e dt, upper −
u_ff − P − D))`` (mirrored for < 0 and the lower limit). So the integrator never grows
while the output saturates in the same direction, and when the error reverses the
output leaves saturation at once. ``anti_windup=False`` integrates unconditionally (to
compare).

The first update after construction or :meth:`PID.reset` has no previous measurement:
its derivative term is zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = ["PID", "PIDGains", "PIDTerms"]


def _gain_vector(name: str, value: float | ArrayLike, n_dims: int) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    try:
        array = np.broadcast_to(array, (n_dims,)).copy()
    except ValueError as err:
        raise ValueError(f"{name} must be a number or {n_dims} numbers, got shape "
                         f"{array.shape}") from err
    bad = np.flatnonzero(~(np.isfinite(array) & (array >= 0)))
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}] = {array[bad[0]]}: must be a finite number >= 0")
    return array


@dataclass(frozen=True)
class PIDGains:
    """Gains and limits of :class:`PID`; scalars apply to every axis.

    Attributes
    ----------
    kp : float or array_like (D,)
        Proportional gain ≥ 0, output units per unit of error.
    ki : float or array_like (D,)
        Integral gain ≥ 0, output units per (unit of error · s).
    kd : float or array_like (D,)
        Derivative gain ≥ 0, output units per (unit of measurement / s).
    derivative_time_constant : float
        τ ≥ 0, s, of the first-order filter on the measured derivative (0: none).
    output_lower, output_upper : float or array_like (D,)
        Output limits (``-inf`` / ``inf``: none), ``lower ≤ upper``.
    anti_windup : bool
        Conditional integration (True) or plain integration (False).
    """

    kp: float | ArrayLike = 0.0
    ki: float | ArrayLike = 0.0
    kd: float | ArrayLike = 0.0
    derivative_time_constant: float = 0.0
    output_lower: float | ArrayLike = -math.inf
    output_upper: float | ArrayLike = math.inf
    anti_windup: bool = True

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            array = np.asarray(getattr(self, name), dtype=np.float64)
            bad = np.flatnonzero(~(np.isfinite(array) & (array >= 0)).ravel())
            if bad.size:
                raise ValueError(f"{name} must be finite numbers >= 0, got "
                                 f"{array.ravel()[bad[0]]}")
        tau = self.derivative_time_constant
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"derivative_time_constant must be a finite number >= 0, got "
                             f"{tau!r}")
        lower = np.asarray(self.output_lower, dtype=np.float64)
        upper = np.asarray(self.output_upper, dtype=np.float64)
        if np.isnan(lower).any() or np.isnan(upper).any():
            raise ValueError("output_lower and output_upper must be numbers (±inf: none)")
        try:
            crossed = bool((lower > upper).any())
        except ValueError as err:
            raise ValueError(f"output_lower {lower.tolist()} and output_upper "
                             f"{upper.tolist()} differ in size") from err
        if crossed:
            raise ValueError(f"output_lower {lower.tolist()} exceeds output_upper "
                             f"{upper.tolist()}")


class PIDTerms(NamedTuple):
    """The parts of the last output, each (D,), output units (before the clip)."""

    proportional: FloatArray
    integral: FloatArray
    derivative: FloatArray
    feedforward: FloatArray


class PID:
    """The controller of the module docstring for D axes.

    Parameters
    ----------
    gains : PIDGains
    n_dims : int
        D.
    """

    def __init__(self, gains: PIDGains, n_dims: int) -> None:
        if n_dims < 1:
            raise ValueError(f"n_dims must be >= 1, got {n_dims}")
        self.n_dims = n_dims
        self.gains = gains
        self._kp = _gain_vector("kp", gains.kp, n_dims)
        self._ki = _gain_vector("ki", gains.ki, n_dims)
        self._kd = _gain_vector("kd", gains.kd, n_dims)
        self._lower = self._limit("output_lower", gains.output_lower)
        self._upper = self._limit("output_upper", gains.output_upper)
        #: The integrator state I (D,), output units.
        self.integral = np.zeros(n_dims)
        self._previous: FloatArray | None = None
        self._derivative = np.zeros(n_dims)
        #: Which axes were clipped by the output limits on the last update (D,).
        self.saturated = np.zeros(n_dims, dtype=bool)
        zero = np.zeros(n_dims)
        #: The terms of the last update.
        self.terms = PIDTerms(zero, zero, zero, zero)

    def _limit(self, name: str, value: float | ArrayLike) -> FloatArray:
        array = np.asarray(value, dtype=np.float64)
        try:
            return np.broadcast_to(array, (self.n_dims,)).copy()
        except ValueError as err:
            raise ValueError(f"{name} must be a number or {self.n_dims} numbers, got shape "
                             f"{array.shape}") from err

    def reset(self, integral: ArrayLike | None = None) -> None:
        """Forget the past: the integrator (to ``integral`` (D,), default zero), the previous
        measurement and the filtered derivative."""
        self.integral = (np.zeros(self.n_dims) if integral is None
                         else self._vector("integral", integral).copy())
        self._previous = None
        self._derivative = np.zeros(self.n_dims)
        self.saturated = np.zeros(self.n_dims, dtype=bool)

    def _vector(self, name: str, value: ArrayLike) -> FloatArray:
        array = np.asarray(value, dtype=np.float64)
        if array.shape != (self.n_dims,):
            raise ValueError(f"{name} must have shape ({self.n_dims},), got {array.shape}")
        if not np.isfinite(array).all():
            raise ValueError(f"{name} has NaN/inf: {array.tolist()}")
        return array

    def update(self, reference: ArrayLike, measurement: ArrayLike, dt: float,
               feedforward: ArrayLike | None = None) -> FloatArray:
        """One tick: the output (D,) for ``reference`` (D,) and ``measurement`` (D,) after
        ``dt`` s since the last update, with an optional ``feedforward`` (D,) added inside
        the limits (e.g. the mapped master velocity for a velocity output).

        Raises
        ------
        ValueError
            ``dt`` not a finite number > 0, or an input of the wrong shape or with
            NaN/inf (naming it); the controller's state is left unchanged.
        """
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        r = self._vector("reference", reference)
        y = self._vector("measurement", measurement)
        u_ff = (np.zeros(self.n_dims) if feedforward is None
                else self._vector("feedforward", feedforward))
        tau = self.gains.derivative_time_constant
        if self._previous is None:
            derivative = np.zeros(self.n_dims)
        else:
            derivative = (tau * self._derivative + (y - self._previous)) / (tau + dt)
        error = r - y
        proportional = self._kp * error
        damping = -self._kd * derivative
        increment = self._ki * error * dt
        candidate = self.integral + increment
        if self.gains.anti_windup:
            rest = u_ff + proportional + damping
            room_up = self._upper - rest  # the integral that just reaches the upper limit
            room_down = self._lower - rest
            integral = np.where(
                increment > 0, np.maximum(self.integral, np.minimum(candidate, room_up)),
                np.where(increment < 0,
                         np.minimum(self.integral, np.maximum(candidate, room_down)),
                         self.integral))
        else:
            integral = candidate
        unclipped = u_ff + proportional + integral + damping
        output = np.clip(unclipped, self._lower, self._upper)
        if not np.isfinite(output).all():  # only huge gains × huge errors
            raise ValueError(f"the PID output overflowed (error {error.tolist()})")
        self.integral = integral
        self._previous = y.copy()
        self._derivative = derivative
        self.saturated = output != unclipped
        self.terms = PIDTerms(proportional, integral.copy(), damping, u_ff)
        return output
