"""Exact discretisation of the DMP transformation system.

Both DMP formulations are, per dimension, the same linear time-invariant spring–damper
driven through a moving attractor ``e(t)``::

    τ² ÿ = K (e(t) − y) − D τ ẏ          (K = α_z β_z, D = α_z)

* Ijspeert et al. 2013: ``e = g + f(x) / K``, ``f(x) = (Σ ψ_i w_i / Σ ψ_i) x (g − y0)``;
* Hoffmann / Pastor et al. 2009: ``e = g − (g − y0) x + f(x)``, ``f(x) = Σ ψ_i w_i / Σ ψ_i · x``.

With ``s = (y, ẏ)`` and ``A = [[0, 1], [−K/τ², −D/τ]]``, holding ``e`` piecewise linear
between samples (first-order hold) gives the exact recurrence over a step of ``h`` s::

    s_{k+1} = Φ s_k + G0 e_k + G1 e_{k+1},   Φ = exp(A h)

It follows from the ramp's particular solution ``y_p = e(t) − ρ δ``, ``ẏ_p = ρ`` (``ρ`` the
slope of ``e``, ``δ = D τ / K`` the lag), hence with ``u = (1, 0)`` and ``m = (δ, −1)``:
``G1 = u + (Φ m − m) / h`` and ``G0 = −Φ u − (Φ m − m) / h``. ``Φ`` is the closed-form
exponential of a 2×2 matrix (a series near critical damping, where the default
``β_z = α_z / 4`` puts it). The only discretisation error left is the first-order hold of
``e``, O(h²) and ≈ 1e-9 at 1 kHz.

For a uniform grid the recurrence is an order-2 IIR filter from ``e`` to ``y`` (and to
``ẏ``), which :func:`scipy.signal.lfilter` runs in C for all dimensions at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

FloatArray = NDArray[np.float64]


def _cos_sinc(q: float, h: float) -> tuple[float, float]:
    """``(cos(√q h), sin(√q h)/√q)`` for any sign of q (hyperbolic for q < 0)."""
    qh2 = q * h * h
    if abs(qh2) < 1e-2:
        c = 1.0 - qh2 / 2.0 * (1.0 - qh2 / 12.0 * (1.0 - qh2 / 30.0 * (1.0 - qh2 / 56.0)))
        s = h * (1.0 - qh2 / 6.0 * (1.0 - qh2 / 20.0 * (1.0 - qh2 / 42.0 * (1.0 - qh2 / 72.0))))
        return c, s
    if q > 0.0:
        root = math.sqrt(q)
        return math.cos(root * h), math.sin(root * h) / root
    root = math.sqrt(-q)
    return math.cosh(root * h), math.sinh(root * h) / root


@dataclass(frozen=True)
class Transition:
    """One exact step of ``h`` seconds of the transformation system.

    Attributes
    ----------
    phi : ndarray, shape (2, 2)
        ``Φ = exp(A h)``.
    g0, g1 : ndarray, shape (2,)
        Input vectors of ``e_k`` and ``e_{k+1}``.
    stiffness, damping : float
        ``K/τ²`` (1/s²) and ``D/τ`` (1/s) of ``ÿ = (K/τ²)(e − y) − (D/τ) ẏ``.
    """

    phi: FloatArray
    g0: FloatArray
    g1: FloatArray
    stiffness: float
    damping: float

    @property
    def matrix(self) -> FloatArray:
        """``[Φ | G0 | G1]``, shape (2, 4): ``s_{k+1} = M @ (y, ẏ, e_k, e_{k+1})``."""
        return np.column_stack([self.phi, self.g0, self.g1])


def transition(h: float, tau: float, alpha_z: float, beta_z: float) -> Transition:
    """Exact first-order-hold transition over ``h`` s for duration ``tau``.

    Parameters
    ----------
    h : float
        Step, s (> 0).
    tau : float
        Temporal scaling τ, s (> 0).
    alpha_z, beta_z : float
        Gains; ``K = α_z β_z``, ``D = α_z``.
    """
    stiffness = alpha_z * beta_z / (tau * tau)
    damping = alpha_z / tau
    real = -0.5 * damping
    q = stiffness - real * real
    c, s = _cos_sinc(q, h)
    scale = math.exp(real * h)
    p00 = scale * (c - real * s)
    p01 = scale * s
    p10 = -scale * s * stiffness
    p11 = scale * (c - real * s - s * damping)
    phi = np.array([[p00, p01], [p10, p11]])
    lag = damping / stiffness
    m = np.array([lag, -1.0])
    ramp = (phi @ m - m) / h
    g1 = np.array([1.0, 0.0]) + ramp
    g0 = -phi[:, 0] - ramp
    return Transition(phi=phi, g0=g0, g1=g1, stiffness=stiffness, damping=damping)


def simulate(
    attractor: FloatArray,
    y0: FloatArray,
    v0: FloatArray,
    step: Transition,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Positions, velocities and accelerations on a uniform grid, exactly (FOH of ``e``).

    Parameters
    ----------
    attractor : ndarray, shape (T, D)
        ``e_k`` at the grid times.
    y0, v0 : ndarray, shape (D,)
        Initial position and velocity.
    step : Transition
        Transition of the grid step.

    Returns
    -------
    positions, velocities, accelerations : ndarray, shape (T, D)
    """
    phi, g1 = step.phi, step.g1
    h = phi @ g1 + step.g0  # input vector of the strictly proper form
    a = np.array([1.0, -np.trace(phi), np.linalg.det(phi)])
    b_pos = np.array([0.0, h[0], phi[0, 1] * h[1] - phi[1, 1] * h[0]])
    b_vel = np.array([0.0, h[1], phi[1, 0] * h[0] - phi[0, 0] * h[1]])
    # State of the strictly proper form: x' = s − G1 e.
    x_pos = y0 - g1[0] * attractor[0]
    x_vel = v0 - g1[1] * attractor[0]
    next_pos = phi[0, 0] * x_pos + phi[0, 1] * x_vel
    next_vel = phi[1, 0] * x_pos + phi[1, 1] * x_vel
    zi_pos = np.stack([x_pos, next_pos + a[1] * x_pos])
    zi_vel = np.stack([x_vel, next_vel + a[1] * x_vel])
    positions, _ = lfilter(b_pos, a, attractor, axis=0, zi=zi_pos)
    velocities, _ = lfilter(b_vel, a, attractor, axis=0, zi=zi_vel)
    positions += g1[0] * attractor
    velocities += g1[1] * attractor
    accelerations = step.stiffness * (attractor - positions) - step.damping * velocities
    return positions, velocities, accelerations


def simulate_nonuniform(
    attractor: FloatArray,
    y0: FloatArray,
    v0: FloatArray,
    times: FloatArray,
    tau: float,
    alpha_z: float,
    beta_z: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """As :func:`simulate` on an arbitrary increasing grid ``times`` (T,), one step at a
    time (a transition per distinct step)."""
    n = attractor.shape[0]
    positions = np.empty_like(attractor)
    velocities = np.empty_like(attractor)
    state = np.vstack([y0, v0])
    positions[0], velocities[0] = state
    cache: dict[float, Transition] = {}
    step = transition(1.0, tau, alpha_z, beta_z)
    for k in range(n - 1):
        h = float(times[k + 1] - times[k])
        step = cache.get(h) or cache.setdefault(h, transition(h, tau, alpha_z, beta_z))
        state = (
            step.phi @ state
            + np.outer(step.g0, attractor[k])
            + np.outer(step.g1, attractor[k + 1])
        )
        positions[k + 1], velocities[k + 1] = state
    accelerations = step.stiffness * (attractor - positions) - step.damping * velocities
    return positions, velocities, accelerations
