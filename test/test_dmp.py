"""Discrete DMP: accuracy, online behaviour, generalisation, serialization, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.data.synthetic import planar_shape
from lfd_ros.errors import DemonstrationError
from lfd_ros.evaluation.rollout import reproduce
from lfd_ros.metrics import dtw_distance
from lfd_ros.models import dmp as dmp_module
from lfd_ros.models.bases import PhaseBasis
from lfd_ros.models.dmp import DMP
from lfd_ros.models.fitting import ridge_weights
from lfd_ros.models.selection import elbow, select_n_weights

DT = 1e-3


def curve(n: int = 1001, dt: float = DT, scale: float = 1.0, flat_goal: bool = False) -> tuple[
    np.ndarray, np.ndarray
]:
    """2-D curve at rest at both ends (minimum-jerk timing)."""
    t = np.arange(n) * dt
    s = t / t[-1]
    m = 10 * s**3 - 15 * s**4 + 6 * s**5
    y1 = m + 0.25 * np.sin(2 * np.pi * m)
    y2 = 0.3 * np.sin(np.pi * m) ** 2 if flat_goal else 0.6 * m - 0.3 * np.sin(3 * np.pi * m)
    return t, scale * np.column_stack([y1, y2])


@pytest.fixture(scope="module")
def demo() -> Demonstration:
    t, y = curve()
    return Demonstration(t, y, names=("a", "b"))


@pytest.fixture(scope="module")
def model(demo: Demonstration) -> DMP:
    return DMP(50).fit(demo)


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def run_online(model: DMP, state0: np.ndarray, steps: int, dt: float = DT,
               tau: float | None = None) -> dict:
    """Closed loop with a perfect tracker (the measured state is the previous reference),
    on a fresh runner (returned as ``runner``)."""
    runner = model.runner()
    runner.start(state0, tau=tau)
    state = state0.copy()
    positions, velocities, dones = [state0], [np.zeros_like(state0)], []
    for _ in range(steps):
        result = runner.step(state, dt)
        state = result.position
        positions.append(result.position)
        velocities.append(result.velocity)
        dones.append(result.done)
    return {"y": np.array(positions), "v": np.array(velocities), "done": dones,
            "runner": runner}


# ---------------------------------------------------------------- accuracy


@pytest.mark.parametrize("formulation", ["ijspeert2013", "pastor2009"])
def test_reproduction_accuracy_on_the_demonstration_grid(
    demo: Demonstration, formulation: str
) -> None:
    model = DMP(50, formulation=formulation).fit(demo)
    reproduction = model.rollout(times=demo.times - demo.times[0])
    assert reproduction.positions.shape == demo.positions.shape
    assert rmse(reproduction.positions, demo.positions) < 2e-5
    # aligned with the grid: shifting by one sample makes it much worse (no step-ahead bug)
    assert rmse(reproduction.positions[1:], demo.positions[:-1]) > 10 * rmse(
        reproduction.positions, demo.positions
    )
    np.testing.assert_allclose(reproduction.positions[0], demo.start, atol=1e-12)


def test_lwr_is_the_papers_regression_and_less_accurate_than_ridge(demo: Demonstration) -> None:
    lwr = DMP(100, regression="lwr").fit(demo)
    ridge = DMP(100).fit(demo)
    t = demo.times - demo.times[0]
    error_lwr = rmse(lwr.rollout(times=t).positions, demo.positions)
    error_ridge = rmse(ridge.rollout(times=t).positions, demo.positions)
    assert error_lwr < 5e-3
    assert error_ridge < error_lwr / 10


def test_more_weights_reproduce_better(demo: Demonstration) -> None:
    t = demo.times - demo.times[0]
    errors = [rmse(DMP(n).fit(demo).rollout(times=t).positions, demo.positions)
              for n in (2, 8, 32)]
    assert errors[0] > errors[1] > errors[2]


def test_online_step_equals_the_open_loop_rollout(model: DMP, demo: Demonstration) -> None:
    online = run_online(model, demo.start, 1000)
    rollout = model.rollout(times=demo.times - demo.times[0])
    np.testing.assert_allclose(online["y"], rollout.positions, atol=1e-9)
    np.testing.assert_allclose(online["v"], rollout.velocities, atol=1e-8)
    assert online["done"][-1] and not any(online["done"][:-1])


def test_nonuniform_grid_matches_the_uniform_rollout(model: DMP) -> None:
    uniform = model.rollout(dt=DT)
    rng = np.random.default_rng(0)
    keep = np.sort(rng.choice(np.arange(1, 1000), 300, replace=False))
    times = np.concatenate([[0.0], uniform.times[keep], [uniform.times[-1]]])
    sparse = model.rollout(times=times)
    index = np.concatenate([[0], keep, [1000]])
    np.testing.assert_allclose(sparse.positions, uniform.positions[index], atol=1e-10)
    coarse = model.rollout(dt=10 * DT)  # internally refined to the demonstration step
    np.testing.assert_allclose(coarse.positions, uniform.positions[::10], atol=1e-10)


@pytest.mark.parametrize("n_dims", [1, 7])
def test_any_number_of_dimensions(n_dims: int) -> None:
    t = np.linspace(0.0, 2.0, 401)
    s = t / t[-1]
    ramp = 10 * s**3 - 15 * s**4 + 6 * s**5
    y = np.column_stack([(1 + k) * ramp + 0.2 * np.sin(np.pi * ramp * (k + 1))
                         for k in range(n_dims)])
    model = DMP(40).fit(t, y)
    assert model.weights_.shape == (40, n_dims)
    assert model.n_dims == n_dims
    assert rmse(model.rollout(times=t).positions, y) < 1e-3


def test_a_demonstration_that_starts_moving_is_reproduced_with_its_velocity() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    y = np.column_stack([np.sin(np.pi * t / 2), t**2])  # ẏ(0) = (π/2, 0), ends moving
    model = DMP(50).fit(t, y)
    run = model.rollout(times=t, start_velocity=[np.pi / 2, 0.0])
    assert rmse(run.positions[:-20], y[:-20]) < 1e-4  # the forcing term stops at τ


# ---------------------------------------------------------------- generalisation


@settings(max_examples=15, deadline=None, database=None)
@given(
    st.lists(st.floats(-2, 2), min_size=2, max_size=2),
    st.lists(st.floats(-2, 2), min_size=2, max_size=2),
    st.sampled_from(["ijspeert2013", "pastor2009"]),
)
def test_converges_to_the_goal_from_random_starts(
    model: DMP, start: list[float], goal: list[float], formulation: str
) -> None:
    candidate = model if formulation == "ijspeert2013" else _pastor(model)
    run = candidate.rollout(dt=5e-3, duration=4.0, start=start, goal=goal)
    assert np.isfinite(run.positions).all()
    np.testing.assert_allclose(run.positions[-1], goal, atol=1e-4)
    np.testing.assert_allclose(run.velocities[-1], 0.0, atol=1e-3)


_PASTOR: dict[int, DMP] = {}


def _pastor(model: DMP) -> DMP:
    if id(model) not in _PASTOR:
        t, y = curve()
        _PASTOR[id(model)] = DMP(50, formulation="pastor2009").fit(t, y)
    return _PASTOR[id(model)]


def test_several_demonstrations_of_one_skill() -> None:
    demos = []
    for scale, n in ((1.0, 1001), (1.5, 1301), (0.7, 801)):
        t, y = curve(n=n, scale=scale)
        demos.append(Demonstration(t + 5.0, y + 0.1, names=("a", "b")))  # times need not start at 0
    model = DMP(50).fit(DemonstrationSet(demos))
    assert model.n_demonstrations_ == 3
    assert model.tau_ == pytest.approx(np.mean([d.duration for d in demos]))
    np.testing.assert_allclose(model.goal_, np.mean([d.goal for d in demos], axis=0))
    for demo in demos:  # same shape, scaled in space and time: each one is reproduced
        run = model.rollout(times=demo.times - demo.times[0], start=demo.start,
                            goal=demo.goal, tau=demo.duration)
        assert rmse(run.positions, demo.positions) < 1e-4
    # a list of demonstrations is accepted too
    assert DMP(20).fit(demos).n_demonstrations_ == 3


def test_goal_equal_to_start_is_handled_explicitly() -> None:
    t, y = curve(flat_goal=True)  # dimension 1 leaves and returns to its start
    model = DMP(50).fit(t, y)
    assert model.amplitude_scaled_.tolist() == [True, False]
    run = model.rollout(times=t).positions
    assert np.sqrt(np.mean((run[:, 1] - y[:, 1]) ** 2)) < 1e-4  # not flat
    assert np.ptp(run[:, 1]) == pytest.approx(0.3, rel=1e-3)
    pastor = DMP(50, formulation="pastor2009").fit(t, y)
    assert np.sqrt(np.mean((pastor.rollout(times=t).positions[:, 1] - y[:, 1]) ** 2)) < 1e-4


def test_temporal_scaling(model: DMP) -> None:
    slow = model.rollout(dt=DT, tau=2 * model.tau_)
    fine = model.rollout(dt=DT / 2)
    assert slow.times[-1] == pytest.approx(2 * model.tau_)
    np.testing.assert_allclose(slow.positions, fine.positions, atol=1e-10)
    np.testing.assert_allclose(slow.velocities, fine.velocities / 2, atol=1e-8)
    # online: the same through the runner's tau
    online = run_online(model, model.start_, 2000, tau=2 * model.tau_)
    np.testing.assert_allclose(online["y"], slow.positions, atol=1e-9)
    runner = model.runner()
    runner.tau = 2 * model.tau_
    runner.start(model.start_)
    np.testing.assert_array_equal(runner.step(model.start_, DT).position, online["y"][1])


# ---------------------------------------------------------------- online features


def test_goal_change_mid_motion_keeps_acceleration_continuous(model: DMP) -> None:
    shift = np.array([0.2, -0.2])
    runner = model.runner()
    runner.start(model.start_)
    state = model.start_.copy()
    accelerations = []
    velocity = np.zeros(2)
    for k in range(2500):
        if k == 500:
            runner.set_goal(model.goal_ + shift)
            np.testing.assert_allclose(runner.filtered_goal, model.goal_)  # filtered, not yet
        result = runner.step(state, DT)
        accelerations.append((result.velocity - velocity) / DT)
        velocity, state = result.velocity, result.position
    accelerations = np.array(accelerations)
    jumps = np.abs(np.diff(accelerations, axis=0)).max(axis=1)
    # an unfiltered goal would jump the acceleration by α_z β_z / τ² · 0.2 ≈ 31 units/s²
    assert jumps[495:505].max() < 1.0
    assert jumps[495:505].max() < 3 * jumps[400:490].max()
    np.testing.assert_allclose(state, model.goal_ + shift, atol=1e-3)
    assert result.done
    np.testing.assert_array_equal(runner.goal, model.goal_ + shift)
    np.testing.assert_array_equal(model.goal, model.goal_)  # the run's goal, not the model's


def test_start_from_measured_state_and_velocity(model: DMP) -> None:
    start = np.array([0.3, -0.2])
    velocity = np.array([0.5, 0.1])
    runner = model.runner()
    runner.start(start, velocity)
    result = runner.step(start, DT)
    np.testing.assert_allclose(result.position, start + velocity * DT, atol=1e-5)
    np.testing.assert_allclose(runner.velocity_at(start), result.velocity)
    reference = model.rollout(dt=DT, duration=DT, start=start, start_velocity=velocity)
    np.testing.assert_allclose(result.position, reference.positions[-1], atol=1e-12)


def test_phase_stopping_holds_the_phase_while_the_robot_is_held(demo: Demonstration) -> None:
    model = DMP(50, alpha_phase_stop=1e6).fit(demo)
    runner = model.runner()
    runner.start(demo.start)
    held = demo.start.copy()
    for _ in range(500):
        runner.step(held, DT)  # the robot does not move
    assert runner.phase > 0.8  # undisturbed it would be exp(−4.6 · 0.5) ≈ 0.1
    state, steps, result = runner.position, 0, None
    while steps < 5000:  # released: it completes and reaches the goal
        result = runner.step(state, DT)
        state = result.position
        steps += 1
        if result.done:
            break
    assert result is not None and result.done
    np.testing.assert_allclose(state, demo.goal, atol=1e-3)
    free = DMP(50).fit(demo).runner()
    free.start(demo.start)
    for _ in range(500):
        free.step(held, DT)
    assert free.phase == pytest.approx(math.exp(-model.params_.alpha_x * 0.5), rel=1e-9)


def test_forcing_is_exactly_zero_at_and_after_the_end(model: DMP) -> None:
    alpha_x = model.params_.alpha_x
    after = np.exp(-alpha_x * np.array([1.0, 1.0 + 1e-12, 1.5, 3.0, 50.0]))
    assert (model.forcing(after) == 0.0).all()
    assert np.abs(model.forcing(np.exp(-alpha_x * np.array([0.5, 0.9])))).max() > 0
    run = run_online(model, model.start_, 3000)
    assert run["runner"].phase < math.exp(-alpha_x)
    np.testing.assert_array_equal(run["runner"].attractor, model.goal_)  # e = g: no drift
    tail = run["y"][1000:]
    distance = np.abs(tail - model.goal_).max(axis=1)
    assert distance[-1] < 1e-9 and distance[-1] <= distance[0]


@pytest.mark.parametrize("regression", ["ridge", "lwr"])
def test_no_nan_or_inf_at_100000_weights(demo: Demonstration, regression: str) -> None:
    model = DMP(100_000, regression=regression).fit(demo)
    assert np.isfinite(model.weights_).all()
    run = model.rollout(dt=DT, duration=2 * model.tau_)
    assert np.isfinite(run.positions).all() and np.isfinite(run.accelerations).all()
    assert rmse(run.positions[:1001], demo.positions) < 1e-3
    online = run_online(model, demo.start, 1200)
    assert np.isfinite(online["y"]).all()
    assert np.isfinite(model.forcing(np.geomspace(1e-300, 1.0, 50))).all()


def test_basis_windows_are_exact() -> None:
    basis = PhaseBasis(60, overlap=0.7)
    lx = -basis.alpha_x * np.linspace(0, 1, 333)
    x = np.exp(lx)[:, None]
    full = np.exp(-basis.widths * (x - basis.centres) ** 2)
    full /= full.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(basis.dense(lx), full, atol=1e-15)
    assert basis.n_window < basis.n_bases


@pytest.mark.parametrize("multiple", [5, 20])
def test_many_more_bases_than_samples_stay_on_the_plateau(multiple: int) -> None:
    """N ≫ samples: the widths are bounded by the sample step, so the forcing term is
    interpolated between the sample phases and an open-loop run whose phases miss them
    (τ is the mean duration) reproduces nearly as well as with N = 50. With widths from
    the centre spacing alone the DTW was 2× (N = 20 T) to 9× (N = 5 T) worse."""
    demos = planar_shape("c_shape", n_demos=3, rng=0)
    n_samples = max(demo.n_samples for demo in demos)

    def distance(n_weights: int) -> float:
        model = DMP(n_weights).fit(demos)
        runs = [
            reproduce(model, d.start, d.duration / (d.n_samples - 1),
                      max_duration=3 * d.duration)[1]
            for d in demos
        ]
        return float(np.mean([dtw_distance(run, d.positions) for run, d in zip(runs, demos)]))

    assert distance(multiple * n_samples) < 1.3 * distance(50)


def test_widths_are_bounded_by_the_sample_step() -> None:
    step = 1.0 / 300.0
    for n in (2, 50, 301):  # N − 1 ≤ τ / Δt: the classical rule, bit for bit
        bounded, classical = PhaseBasis(n, min_step=step), PhaseBasis(n)
        assert bounded.kappa == classical.kappa
        np.testing.assert_array_equal(bounded.widths, classical.widths)
        assert bounded.n_window == classical.n_window
    resolved = PhaseBasis(301, overlap=0.7)
    for n in (302, 3001, 100_000):  # no basis narrower than the sample step
        basis = PhaseBasis(n, overlap=0.7, min_step=step)
        assert basis.kappa == pytest.approx(resolved.kappa, rel=1e-12)
        assert basis.width_spacing == pytest.approx(basis.alpha_x * step, rel=1e-15)
        # ψ_i falls to `overlap` halfway to where its neighbour would be one sample step later
        c = basis.centres[n // 2]
        x = c - 0.5 * (c - c * math.exp(-basis.alpha_x * step))
        psi = math.exp(-basis.widths[n // 2] * (x - c) ** 2)
        assert psi == pytest.approx(0.7, rel=1e-9)
    basis = PhaseBasis(3001, overlap=0.7, min_step=step)
    lx = -basis.alpha_x * np.linspace(0, 1, 777)
    x = np.exp(lx)[:, None]
    full = np.exp(-basis.widths * (x - basis.centres) ** 2)
    full /= full.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(basis.dense(lx), full, atol=1e-15)
    with pytest.raises(ValueError, match="min_step"):
        PhaseBasis(10, min_step=-1.0)


def test_up_to_one_basis_per_sample_the_fit_is_unchanged(
    demo: Demonstration, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The width bound only acts with more bases than samples: N ≤ samples gives the same
    weights and rollouts, bit for bit, as widths from the centre spacing alone."""
    bounded = [DMP(n).fit(demo) for n in (50, 1000)]
    monkeypatch.setattr(
        dmp_module, "_basis", lambda p, dt, tau: PhaseBasis(p.n_weights, p.alpha_x, p.overlap)
    )
    for model in bounded:
        classical = DMP(model.n_weights).fit(demo)
        np.testing.assert_array_equal(model.weights_, classical.weights_)
        np.testing.assert_array_equal(model.rollout().positions, classical.rollout().positions)


def test_dual_ridge_solves_the_same_normal_equations() -> None:
    basis = PhaseBasis(1500, overlap=0.7, min_step=1.0 / 200.0)
    rng = np.random.default_rng(3)
    lx = -basis.alpha_x * np.concatenate([np.linspace(0, 1, 201)[:-1], rng.random(150)])
    targets = rng.standard_normal((lx.size, 2))
    weights = ridge_weights(basis, lx, targets, 1e-6)  # N > T: the dual form
    design = basis.dense(lx) * np.exp(lx)[:, None]
    gram = design.T @ design + 1e-6 * lx.size * np.eye(basis.n_bases)
    np.testing.assert_allclose(gram @ weights, design.T @ targets, atol=1e-11)


def test_serialized_many_bases_model_keeps_its_widths() -> None:
    demos = planar_shape("c_shape", n_demos=2, rng=1)
    model = DMP(5000).fit(demos)
    copy = DMP.from_dict(json.loads(json.dumps(model.to_dict())))
    assert copy.basis_.kappa == model.basis_.kappa
    np.testing.assert_array_equal(copy.rollout().positions, model.rollout().positions)


# ---------------------------------------------------------------- serialization


def test_serialization_round_trip(model: DMP) -> None:
    data = json.loads(json.dumps(model.to_dict(), allow_nan=False))
    assert data["type"] == "dmp" and data["version"] == 1
    assert data["names"] == ["a", "b"]
    assert data["hyperparameters"]["n_weights"] == 50
    assert np.array(data["weights"]).shape == (50, 2)
    copy = DMP.from_dict(data)
    np.testing.assert_array_equal(copy.weights_, model.weights_)
    assert copy.tau_ == model.tau_ and copy.names_ == model.names_
    np.testing.assert_array_equal(copy.rollout().positions, model.rollout().positions)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"type": "SEDS"}, "type"),
        ({"version": 99}, "version"),
        ({"weights": [[1.0, 2.0]]}, "weights"),
        ({"tau": -1.0}, "tau"),
        ({"goal": [1.0]}, "goal"),
        ({"hyperparameters": {"n_weights": 0}}, "hyperparameters"),
        ({"names": []}, "names"),
    ],
)
def test_from_dict_names_the_bad_field(model: DMP, change: dict, field: str) -> None:
    data = {**model.to_dict(), **change}
    with pytest.raises(ValueError, match=field):
        DMP.from_dict(data)
    data = model.to_dict()
    del data["start"]
    with pytest.raises(ValueError, match="start: missing"):
        DMP.from_dict(data)


# ---------------------------------------------------------------- bad input


def test_bad_demonstrations_raise_value_errors() -> None:
    t, y = curve(n=101)
    with pytest.raises(DemonstrationError, match="empty"):
        DMP().fit(np.zeros(0), np.zeros((0, 2)))
    bad = y.copy()
    bad[10, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        DMP().fit(t, bad)
    with pytest.raises(ValueError, match="samples"):
        DMP().fit(t, y[:-1])
    with pytest.raises(ValueError, match="dimensions"):
        DMP().fit([Demonstration(t, y), Demonstration(t, y[:, :1])])
    with pytest.raises(ValueError, match="demonstrations"):
        DMP().fit("not a demonstration")
    with pytest.raises(ValueError, match="empty"):
        DMP().fit([])


@pytest.mark.parametrize("n_weights", [0, -3, 2.5, True])
def test_bad_number_of_weights(n_weights: object) -> None:
    t, y = curve(n=101)
    with pytest.raises(ValueError, match="n_weights"):
        DMP(n_weights).fit(t, y)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("parameter", "value"),
    [("regularization", 0.0), ("alpha_z", -1.0), ("overlap", 1.0), ("formulation", "x"),
     ("regression", "svm"), ("alpha_phase_stop", -1.0), ("goal_tolerance", 0.0)],
)
def test_bad_hyperparameters(parameter: str, value: object) -> None:
    t, y = curve(n=101)
    with pytest.raises(ValueError, match=parameter):
        DMP(**{parameter: value}).fit(t, y)


def test_bad_tau_dt_and_states(model: DMP) -> None:
    runner = model.runner()
    for tau in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="tau"):
            model.rollout(tau=tau)
        with pytest.raises(ValueError, match="tau"):
            runner.tau = tau
        with pytest.raises(ValueError, match="tau"):
            runner.start(model.start_, tau=tau)
    assert runner.tau == model.tau_
    with pytest.raises(ValueError, match="state"):
        runner.start([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="goal"):
        runner.set_goal([np.nan, 0.0])
    runner.start(model.start_)
    with pytest.raises(ValueError, match="dt"):
        runner.step(model.start_, 0.0)
    with pytest.raises(ValueError, match="state"):
        runner.step(np.zeros(3), DT)
    with pytest.raises(ValueError, match="times"):
        model.rollout(times=[0.0, 0.2, 0.1])
    with pytest.raises(ValueError, match="phase"):
        model.forcing([0.5, -1.0])
    with pytest.raises(RuntimeError, match="start"):
        DMP.from_dict(model.to_dict()).runner().step(model.start_, DT)
    with pytest.raises(ValueError, match="not fitted"):
        DMP().rollout()
    with pytest.raises(ValueError, match="not fitted"):
        DMP().runner()


def test_phase_stopping_rejects_nan_states(demo: Demonstration) -> None:
    runner = DMP(10, alpha_phase_stop=10.0).fit(demo).runner()
    runner.start(demo.start)
    with pytest.raises(ValueError, match="NaN"):
        runner.step(np.array([np.nan, 0.0]), DT)


# ---------------------------------------------------------------- number of bases


def test_elbow_rule() -> None:
    scores = {1: 10.0, 2: 5.0, 4: 2.0, 8: 1.9, 16: 1.89, 32: 1.0}
    chosen = elbow(scores.__getitem__, [1, 2, 4, 8, 16, 32], rel_tol=0.05)
    assert chosen.value == 4  # 8 and 16 improve by ≤ 5 % of 10: stop before 32
    assert chosen.candidates == (1, 2, 4, 8, 16)
    assert elbow(scores.__getitem__, [1, 2, 4, 8, 16], rel_tol=0.05, patience=1).candidates == (
        1, 2, 4, 8)
    bump = {1: 10.0, 2: 11.0, 4: 3.0, 8: 2.9, 16: 2.8}  # a bump is stepped over
    assert elbow(bump.__getitem__, [1, 2, 4, 8, 16], rel_tol=0.05).value == 4
    with pytest.raises(ValueError, match="increasing"):
        elbow(scores.__getitem__, [4, 2])


def test_select_n_weights_by_dtw_elbow(demo: Demonstration) -> None:
    selection = select_n_weights(demo, candidates=(2, 4, 8, 16, 32, 64), rel_tol=0.01)
    assert selection.n_weights in selection.candidates
    assert 4 <= selection.n_weights <= 64
    chosen = selection.candidates.index(selection.n_weights)
    assert selection.scores[chosen] == min(selection.scores[: chosen + 1])
    assert selection.scores[chosen] < 0.05 * selection.scores[0]


def test_a_copy_of_a_runner_mid_motion_runs_on_its_own(model: DMP) -> None:
    import copy

    runner = model.runner()
    runner.start(model.start_)
    for _ in range(300):
        result = runner.step(runner.position, DT)
    twin = copy.deepcopy(runner)  # plain arrays and floats: nothing to rebuild
    a = [runner.step(runner.position, DT).position for _ in range(200)]
    b = [twin.step(twin.position, DT).position for _ in range(200)]
    np.testing.assert_array_equal(a, b)
    assert result.position.shape == (2,)


@pytest.mark.parametrize("formulation", ["ijspeert2013", "pastor2009"])
def test_running_leaves_the_fitted_model_unchanged(
    demo: Demonstration, formulation: str
) -> None:
    model = DMP(20, formulation=formulation, alpha_phase_stop=10.0).fit(demo)
    before = json.dumps(model.to_dict())
    offline = model.rollout()
    runner = model.runner()
    runner.tau = 2 * model.tau_
    runner.set_goal(model.goal_ + 0.3)
    runner.start(model.start_ + 0.1, np.ones(2))
    for k in range(700):
        if k == 100:
            runner.set_goal(model.goal_ - 0.2)
        runner.step(runner.position, 4 * DT)
    assert json.dumps(model.to_dict()) == before
    np.testing.assert_array_equal(model.goal, model.goal_)
    np.testing.assert_array_equal(model.rollout().positions, offline.positions)


def test_two_runners_of_one_model_are_independent(model: DMP) -> None:
    alone = run_online(model, model.start_, 400)["y"]
    first, second = model.runner(), model.runner()
    first.start(model.start_)
    second.start(model.start_ + 0.05)
    second.set_goal(model.goal_ + 0.1)
    interleaved = [model.start_]
    for _ in range(400):  # ticks of the two runs alternate
        interleaved.append(first.step(interleaved[-1], DT).position)
        second.step(second.position, DT)
    np.testing.assert_array_equal(np.array(interleaved), alone)
    np.testing.assert_array_equal(first.goal, model.goal_)
    assert not np.array_equal(first.position, second.position)
