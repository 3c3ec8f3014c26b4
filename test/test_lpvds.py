"""Tests of LPV-DS (lfd_ros.models.lpvds, lpv_fit): the certificate holds for every fit and
is checked on load, every start reaches the target, the conic programs solve what they
state, and P-QLF fits fields that QLF cannot."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.models.dynamical_system import safe_step
from lfd_ros.models.lpv_fit import fit_linear_systems, fit_lyapunov_matrix, lyapunov_certificate
from lfd_ros.models.lpvds import LPVDS, direction_aware_labels
from lfd_ros.models.serialization import model_from_dict, model_from_json, model_to_json
from lfd_ros.pipeline import FitConfig, fit


def simulate(matrix: np.ndarray, starts: list[list[float]], duration: float = 4.0,
             dt: float = 0.01, target=(0.0, 0.0)) -> DemonstrationSet:
    """Demonstrations of ẋ = A (x − x*) from each start (exact matrix exponential)."""
    from scipy.linalg import expm

    times = np.arange(0.0, duration, dt)
    step = expm(matrix * dt)
    demos = []
    for i, start in enumerate(starts):
        r = np.array(start, dtype=float) - target
        rows = []
        for _ in times:
            rows.append(r)
            r = step @ r
        positions = np.array(rows) + target
        velocities = (np.array(rows) @ matrix.T)
        demos.append(Demonstration(times=times, positions=positions, velocities=velocities,
                                   names=("x", "y"), label=f"linear {i}"))
    return DemonstrationSet(demos)


#: Stable (eigenvalues −1, −1) but A + Aᵀ is indefinite: ‖x‖² rises along some motions,
#: so no field under the QLF constraint can match it, while xᵀPx with a P ≠ I decreases.
SHEARED = np.array([[-1.0, 6.0], [0.0, -1.0]])
STARTS = [[1.0, 0.2], [-0.4, 1.0], [0.3, -1.0], [-1.0, -0.5], [0.8, 0.9]]


@pytest.fixture(scope="module")
def sheared_demos() -> DemonstrationSet:
    return simulate(SHEARED, STARTS, target=(0.5, -0.2))


@pytest.fixture(scope="module", params=["p_qlf", "qlf"])
def fitted(request, sheared_demos) -> LPVDS:
    return LPVDS(3, mixture="em", lyapunov=request.param).fit(sheared_demos)


def velocity_rmse(model: LPVDS, demos: DemonstrationSet) -> float:
    x = np.vstack([d.positions for d in demos])
    v = np.vstack([d.velocities for d in demos])
    return float(np.sqrt(np.mean(np.sum((model.velocity_field(x) - v) ** 2, axis=1))))


def test_the_lyapunov_function_decreases_everywhere_not_only_on_the_data(fitted) -> None:
    rng = np.random.default_rng(3)
    points = fitted.target_ + rng.uniform(-50.0, 50.0, size=(4000, 2))
    points[:1000] = fitted.target_ + rng.uniform(-1e-3, 1e-3, size=(1000, 2))
    relative = points - fitted.target_
    derivative = 2.0 * np.einsum("na,ab,nb->n", relative, fitted.lyapunov_matrix_,
                                 fitted.velocity_field(points))
    assert fitted.certified
    assert (fitted.certificate_ < 0).all()
    assert (derivative < 0).all()
    assert np.linalg.eigvalsh(fitted.lyapunov_matrix_)[0] == pytest.approx(1.0)


def test_every_start_reaches_the_target_even_far_outside_the_data(fitted) -> None:
    rng = np.random.default_rng(4)
    for start in fitted.target_ + rng.uniform(-20.0, 20.0, size=(12, 2)):
        _, path, _ = fitted.reproduce(start, dt=0.05, max_duration=400.0)
        assert np.linalg.norm(path[-1] - fitted.target_) <= fitted.goal_tolerance_


def test_p_qlf_fits_a_field_that_the_euclidean_constraint_cannot(sheared_demos) -> None:
    p_qlf = LPVDS(3, mixture="em", lyapunov="p_qlf").fit(sheared_demos)
    qlf = LPVDS(3, mixture="em", lyapunov="qlf").fit(sheared_demos)
    speed = float(np.sqrt(np.mean([np.sum(d.velocities**2, axis=1).mean()
                                   for d in sheared_demos])))
    assert np.linalg.cond(p_qlf.lyapunov_matrix_) > 2.0  # P learned, not the identity
    assert np.allclose(qlf.lyapunov_matrix_, np.eye(2))
    assert velocity_rmse(p_qlf, sheared_demos) < 0.3 * speed
    assert velocity_rmse(qlf, sheared_demos) > 2.5 * velocity_rmse(p_qlf, sheared_demos)


def test_the_linear_systems_program_matches_the_unconstrained_least_squares() -> None:
    """Data of a field inside the constraint: the program returns it (the optimum of the
    unconstrained least squares is feasible), up to the small ridge."""
    rng = np.random.default_rng(0)
    true = np.array([[[-1.0, 2.0], [-2.0, -1.0]], [[-3.0, 0.5], [0.0, -0.5]]])
    x = rng.normal(size=(400, 2))
    gamma = np.exp(-(x[:, :1] - [[-1.0, 1.0]]) ** 2)
    gamma /= gamma.sum(axis=1, keepdims=True)
    v = np.einsum("nk,kab,nb->na", gamma, true, x)
    solution = fit_linear_systems(gamma, x, v, np.eye(2), 1e-3)
    assert solution.converged
    assert np.allclose(solution.matrices, true, atol=1e-4)
    assert solution.objective < 1e-8


def test_an_active_constraint_is_met_exactly_and_costs_objective() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(300, 2))
    v = x @ np.array([[0.5, 0.0], [0.0, -1.0]]).T  # unstable along x: the LMI binds
    gamma = np.ones((300, 1))
    solution = fit_linear_systems(gamma, x, v, np.eye(2), 0.2)
    assert lyapunov_certificate(solution.matrices, np.eye(2))[0] <= -0.2 * (1 - 1e-9)
    assert solution.objective > 0.1


def test_the_lyapunov_matrix_makes_demonstrated_motions_descend() -> None:
    demos = simulate(SHEARED, STARTS)
    x = np.vstack([d.positions for d in demos])
    v = np.vstack([d.velocities for d in demos])
    lyap = fit_lyapunov_matrix(x, v)
    assert np.mean(np.einsum("na,na->n", x, v) > 0) > 0.1  # ‖x‖² rises along many samples
    assert np.mean(np.einsum("na,ab,nb->n", x, lyap, v) > 0) < 0.01
    values = np.linalg.eigvalsh(lyap)
    assert values[0] == pytest.approx(1.0) and values[-1] <= 100.0 * (1 + 1e-6)


def test_too_few_usable_samples_give_the_identity() -> None:
    assert np.array_equal(fit_lyapunov_matrix(np.zeros((5, 3)), np.ones((5, 3))), np.eye(3))


def test_the_safe_step_never_raises_the_lyapunov_function(fitted) -> None:
    runner = fitted.runner()
    lyap = fitted.lyapunov_matrix_
    state = fitted.target_ + np.array([3.0, -2.0])
    values = []
    for _ in range(200):
        result = runner.step(state, 0.5)  # a huge tick for these dynamics
        state = result.position
        r = state - fitted.target_
        values.append(float(r @ lyap @ r))
    assert all(b <= a * (1 + 1e-12) + 1e-18 for a, b in itertools.pairwise(values))
    assert values[-1] < 1e-6 * values[0]


def test_the_metric_step_minimises_the_metric_along_the_velocity() -> None:
    metric = np.array([[4.0, 1.0], [1.0, 1.0]])
    relative, velocity = np.array([1.0, 0.5]), np.array([-2.0, 0.3])
    s = safe_step(relative, velocity, 10.0, metric)
    along = [float((relative + t * velocity) @ metric @ (relative + t * velocity))
             for t in (s - 1e-3, s, s + 1e-3)]
    assert along[1] < along[0] and along[1] < along[2]
    assert safe_step(relative, velocity, 1e-3, metric) == 1e-3  # dt shorter: dt
    assert safe_step(relative, -velocity, 0.1, metric) == 0.1  # pointing away: dt


def test_the_model_file_round_trips_and_its_certificate_is_checked_on_load(fitted) -> None:
    text = model_to_json(fitted)
    loaded = model_from_json(text)
    points = fitted.target_ + np.random.default_rng(5).normal(size=(50, 2))
    assert np.array_equal(loaded.velocity_field(points), fitted.velocity_field(points))
    assert np.array_equal(loaded.runner().velocity_at(points[0]),
                          fitted.runner().velocity_at(points[0]))
    data = json.loads(text)
    unstable = json.loads(text)
    unstable["A"][0] = [[0.5, 0.0], [0.0, -1.0]]
    with pytest.raises(ValueError, match=r"certificate: .* component 0"):
        model_from_dict(unstable)
    indefinite = json.loads(text)
    indefinite["lyapunov_matrix"] = [[1.0, 0.0], [0.0, -1.0]]
    with pytest.raises(ValueError, match="lyapunov_matrix: not positive definite"):
        model_from_dict(indefinite)
    for key in ("A", "lyapunov_matrix", "certificate", "priors"):
        broken = dict(data)
        del broken[key]
        with pytest.raises(ValueError, match=f"{key}: missing"):
            model_from_dict(broken)
    wrong = dict(data, A=data["A"][:1])
    with pytest.raises(ValueError, match="A: must be"):
        model_from_dict(wrong)


def test_direction_aware_labels_separate_opposite_motions_on_one_line() -> None:
    s = np.linspace(-1.0, 1.0, 200)
    positions = np.column_stack([np.concatenate([s, s]), np.zeros(400)])
    velocities = np.concatenate([np.tile([1.0, 0.0], (200, 1)), np.tile([-1.0, 0.0], (200, 1))])
    labels = direction_aware_labels(positions, velocities, 2, np.random.default_rng(0))
    assert len(set(labels[:200])) == 1 and len(set(labels[200:])) == 1
    assert labels[0] != labels[-1]


@pytest.mark.parametrize(("argument", "value", "message"), [
    ("mixture", "kmeans", "mixture must be 'pc_gmm' or 'em'"),
    ("lyapunov", "sos", "lyapunov must be 'p_qlf' or 'qlf'"),
    ("stability_margin", 0.0, "stability_margin must be a finite number > 0"),
    ("concentration", float("nan"), "concentration must be a finite number > 0"),
    ("em_max_iter", -1, "em_max_iter must be an integer >= 0"),
])
def test_bad_hyperparameters_are_named(sheared_demos, argument, value, message) -> None:
    with pytest.raises(ValueError, match=message):
        LPVDS(3, **{"mixture": "em", argument: value}).fit(sheared_demos)


def test_the_pipeline_fits_lpvds_on_the_bundled_planar_bag() -> None:
    result = fit(FitConfig(bags=("bags/planar_c_shape",), topic="/stylus/point",
                           dims=("x", "y"), model="lpvds", n_components=4, mixture="em"))
    model = result.model
    assert isinstance(model, LPVDS)
    assert result.details["certified"] is True
    assert result.details["certificate_max_eigenvalue"] < 0
    for demo in result.demonstrations:
        _, path, _ = model.reproduce(demo.positions[0])
        assert np.linalg.norm(path[-1] - model.goal) <= model.goal_tolerance_
    assert result.reproduction_error < 0.05  # m of DTW per sample on strokes ~0.2 m long


def test_lfd_fit_writes_a_certified_model_file(tmp_path, capsys) -> None:
    from lfd_ros.cli import main
    from lfd_ros.models.serialization import load_model

    output = tmp_path / "lpvds.json"
    assert main(["fit", "bags/planar_c_shape", "--topic", "/stylus/point", "--dims", "x", "y",
                 "--model", "lpvds", "--mixture", "em", "--n-components", "3", "--lyapunov",
                 "qlf", "-o", str(output)]) == 0
    model = load_model(output)
    assert isinstance(model, LPVDS) and model.n_components_ == 3 and model.lyapunov == "qlf"
    assert "certified" in capsys.readouterr().out
    with pytest.raises(SystemExit) as refused:
        main(["fit", "bags/planar_c_shape", "--model", "lpvds", "--lyapunov", "sos"])
    assert refused.value.code == 2
    assert "--lyapunov: invalid choice: 'sos'" in capsys.readouterr().err


def test_the_triangle_coordinates_round_trip_and_keep_inner_products() -> None:
    from lfd_ros.models.psd_triangle import smat, svec

    rng = np.random.default_rng(6)
    for d in (1, 2, 3, 7):
        a, b = rng.normal(size=(2, d, d))
        a, b = a + a.T, b + b.T
        assert np.allclose(smat(svec(a), d), a)
        assert svec(a) @ svec(b) == pytest.approx(float(np.sum(a * b)))
