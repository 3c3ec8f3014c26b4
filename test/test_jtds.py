"""Tests of JT-DS (lfd_ros.models.jtds), its synergy least squares and its joint-space
embedding, on demonstrations made by a known JT-DS on the bundled Panda."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lfd_ros.cli import main
from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.errors import MissingNameError
from lfd_ros.kinematics import bundled_chain, bundled_urdf
from lfd_ros.models.joint_embedding import JointEmbedding
from lfd_ros.models.jtds import JTDS
from lfd_ros.models.serialization import load_model
from lfd_ros.models.synergy_fit import fit_synergies, project_psd

PANDA = bundled_chain("panda")
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
TARGET = np.array([0.45, 0.1, 0.35])


def true_synergy(seed: int = 0) -> np.ndarray:
    b = np.random.default_rng(seed).normal(size=(7, 7))
    return 12.0 * (b @ b.T / 7 + 0.5 * np.eye(7))


def demonstrations(count: int = 6, seed: int = 0, dt: float = 0.002,
                   seconds: float = 4.0) -> DemonstrationSet:
    """Motions of q̇ = −A Jᵀ(H − x*) with one known A, from starts around READY."""
    rng = np.random.default_rng(seed)
    synergy = true_synergy()
    demos = []
    for index in range(count):
        q = READY + rng.normal(0.0, 0.25, 7)
        path = [q]
        for _ in range(int(seconds / dt)):
            position, jacobian = PANDA.position_and_jacobian(q)
            q = q + dt * (synergy @ (-jacobian.T @ (position - TARGET)))
            path.append(q)
        demos.append(Demonstration(np.arange(len(path)) * dt, np.array(path),
                                   names=PANDA.names, label=f"demo {index}"))
    return DemonstrationSet(demos)


@pytest.fixture(scope="module")
def demos() -> DemonstrationSet:
    return demonstrations()


@pytest.fixture(scope="module", params=["kpca", "pca", "none"])
def model(request: pytest.FixtureRequest, demos: DemonstrationSet) -> JTDS:
    return JTDS(0, embedding=request.param).fit(demos, PANDA)


def test_the_certificate_holds_and_the_task_error_never_grows(model: JTDS) -> None:
    assert model.min_eigenvalue_ >= model.epsilon * (1 - 1e-9)
    # V̇ = eᵀ J q̇ ≤ 0 anywhere in the joint limits, not only near the demonstrations.
    q = np.random.default_rng(3).uniform(PANDA.lower, PANDA.upper, (2000, 7))
    position, jacobian = PANDA.position_and_jacobian(q)
    error = position - model.target_
    v_dot = np.einsum("ni,nij,nj->n", error, jacobian, model.velocity(q))
    assert np.all(v_dot <= 1e-12), v_dot.max()


def test_the_fit_reproduces_the_velocities_of_held_out_demonstrations(model: JTDS) -> None:
    speeds = np.concatenate([np.gradient(d.positions, d.times, axis=0)
                             for d in demonstrations()])
    assert model.training_rmse_ < 0.02 * np.sqrt(np.mean(speeds**2))
    assert model.cv_scores_ and model.n_components_ in model.cv_scores_  # chosen by them
    for demo in demonstrations(count=3, seed=11):
        moving = slice(0, demo.n_samples // 2)
        predicted = model.velocity(demo.positions[moving])
        recorded = np.gradient(demo.positions, demo.times, axis=0)[moving]
        rms = np.sqrt(np.mean(recorded**2))
        assert np.sqrt(np.mean((predicted - recorded) ** 2)) < 0.05 * rms  # 1-2 % here


def test_a_run_reaches_a_target_no_demonstration_ended_at(model: JTDS) -> None:
    runner = model.runner()
    runner.set_goal([0.35, -0.2, 0.5])
    q = READY + np.array([0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.1])
    start = runner.distance(q)
    for _ in range(20_000):
        result = runner.step(q, 0.002)
        if result.done:
            break
        q = result.position
    assert result.done and runner.distance(q) <= model.tolerance < 0.1 * start
    assert np.all(np.isfinite(q))


def test_a_runners_one_state_path_equals_the_models_batch_path(model: JTDS) -> None:
    """The runner's tick path (one posture: inverted mixture factors, the chain's and the
    embedding's one-configuration code) gives the batch path's velocities, and its done
    flag is the task-space tolerance."""
    rng = np.random.default_rng(4)
    postures = READY + rng.normal(0.0, 0.4, size=(20, 7))
    runner = model.runner()
    batch = model.velocity(postures)
    for q, expected in zip(postures, batch, strict=True):
        np.testing.assert_allclose(runner.velocity_at(q), expected, rtol=1e-9, atol=1e-12)
        result = runner.step(q, 0.01)
        np.testing.assert_allclose(result.velocity, expected, rtol=1e-9, atol=1e-12)
        assert result.done == (runner.distance(q) <= model.tolerance)
    np.testing.assert_allclose(model.embedding_.transform(postures[3]),
                               model.embedding_.transform(postures)[3], atol=1e-12)


def test_a_model_round_trips_through_json_and_a_broken_certificate_is_refused(
        model: JTDS) -> None:
    data = json.loads(json.dumps(model.to_dict()))
    again = JTDS.from_dict(data)
    q = READY + 0.1
    np.testing.assert_allclose(again.velocity(q), model.velocity(q), rtol=1e-12, atol=1e-15)
    broken = json.loads(json.dumps(data))
    synergies = np.array(broken["synergies"])
    synergies[0] -= 2.0 * abs(np.linalg.eigvalsh(synergies[0]).max()) * np.eye(7)
    broken["synergies"] = synergies.tolist()
    with pytest.raises(ValueError, match="certificate"):
        JTDS.from_dict(broken)
    skewed = json.loads(json.dumps(data))
    matrix = np.array(skewed["synergies"])
    matrix[0, 0, 1] += 0.1
    skewed["synergies"] = matrix.tolist()
    with pytest.raises(ValueError, match="not symmetric"):
        JTDS.from_dict(skewed)
    indefinite = json.loads(json.dumps(data))
    indefinite["covariances"] = (-np.array(indefinite["covariances"])).tolist()
    with pytest.raises(ValueError, match="covariances: not positive definite"):
        JTDS.from_dict(indefinite)


def test_one_demonstration_gives_one_component_without_held_out_scores() -> None:
    model = JTDS(0, embedding="none").fit(demonstrations(count=1), PANDA)
    assert model.n_components_ == 1 and model.cv_scores_ == {}


def test_demonstrations_without_the_robots_joints_are_refused(demos: DemonstrationSet) -> None:
    other = DemonstrationSet([d.replace(names=tuple(f"j{i}" for i in range(7))) for d in demos])
    with pytest.raises(MissingNameError, match="lack the robot's joints"):
        JTDS().fit(other, PANDA)


def test_bad_hyperparameters_are_refused(demos: DemonstrationSet) -> None:
    for options, field in (({"embedding": "isomap"}, "embedding"), ({"variance": 0.0},
                           "variance"), ({"epsilon": -1.0}, "epsilon"),
                           ({"n_components": -1}, "n_components")):
        with pytest.raises(ValueError, match=field):
            JTDS(**options).fit(demos, PANDA)  # type: ignore[arg-type]


def random_problem(seed: int, shift: float) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    theta = rng.dirichlet(np.full(3, 0.3), 800)
    u = rng.normal(size=(800, 5))
    truth = np.array([m @ m.T / 5 for m in rng.normal(size=(3, 5, 5))]) + shift * np.eye(5)
    velocity = np.einsum("nk,kab,nb->na", theta, truth, u) + 0.01 * rng.normal(size=(800, 5))
    return theta, u, velocity, truth


def test_the_synergy_fit_is_the_least_squares_solution_when_that_is_feasible() -> None:
    theta, u, velocity, _ = random_problem(0, 0.2)
    fit = fit_synergies(theta, u, velocity, 1e-3)
    # The unconstrained least squares over symmetric matrices, in closed form.
    rows = []
    for k in range(3):
        for a in range(5):
            for b in range(a, 5):
                basis = np.zeros((5, 5))
                basis[a, b] = basis[b, a] = 1.0
                rows.append((theta[:, k, None] * (u @ basis)).ravel())
    design = np.array(rows).T
    coefficients, *_ = np.linalg.lstsq(design, velocity.ravel(), rcond=None)
    expected = np.zeros((3, 5, 5))
    index = 0
    for k in range(3):
        for a in range(5):
            for b in range(a, 5):
                expected[k, a, b] = expected[k, b, a] = coefficients[index]
                index += 1
    assert np.linalg.eigvalsh(expected).min() > 1e-3  # feasible: the constraint is inactive
    np.testing.assert_allclose(fit.matrices, expected, atol=1e-5)
    assert fit.converged


def test_the_constrained_synergy_fit_is_optimal_on_the_cone() -> None:
    theta, u, velocity, _ = random_problem(1, -0.6)  # the truth is indefinite
    fit = fit_synergies(theta, u, velocity, 1e-3)
    assert np.linalg.eigvalsh(fit.matrices).min() >= 1e-3 - 1e-12
    # Optimality: a projected gradient step from the solution goes nowhere, and no
    # feasible point nearby (random feasible perturbations) has a lower objective.
    def objective(matrices: np.ndarray) -> float:
        residual = velocity - np.einsum("nk,kab,nb->na", theta, matrices, u)
        return float(np.mean(np.sum(residual**2, axis=1)))

    assert objective(fit.matrices) == pytest.approx(fit.objective, rel=1e-9)
    rng = np.random.default_rng(5)
    for _ in range(50):
        other = project_psd(fit.matrices + 1e-3 * rng.normal(size=fit.matrices.shape), 1e-3)
        assert objective(other) >= fit.objective - 1e-12


def test_the_synergy_fit_of_the_arm_bag_meets_the_optimality_conditions(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The program JT-DS solves on the bundled arm bag, badly conditioned (u = −Jᵀ(H − x*)
    shrinks to 0 at the target; a first-order method stalled 1.3 % above the optimum on
    it): the solution satisfies the KKT conditions of min f(A) s.t. A_k ⪰ εI — the
    gradient G_k is positive semidefinite (the multiplier) and complementary to
    A_k − εI —, which no other feasible point can beat."""
    import lfd_ros.models.jtds as jtds_module
    from lfd_ros.pipeline import FitConfig, fit

    problems = []

    def recorded(*args: object, **kwargs: object) -> object:
        problems.append(args[:4])
        return fit_synergies(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(jtds_module, "fit_synergies", recorded)
    fit(FitConfig(bags=("bags/arm_7dof",), joints=PANDA.names, model="jtds", n_components=3))
    theta, u, velocity, epsilon = problems[-1]
    solved = fit_synergies(theta, u, velocity, epsilon)
    assert solved.converged
    # the ridge keeps the synergies of unexcited directions bounded (26 000 without it)
    assert np.linalg.eigvalsh(solved.matrices).max() < 1e3
    matrices, n, d = solved.matrices, len(u), u.shape[1]
    assert np.linalg.eigvalsh(matrices).min() >= epsilon * (1 - 1e-9)
    residual = velocity - np.einsum("nk,kab,nb->na", theta, matrices, u)
    gradient = -2.0 * np.einsum("nk,na,nb->kab", theta, residual, u) / n
    gradient = 0.5 * (gradient + gradient.swapaxes(1, 2)) + 2.0 * solved.ridge * matrices
    scale = float(np.linalg.norm(2.0 * np.einsum("nk,na,nb->kab", theta, velocity, u) / n))
    assert np.linalg.eigvalsh(gradient).min() >= -1e-6 * scale  # dual feasible
    slack = matrices - epsilon * np.eye(d)
    assert abs(float(np.sum(gradient * slack))) <= 1e-6 * scale * float(np.linalg.norm(slack))


@pytest.mark.parametrize("kind", ["none", "pca", "kpca"])
def test_embeddings_round_trip_and_keep_what_they_promise(kind: str) -> None:
    rng = np.random.default_rng(0)
    q = rng.normal(size=(300, 7)) @ np.diag([1.0, 0.5, 0.2, 0.05, 0.01, 0.01, 0.01])
    embedding = JointEmbedding(kind, variance=0.9).fit(q)
    z = embedding.transform(q)
    again = JointEmbedding.from_dict(json.loads(json.dumps(embedding.to_dict())))
    np.testing.assert_allclose(again.transform(q[:20]), z[:20], atol=1e-12)
    covariance = np.cov(z, rowvar=False)
    if kind == "pca":  # 1, 0.25, 0.04 of 1.29… in variance: 90 % needs the first two
        assert embedding.n_components_ == 2
    if kind != "none":  # uncorrelated components
        np.testing.assert_allclose(covariance - np.diag(np.diag(covariance)), 0, atol=1e-10)


# ------------------------------------------------------------------ the pipeline and the CLI

BUNDLED_BAGS = Path(__file__).resolve().parents[1] / "bags"


def test_lfd_fit_fits_jtds_on_the_bundled_arm_bag_and_the_file_loads_certified(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    output = tmp_path / "jtds.json"
    assert main(["fit", str(BUNDLED_BAGS / "arm_7dof"), "--model", "jtds",
                 "--n-components", "0", "-o", str(output)]) == 0
    summary = capsys.readouterr().out
    assert "certified: True" in summary and "n_components_selected:" in summary
    model = load_model(output)
    assert isinstance(model, JTDS) and model.names_ == PANDA.names
    assert model.min_eigenvalue_ >= model.epsilon * (1 - 1e-9)
    # The task error never grows, for the learned model too.
    q = np.random.default_rng(0).uniform(PANDA.lower, PANDA.upper, (500, 7))
    position, jacobian = PANDA.position_and_jacobian(q)
    v_dot = np.einsum("ni,nij,nj->n", position - model.target_, jacobian, model.velocity(q))
    assert np.all(v_dot <= 1e-12)


def test_a_robot_from_a_urdf_file_fits_like_the_bundled_one(tmp_path: Path) -> None:
    urdf = tmp_path / "my_panda.urdf"
    urdf.write_text(bundled_urdf("panda"))
    demos = demonstrations(count=3)
    from_file = JTDS(2, robot=str(urdf), base_link="panda_link0",
                     tip_link="panda_link8").fit(demos)
    bundled = JTDS(2).fit(demos)
    np.testing.assert_allclose(from_file.velocity(READY), bundled.velocity(READY), atol=1e-12)


@pytest.mark.parametrize(("options", "message"), [
    (["--robot", "ur5"], "robot 'ur5' is neither a bundled robot (panda, iiwa14) nor a URDF"),
    (["--robot", "FILE"], "base_link and tip_link are needed with a URDF file"),
    (["--robot", "FILE", "--base-link", "panda_link0", "--tip-link", "hand"],
     "tip_link 'hand' is not a link of the robot"),
    (["--synergy-epsilon", "0"], "synergy_epsilon must be a number in [1e-12, 1e+06]"),
])
def test_a_robot_or_setting_jtds_cannot_use_is_one_line_and_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str],
        message: str) -> None:
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(bundled_urdf("panda"))
    options = [str(urdf) if o == "FILE" else o for o in options]
    assert main(["fit", str(BUNDLED_BAGS / "arm_7dof"), "--model", "jtds", *options]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lfd: error: ") and message in err and err.count("\n") == 1
