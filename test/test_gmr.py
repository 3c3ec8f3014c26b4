"""Tests of lfd_ros.models.gmr: GMR against a brute-force conditional Gaussian, and the
unconstrained GMR dynamical system."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import multivariate_normal

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.models import GaussianMixtureRegression, GMRDynamics, MotionModel


def random_mixture(rng: np.random.Generator, k: int, d: int):
    priors = rng.dirichlet(np.ones(k))
    means = 2.0 * rng.standard_normal((k, d))
    factors = rng.standard_normal((k, d, d))
    covs = factors @ factors.transpose(0, 2, 1) + 0.3 * np.eye(d)
    return priors, means, covs


def brute_force(priors, means, covs, x, i, o):
    """Conditional mean and covariance of y = z[o] given z[i] = x, one point at a time."""
    out_mean, out_cov = [], []
    for point in x:
        dens = np.array([p * multivariate_normal(m[i], c[np.ix_(i, i)]).pdf(point)
                         for p, m, c in zip(priors, means, covs)])
        h = dens / dens.sum()
        ys, cs = [], []
        for m, c in zip(means, covs):
            gain = np.linalg.solve(c[np.ix_(i, i)], c[np.ix_(i, o)]).T
            ys.append(m[o] + gain @ (point - m[i]))
            cs.append(c[np.ix_(o, o)] - gain @ c[np.ix_(i, o)])
        ys, cs = np.array(ys), np.array(cs)
        mean = h @ ys
        second = np.einsum("k,kab->ab", h, cs + ys[:, :, None] * ys[:, None, :])
        out_mean.append(mean)
        out_cov.append(second - np.outer(mean, mean))
    return np.array(out_mean), np.array(out_cov)


@settings(max_examples=15, deadline=None, database=None)
@given(seed=st.integers(0, 2**16), k=st.integers(1, 5), d_in=st.integers(1, 3),
       d_out=st.integers(1, 2))
def test_gmr_matches_the_brute_force_conditional_gaussian(seed, k, d_in, d_out) -> None:
    rng = np.random.default_rng(seed)
    priors, means, covs = random_mixture(rng, k, d_in + d_out)
    i = rng.permutation(d_in + d_out)
    inputs, outputs = np.sort(i[:d_in]), np.sort(i[d_in:])
    gmr = GaussianMixtureRegression(priors, means, covs, inputs, outputs)
    x = 1.5 * rng.standard_normal((6, d_in))
    expected_mean, expected_cov = brute_force(priors, means, covs, x, inputs, outputs)
    mean, cov = gmr.predict(x, return_covariance=True)
    assert np.allclose(mean, expected_mean, rtol=1e-8, atol=1e-8)
    assert np.allclose(cov, expected_cov, rtol=1e-7, atol=1e-8)
    single = np.array([gmr.predict_one(point) for point in x])
    assert np.allclose(single, expected_mean, rtol=1e-7, atol=1e-7)


def test_one_component_gmr_is_linear_regression() -> None:
    rng = np.random.default_rng(0)
    priors, means, covs = random_mixture(rng, 1, 3)
    gmr = GaussianMixtureRegression(priors, means, covs, [0, 1], [2])
    x = rng.standard_normal((4, 2))
    gain = np.linalg.solve(covs[0][:2, :2], covs[0][:2, 2])
    assert np.allclose(gmr.predict(x)[:, 0], means[0, 2] + (x - means[0, :2]) @ gain)


def test_weights_stay_finite_far_from_every_component() -> None:
    rng = np.random.default_rng(1)
    gmr = GaussianMixtureRegression(*random_mixture(rng, 4, 4))
    far = np.array([[1e8, -1e8], [1e3, 2e3]])
    h = gmr.weights(far)
    assert np.isfinite(h).all() and np.allclose(h.sum(axis=1), 1.0)
    assert np.isfinite(gmr.predict(far)).all()
    assert np.isfinite(gmr.predict_one(far[1])).all()


def test_bad_mixture_is_refused_naming_the_field() -> None:
    rng = np.random.default_rng(2)
    priors, means, covs = random_mixture(rng, 2, 2)
    with pytest.raises(ValueError, match="priors"):
        GaussianMixtureRegression([0.5, 0.6], means, covs)
    bad = covs.copy()
    bad[0] = -np.eye(2)
    with pytest.raises(ValueError, match="covariances"):
        GaussianMixtureRegression(priors, means, bad)
    with pytest.raises(ValueError, match="means"):
        GaussianMixtureRegression(priors, means[:, :1][:, :, None], covs)


# -- GMR dynamical system --------------------------------------------------------------


def spiral_demos(n_demos: int = 3, n: int = 150, rate: float = 50.0) -> DemonstrationSet:
    """Demonstrations of ẋ = A (x − g) with A = [[−1, −2], [2, −1]], ending near g."""
    a = np.array([[-1.0, -2.0], [2.0, -1.0]])
    goal = np.array([0.3, -0.2])
    times = np.arange(n) / rate
    demos = []
    for m in range(n_demos):
        angle = 2 * np.pi * m / n_demos
        x0 = 2.0 * np.array([np.cos(angle), np.sin(angle)])
        # Closed form: x(t) = e^{−t} R(2t) x0.
        c, s = np.cos(2 * times), np.sin(2 * times)
        rel = np.exp(-times)[:, None] * np.column_stack([c * x0[0] - s * x0[1],
                                                          s * x0[0] + c * x0[1]])
        demos.append(Demonstration(times, rel + goal, names=("x", "y"),
                                   velocities=rel @ a.T, label=f"spiral {m}"))
    return DemonstrationSet(demos)


def test_gmr_dynamics_fits_the_demonstrated_velocities() -> None:
    demos = spiral_demos()
    model = GMRDynamics(4, random_state=0).fit(demos)
    assert isinstance(model, MotionModel)
    assert model.n_dims == 2 and model.names_ == ("x", "y")
    x = np.vstack([d.positions for d in demos])
    v = np.vstack([d.velocities for d in demos])
    error = np.sqrt(np.mean(np.sum((model.velocity_field(x) - v) ** 2, axis=1)))
    assert error < 0.2 * np.sqrt(np.mean(np.sum(v**2, axis=1)))
    runner = model.runner()
    single = np.array([runner.velocity_at(p) for p in x[::25]])
    assert np.allclose(single, model.velocity_field(x[::25]), atol=1e-9)


def test_gmr_dynamics_round_trips_through_json() -> None:
    model = GMRDynamics(3, random_state=1).fit(spiral_demos())
    data = json.loads(json.dumps(model.to_dict()))
    assert data["type"] == "gmr" and data["version"] == 1
    loaded = GMRDynamics.from_dict(data)
    points = np.random.default_rng(3).uniform(-2, 2, size=(20, 2))
    assert np.allclose(loaded.velocity_field(points), model.velocity_field(points))
    assert np.allclose(loaded.goal, model.goal)
    assert loaded.names_ == model.names_
    assert loaded.to_dict() == data


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(type="seds"), "type"),
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.pop("priors"), "priors"),
        (lambda d: d.update(target=[0.0]), "target"),
        (lambda d: d["hyperparameters"].update(colour="red"), "hyperparameters"),
        (lambda d: d.update(covariances="many"), "covariances"),
    ],
)
def test_gmr_dynamics_from_dict_names_the_bad_field(change, message) -> None:
    data = GMRDynamics(2, random_state=1).fit(spiral_demos()).to_dict()
    change(data)
    with pytest.raises(ValueError, match=message):
        GMRDynamics.from_dict(data)
