"""Unit-quaternion algebra in ROS order ``(x, y, z, w)``, vectorised over leading axes.

Every function takes arrays of shape ``(..., 4)`` (quaternions) or ``(..., 3)`` (vectors)
and broadcasts over the leading axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def normalize(q: ArrayLike) -> FloatArray:
    """``q / ‖q‖``, shape (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a ⊗ b``, shape (..., 4).

    With ``a = (v_a, w_a)``, ``b = (v_b, w_b)``:
    ``a ⊗ b = (w_a v_b + w_b v_a + v_a × v_b, w_a w_b − v_a · v_b)``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    va, wa = a[..., :3], a[..., 3:]
    vb, wb = b[..., :3], b[..., 3:]
    vector = wa * vb + wb * va + np.cross(va, vb)
    scalar = wa * wb - np.sum(va * vb, axis=-1, keepdims=True)
    return np.concatenate([vector, scalar], axis=-1)


def conjugate(q: ArrayLike) -> FloatArray:
    """``q̄ = (−v, w)``: the inverse of a unit quaternion, shape (..., 4)."""
    q = np.array(q, dtype=np.float64)
    q[..., :3] *= -1.0
    return q


def rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4): ``q ⊗ (v, 0) ⊗ q̄``.

    Uses ``v' = v + 2w (u × v) + 2 u × (u × v)`` with ``q = (u, w)``.
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def log(q: ArrayLike) -> FloatArray:
    """Logarithmic map of unit quaternions to rotation vectors / 2, shape (..., 3).

    ``log(q) = arccos(w) · v / ‖v‖`` (0 when ``v = 0``), so that ``exp(log(q)) = q``; the
    rotation angle is ``2‖log(q)‖``.
    """
    q = np.asarray(q, dtype=np.float64)
    v, w = q[..., :3], np.clip(q[..., 3:], -1.0, 1.0)
    norm_v = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = np.arctan2(norm_v, w)
    scale = np.divide(angle, norm_v, out=np.ones_like(norm_v), where=norm_v > 1e-12)
    return scale * v


def exp(r: ArrayLike) -> FloatArray:
    """Exponential map of ``r`` (..., 3) to unit quaternions: ``(sin‖r‖ r/‖r‖, cos‖r‖)``."""
    r = np.asarray(r, dtype=np.float64)
    norm_r = np.linalg.norm(r, axis=-1, keepdims=True)
    sinc = np.divide(np.sin(norm_r), norm_r, out=np.ones_like(norm_r), where=norm_r > 1e-12)
    return np.concatenate([sinc * r, np.cos(norm_r)], axis=-1)


def make_continuous(q: ArrayLike) -> FloatArray:
    """Flip signs along axis 0 so consecutive quaternions of a series (T, 4) stay in the
    same hemisphere (``q`` and ``−q`` are the same rotation)."""
    q = np.array(q, dtype=np.float64)
    if q.shape[0] < 2:
        return q
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
    return q * flips[:, None]


def slerp(a: ArrayLike, b: ArrayLike, fraction: ArrayLike) -> FloatArray:
    """Spherical linear interpolation ``a ⊗ exp(fraction · log(ā ⊗ b))``, shortest path."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0.0, -b, b)
    fraction = np.asarray(fraction, dtype=np.float64)[..., None]
    return multiply(a, exp(fraction * log(multiply(conjugate(a), b))))
