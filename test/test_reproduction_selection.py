"""The choice of K by held-out reproduction (lfd_ros.models.reproduction_selection): its
folds and rule, that it follows the reproduction where the BIC of the mixture disagrees,
and the registry's ``k_selection`` for SEDS and GMR."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.models import GMRDynamics, registry
from lfd_ros.models.reproduction_selection import (
    DEFAULT_REL_TOL,
    demonstration_folds,
    held_out_score,
    reproduction_distance,
    select_by_reproduction,
    smallest_near_best,
)
from lfd_ros.models.seds import select_n_components

#: SEDS settings that keep the tests quick (as in test_seds.py).
FAST = {"max_iter": 60, "em_max_iter": 30, "max_samples": 300}


def rays(n_demos: int = 6, n: int = 150, rate: float = 1.5) -> DemonstrationSet:
    """Straight reaches to the origin from every direction, ``x(t) = e^{−rate t} x_0``: one
    linear system ``ẋ = −rate x`` reproduces each from its start, while the samples
    ``[x; ẋ]`` lie on ``n_demos`` separate segments (a mixture's BIC wants many
    components for them)."""
    times = np.linspace(0.0, 3.0, n)
    demos = []
    for m in range(n_demos):
        angle = 2 * np.pi * m / n_demos + 0.3
        start = 2.0 * np.array([np.cos(angle), np.sin(angle)])
        positions = np.outer(np.exp(-rate * times), start)
        demos.append(Demonstration(times, positions, velocities=-rate * positions,
                                   label=f"ray {m}"))
    return DemonstrationSet(demos)


# -- folds and rule ----------------------------------------------------------------------


def test_folds_are_three_contiguous_blocks_or_one_demonstration_each() -> None:
    assert demonstration_folds(7) == ((0, 1, 2), (3, 4), (5, 6))
    assert demonstration_folds(10) == ((0, 1, 2, 3), (4, 5, 6), (7, 8, 9))
    assert demonstration_folds(3) == ((0,), (1,), (2,))  # leave one out
    assert demonstration_folds(2) == ((0,), (1,))
    assert demonstration_folds(1) == ()  # nothing to hold out
    for count in range(2, 12):
        folds = demonstration_folds(count)
        assert sorted(i for fold in folds for i in fold) == list(range(count))
    with pytest.raises(ValueError, match="folds"):
        demonstration_folds(5, most=1)


def test_the_smallest_k_within_the_tolerance_of_the_best_is_chosen() -> None:
    scores = {1: 10.0, 2: 9.6, 3: 9.2, 4: 9.5}
    assert smallest_near_best(scores, 0.05) == 2  # 9.6 <= 1.05 × 9.2; 10 is not
    assert smallest_near_best(scores, 0.0) == 3
    assert smallest_near_best(scores, 0.1) == 1
    assert smallest_near_best({5: -2.0, 6: -2.05}, 0.05) == 5  # |best| for negatives
    with pytest.raises(ValueError, match="no scores"):
        smallest_near_best({}, 0.05)
    with pytest.raises(ValueError, match="rel_tol"):
        smallest_near_best(scores, -0.1)


def test_a_held_out_demonstration_is_translated_to_the_model_target() -> None:
    demos = rays(4)
    model = GMRDynamics(1, random_state=0).fit(DemonstrationSet(list(demos)[1:]))
    shifted = Demonstration(demos[0].times, demos[0].positions + np.array([5.0, -3.0]))
    # Ending 5.8 units away from the target, the demonstration is still scored as the
    # reach it is: translated onto the target, reproduced from its translated start.
    assert reproduction_distance(model, shifted) == pytest.approx(
        reproduction_distance(model, demos[0]), rel=1e-9)
    # and reproduced well: a mean aligned distance below 1 % of the reach's length
    assert reproduction_distance(model, demos[0]) < 0.01 * np.linalg.norm(
        demos[0].start) * demos[0].n_samples


# -- the choice ---------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["seds", "gmr"])
def test_where_the_bic_and_the_reproduction_disagree_k_follows_the_reproduction(
        model: str) -> None:
    demos = rays()
    model_type = registry.get(model)

    def fit(k_selection: str) -> tuple[int, dict[str, object]]:
        hyperparameters = model_type.resolve({"n_components": registry.AUTO,
                                              "k_selection": k_selection})
        fitted, details = model_type.fitter(model_type, hyperparameters, demos, 0)
        assert details["n_components_selected"] == fitted.n_components_  # type: ignore[attr-defined]
        return fitted.n_components_, details  # type: ignore[attr-defined]

    by_bic, bic_details = fit("bic")
    by_reproduction, details = fit("reproduction")
    assert "BIC" in str(bic_details["n_components_selected_by"])
    assert by_bic >= 6  # one Gaussian (or more) per ray
    assert "held-out reproduction" in str(details["n_components_selected_by"])
    scores = details["n_components_scores"]
    assert isinstance(scores, dict) and by_reproduction in scores
    assert by_reproduction == smallest_near_best(scores, DEFAULT_REL_TOL)
    assert by_reproduction < by_bic
    # The held-out reproduction of the BIC's K is worse than that of the chosen K.
    def factory(k: int) -> object:
        return model_type.new_model(model_type.resolve({"n_components": k}), 0)

    folds = demonstration_folds(len(demos))
    assert held_out_score(demos, factory, by_bic, folds) > held_out_score(
        demos, factory, by_reproduction, folds)


def test_the_walk_stops_after_patience_candidates_that_leave_the_choice() -> None:
    demos = rays()

    def factory(k: int) -> GMRDynamics:
        return GMRDynamics(k, random_state=0)

    every_model, every = select_by_reproduction(demos, range(1, 7), factory, patience=None)
    assert sorted(every.scores) == [1, 2, 3, 4, 5, 6]
    assert every.value == smallest_near_best(every.scores, DEFAULT_REL_TOL)
    model, walk = select_by_reproduction(demos, range(1, 7), factory, patience=2)
    scored = sorted(walk.scores)
    assert scored == list(range(1, len(scored) + 1))  # in order, from the first
    assert all(walk.scores[k] == every.scores[k] for k in scored)
    # The choice after each candidate; the walk stops at the first 2 candidates in a row
    # that leave it unchanged (or after the last).
    choices = [smallest_near_best({k: walk.scores[k] for k in scored[:j]}, walk.rel_tol)
               for j in range(1, len(scored) + 1)]
    unchanged = [a == b for a, b in itertools.pairwise(choices)]
    runs = [i for i in range(1, len(unchanged)) if unchanged[i - 1] and unchanged[i]]
    assert runs[:1] == [len(unchanged) - 1] or (not runs and len(scored) == 6)
    assert len(scored) < 6  # here it stopped early
    assert walk.value == choices[-1]
    # The final model is fitted on all demonstrations at the chosen K.
    assert model.n_components_ == walk.value
    np.testing.assert_allclose(model.means_, factory(walk.value).fit(demos).means_)
    assert walk.folds == demonstration_folds(len(demos))
    assert every_model.n_components_ == every.value


def test_a_candidate_that_cannot_be_fitted_is_skipped_with_its_reason() -> None:
    times = np.linspace(0.0, 1.0, 6)
    demos = DemonstrationSet([  # three short reaches: 6 samples each
        Demonstration(times, np.outer(1.0 - times, [1.0 + 0.1 * m, 0.5])) for m in range(3)])
    model, selection = select_by_reproduction(
        demos, (1, 2, 40), lambda k: GMRDynamics(k, random_state=0, trim_speed=0.0),
        patience=None)
    assert 40 in selection.failures and "larger than" in selection.failures[40]
    assert set(selection.scores) == {1, 2} and model.n_components_ in (1, 2)
    with pytest.raises(ValueError, match="no candidate K in \\[40, 50\\] could be scored"):
        select_by_reproduction(demos, (40, 50), lambda k: GMRDynamics(k, trim_speed=0.0))


def test_one_demonstration_is_scored_in_sample() -> None:
    demo = rays(1)
    model, selection = select_by_reproduction(demo, (1, 2), lambda k: GMRDynamics(
        k, random_state=0), patience=None)
    assert selection.folds == () and "in sample" in selection.describe()
    assert set(selection.scores) == {1, 2} and model.n_components_ == selection.value


@pytest.mark.parametrize(("candidates", "message"), [
    ((), "candidates"), ((2, 1), "candidates"), ((0, 1), "candidates")])
def test_bad_candidates_are_refused(candidates: tuple[int, ...], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        select_by_reproduction(rays(2), candidates, GMRDynamics)


def test_seds_select_n_components_by_reproduction() -> None:
    demos = rays(4)
    model, scores = select_n_components(demos, candidates=(1, 2, 3), criterion="reproduction",
                                        random_state=0, **FAST)
    assert model.n_components_ == smallest_near_best(scores, DEFAULT_REL_TOL)
    assert model.certified and model.max_iter == FAST["max_iter"]
