"""Tests of lfd_ros.data.model_inputs: one velocity policy for every model, the check of
recorded velocities, and what the fits report (velocity_source_, converged_)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import savgol_filter

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet, Source
from lfd_ros.data.model_inputs import (
    describe_sources,
    model_inputs,
    model_inputs_set,
    stencil_derivatives,
)
from lfd_ros.data.preprocessing import (
    VelocityWarning,
    check_velocities,
    preprocess,
    savgol_derivatives,
)
from lfd_ros.data.synthetic import joint_motion_7dof
from lfd_ros.errors import ConvergenceWarning
from lfd_ros.models import SEDS, GMRDynamics
from lfd_ros.models.dynamical_system import prepare_ds_data
from lfd_ros.models.gmm import GaussianMixture
from lfd_ros.models.gmr import GaussianMixtureRegression
from lfd_ros.models.inputs import as_demonstration_set, check_positive, check_vector

ROOT = Path(__file__).resolve().parents[1]
ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def reach(n: int = 201, duration: float = 2.0, times: np.ndarray | None = None,
          velocities: str | None = "true", noise: float = 0.0, seed: int = 0) -> Demonstration:
    """A 3-D minimum-jerk reach; ``velocities`` "true", "inverted", "degrees" or None."""
    t = np.linspace(0.0, duration, n) if times is None else times
    s = (t - t[0]) / (t[-1] - t[0])
    m = 10 * s**3 - 15 * s**4 + 6 * s**5
    dm = (30 * s**2 - 60 * s**3 + 30 * s**4) / (t[-1] - t[0])
    amplitude = np.array([0.4, -0.3, 0.2])
    positions = m[:, None] * amplitude + 0.02 * np.sin(np.pi * m)[:, None]
    true = dm[:, None] * (amplitude + 0.02 * np.pi * np.cos(np.pi * m)[:, None])
    positions = positions + noise * np.random.default_rng(seed).standard_normal(positions.shape)
    field = {"true": true, "inverted": -true, "degrees": np.degrees(true), None: None}[velocities]
    return Demonstration(t, positions, velocities=field, label=f"reach {seed}",
                         source=Source("bags/kuka", "/joint_states", 1.0, 3.0))


# -- the policy ----------------------------------------------------------------------------


def test_recorded_velocities_are_used_when_consistent() -> None:
    demo = reach(noise=1e-4)  # position noise does not upset the check
    with warnings.catch_warnings():
        warnings.simplefilter("error", VelocityWarning)
        inputs = model_inputs(demo)
    assert inputs.velocity_source == "recorded"
    assert inputs.velocities is demo.velocities
    assert inputs.check is not None and inputs.check.cosine > 0.99
    assert inputs.check.ratio == pytest.approx(1.0, abs=0.02)
    np.testing.assert_allclose(  # d/dt of the recorded velocities
        inputs.accelerations, np.gradient(demo.velocities, demo.times, axis=0, edge_order=2))


def test_uniform_demonstrations_without_velocities_use_savitzky_golay() -> None:
    demo = reach(velocities=None)
    inputs = model_inputs(demo, window_s=0.1, polyorder=3)
    assert inputs.velocity_source == "savitzky_golay" and inputs.check is None
    velocities, accelerations = savgol_derivatives(demo, 0.1, 3)
    np.testing.assert_array_equal(inputs.velocities, velocities)
    np.testing.assert_array_equal(inputs.accelerations, accelerations)
    only_v = model_inputs(demo, accelerations=False)
    assert only_v.accelerations is None
    with pytest.raises(ValueError, match="accelerations were not computed"):
        _ = only_v.derivatives


def test_shortest_window_is_the_five_point_savitzky_golay_filter() -> None:
    rng = np.random.default_rng(3)
    y = rng.standard_normal((40, 3))
    h = 0.01
    velocities, accelerations = stencil_derivatives(y, h)
    for ours, deriv in ((velocities, 1), (accelerations, 2)):
        reference = savgol_filter(y, 5, 4, deriv=deriv, delta=h, axis=0, mode="interp")
        np.testing.assert_allclose(ours, reference, rtol=1e-9, atol=1e-9 * np.abs(reference).max())
    demo = reach(velocities=None)
    inputs = model_inputs(demo, window_s=None)  # the DMPs' choice
    assert inputs.velocity_source == "savitzky_golay"
    np.testing.assert_array_equal(inputs.velocities,
                                  stencil_derivatives(demo.positions, demo.duration / 200)[0])


def test_non_uniform_or_short_demonstrations_use_the_gradient_over_the_times() -> None:
    times = np.linspace(0.0, 1.0, 101) ** 1.2 * 2.0
    demo = reach(times=times, velocities=None)
    inputs = model_inputs(demo)
    assert inputs.velocity_source == "gradient"
    np.testing.assert_allclose(inputs.velocities,
                               np.gradient(demo.positions, times, axis=0, edge_order=2))
    short = reach(n=4, velocities=None)  # fewer samples than the smallest cubic window
    assert model_inputs(short).velocity_source == "gradient"
    assert model_inputs(reach(n=2, velocities=None)).accelerations.shape == (2, 3)


def test_a_bad_window_is_an_error_naming_it() -> None:
    with pytest.raises(ValueError, match="window_s"):
        model_inputs(reach(velocities=None), window_s=-1.0)


# -- recorded velocities that are wrong ----------------------------------------------------


def test_sign_inverted_velocities_are_detected_warned_and_not_used() -> None:
    good, inverted = reach(seed=0), reach(velocities="inverted", seed=1, noise=1e-4)
    check = check_velocities(inverted)
    assert check is not None and not check.consistent and check.cosine < -0.99
    with pytest.warns(VelocityWarning, match=r"demonstration 1 \(reach 1\) from bags/kuka "
                      r"topic /joint_states.*cosine -(0\.99\d|1\.000).*sign inverted"):
        items, source = model_inputs_set([good, inverted, reach(seed=2)])
    assert [item.velocity_source for item in items] == [
        "recorded", "savitzky_golay", "recorded"]
    assert items[1].replaced
    error = items[1].velocities + inverted.velocities  # estimated vs the true field
    assert np.sqrt(np.mean(error**2)) < 0.02 * np.sqrt(np.mean(inverted.velocities**2))
    assert source == ("recorded (1 of 3 replaced by savitzky_golay: inconsistent with the "
                      "positions)")


def test_velocities_in_wrong_units_are_rejected_by_the_magnitude_ratio() -> None:
    check = check_velocities(reach(velocities="degrees"))
    assert check is not None and check.cosine > 0.99 and check.ratio > 50
    assert not check.consistent and "wrong units" in check.describe()


def test_the_check_holds_on_jittered_times() -> None:
    rng = np.random.default_rng(0)
    times = np.linspace(0.0, 2.0, 1001) + rng.uniform(-2e-4, 2e-4, 1001)
    check = check_velocities(reach(times=times, noise=1e-4))
    assert check is not None and check.consistent and check.cosine > 0.99


def test_sources_are_summarised_in_short() -> None:
    uniform = model_inputs(reach(velocities=None))
    uneven = model_inputs(reach(times=np.linspace(0, 1, 50) ** 2, velocities=None))
    assert describe_sources([uniform, uniform]) == "savitzky_golay"
    assert describe_sources([uniform, uneven, uneven]) == (
        "savitzky_golay (1 of 3), gradient (2 of 3)")


def test_models_report_the_velocity_source_and_skip_inverted_velocities() -> None:
    demos = [reach(seed=0), reach(velocities="inverted", seed=1), reach(seed=2)]
    with pytest.warns(VelocityWarning, match="demonstration 1"):
        data = prepare_ds_data(demos)
    assert "1 of 3 replaced" in data.velocity_source
    # The inverted field would point away from the target: the data used points towards it.
    x, v = data.positions[1], data.velocities[1]
    assert np.sum(x * v) < 0
    with pytest.warns(VelocityWarning):
        model = GMRDynamics(2, random_state=0).fit(demos)
    assert model.velocity_source_ == data.velocity_source
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        with pytest.warns(VelocityWarning):
            seds = SEDS(2, max_iter=50).fit(demos)
    assert seds.velocity_source_ == data.velocity_source and seds.certified


def test_pipeline_preprocessing_warns_about_inverted_velocities_it_replaces() -> None:
    demos = DemonstrationSet([reach(seed=0), reach(velocities="inverted", seed=1)])
    with pytest.warns(VelocityWarning, match="demonstration 1.*Savitzky–Golay"):
        result = preprocess(demos)
    assert result[1].velocities is not None


# -- SEDS / GMR on raw 500 Hz joint-state demonstrations -----------------------------------


def test_seds_and_gmr_fit_the_raw_arm_bag() -> None:
    from lfd_ros.data.bags import read_demonstrations

    demos = read_demonstrations(ROOT / "bags" / "arm_7dof", "/joint_states", joints=ARM_JOINTS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("error", VelocityWarning)
        seds = SEDS(n_components=3).fit(demos)
        gmr = GMRDynamics(n_components=3).fit(demos)
    assert seds.certified and isinstance(seds.converged_, bool)
    # 500 Hz with still ends gives a fast component (‖A_k‖ ≈ 100 /s): its joint covariance
    # stays well conditioned (it used to pass 1e14, next to losing positive definiteness).
    assert np.linalg.cond(seds.covariances_).max() < 1e12
    assert seds.velocity_source_ == gmr.velocity_source_ == "recorded"
    assert isinstance(gmr.converged_, bool)
    for model in (seds, gmr):
        assert np.isfinite(model.velocity_field(demos[0].positions)).all()


def kinesthetic(seed: int = 0, quantum: float | None = None) -> DemonstrationSet:
    """4 demonstrations at 500 Hz with jittered stamps, still ends, noisy recorded
    velocities and panda_joint5 held still (its encoder reads ±1e-6 rad, its velocity
    channel noise of 0.03 rad/s); optionally positions quantised to ``quantum`` rad. The
    data on which SEDS used to fail with "covariances: not positive definite"."""
    rng = np.random.default_rng(seed)
    raw = joint_motion_7dof(4, 500.0, rng, with_gripper=False, duration_s=2.8,
                            still_s=(0.5, 0.8), velocity_noise=3e-2)
    demos = []
    for i, demo in enumerate(raw):
        times = np.maximum.accumulate(demo.times + rng.uniform(-2e-4, 2e-4, demo.n_samples))
        positions = demo.positions.copy()
        velocities = demo.velocities.copy()
        positions[:, 4] = positions[0, 4] + 1e-6 * rng.standard_normal(demo.n_samples)
        velocities[:, 4] = 3e-2 * rng.standard_normal(demo.n_samples)
        if quantum is not None:
            positions = np.round(positions / quantum) * quantum
        demos.append(Demonstration(times, positions, names=demo.names, velocities=velocities,
                                   label=f"kinesthetic {i}"))
    return DemonstrationSet(demos)


def test_seds_learns_around_a_joint_that_does_not_move() -> None:
    demos = kinesthetic()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        with pytest.warns(UserWarning, match="panda_joint5 .*does not move in any demonstration"):
            model = SEDS(n_components=3, max_iter=300).fit(demos)
    assert model.still_dimensions_ == ("panda_joint5",)
    assert model.certified
    assert np.linalg.cond(model.covariances_).max() < 1e12
    # The learned joints' field is that of the mixture without panda_joint5 ...
    moving = np.array([name != "panda_joint5" for name in model.names_])
    index = np.concatenate([np.flatnonzero(moving), 7 + np.flatnonzero(moving)])
    sub = GaussianMixtureRegression(model.priors_, model.means_[:, index],
                                    model.covariances_[:, index[:, None], index[None, :]],
                                    range(6), range(6, 12), offsets=False)
    points = np.concatenate([demo.positions[::100] for demo in demos])
    field = model.velocity_field(points)
    np.testing.assert_allclose(field[:, moving], sub.predict((points - model.target_)[:, moving]),
                               rtol=1e-6, atol=1e-9)
    # ... and panda_joint5 decays to the target.
    offset = (points - model.target_)[:, 4]
    assert np.all(field[:, 4] * offset <= 0)


def test_gmr_fits_the_same_data() -> None:
    model = GMRDynamics(n_components=3, random_state=0).fit(kinesthetic())
    assert np.isfinite(model.covariances_).all()


# -- non-converged fits --------------------------------------------------------------------


def test_em_that_runs_out_of_iterations_warns_and_says_so() -> None:
    x = np.random.default_rng(0).standard_normal((300, 2))
    with pytest.warns(ConvergenceWarning, match="max_iter=1"):
        gmm = GaussianMixture(3, max_iter=1, random_state=0).fit(x)
    assert gmm.converged_ is False
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)
        assert GaussianMixture(2, max_iter=500, tol=1e-3, random_state=0).fit(x).converged_
    with pytest.warns(ConvergenceWarning):
        gmr = GMRDynamics(3, max_iter=1, random_state=0).fit(reach(seed=0))
    assert gmr.converged_ is False


def test_seds_that_runs_out_of_iterations_warns_and_stays_certified() -> None:
    demos = [reach(seed=0), reach(seed=1)]
    with pytest.warns(ConvergenceWarning, match="L-BFGS-B stopped without converging"):
        model = SEDS(2, max_iter=2).fit(demos)
    assert model.converged_ is False and model.certified
    assert "ITERATIONS" in model.optimizer_message_.upper()


# -- shared checks -------------------------------------------------------------------------


def test_check_vector_copies_unless_asked_and_chains_errors() -> None:
    value = np.array([1.0, 2.0])
    assert check_vector("goal", value, 2) is not value
    assert check_vector("state", value, 2, copy=False) is value
    np.testing.assert_array_equal(check_vector("goal", [1, 2], 2), value)
    with pytest.raises(ValueError, match=r"goal must have shape \(2,\)"):
        check_vector("goal", [1.0, 2.0, 3.0], 2)
    with pytest.raises(ValueError, match="goal has a NaN or inf value"):
        check_vector("goal", np.array([1.0, np.nan]), 2, copy=False)
    with np.errstate(over="ignore"):  # the dot product overflows: no false alarm
        assert check_vector("big", np.array([1e200, 1e200]), 2)[0] == 1e200
    with pytest.raises(ValueError, match="goal must be a vector") as info:
        check_vector("goal", ["a", "b"], 2)
    assert isinstance(info.value.__cause__, ValueError)
    with pytest.raises(ValueError, match="tau must be a positive number") as info:
        check_positive("tau", "fast")
    assert info.value.__cause__ is not None


def test_fit_inputs_accept_any_iterable_of_demonstrations() -> None:
    demos = as_demonstration_set(reach(seed=i) for i in range(2))
    assert len(demos) == 2
    with pytest.raises(ValueError, match="expected Demonstration objects, got int"):
        as_demonstration_set([reach(), 3])
