"""Tests of lfd_ros.models.seds and lfd_ros.models.dynamical_system."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import approx_fprime
from scipy.special import logsumexp

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.models import SEDS, GMRDynamics, MotionModel, select_n_components
from lfd_ros.models.dynamical_system import demo_velocities, prepare_ds_data, safe_step
from lfd_ros.models.gmm import GaussianMixture
from lfd_ros.models.seds import _Problem, stability_certificate

FAST = {"max_iter": 60, "em_max_iter": 30, "max_samples": 300}


def curved_demos(d: int = 2, n_demos: int = 3, n: int = 120, goal=None, seed: int = 0,
                 with_velocities: bool = True) -> DemonstrationSet:
    """Smooth curved reaches ending at ``goal`` (minimum-jerk progress plus a bend)."""
    rng = np.random.default_rng(seed)
    goal = np.zeros(d) if goal is None else np.asarray(goal, float)
    times = np.linspace(0.0, 2.0, n)
    s = times / times[-1]
    progress = 10 * s**3 - 15 * s**4 + 6 * s**5
    demos = []
    for m in range(n_demos):
        # Starts spread along the last axis, one bend for all: the demonstrations do not cross.
        spread = np.r_[3.0, np.zeros(d - 1)] + (m - (n_demos - 1) / 2) * np.r_[np.zeros(d - 1), 0.8]
        start = spread + rng.uniform(-0.05, 0.05, d)
        bend = rng.uniform(0.6, 0.7) * np.r_[0.0, 1.0, np.zeros(d - 2)]
        positions = (goal + np.outer(1 - progress, start - goal)
                     + np.outer(np.sin(np.pi * progress), bend))
        velocities = np.gradient(positions, times, axis=0) if with_velocities else None
        demos.append(Demonstration(times, positions, velocities=velocities,
                                   label=f"reach {m}"))
    return DemonstrationSet(demos)


def lyapunov_derivative(model: SEDS, points: np.ndarray) -> np.ndarray:
    """``(x − x*)ᵀ f(x − x*)`` at many points (must be < 0 away from the target)."""
    rel = points - model.goal
    return np.sum(rel * model.velocity_field(points), axis=1)


# -- certificate and stability ---------------------------------------------------------


@settings(max_examples=10, deadline=None, database=None)
@given(
    seed=st.integers(0, 2**16),
    d=st.integers(2, 3),
    k=st.integers(1, 3),
    objective=st.sampled_from(["mse", "likelihood"]),
    init=st.sampled_from(["kmeans", "dbscan"]),
)
def test_certificate_holds_on_random_demonstrations(seed, d, k, objective, init) -> None:
    rng = np.random.default_rng(seed)
    times = np.linspace(0, 1, 40)
    demos = []
    for m in range(2):  # random walks: nothing about them is stable
        steps = rng.standard_normal((40, d)) * rng.uniform(0.01, 10.0)
        demos.append(Demonstration(times, np.cumsum(steps, axis=0), label=f"walk {m}"))
    model = SEDS(k, objective=objective, init=init, random_state=seed, **FAST).fit(demos)
    assert model.certificate_.shape == (model.n_components_,)
    assert (model.certificate_ < 0).all() and model.certified
    assert np.allclose(stability_certificate(model.A_), model.certificate_)
    # The certificate is about the matrices the field uses: Σ_ẋx Σ_x⁻¹ of the stored mixture.
    cov = model.covariances_
    a = np.linalg.solve(cov[:, :d, :d], cov[:, :d, d:]).transpose(0, 2, 1)
    assert np.allclose(a, model.A_, rtol=1e-6, atol=1e-9 * np.abs(a).max())
    points = model.goal + rng.standard_normal((200, d)) * 10.0 ** rng.uniform(-3, 3, (200, 1))
    assert (lyapunov_derivative(model, points) < 0).all()
    assert np.allclose(model.runner().velocity_at(model.goal), 0.0, atol=1e-12)


@pytest.mark.parametrize("d", [2, 3])
def test_reproductions_from_random_starts_converge(d: int) -> None:
    goal = np.arange(1.0, d + 1.0)
    model = SEDS(3, random_state=0, **FAST).fit(curved_demos(d, goal=goal))
    rng = np.random.default_rng(d)
    for _ in range(5):
        start = goal + rng.uniform(-10, 10, d)
        times, path, velocities = model.reproduce(start, dt=0.1, max_duration=2000.0)
        distances = np.linalg.norm(path - goal, axis=1)
        assert distances[-1] <= model.goal_tolerance_
        assert np.all(np.diff(distances) <= 1e-12)  # ‖x − x*‖ is a Lyapunov function
        assert times.shape[0] == path.shape[0] == velocities.shape[0]


def test_sedsfit_follows_the_demonstrations() -> None:
    demos = curved_demos(2, n_demos=4)
    model = SEDS(3, random_state=0, max_samples=None).fit(demos)
    x = np.vstack([d.positions for d in demos])
    v = np.vstack([d.velocities for d in demos])
    rmse = np.sqrt(np.mean(np.sum((model.velocity_field(x) - v) ** 2, axis=1)))
    assert rmse < 0.2 * np.sqrt(np.mean(np.sum(v**2, axis=1)))
    for demo in demos:
        _, path, _ = model.reproduce(demo.positions[0])
        assert np.linalg.norm(path[-1] - model.goal) <= model.goal_tolerance_
        # The reproduction stays near its demonstration (Hausdorff-like bound).
        gaps = np.min(np.linalg.norm(path[:, None] - demo.positions[None], axis=2), axis=1)
        assert gaps.max() < 0.2


@pytest.mark.parametrize("objective", ["mse", "likelihood"])
def test_both_objectives_decrease_from_the_initial_guess(objective: str) -> None:
    model = SEDS(3, objective=objective, random_state=0, max_iter=80).fit(curved_demos())
    assert model.objective_ < model.initial_objective_
    assert model.n_iter_ > 0


@pytest.mark.parametrize(("objective", "direction_weight"),
                         [("mse", 0.0), ("mse", 1.5), ("likelihood", 0.0)])
@pytest.mark.parametrize("d", [2, 3])
def test_analytic_gradient_matches_finite_differences(objective: str, direction_weight: float,
                                                      d: int) -> None:
    rng = np.random.default_rng(d)
    x = rng.standard_normal((60, d))
    v = -x + 0.2 * rng.standard_normal((60, d))
    v[-1] = 0.0  # the appended zero-velocity sample has no direction
    problem = _Problem(x, v, 3, objective, 1e-3, 1e-6, direction_weight)
    theta = problem.initial(GaussianMixture(3, random_state=0).fit(np.hstack([x, v])))
    theta = theta + 0.1 * rng.standard_normal(theta.shape)
    numeric = approx_fprime(theta, lambda t: problem.value_and_grad(t)[0], 1e-7)
    analytic = problem.value_and_grad(theta)[1]
    assert np.allclose(analytic, numeric, rtol=1e-4, atol=1e-5)


def test_direction_weight_adds_the_mean_cosine_error_to_the_mse_objective() -> None:
    rng = np.random.default_rng(0)
    x = rng.standard_normal((80, 2))
    v = -x + 0.3 * rng.standard_normal((80, 2))
    v[-1] = 0.0
    plain = _Problem(x, v, 2, "mse", 1e-3, 1e-6)
    weighted = _Problem(x, v, 2, "mse", 1e-3, 1e-6, direction_weight=2.0)
    theta = plain.initial(GaussianMixture(2, random_state=0).fit(np.hstack([x, v])))
    a, _ = plain.layout.a_matrices(theta, plain.eps)
    log_gate = plain.gates(theta)[0]
    h = np.exp(log_gate - logsumexp(log_gate, axis=0))  # h_k(x_n), (K, N)
    f = np.einsum("kn,knd->nd", h, x[None] @ np.swapaxes(a, 1, 2))
    cosine = np.sum(f[:-1] * v[:-1], 1) / (np.linalg.norm(f[:-1], axis=1)
                                             * np.linalg.norm(v[:-1], axis=1))
    expected = np.sum(1.0 - cosine) / 80
    difference = weighted.value_and_grad(theta)[0] - plain.value_and_grad(theta)[0]
    assert difference == pytest.approx(2.0 * expected, rel=1e-4)


def test_direction_term_lowers_the_direction_error_of_the_fit() -> None:
    demos = curved_demos(n_demos=3)
    x = np.vstack([d.positions for d in demos])
    v = np.vstack([d.velocities for d in demos])
    moving = np.linalg.norm(v, axis=1) > 1e-9

    def direction_error(model: SEDS) -> float:
        f = model.velocity_field(x)[moving]
        cos = np.sum(f * v[moving], 1) / (np.linalg.norm(f, axis=1)
                                          * np.linalg.norm(v[moving], axis=1))
        return float(np.mean(1.0 - cos))

    plain = SEDS(3, random_state=0, direction_weight=0.0, **FAST).fit(demos)
    weighted = SEDS(3, random_state=0, direction_weight=5.0, **FAST).fit(demos)
    assert weighted.direction_weight_ == 5.0 and plain.direction_weight_ == 0.0
    assert SEDS(3, **FAST).fit(demos).direction_weight_ == 1.0  # the mse default
    assert direction_error(weighted) < direction_error(plain)
    assert weighted.certified


def test_velocities_are_estimated_when_missing() -> None:
    with_v = curved_demos(with_velocities=True)
    without = curved_demos(with_velocities=False)
    for a, b in zip(without, with_v):
        estimate = demo_velocities(a)  # Savitzky–Golay: uniform sampling
        assert estimate.shape == b.velocities.shape
        assert np.allclose(estimate, b.velocities, atol=0.05 * np.abs(b.velocities).max())
    uneven = without[0].replace(times=without[0].times ** 1.1)
    assert np.allclose(demo_velocities(uneven),  # non-uniform: gradient over the times
                       np.gradient(uneven.positions, uneven.times, axis=0, edge_order=2))
    assert SEDS(2, random_state=0, **FAST).fit(without).certified


def test_preprocessing_shifts_trims_and_appends_a_zero_velocity() -> None:
    demos = curved_demos(2, goal=[1.0, 2.0])
    moved = DemonstrationSet([demos[0], demos[1].replace(positions=demos[1].positions + 0.1)])
    times = moved[0].times
    still = np.vstack([np.repeat(moved[0].positions[:1], 10, 0), moved[0].positions,
                       np.repeat(moved[0].positions[-1:], 10, 0)])
    padded = Demonstration(np.linspace(0, 2.4, still.shape[0]), still, label="padded")
    data = prepare_ds_data(DemonstrationSet([*moved, padded]))
    assert np.allclose(data.target, np.mean([d.goal for d in moved] + [padded.goal], axis=0))
    for x, v in zip(data.positions, data.velocities):
        assert np.allclose(x[-1], 0.0) and np.allclose(v[-1], 0.0)
    assert data.positions[2].shape[0] < still.shape[0]  # still ends trimmed
    assert times.shape[0] > 0


# -- online interface ------------------------------------------------------------------


def test_step_cannot_overshoot_even_with_a_huge_tick() -> None:
    model = SEDS(2, random_state=0, **FAST).fit(curved_demos())
    assert isinstance(model, MotionModel)
    rng = np.random.default_rng(0)
    runner = model.runner()
    runner.start(model.goal + 1.0)
    for _ in range(20):
        state = model.goal + rng.uniform(-5, 5, 2)
        result = runner.step(state, dt=100.0)
        assert np.linalg.norm(result.position - model.goal) <= np.linalg.norm(state - model.goal)
        # The reference is where the commanded velocity takes the state in one tick.
        assert np.allclose(result.position, state + 100.0 * result.velocity)
    rel = np.array([1.0, 0.0])
    assert safe_step(rel, np.array([-1.0, 0.0]), 5.0) == pytest.approx(1.0)
    assert safe_step(rel, np.array([1.0, 0.0]), 5.0) == 5.0


def test_online_run_reaches_the_goal_and_a_goal_change_has_no_velocity_jump() -> None:
    demos = curved_demos()
    model = SEDS(2, random_state=0, **FAST).fit(demos)
    state = demos[0].positions[0].copy()
    runner = model.runner()
    runner.start(state)
    previous = None
    for tick in range(4000):
        if tick == 50:
            runner.set_goal(model.goal + np.array([0.5, -0.5]))
        result = runner.step(state, 0.01)
        if previous is not None:
            assert np.linalg.norm(result.velocity - previous) < 0.5
        previous = result.velocity
        state = result.position
        if result.done:
            break
    assert result.done
    assert np.linalg.norm(state - np.array([0.5, -0.5])) <= model.goal_tolerance_


# -- choice of K -----------------------------------------------------------------------


@pytest.mark.parametrize("criterion", ["bic", "dtw"])
def test_select_n_components_sweeps_the_candidates(criterion: str) -> None:
    model, scores = select_n_components(curved_demos(), candidates=(1, 2, 3),
                                        criterion=criterion, random_state=0, **FAST)
    assert sorted(scores) == [1, 2, 3]
    assert all(np.isfinite(list(scores.values())))
    assert scores[model.n_components_] == min(scores.values())
    assert model.certified


def clustered_demos(n_clusters: int, seed: int = 0) -> DemonstrationSet:
    """Demonstrations whose samples ``[x; ẋ]`` form ``n_clusters`` Gaussian clumps.

    Clump ``c`` sits at position ``p_c`` (on a half circle around the origin) with velocity
    ``−p_c / 2`` (towards the target); each demonstration visits every clump in turn, its
    samples scattered around the clump (positions σ = 0.1, velocities σ = 0.05).
    """
    rng = np.random.default_rng(seed)
    angles = np.linspace(0.0, np.pi, n_clusters)
    centres = 3.0 * np.column_stack([np.cos(angles), np.sin(angles)])
    per_clump = 40
    demos = []
    for _ in range(3):
        positions = np.repeat(centres, per_clump, axis=0)
        velocities = -0.5 * positions + 0.05 * rng.standard_normal(positions.shape)
        positions = positions + 0.1 * rng.standard_normal(positions.shape)
        times = 0.01 * np.arange(positions.shape[0])
        demos.append(Demonstration(times, positions, velocities=velocities))
    return DemonstrationSet(demos)


# The clumps' velocities are not the derivative of their positions: the velocity policy
# rejects them (VelocityWarning) and estimates them; the clumps in x still set K.
@pytest.mark.filterwarnings("ignore::lfd_ros.errors.VelocityWarning")
def test_gmm_bic_picks_more_components_for_more_clusters() -> None:
    few, _ = select_n_components(clustered_demos(2), candidates=range(1, 9),
                                 criterion="gmm_bic", random_state=0, **FAST)
    many, scores = select_n_components(clustered_demos(6), candidates=range(1, 9),
                                       criterion="gmm_bic", random_state=0, **FAST)
    # One component per clump, plus at most one for the sample appended at the target.
    assert few.n_components_ <= 3 < 6 <= many.n_components_
    assert sorted(scores) == list(range(1, 9))
    assert scores[many.n_components_] == min(scores.values())
    assert few.certified and many.certified


def test_gmm_bic_fits_seds_once_from_the_chosen_mixture() -> None:
    demos = curved_demos()
    model, _ = select_n_components(demos, candidates=(2, 3), criterion="gmm_bic",
                                   random_state=0, **FAST)
    direct = SEDS(model.n_components_, random_state=0, **FAST).fit(demos)
    np.testing.assert_allclose(model.means_, direct.means_)
    with pytest.raises(ValueError, match="criterion"):
        select_n_components(demos, criterion="aic")


def test_more_initialisations_keep_the_lowest_objective() -> None:
    demos = curved_demos()
    one = SEDS(3, random_state=0, **FAST).fit(demos)
    three = SEDS(3, random_state=0, n_init=3, **FAST).fit(demos)
    assert three.init_objectives_.shape == (3,)
    assert three.init_objectives_[0] == pytest.approx(one.objective_, rel=1e-12)
    assert three.objective_ == three.init_objectives_.min() <= one.objective_
    assert three.certified
    # select_n_components passes n_init to the final fit; the selection is unchanged.
    chosen, scores = select_n_components(demos, candidates=(2, 3), criterion="gmm_bic",
                                         random_state=0, n_init=3, **FAST)
    plain, plain_scores = select_n_components(demos, candidates=(2, 3), criterion="gmm_bic",
                                              random_state=0, **FAST)
    assert scores == plain_scores and chosen.n_components_ == plain.n_components_
    assert chosen.init_objectives_.shape == (3,)
    assert chosen.objective_ <= plain.objective_
    with pytest.raises(ValueError, match="n_init"):
        select_n_components(demos, candidates=(2,), criterion="gmm_bic", n_init=0)


# -- serialization -----------------------------------------------------------------------


def test_round_trip_through_json_keeps_the_field_and_the_certificate() -> None:
    model = SEDS(3, objective="likelihood", random_state=0, **FAST).fit(curved_demos())
    data = json.loads(json.dumps(model.to_dict()))
    assert data["type"] == "seds" and data["version"] == 1
    assert data["hyperparameters"]["objective"] == "likelihood"
    loaded = SEDS.from_dict(data)
    points = np.random.default_rng(0).uniform(-4, 4, size=(30, 2))
    assert np.allclose(loaded.velocity_field(points), model.velocity_field(points), atol=1e-12)
    assert np.allclose(loaded.certificate_, model.certificate_)
    assert loaded.to_dict() == data
    assert loaded.goal_tolerance_ == model.goal_tolerance_
    assert data["hyperparameters"]["n_init"] == 1
    # Files written before n_init existed load with the default, one initialisation.
    del data["hyperparameters"]["n_init"]
    assert SEDS.from_dict(data).n_init == 1


def test_from_dict_refuses_an_unstable_mixture_and_bad_fields() -> None:
    data = SEDS(2, random_state=0, **FAST).fit(curved_demos()).to_dict()
    unstable = json.loads(json.dumps(data))
    cov = np.array(unstable["covariances"])
    cov[0, 2:, :2] = cov[0, :2, :2]  # Σ_ẋx = Σ_x  ⇒  A_0 = I
    cov[0, :2, 2:] = cov[0, :2, :2]
    cov[0, 2:, 2:] = 2.0 * cov[0, :2, :2]
    unstable["covariances"] = cov.tolist()
    with pytest.raises(ValueError, match="certificate"):
        SEDS.from_dict(unstable)
    for key in ("certificate", "names", "means"):
        broken = json.loads(json.dumps(data))
        broken.pop(key)
        with pytest.raises(ValueError, match=key):
            SEDS.from_dict(broken)
    with pytest.raises(ValueError, match="type"):
        SEDS.from_dict({**data, "type": "gmr"})
    with pytest.raises(ValueError, match="type"):
        GMRDynamics.from_dict(data)


# -- bad input -------------------------------------------------------------------------


def test_more_components_than_samples_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="larger than the"):
        SEDS(500, max_samples=None).fit(curved_demos(n=40))


def test_demonstrations_not_ending_together_need_the_shift_option() -> None:
    demos = curved_demos()
    apart = DemonstrationSet([demos[0], demos[1].replace(positions=demos[1].positions + 1.0)])
    with pytest.raises(ValueError, match="do not end at the same point"):
        SEDS(2, shift_to_target=False, **FAST).fit(apart)
    with pytest.raises(ValueError, match="do not end at the same point"):
        GMRDynamics(2, shift_to_target=False).fit(apart)
    assert SEDS(2, shift_to_target=True, random_state=0, **FAST).fit(apart).certified
    together = SEDS(2, shift_to_target=False, random_state=0, **FAST).fit(demos)
    assert np.allclose(together.goal, demos[0].goal)


def test_nan_and_single_sample_demonstrations_are_value_errors() -> None:
    times = np.linspace(0, 1, 10)
    positions = np.zeros((10, 2))
    positions[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        SEDS(2).fit(Demonstration(times, positions))
    with pytest.raises(ValueError, match="too few samples"):
        SEDS(2).fit([Demonstration(np.array([0.0]), np.zeros((1, 2)))])
    with pytest.raises(ValueError, match="never moves"):
        SEDS(1).fit(Demonstration(times, np.zeros((10, 2))))
    with pytest.raises(ValueError, match="Demonstration"):
        SEDS(1).fit([np.zeros((10, 2))])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"objective": "mae"}, "objective"),
        ({"stability_margin": 0.0}, "stability_margin"),
        ({"direction_weight": -1.0}, "direction_weight"),
        ({"direction_weight": float("nan")}, "direction_weight"),
        ({"objective": "likelihood", "direction_weight": 0.5}, "direction_weight"),
        ({"max_iter": -1}, "max_iter"),
        ({"n_init": 0}, "n_init"),
        ({"n_init": 1.5}, "n_init"),
        ({"n_init": True}, "n_init"),
        ({"n_components": 0}, "n_components"),
        ({"init": "spectral"}, "init"),
        ({"goal_time_constant": -1.0}, "goal_time_constant"),
    ],
)
def test_bad_hyperparameters_are_value_errors(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        SEDS(**{"n_components": 2, **kwargs}).fit(curved_demos())


def test_online_calls_check_their_arguments() -> None:
    runner = SEDS(2, random_state=0, **FAST).fit(curved_demos()).runner()
    with pytest.raises(ValueError, match="state"):
        runner.step(np.zeros(3), 0.01)
    with pytest.raises(ValueError, match="dt"):
        runner.step(np.zeros(2), 0.0)
    with pytest.raises(ValueError, match="goal"):
        runner.set_goal(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="velocity"):
        runner.start(np.zeros(2), np.array([np.inf, 0.0]))


@pytest.mark.parametrize("kind", [SEDS, GMRDynamics])
def test_runners_are_independent_and_leave_the_model_unchanged(kind: type) -> None:
    demos = curved_demos()
    options = FAST if kind is SEDS else {}
    model = kind(2, random_state=0, goal_time_constant=0.2, **options).fit(demos)
    before = json.dumps(model.to_dict())
    start = demos[0].positions[0].copy()
    moved, plain = model.runner(), model.runner()
    assert not moved.started
    moved.start(start)
    other, trajectory = start.copy(), [start.copy()]
    for tick in range(300):
        if tick == 10:
            moved.set_goal(model.goal + np.array([0.5, -0.5]))
        other = moved.step(other, 0.01).position
        trajectory.append(plain.step(trajectory[-1], 0.01).position)  # starts on step 1
    assert plain.started
    assert json.dumps(model.to_dict()) == before
    np.testing.assert_array_equal(model.goal, model.target_)
    np.testing.assert_array_equal(plain.goal, model.target_)
    np.testing.assert_array_equal(plain.attractor, model.target_)
    assert not np.allclose(moved.attractor, model.target_)
    # the undisturbed run is the offline reproduction (the same safe steps)
    _, path, _ = model.reproduce(start, dt=0.01, max_duration=3.0)
    np.testing.assert_allclose(trajectory[: len(path)], path, atol=1e-12)
