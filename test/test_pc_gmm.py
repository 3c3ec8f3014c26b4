"""Tests of lfd_ros.models.pc_gmm (the physically-consistent GMM), on synthetic data."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import integrate
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.stats import invgamma, multivariate_normal, multivariate_t, norm

from lfd_ros.models import pc_gmm
from lfd_ros.models.gmm import GaussianMixture
from lfd_ros.models.pc_gmm import NIWPrior, PhysicallyConsistentGMM, physical_similarity


def opposite_lines(n_per: int = 80, gap: float = 0.05, seed: int = 0
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two parallel lines 10 long, ``gap`` apart with a position noise of 0.05 (so they
    overlap), traversed in opposite directions at varying speeds; positions, velocities,
    line of every point."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 10.0, n_per)
    lower = np.column_stack([s, 0.05 * rng.standard_normal(n_per)])
    upper = np.column_stack([s[::-1], gap + 0.05 * rng.standard_normal(n_per)])
    speed = rng.uniform(0.5, 2.0, 2 * n_per)
    velocities = np.column_stack([np.repeat([1.0, -1.0], n_per) * speed,
                                  np.zeros(2 * n_per)])
    return np.vstack([lower, upper]), velocities, np.repeat([0, 1], n_per)


def right_angle(n_per: int = 80, seed: int = 0
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three demonstrations of an L: along +x from (−10, 0) to (0, 0), then along +y to
    (0, 10); positions, velocities (unit speed) and segment of every point."""
    rng = np.random.default_rng(seed)
    positions, velocities, segment = [], [], []
    for offset in (-0.3, 0.0, 0.3):
        s = np.linspace(0.0, 10.0, n_per, endpoint=False)
        positions += [np.column_stack([s - 10.0, offset + 0.05 * rng.standard_normal(n_per)]),
                      np.column_stack([offset + 0.05 * rng.standard_normal(n_per), s])]
        velocities += [np.tile([1.0, 0.0], (n_per, 1)), np.tile([0.0, 1.0], (n_per, 1))]
        segment += [np.zeros(n_per, int), np.ones(n_per, int)]
    return np.vstack(positions), np.vstack(velocities), np.concatenate(segment)


def impurity(labels: np.ndarray, truth: np.ndarray) -> float:
    """Fraction of the points not in their cluster's majority class."""
    wrong = sum(int(np.sum(labels == k)) - int(np.bincount(truth[labels == k]).max())
                for k in np.unique(labels))
    return wrong / len(labels)


def log_posterior_from_scratch(model: PhysicallyConsistentGMM, x: np.ndarray,
                               v: np.ndarray, links: np.ndarray) -> float:
    """``log p(c, X)`` of links over the points used, recomputed without the sampler:
    similarities point by point, components by scipy, evidence per cluster."""
    n = len(x)
    s = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i != j:
                a, b = np.linalg.norm(v[i]), np.linalg.norm(v[j])
                cosine = v[i] @ v[j] / (a * b) if a > 0 and b > 0 else 0.0
                s[i, j] = 0.5 * (1 + cosine) * math.exp(-model.length_scale_
                                                         * np.sum((x[i] - x[j]) ** 2))
    s[s < 1e-12 * s.max(axis=1, keepdims=True)] = 0.0
    alpha = model.concentration
    log_prior = sum(math.log(alpha if j == i else s[i, j]) - math.log(alpha + s[i].sum())
                    for i, j in enumerate(links))
    graph = coo_matrix((np.ones(n), (np.arange(n), links)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return log_prior + sum(model.prior_.log_evidence(x[labels == k])
                           for k in np.unique(labels))


# -- the NIW evidence --------------------------------------------------------------------


def test_niw_evidence_matches_numerical_integration_in_1d() -> None:
    """p(x_1..x_3) = ∫∫ Π N(x_i; μ, σ²) N(μ; μ0, σ²/κ0) IW(σ²; Λ0, ν0) dμ dσ², by Simpson's
    rule on a grid of (μ, log σ²); in 1-D IW(Λ0, ν0) is the inverse gamma (ν0/2, Λ0/2)."""
    prior = NIWPrior(mean=np.array([0.5]), kappa=0.7, nu=3.0, scale=np.array([[2.0]]))
    x = np.array([0.1, 1.3, -0.4])
    mu = np.linspace(-12.0, 12.0, 401)
    log_variance = np.linspace(-9.0, 9.0, 401)
    m, u = np.meshgrid(mu, log_variance, indexing="ij")
    sd = np.exp(0.5 * u)
    log_f = (norm.logpdf(x[:, None, None], m, sd).sum(axis=0)
             + norm.logpdf(m, 0.5, sd / math.sqrt(0.7))
             + invgamma.logpdf(sd**2, 1.5, scale=1.0) + u)  # + u: dσ² = σ² d log σ²
    value = integrate.simpson(integrate.simpson(np.exp(log_f), x=log_variance), x=mu)
    assert prior.log_evidence(x[:, None]) == pytest.approx(math.log(value), abs=1e-6)
    assert prior.log_evidence(x[:2, None]) != pytest.approx(math.log(value), abs=1e-2)


@pytest.mark.parametrize("d", [1, 2, 3, 4])
def test_niw_evidence_is_the_chain_of_student_t_predictives(d: int) -> None:
    """log p(X) = Σ_k log t(x_k | x_1..x_{k−1}), the NIW posterior predictive (a
    multivariate t with ν_n − D + 1 dof, location μ_n, shape Λ_n (κ_n + 1) / (κ_n (ν_n −
    D + 1))); and the sampler's scalar evidence of a statistics row agrees."""
    rng = np.random.default_rng(d)
    a = rng.standard_normal((d, d))
    prior = NIWPrior(mean=rng.standard_normal(d), kappa=0.3, nu=d + 1.5,
                     scale=a @ a.T + d * np.eye(d))
    x = rng.standard_normal((6, d)) * 2.0
    chain = 0.0
    for k in range(len(x)):
        seen = x[:k]
        kappa_n, nu_n = prior.kappa + k, prior.nu + k
        mean = (prior.kappa * prior.mean + seen.sum(axis=0)) / kappa_n
        scatter = (seen - seen.mean(axis=0)).T @ (seen - seen.mean(axis=0)) if k else 0.0
        offset = (seen.mean(axis=0) - prior.mean) if k else np.zeros(d)
        scale_n = prior.scale + scatter + prior.kappa * k / kappa_n * np.outer(offset, offset)
        dof = nu_n - d + 1
        shape = scale_n * (kappa_n + 1) / (kappa_n * dof)
        chain += multivariate_t(loc=mean, shape=shape, df=dof).logpdf(x[k])
    assert prior.log_evidence(x) == pytest.approx(chain, rel=1e-10)

    y = x - prior.mean
    upper = np.triu_indices(d)
    row = [float(len(y)), *y.sum(axis=0), *(y.T @ y)[upper]]
    evidence = pc_gmm._row_evidence_function(prior, 10)
    assert evidence(row) == pytest.approx(chain, rel=1e-10)
    assert evidence([0.0] * len(row)) == 0.0


def test_similarity_is_physically_consistent() -> None:
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.1], [3.0, 4.0]])
    v = np.array([[1.0, 0.0], [2.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    s = physical_similarity(x, v, length_scale=0.5)
    assert s[0, 1] == pytest.approx(math.exp(-0.5))  # same direction, distance 1
    assert s[0, 2] == 0.0  # opposite directions, however close
    assert s[0, 3] == pytest.approx(0.5 * math.exp(-0.5 * 25.0))  # zero velocity: ½
    assert np.allclose(s, s.T)


# -- clustering --------------------------------------------------------------------------


def test_opposite_parallel_lines_are_separated_where_a_position_gmm_mixes_them() -> None:
    x, v, line = opposite_lines()
    model = PhysicallyConsistentGMM(random_state=0).fit(x, v)
    assert model.n_components_ >= 2
    assert impurity(model.labels_, line) == 0.0
    # A plain GMM on the positions, with as many components, cuts across the lines.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = GaussianMixture(model.n_components_, random_state=0).fit(x)
    assert impurity(plain.predict(x), line) > 0.2


def test_right_angle_segments_get_their_own_components() -> None:
    x, v, segment = right_angle()
    model = PhysicallyConsistentGMM(random_state=1).fit(x, v)
    assert 2 <= model.n_components_ <= 10
    assert len(model.labels_) == 240  # every 2nd of the 480 points
    used, truth = x[model.sample_indices_], segment[model.sample_indices_]
    # Away from the corner (where a component may sit across it), every component holds
    # points of one segment only.
    far = np.linalg.norm(used, axis=1) > 3.5
    assert impurity(model.labels_[far], truth[far]) == 0.0
    # The middle of each segment belongs to that segment's components.
    proba = model.predict_proba(np.array([[-6.0, 0.0], [0.0, 6.0]]))
    for side in (0, 1):
        own = [k for k in range(model.n_components_)
               if np.all(truth[model.labels_ == k] == side)]
        assert proba[side, own].sum() > 0.95


def test_fitted_mixture_is_a_valid_gmm_and_predict_proba_is_its_posterior() -> None:
    x, v, _ = right_angle(40)
    model = PhysicallyConsistentGMM(max_points=100, random_state=0).fit(x, v)
    k = model.n_components_
    assert model.priors_.shape == (k,) and model.priors_.sum() == pytest.approx(1.0)
    assert model.means_.shape == (k, 2) and model.covariances_.shape == (k, 2, 2)
    assert np.all(np.linalg.eigvalsh(model.covariances_) > 0)
    assert np.allclose(model.covariances_, np.swapaxes(model.covariances_, 1, 2))
    assert sorted(set(model.labels_.tolist())) == list(range(k))
    assert np.allclose(model.priors_, np.bincount(model.labels_) / len(model.labels_))
    query = np.array([[-5.0, 0.2], [0.1, 5.0], [3.0, 3.0]])
    joint = np.column_stack([p * multivariate_normal(m, c).pdf(query) for p, m, c in
                             zip(model.priors_, model.means_, model.covariances_)])
    proba = model.predict_proba(query)
    assert proba.shape == (3, k)
    assert np.allclose(proba, joint / joint.sum(axis=1, keepdims=True))


def test_subsampling_takes_every_kth_point() -> None:
    x, v, _ = right_angle(100)  # 600 points
    model = PhysicallyConsistentGMM(max_points=250, n_sweeps=3).fit(x, v)
    assert np.array_equal(model.sample_indices_, np.arange(0, 600, 3))
    assert model.labels_.shape == model.links_.shape == (200,)
    assert model.n_sweeps_ == 3 and len(model.log_posterior_) == 4


def test_returned_sample_is_the_map_of_the_chain() -> None:
    x, v, _ = opposite_lines(30, seed=3)
    model = PhysicallyConsistentGMM(n_sweeps=8, random_state=2).fit(x, v)
    trace = np.array(model.log_posterior_)
    assert model.best_sweep_ == int(np.argmax(trace))
    assert log_posterior_from_scratch(model, x, v, model.links_) == pytest.approx(
        trace.max(), abs=1e-6)
    n = len(x)
    graph = coo_matrix((np.ones(n), (np.arange(n), model.links_)), shape=(n, n))
    _, components = connected_components(graph, directed=False)
    assert impurity(model.labels_, components) == impurity(components, model.labels_) == 0


def test_incremental_bookkeeping_matches_a_recomputation_after_sweeps() -> None:
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.standard_normal((120, 2)), axis=0)  # a random walk
    v = np.gradient(x, axis=0) + 0.3 * rng.standard_normal((120, 2))
    prior = NIWPrior.from_data(x, nu=6.0, scale_fraction=0.3)
    neighbours, similarities = pc_gmm._neighbours(physical_similarity(x, v, 0.05))
    sampler = pc_gmm._LinkSampler(x - prior.mean, neighbours, similarities, 1.0, prior,
                                  np.random.default_rng(0))
    sampler.draw_from_prior()
    partitions = set()
    for _ in range(3):
        sampler.sweep()
        partitions.add(tuple(sampler.labels.tolist()))
    assert len(partitions) > 1  # tables did split and merge
    incremental = (sampler.labels.copy(), [list(r) for r in sampler.stats],
                   list(sampler.log_ev), sampler.log_posterior(),
                   [set(c) for c in sampler._children], sorted(sampler._free))
    sampler.rebuild()  # everything from the links alone
    labels, stats, log_ev, log_posterior, children, free = incremental
    assert impurity(labels, sampler.labels) == impurity(sampler.labels, labels) == 0.0
    for slot in np.unique(labels):
        again = sampler.labels[labels == slot][0]
        assert np.allclose(stats[slot], sampler.stats[again], rtol=1e-9, atol=1e-9)
        assert log_ev[slot] == pytest.approx(sampler.log_ev[again], abs=1e-8)
        assert log_ev[slot] == pytest.approx(prior.log_evidence(x[labels == slot]), abs=1e-8)
    assert all(log_ev[k] == 0.0 and stats[k][0] == 0.0 for k in free)
    assert len(free) == len(x) - len(np.unique(labels))
    assert children == sampler._children
    assert log_posterior == pytest.approx(sampler.log_posterior(), abs=1e-7)


def test_same_seed_same_model_and_another_seed_another_chain() -> None:
    x, v, _ = right_angle(40)
    first = PhysicallyConsistentGMM(n_sweeps=5, random_state=7).fit(x, v)
    second = PhysicallyConsistentGMM(n_sweeps=5, random_state=7).fit(x, v)
    other = PhysicallyConsistentGMM(n_sweeps=5, random_state=8).fit(x, v)
    assert first.log_posterior_ == second.log_posterior_
    assert np.array_equal(first.labels_, second.labels_)
    assert np.array_equal(first.covariances_, second.covariances_)
    assert first.log_posterior_ != other.log_posterior_


def test_zero_velocities_are_allowed() -> None:
    x, _, _ = right_angle(20)
    model = PhysicallyConsistentGMM(n_sweeps=3).fit(x, np.zeros_like(x))
    assert model.n_components_ >= 1
    assert np.all(np.isfinite(model.log_posterior_))


# -- validation --------------------------------------------------------------------------

GOOD_X = np.arange(20.0).reshape(10, 2)


@pytest.mark.parametrize(("positions", "velocities", "kwargs", "message"), [
    (np.arange(10.0), np.arange(10.0), {}, "positions must have shape"),
    (GOOD_X, GOOD_X[:9], {}, "velocities must have the shape"),
    (GOOD_X[:1], GOOD_X[:1], {}, "at least 2 points"),
    (np.where(GOOD_X == 3, np.nan, GOOD_X), GOOD_X, {}, "positions has NaN"),
    (GOOD_X, np.where(GOOD_X == 3, np.inf, GOOD_X), {}, "velocities has NaN"),
    (GOOD_X, GOOD_X, {"concentration": 0.0}, "concentration"),
    (GOOD_X, GOOD_X, {"length_scale": -1.0}, "length_scale"),
    (GOOD_X, GOOD_X, {"n_sweeps": 0}, "n_sweeps"),
    (GOOD_X, GOOD_X, {"n_sweeps": 2.5}, "n_sweeps"),
    (GOOD_X, GOOD_X, {"max_points": 1}, "max_points"),
    (GOOD_X, GOOD_X, {"reg_covar": float("nan")}, "reg_covar"),
    (GOOD_X, GOOD_X, {"random_state": "seed"}, "random_state"),
])
def test_bad_input_is_refused_naming_the_argument(positions: np.ndarray,
                                                  velocities: np.ndarray, kwargs: dict,
                                                  message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PhysicallyConsistentGMM(**kwargs).fit(positions, velocities)


def test_predict_proba_checks_its_input() -> None:
    model = PhysicallyConsistentGMM()
    with pytest.raises(ValueError, match="not fitted"):
        model.predict_proba(GOOD_X)
    model.fit(GOOD_X, np.ones_like(GOOD_X))
    with pytest.raises(ValueError, match=r"positions must have shape \(N, 2\)"):
        model.predict_proba(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="NaN"):
        model.predict_proba(np.array([[np.nan, 0.0]]))
