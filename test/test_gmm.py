"""Tests of lfd_ros.models.clustering and lfd_ros.models.gmm."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.stats import multivariate_normal

from lfd_ros.models.clustering import dbscan, kmeans, kmeans_plusplus
from lfd_ros.models.gmm import GaussianMixture, gaussian_log_density

CENTRES = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])


def blobs(n_per: int = 60, seed: int = 0, spread: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.vstack([c + spread * rng.standard_normal((n_per, 2)) for c in CENTRES])
    return x, np.repeat(np.arange(3), n_per)


def same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Labels equal up to a renumbering."""
    pairs = set(zip(a.tolist(), b.tolist()))
    return len(pairs) == len(set(a.tolist())) == len(set(b.tolist()))


def brute_force_dbscan_core(x: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    return (d <= eps).sum(axis=1) >= min_samples


# -- clustering --------------------------------------------------------------------------


def test_kmeans_plusplus_draws_distinct_samples_of_the_data() -> None:
    x, _ = blobs()
    centres = kmeans_plusplus(x, 3, np.random.default_rng(1))
    assert centres.shape == (3, 2)
    assert all(np.any(np.all(x == c, axis=1)) for c in centres)
    # D² seeding on well separated blobs picks one centre per blob.
    assert len({int(np.argmin(np.linalg.norm(CENTRES - c, axis=1))) for c in centres}) == 3


def test_kmeans_recovers_separated_clusters() -> None:
    x, truth = blobs()
    centres, labels = kmeans(x, 3, np.random.default_rng(2))
    assert same_partition(labels, truth)
    order = np.argsort(centres[:, 0] + 2 * centres[:, 1])
    assert np.allclose(centres[order], CENTRES, atol=0.3)


def test_dbscan_finds_clusters_and_noise() -> None:
    x, truth = blobs(40, seed=3, spread=0.3)
    x = np.vstack([x, [[50.0, 50.0]]])
    labels = dbscan(x, eps=1.0, min_samples=4)
    assert labels[-1] == -1
    assert same_partition(labels[:-1], truth)
    assert set(labels.tolist()) == {-1, 0, 1, 2}


def test_dbscan_core_samples_match_the_definition() -> None:
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 5, size=(120, 2))
    eps, min_samples = 0.6, 5
    labels = dbscan(x, eps, min_samples)
    core = brute_force_dbscan_core(x, eps, min_samples)
    assert (labels[core] >= 0).all()
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    # Noise: not core and no core sample within eps.
    noise = labels == -1
    assert not (d[noise][:, core] <= eps).any()
    # Two core samples within eps share a cluster.
    i, j = np.nonzero((d <= eps) & core[:, None] & core[None, :])
    assert (labels[i] == labels[j]).all()


def test_dbscan_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="eps"):
        dbscan(np.zeros((3, 2)), eps=0.0)
    with pytest.raises(ValueError, match="NaN"):
        dbscan(np.array([[0.0, np.nan]]), eps=1.0)


# -- GMM --------------------------------------------------------------------------------


def test_log_density_matches_scipy() -> None:
    rng = np.random.default_rng(5)
    means = rng.standard_normal((2, 3))
    factors = rng.standard_normal((2, 3, 3))
    covs = factors @ factors.transpose(0, 2, 1) + 0.5 * np.eye(3)
    x = rng.standard_normal((7, 3))
    expected = np.column_stack([multivariate_normal(m, c).logpdf(x) for m, c in zip(means, covs)])
    assert np.allclose(gaussian_log_density(x, means, covs), expected, atol=1e-10)


def test_em_recovers_a_known_mixture() -> None:
    x, truth = blobs(150, seed=6)
    gmm = GaussianMixture(3, random_state=0).fit(x)
    order = np.argsort(gmm.means_[:, 0] + 2 * gmm.means_[:, 1])
    assert np.allclose(gmm.means_[order], CENTRES, atol=0.15)
    assert np.allclose(gmm.priors_, 1 / 3, atol=0.02)
    assert np.allclose(gmm.covariances_[order], 0.25 * np.eye(2), atol=0.08)
    assert same_partition(gmm.predict(x), truth)
    assert gmm.converged_


@settings(max_examples=12, deadline=None, database=None)
@given(
    seed=st.integers(0, 2**16),
    k=st.integers(1, 4),
    d=st.integers(1, 3),
    init=st.sampled_from(["kmeans", "dbscan"]),
)
@example(seed=324, k=3, d=2, init="kmeans")  # the likelihood ends 7.2e-9 below its start
def test_em_objective_never_decreases(seed: int, k: int, d: int, init: str) -> None:
    rng = np.random.default_rng(seed)
    n = 80
    centres = 3.0 * rng.standard_normal((3, d))
    x = centres[rng.integers(3, size=n)] + rng.standard_normal((n, d)) * rng.uniform(0.1, 1.5)
    gmm = GaussianMixture(k, init=init, random_state=seed, max_iter=60, tol=0.0).fit(x)
    objective = np.array(gmm.objective_history_)
    assert np.all(np.diff(objective) >= -1e-10 * (1.0 + np.abs(objective[:-1])))
    # EM raises the penalised objective, not the likelihood: the likelihood can give up to
    # the penalty (ε / 2K) Σ_k tr(Σ_k⁻¹) ≥ 0 it started with, no more.
    likelihood = np.array(gmm.log_likelihood_history_)
    penalty = likelihood - objective
    assert (penalty >= -1e-12).all()
    assert likelihood[-1] >= likelihood[0] - penalty[0] - 1e-10 * (1.0 + abs(likelihood[0]))
    assert np.isfinite(gmm.score_samples(x)).all()
    assert np.isclose(gmm.priors_.sum(), 1.0)
    assert (np.linalg.eigvalsh(gmm.covariances_) > 0).all()


def test_em_stays_finite_on_duplicated_samples() -> None:
    x = np.repeat(np.array([[0.0, 0.0], [1.0, 1.0]]), 20, axis=0)
    gmm = GaussianMixture(3, random_state=0).fit(x)
    assert np.isfinite(gmm.covariances_).all()
    assert (np.linalg.eigvalsh(gmm.covariances_) > 0).all()
    assert np.isfinite(gmm.score(x))


def test_dbscan_init_chooses_or_matches_the_number_of_components() -> None:
    x, _ = blobs(50, seed=7, spread=0.4)
    chosen = GaussianMixture(None, init="dbscan", random_state=0).fit(x)
    assert chosen.n_components_ == 3
    forced = GaussianMixture(5, init="dbscan", random_state=0).fit(x)
    assert forced.n_components_ == 5
    fewer = GaussianMixture(2, init="dbscan", random_state=0).fit(x)
    assert fewer.n_components_ == 2


def test_bic_prefers_the_true_number_of_components() -> None:
    x, _ = blobs(80, seed=8)
    scores = {k: GaussianMixture(k, random_state=0).fit(x).bic(x) for k in (1, 2, 3, 6)}
    assert min(scores, key=scores.get) == 3


def test_predict_proba_rows_sum_to_one_far_from_the_data() -> None:
    x, _ = blobs(30)
    gmm = GaussianMixture(3, random_state=0).fit(x)
    proba = gmm.predict_proba(np.array([[1e6, -1e6], [0.0, 0.0]]))
    assert np.isfinite(proba).all()
    assert np.allclose(proba.sum(axis=1), 1.0)


@pytest.mark.parametrize(
    ("kwargs", "data", "message"),
    [
        ({"n_components": 10}, np.zeros((5, 2)), "larger than the 5 samples"),
        ({"n_components": 2}, np.array([[0.0, np.nan], [1.0, 2.0], [3, 4]]), "NaN"),
        ({"n_components": 2, "init": "spectral"}, np.zeros((5, 2)), "init"),
        ({"n_components": None}, np.zeros((5, 2)), "dbscan"),
        ({"n_components": 0}, np.zeros((5, 2)), "n_components"),
        ({"n_components": 2}, np.zeros(5), "shape"),
    ],
)
def test_bad_input_raises_a_clear_value_error(kwargs, data, message) -> None:
    with pytest.raises(ValueError, match=message):
        GaussianMixture(**kwargs).fit(data)
