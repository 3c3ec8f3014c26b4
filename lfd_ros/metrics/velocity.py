"""Error of a dynamical system's velocities at the demonstrated positions: e-dot, the
measure of SEDS (Khansari-Zadeh & Billard 2011)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from lfd_ros.data.demonstration import Demonstration
from lfd_ros.metrics.paths import as_path

__all__ = ["edot"]


def _check_weight(name: str, value: float) -> float:
    number = float(value)
    if not np.isfinite(number) or number < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return number


def edot(velocities: ArrayLike, predicted: ArrayLike, r: float = 0.6, q: float = 0.4,
         eps: float = 1e-12) -> float:
    """Velocity error of a dynamical system, the measure of SEDS (Khansari-Zadeh & Billard
    2011, the error used to compare the models in its experiments).

    With ``ẋ_t`` the demonstrated velocities and ``ẋ̂_t = f(x_t)`` the model's velocities
    at the demonstrated positions, ``T`` samples (of all demonstrations, concatenated)::

        e = 1/T Σ_t sqrt( r (1 − ẋ_tᵀ ẋ̂_t / (‖ẋ_t‖ ‖ẋ̂_t‖ + ε))²
                          + q (ẋ_t − ẋ̂_t)ᵀ (ẋ_t − ẋ̂_t) / (‖ẋ_t‖ ‖ẋ̂_t‖ + ε) )

    The first term penalises the direction (``1 − cos`` of the angle between both), the
    second the difference relative to the speeds; ``r`` and ``q`` weigh them (the paper
    uses r = 0.6, q = 0.4), ``ε`` avoids a division by zero. Unitless: invariant to a
    common scaling ``c > 0`` of both velocity sets and to a rotation of both. 0 when
    ``ẋ̂ = ẋ ≠ 0``; for equal speeds it is ``sqrt(4r + 4q)`` (= 2 for r + q = 1) when
    opposite and ``sqrt(r + 2q)`` when orthogonal. Note that a sample where both are exactly
    zero (a demonstration at rest) contributes ``sqrt(r)``, as in the formula; drop at-rest
    samples before calling when that matters.

    Khansari-Zadeh, S. M. and Billard, A. (2011), "Learning stable nonlinear dynamical
    systems with Gaussian mixture models", IEEE Transactions on Robotics 27(5), 943–957.

    Parameters
    ----------
    velocities : array_like, shape (T, D)
        Demonstrated velocities ẋ, units per s (1-D: one dimension).
    predicted : array_like, shape (T, D)
        The model's velocities ẋ̂ at the demonstrated positions, same units.
    r, q : float, default 0.6, 0.4
        Weights of the direction and magnitude terms, >= 0.
    eps : float, default 1e-12
        Regulariser of the denominators, >= 0 (units per s squared).

    Returns
    -------
    float
        Mean error, unitless.
    """
    for name, value in (("velocities", velocities), ("predicted", predicted)):
        if isinstance(value, Demonstration):  # its positions are not velocities
            raise ValueError(f"{name} must be a velocity array (T, D), got a Demonstration")
    observed, model = as_path("velocities", velocities), as_path("predicted", predicted)
    if observed.shape != model.shape:
        raise ValueError(
            f"velocities has shape {observed.shape} but predicted has {model.shape}: edot "
            "needs the model's velocity at each demonstrated sample"
        )
    weight_r, weight_q = _check_weight("r", r), _check_weight("q", q)
    regulariser = _check_weight("eps", eps)
    speeds = np.linalg.norm(observed, axis=1) * np.linalg.norm(model, axis=1) + regulariser
    with np.errstate(divide="ignore", invalid="ignore"):  # 0/0 only when eps = 0
        cosine = np.einsum("ij,ij->i", observed, model) / speeds
        difference = observed - model
        relative = np.einsum("ij,ij->i", difference, difference) / speeds
    return float(np.mean(np.sqrt(weight_r * (1.0 - cosine) ** 2 + weight_q * relative)))
