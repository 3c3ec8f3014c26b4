"""Choosing a model's size by the elbow of its reproduction error (reference paper, IV.A).

The paper proposes for DMPs to "iteratively keep adding more [basis functions] until the
distance difference between iterations reached a certain value". :func:`elbow` implements
that greedy search for any size parameter and any score; :func:`select_n_weights` applies
it to :class:`~lfd_ros.models.dmp.DMP` with the exact DTW distance between each
demonstration and the model's reproduction from the same start to the same goal.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lfd_ros.metrics import dtw_distance
from lfd_ros.models.dmp import DMP
from lfd_ros.models.inputs import DemonstrationsLike, as_demonstration_set

#: Default candidate numbers of weights: roughly doubling, 2 … 512.
DEFAULT_CANDIDATES = (2, 4, 8, 16, 32, 64, 128, 256, 512)


@dataclass(frozen=True)
class Selection:
    """Outcome of an elbow search.

    Attributes
    ----------
    value : int
        Selected size (``n_weights`` for DMPs).
    candidates : tuple of int
        Sizes evaluated, in order.
    scores : tuple of float
        Score of each evaluated size (lower is better).
    """

    value: int
    candidates: tuple[int, ...]
    scores: tuple[float, ...]

    @property
    def n_weights(self) -> int:
        """Alias of :attr:`value` for DMPs."""
        return self.value


def elbow(
    score: Callable[[int], float],
    candidates: Sequence[int],
    *,
    rel_tol: float = 0.05,
    abs_tol: float = 0.0,
    patience: int = 2,
) -> Selection:
    """Greedy elbow search: walk ``candidates`` (increasing) while the score still improves.

    A candidate *improves* when its score is below the best so far by more than
    ``threshold = max(abs_tol, rel_tol × score(first))``. The search stops after
    ``patience`` consecutive candidates that do not improve (the paper's rule is
    ``patience = 1``; 2 steps over the plateaus and bumps of very small bases counts) and
    selects the last candidate that improved — adding more did not pay off.

    Parameters
    ----------
    score : callable int → float
        Lower is better (e.g. a DTW distance).
    candidates : sequence of int
        Strictly increasing sizes, at least one.
    rel_tol : float
        Threshold relative to the first score.
    abs_tol : float
        Absolute threshold, in the score's units.
    patience : int
        Non-improving candidates in a row that end the search (≥ 1).
    """
    values = [int(c) for c in candidates]
    if not values:
        raise ValueError("candidates: at least one size is needed")
    if any(b <= a for a, b in itertools.pairwise(values)):
        raise ValueError(f"candidates must be strictly increasing, got {values}")
    if not (rel_tol >= 0 and abs_tol >= 0):
        raise ValueError(f"rel_tol and abs_tol must be ≥ 0, got {rel_tol}, {abs_tol}")
    if patience < 1:
        raise ValueError(f"patience must be ≥ 1, got {patience}")
    scores = [float(score(values[0]))]
    threshold = max(abs_tol, rel_tol * abs(scores[0]))
    chosen, best, waited = values[0], scores[0], 0
    for value in values[1:]:
        scores.append(float(score(value)))
        if scores[-1] < best - threshold:
            chosen, best, waited = value, scores[-1], 0
            continue
        waited += 1
        if waited >= patience:
            break
    return Selection(value=chosen, candidates=tuple(values[: len(scores)]), scores=tuple(scores))


def select_n_weights(
    demonstrations: DemonstrationsLike,
    positions: ArrayLike | None = None,
    *,
    candidates: Sequence[int] = DEFAULT_CANDIDATES,
    rel_tol: float = 0.05,
    abs_tol: float = 0.0,
    patience: int = 2,
    **dmp_parameters: Any,
) -> Selection:
    """Number of DMP weights at the DTW elbow.

    For each candidate N a :class:`DMP` (``n_weights=N``, other hyperparameters from
    ``dmp_parameters``) is fitted to all demonstrations, rolled out from each one's start
    to its goal on its own time grid, and scored by the mean exact DTW distance to it
    (Euclidean, :func:`lfd_ros.metrics.dtw_distance`). See :func:`elbow` for the rule.

    Returns
    -------
    Selection
        ``n_weights`` (the chosen N), candidates evaluated and their mean DTW distances.
    """
    demos = as_demonstration_set(demonstrations, positions)

    def score(n_weights: int) -> float:
        model = DMP(n_weights, **dmp_parameters).fit(demos)
        distances = []
        for demo in demos:
            reproduction = model.rollout(
                times=demo.times - demo.times[0], start=demo.start, goal=demo.goal,
                tau=demo.duration,
            )
            distances.append(dtw_distance(reproduction.positions, demo.positions))
        return float(np.mean(distances))

    return elbow(score, candidates, rel_tol=rel_tol, abs_tol=abs_tol, patience=patience)
