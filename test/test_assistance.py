"""AssistanceModel: from simulated tele-cooperative demonstrations (a weak, late child with
tremor on a mass–damper slave, a coupling with a known phase-varying stiffness and a known
damping) it recovers the demonstrated reference, K(φ) and D; it round-trips through JSON,
refuses bad demonstrations naming the field, and reports unidentifiable and clipped gains."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lfd_ros.control.mass_damper import MassDamper, MassDamperSettings
from lfd_ros.control.scripted_human import ChildSettings, ScriptedChild
from lfd_ros.errors import DemonstrationError
from lfd_ros.models.assistance import AssistanceModel, IdentifiabilityWarning

DT = 0.01
DAMPING = 8.0  # N s/m, the coupling's damping on every axis
FORCE_NOISE = 0.05  # N


def stiffness(phase: np.ndarray | float) -> np.ndarray | float:
    """The therapist's correcting stiffness K(φ) = 20 + 60 sin(πφ), N/m."""
    return 20.0 + 60.0 * np.sin(np.pi * phase)


def demonstration(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(times (T,), reference (T, 2), slave (T, 2), force (T, 2)) of one demonstration: a
    minimum-jerk reach (amplitude and duration vary with the seed), the child's effort plus
    the coupling force ``F = K(φ) e + D ė`` driving a 2 kg arm; F recorded with noise."""
    rng = np.random.default_rng(100 + seed)
    duration = 4.0 + 0.2 * seed
    times = np.arange(0.0, duration + DT / 2, DT)
    s = np.clip(times / (duration - 0.5), 0.0, 1.0)
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    amplitude = 1.0 + 0.05 * (seed - 1.5)
    reference = np.column_stack([0.3 * amplitude * s, 0.1 * amplitude * np.sin(np.pi * s)])
    reference_velocity = np.gradient(reference, times, axis=0)
    arm = MassDamper(MassDamperSettings(mass=2.0, damping=8.0), reference[0])
    child = ScriptedChild(ChildSettings(gain=20.0, delay=0.3, tremor_amplitude=1.5,
                                        noise_std=0.5, seed=seed), 2)
    slave, force = [], []
    for k, time in enumerate(times):
        position, velocity = arm.state
        coupling = (stiffness(time / duration) * (reference[k] - position)
                    + DAMPING * (reference_velocity[k] - velocity))
        effort = child.effort(time, reference[k], position, velocity)
        slave.append(position.copy())
        force.append(coupling + rng.normal(0.0, FORCE_NOISE, 2))
        arm.step(effort + coupling, None, DT)
    return times, reference, np.array(slave), np.array(force)


Demos = tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], list[np.ndarray]]


@pytest.fixture(scope="module")
def demos() -> Demos:
    times, reference, slave, force = zip(*(demonstration(seed) for seed in range(4)))
    return list(times), list(reference), list(slave), list(force)


def fit(demos: Demos, **hyperparameters: object) -> AssistanceModel:
    hyperparameters = {"n_components": 8, "max_iter": 1000, **hyperparameters}
    return AssistanceModel(**hyperparameters).fit(*demos)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def model(demos: Demos) -> AssistanceModel:
    return fit(demos)


def mean_over_demonstrations(times: list[np.ndarray], values: list[np.ndarray],
                             phases: np.ndarray) -> np.ndarray:
    """Per-demonstration ``values`` (T, D) interpolated at ``phases`` and averaged."""
    return np.mean([np.column_stack([np.interp(phases, (t - t[0]) / (t[-1] - t[0]), v[:, i])
                                     for i in range(v.shape[1])])
                    for t, v in zip(times, values)], axis=0)


def test_the_learned_reference_is_the_demonstrated_mean(demos: Demos,
                                                        model: AssistanceModel) -> None:
    times, reference = demos[0], demos[1]
    phases = np.linspace(0.0, 1.0, 201)
    learned = model.assistance_batch(phases)
    mean = mean_over_demonstrations(times, reference, phases)
    rms = float(np.sqrt(np.mean((learned.reference - mean) ** 2)))
    assert rms < 0.005, rms  # m, on a 0.3 m reach
    velocity = mean_over_demonstrations(
        times, [np.gradient(r, t, axis=0) for t, r in zip(times, reference)], phases)
    velocity_rms = float(np.sqrt(np.mean((learned.reference_velocity - velocity) ** 2)))
    assert velocity_rms < 0.1 * float(np.abs(velocity).max()), velocity_rms
    assert model.n_dims_ == 2 and model.n_demonstrations_ == 4


def test_the_learned_impedance_matches_the_therapist(model: AssistanceModel) -> None:
    phases = np.linspace(0.1, 0.9, 81)
    learned = model.assistance_batch(phases)
    truth = np.asarray(stiffness(phases))[:, None]
    relative = np.abs(learned.stiffness / truth - 1.0)
    assert relative.max() < 0.15, relative.max(axis=0)
    np.testing.assert_allclose(learned.damping, DAMPING, rtol=0.3)
    assert (learned.stiffness >= 0).all() and (learned.damping >= 0).all()
    assert not model.unidentified_stiffness_.any()
    assert not model.unidentified_damping_.any()


def test_one_phase_agrees_with_the_batch_and_phases_are_clipped(
        model: AssistanceModel) -> None:
    phases = np.array([0.0, 0.23, 0.5, 0.91, 1.0])
    batch = model.assistance_batch(phases)
    for n, phase in enumerate(phases):
        one = model.assistance_at(float(phase))
        for field, values in zip(one, batch):
            assert field.shape == (2,)
            np.testing.assert_allclose(field, values[n], rtol=1e-9, atol=1e-12)
    for low, high in ((-0.5, 0.0), (1.7, 1.0)):
        for clipped, edge in zip(model.assistance_at(low), model.assistance_at(high)):
            np.testing.assert_array_equal(clipped, edge)
    np.testing.assert_array_equal(model.assistance_batch([-1.0, 2.0]).stiffness,
                                  model.assistance_batch([0.0, 1.0]).stiffness)
    with pytest.raises(ValueError, match="phase must be a finite number"):
        model.assistance_at(math.nan)


def test_json_round_trip_gives_identical_predictions(model: AssistanceModel) -> None:
    data = model.to_dict()
    assert data["type"] == "assistance" and data["version"] == 1
    loaded = AssistanceModel.from_dict(json.loads(json.dumps(data)))
    phases = np.linspace(0.0, 1.0, 37)
    for original, copy in zip(model.assistance_batch(phases), loaded.assistance_batch(phases)):
        np.testing.assert_array_equal(original, copy)
    for original, copy in zip(model.assistance_at(0.4), loaded.assistance_at(0.4)):
        np.testing.assert_array_equal(original, copy)
    assert loaded.to_dict() == data


@pytest.mark.parametrize(("change", "message"), [
    ({"type": "gmr"}, "type: expected 'assistance'"),
    ({"version": 2}, "version: expected 1"),
    ({"stiffness_nodes": None}, "stiffness_nodes: must have shape"),
    ({"damping_nodes": "negative"}, "damping_nodes: must be >= 0"),
    ({"means": [[math.nan] * 5] * 8}, "means: NaN or inf"),
    ({"hyperparameters": {"bandwidth": 1.0}}, "hyperparameters: unknown bandwidth"),
])
def test_from_dict_names_the_bad_field(model: AssistanceModel, change: dict[str, object],
                                       message: str) -> None:
    data = model.to_dict()
    if change.get("damping_nodes") == "negative":
        change = {"damping_nodes": (-np.asarray(data["damping_nodes"])).tolist()}
    data.update(change)
    with pytest.raises(ValueError, match=message):
        AssistanceModel.from_dict(data)


def small_demos() -> Demos:
    times, reference, slave, force = (list(part) for part in zip(
        *(demonstration(seed) for seed in range(2))))
    return times, reference, slave, force


@pytest.mark.parametrize(("field", "demo", "breakage", "message"), [
    ("slave", 1, "nan", r"demonstration 1: slave: NaN or inf at sample 5, axis 1"),
    ("force", 0, "shape", r"demonstration 0: force: must have shape \(\d+, 2\)"),
    ("reference", 0, "shape", r"demonstration 0: reference: must have shape \(\d+, D\)"),
    ("slave", 1, "shape", r"demonstration 1: slave: must have shape \(\d+, 2\)"),
    ("times", 1, "order", r"demonstration 1: times: must increase strictly"),
    ("times", 0, "short", r"demonstration 0: times: too few samples"),
    ("times", 0, "nan", r"demonstration 0: times: NaN or inf at sample 5"),
])
def test_bad_demonstrations_are_refused_naming_the_field(field: str, demo: int,
                                                         breakage: str, message: str) -> None:
    parts = dict(zip(("times", "reference", "slave", "force"), small_demos()))
    value = np.array(parts[field][demo], dtype=float)
    if breakage == "nan":
        value[(5, 1) if value.ndim == 2 else 5] = math.nan
    elif breakage == "shape":
        value = value[:-1]
    elif breakage == "order":
        value[10] = value[9]
    elif breakage == "short":
        parts = {name: [v[:2] for v in values] for name, values in parts.items()}
        value = parts[field][demo]
    parts[field][demo] = value
    with pytest.raises(DemonstrationError, match=message):
        AssistanceModel(n_components=2).fit(**parts)


def test_lists_of_different_lengths_are_refused() -> None:
    times, reference, slave, force = small_demos()
    with pytest.raises(DemonstrationError, match="same number of demonstrations"):
        AssistanceModel().fit(times, reference, slave[:1], force)
    with pytest.raises(DemonstrationError, match="times: must be a non-empty list"):
        AssistanceModel().fit([], [], [], [])
    with pytest.raises(ValueError, match="n_phase_nodes must be an integer >= 2"):
        AssistanceModel(n_phase_nodes=1).fit(times, reference, slave, force)


def test_an_axis_without_corrections_gets_zero_stiffness_and_a_warning(demos: Demos) -> None:
    times, reference, slave, force = demos
    slave = [np.column_stack([s[:, 0], r[:, 1]]) for s, r in zip(slave, reference)]
    force = [np.column_stack([f[:, 0], np.zeros(len(f))]) for f in force]
    with pytest.warns(IdentifiabilityWarning) as caught:
        model = fit((times, reference, slave, force))
    messages = [str(warning.message) for warning in caught]
    assert any("axis 1: the tracking error never varied" in m and "stiffness" in m
               for m in messages), messages
    assert any("axis 1" in m and "damping" in m for m in messages), messages
    assert not any("axis 0" in m for m in messages), messages
    np.testing.assert_array_equal(model.unidentified_stiffness_, [False, True])
    np.testing.assert_array_equal(model.unidentified_damping_, [False, True])
    learned = model.assistance_batch(np.linspace(0.0, 1.0, 11))
    assert (learned.stiffness[:, 1] == 0).all() and (learned.damping[:, 1] == 0).all()
    assert np.isfinite(learned.stiffness).all()
    phases = np.linspace(0.1, 0.9, 41)
    relative = np.abs(model.assistance_batch(phases).stiffness[:, 0] / stiffness(phases) - 1)
    assert relative.max() < 0.15


def test_a_force_against_the_error_is_clipped_to_zero_and_reported(demos: Demos) -> None:
    times, reference, slave, force = demos
    pushing_away = [-f for f in force]
    model = fit((times, reference, slave, pushing_away))
    assert model.stiffness_clipped_[2:-2].all()
    learned = model.assistance_batch(np.linspace(0.0, 1.0, 21))
    assert (learned.stiffness >= 0).all() and (learned.damping >= 0).all()
    np.testing.assert_allclose(learned.stiffness[2:-2], 0.0, atol=1e-9)


def test_one_axis_vectors_are_accepted_and_an_unfitted_model_refuses() -> None:
    times, reference, slave, force = small_demos()
    model = AssistanceModel(n_components=3).fit(
        times, [r[:, 0] for r in reference], [s[:, 0] for s in slave], [f[:, 0] for f in force])
    assert model.n_dims_ == 1
    assert all(field.shape == (1,) for field in model.assistance_at(0.5))
    with pytest.raises(ValueError, match="not fitted"):
        AssistanceModel().assistance_at(0.5)
