"""Choosing the number of Gaussians K of a dynamical-system model by how well it reproduces
demonstrations it was not fitted on: the reference paper's criterion (the reproduction
error), made honest by holding the scored demonstrations out of the fit.

**Folds** (:func:`demonstration_folds`): the M demonstrations, in recording order, are
cut into ``min(3, M)`` contiguous folds of sizes differing by at most one (``numpy.
array_split``): 3 folds, or leave-one-demonstration-out when there are 2 or 3. One
demonstration has nothing to hold out: it is then scored in sample (fitted on itself).

**Score of a K** (:func:`held_out_score`): for each fold, a model is fitted at K on the
other demonstrations; each held-out demonstration is translated by ``x* − x_end`` (as
:func:`~lfd_ros.models.dynamical_system.prepare_ds_data` does, so that it ends at the
model's common target x*), reproduced from its start
(:meth:`~lfd_ros.models.dynamical_system.DynamicalSystemModel.reproduce`, tick
``duration / (T − 1)``, at most 3 × its duration, as ``lfd evaluate`` and ``lfd fit``
reproduce) and compared with the translated demonstration by the exact DTW distance
(:func:`lfd_ros.metrics.dtw_distance`, both paths thinned to at most ``dtw_samples``
samples by :func:`lfd_ros.metrics.paths.thin`, the thinning of ``lfd evaluate``'s ``dtw``
column). The score is the mean over the demonstrations (each is held out once), in the
units of the state; lower is better.

**Rule** (:func:`select_by_reproduction`): every candidate is scored, in increasing
order; the choice is the smallest K whose score is at most ``(1 + rel_tol)`` × the lowest
score (:func:`smallest_near_best`): a larger K must reproduce clearly better to be
chosen. Optionally (``patience``) the walk stops early once that many candidates in a row
have not changed the choice. A candidate whose fit or reproduction fails (e.g. a
numerically singular mixture) is skipped with its reason. Then the model is fitted once
more, on all demonstrations, at the chosen K.

The model type is given by a factory ``k → unfitted model`` (any
:class:`~lfd_ros.models.dynamical_system.DynamicalSystemModel`: SEDS, GMR, LPV-DS), so
the rule is the same for every type; ``screening_factory`` may give a cheaper variant
for the held-out fits.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.metrics import dtw_distance
from lfd_ros.metrics.paths import thin
from lfd_ros.models.dynamical_system import DynamicalSystemModel
from lfd_ros.models.inputs import DemonstrationsLike, as_demonstration_set

__all__ = [
    "DEFAULT_CANDIDATES",
    "DEFAULT_FOLDS",
    "DEFAULT_REL_TOL",
    "DTW_SAMPLES",
    "HeldOutSelection",
    "ModelFactory",
    "demonstration_folds",
    "held_out_score",
    "reproduction_distance",
    "select_by_reproduction",
    "smallest_near_best",
]

#: Candidate K, in increasing order.
DEFAULT_CANDIDATES: tuple[int, ...] = tuple(range(1, 9))
#: Most folds over the demonstrations (fewer demonstrations: one fold each).
DEFAULT_FOLDS = 3
#: A K is chosen when its score is within this fraction of the lowest score.
DEFAULT_REL_TOL = 0.05
#: Most samples of each path in the exact DTW (``lfd evaluate``'s default thinning).
DTW_SAMPLES = 200

#: ``k → unfitted model`` with K = k and every other hyperparameter fixed.
ModelFactory = Callable[[int], DynamicalSystemModel]


def demonstration_folds(count: int, most: int = DEFAULT_FOLDS) -> tuple[tuple[int, ...], ...]:
    """Held-out folds of ``count`` demonstrations (0-based, recording order).

    ``min(most, count)`` contiguous folds whose sizes differ by at most one
    (``numpy.array_split``); ``most`` or fewer demonstrations give one fold each
    (leave-one-demonstration-out), a single demonstration none (nothing to hold out).

    >>> demonstration_folds(7)
    ((0, 1, 2), (3, 4), (5, 6))
    >>> demonstration_folds(2)
    ((0,), (1,))
    """
    if count < 2:
        return ()
    if most < 2:
        raise ValueError(f"folds must be >= 2 (one to hold out, one to fit), got {most}")
    return tuple(tuple(int(i) for i in fold)
                 for fold in np.array_split(np.arange(count), min(most, count)))


def smallest_near_best(scores: Mapping[int, float], rel_tol: float) -> int:
    """The smallest K whose score is at most ``best + rel_tol × |best|`` (lower is better;
    for scores ≥ 0: within ``rel_tol`` of the lowest, ``score ≤ (1 + rel_tol) × best``).

    Raises ValueError for no scores or a ``rel_tol`` below 0.
    """
    if not scores:
        raise ValueError("no scores to choose from")
    if not rel_tol >= 0:
        raise ValueError(f"rel_tol must be >= 0, got {rel_tol}")
    best = min(scores.values())
    return min(k for k, score in scores.items() if score <= best + rel_tol * abs(best))


def reproduction_distance(model: DynamicalSystemModel, demonstration: Demonstration,
                          dtw_samples: int = DTW_SAMPLES) -> float:
    """Exact DTW distance between ``demonstration``, translated to end at the model's
    target, and the model's reproduction from its (translated) start (tick ``duration /
    (T − 1)``, at most 3 × its duration), both thinned to at most ``dtw_samples`` samples;
    units of the state."""
    translated = demonstration.positions + (model.target_ - demonstration.goal)
    tick = demonstration.duration / (demonstration.n_samples - 1)
    _, path, _ = model.reproduce(translated[0], tick,
                                 max_duration=3.0 * demonstration.duration)
    return dtw_distance(thin(path, dtw_samples), thin(translated, dtw_samples))


def held_out_score(demonstrations: DemonstrationSet, factory: ModelFactory, k: int,
                   folds: Sequence[Sequence[int]], dtw_samples: int = DTW_SAMPLES) -> float:
    """Mean :func:`reproduction_distance` of every demonstration, by a model fitted at
    ``k`` without its fold (``folds`` empty: one model fitted on all, scored on all)."""
    count = len(demonstrations)
    distances = []
    for fold in folds or (tuple(range(count)),):
        held_out = set(fold) if folds else set()
        train = DemonstrationSet([d for i, d in enumerate(demonstrations) if i not in held_out])
        model = factory(k).fit(train)
        distances += [reproduction_distance(model, demonstrations[i], dtw_samples)
                      for i in fold]
    return float(np.mean(distances))


@dataclass(frozen=True)
class HeldOutSelection:
    """Outcome of :func:`select_by_reproduction`.

    Attributes
    ----------
    value : int
        The chosen K.
    scores : dict of int to float
        Held-out mean DTW distance of every candidate scored (state units), in order.
    failures : dict of int to str
        Candidates whose fit or reproduction failed, and why.
    candidates : tuple of int
        Every candidate given (the walk may have stopped before the last).
    folds : tuple of tuple of int
        The held-out folds (empty: one demonstration, scored in sample).
    rel_tol : float
        The tolerance of the rule.
    """

    value: int
    scores: dict[int, float]
    failures: dict[int, str] = field(default_factory=dict)
    candidates: tuple[int, ...] = ()
    folds: tuple[tuple[int, ...], ...] = ()
    rel_tol: float = DEFAULT_REL_TOL

    def describe(self) -> str:
        """One line: the criterion, the folds and the rule (for a fit summary)."""
        held_out = (f"{len(self.folds)} folds" if self.folds
                    else "in sample: one demonstration")
        return (f"held-out reproduction (mean DTW of each demonstration reproduced by a fit "
                f"without it, {held_out}; the smallest K within {100 * self.rel_tol:g} % of "
                f"the best)")


def select_by_reproduction(
    demonstrations: DemonstrationsLike,
    candidates: Sequence[int],
    factory: ModelFactory,
    *,
    rel_tol: float = DEFAULT_REL_TOL,
    patience: int | None = None,
    folds: int = DEFAULT_FOLDS,
    dtw_samples: int = DTW_SAMPLES,
    screening_factory: ModelFactory | None = None,
) -> tuple[DynamicalSystemModel, HeldOutSelection]:
    """Choose K by held-out reproduction (module docstring) and fit at it on all
    demonstrations.

    Parameters
    ----------
    demonstrations : DemonstrationSet, Demonstration or iterable of them
    candidates : sequence of int
        Strictly increasing K >= 1, scored in this order (e.g. :data:`DEFAULT_CANDIDATES`).
    factory : callable int → DynamicalSystemModel
        An unfitted model with K = k (e.g. ``lambda k: SEDS(k, random_state=0)``); the
        final fit, and the held-out fits unless ``screening_factory`` is given.
    rel_tol : float
        Tolerance of :func:`smallest_near_best`, >= 0.
    patience : int or None
        Stop after this many candidates in a row that leave the choice unchanged (>= 1);
        None (the default) scores every candidate.
    folds : int
        Most folds (:func:`demonstration_folds`), >= 2.
    dtw_samples : int
        Thinning of both paths in the DTW, >= 2.
    screening_factory : callable int → DynamicalSystemModel, optional
        The held-out fits' model (e.g. with a looser optimiser tolerance: their scores
        need not be exact); default ``factory``.

    Returns
    -------
    model : DynamicalSystemModel
        ``factory(K).fit(demonstrations)`` at the chosen K.
    selection : HeldOutSelection

    Raises
    ------
    ValueError
        Bad candidates or settings, or no candidate could be scored (the reasons listed).
    """
    values = [int(k) for k in candidates]
    if not values or values[0] < 1 or any(b <= a for a, b in itertools.pairwise(values)):
        raise ValueError(f"candidates must be strictly increasing integers >= 1, got {values}")
    if patience is not None and patience < 1:
        raise ValueError(f"patience must be None or >= 1, got {patience}")
    if dtw_samples < 2:
        raise ValueError(f"dtw_samples must be >= 2, got {dtw_samples}")
    demos = as_demonstration_set(demonstrations)
    held_out = demonstration_folds(len(demos), folds)
    screen = screening_factory or factory
    scores: dict[int, float] = {}
    failures: dict[int, str] = {}
    choice: int | None = None
    unchanged = 0
    for k in values:
        try:
            with warnings.catch_warnings():
                # the held-out fits' warnings (convergence, velocities) are not the
                # final fit's, which warns as usual
                warnings.simplefilter("ignore")
                score = held_out_score(demos, screen, k, held_out, dtw_samples)
            if not math.isfinite(score):
                raise ValueError(f"the score is {score}")
            scores[k] = score
        except (ValueError, np.linalg.LinAlgError) as err:
            failures[k] = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
        previous, choice = choice, smallest_near_best(scores, rel_tol) if scores else None
        unchanged = unchanged + 1 if choice == previous else 0
        if patience is not None and choice is not None and unchanged >= patience:
            break
    if choice is None:
        reasons = "; ".join(f"K = {k}: {why}" for k, why in failures.items())
        raise ValueError(f"no candidate K in {values} could be scored ({reasons})")
    model = factory(choice).fit(demos)
    return model, HeldOutSelection(choice, scores, failures, tuple(values), held_out,
                                   float(rel_tol))
