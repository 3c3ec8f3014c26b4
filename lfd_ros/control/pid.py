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

from lfd_ros.models.inputs import check_nonnegative, check_per_axis, check_vector

FloatArray = NDArray[np.float64]

__all__ = ["PID", "PIDGains", "PIDTerms"]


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
            check_per_axis(name, getattr(self, name), None)
        check_nonnegative("derivative_time_constant", self.derivative_time_constant)
        lower = check_per_axis("output_lower", self.output_lower, None, low=None, finite=False)
        upper = check_per_axis("output_upper", self.output_upper, None, low=None, finite=False)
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
        self._kp = check_per_axis("kp", gains.kp, n_dims)
        self._ki = check_per_axis("ki", gains.ki, n_dims)
        self._kd = check_per_axis("kd", gains.kd, n_dims)
        self._lower = check_per_axis("output_lower", gains.output_lower, n_dims, low=None,
                                     finite=False)
        self._upper = check_per_axis("output_upper", gains.output_upper, n_dims, low=None,
                                     finite=False)
        #: The integrator state I (D,), output units.
        self.integral = np.zeros(n_dims)
        self._previous: FloatArray | None = None
        self._derivative = np.zeros(n_dims)
        #: Which axes were clipped by the output limits on the last update (D,).
        self.saturated = np.zeros(n_dims, dtype=bool)
        zero = np.zeros(n_dims)
        #: The terms of the last update.
        self.terms = PIDTerms(zero, zero, zero, zero)

    def reset(self, integral: ArrayLike | None = None) -> None:
        """Forget the past: the integrator (to ``integral`` (D,), default zero), the previous
        measurement and the filtered derivative."""
        self.integral = (np.zeros(self.n_dims) if integral is None
                         else check_vector("integral", integral, self.n_dims))
        self._previous = None
        self._derivative = np.zeros(self.n_dims)
        self.saturated = np.zeros(self.n_dims, dtype=bool)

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
        r = check_vector("reference", reference, self.n_dims, copy=False)
        y = check_vector("measurement", measurement, self.n_dims, copy=False)
        u_ff = (np.zeros(self.n_dims) if feedforward is None
                else check_vector("feedforward", feedforward, self.n_dims))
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
