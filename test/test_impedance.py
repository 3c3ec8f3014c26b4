"""Impedance assistance along a reference and its admittance variant; and the issue's
key claim: on a mass–damper arm, the scripted child (weak, late, with tremor) tracks the
reference better with impedance assistance than alone, and better as the
assistance_gain rises."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from lfd_ros.control.impedance import (
    AdmittanceSettings,
    ImpedanceSettings,
    admittance_velocity,
    gain_matrix,
    impedance_force,
    nearest_positive_semidefinite,
)
from lfd_ros.control.mass_damper import MassDamper, MassDamperSettings
from lfd_ros.control.scripted_human import ChildSettings, ReferenceTrajectory, ScriptedChild

REFERENCE = np.array([0.3, 0.1])
REFERENCE_VELOCITY = np.array([0.2, 0.0])
POSITION = np.array([0.25, 0.12])
VELOCITY = np.array([0.1, 0.05])


def force(gain: float = 1.0, stiffness: object = (100.0, 50.0), damping: object = 10.0,
          **limits: object) -> np.ndarray:
    settings = ImpedanceSettings(assistance_gain=gain, **limits)  # type: ignore[arg-type]
    return impedance_force(settings, REFERENCE, REFERENCE_VELOCITY, POSITION, VELOCITY,
                           stiffness, damping).force  # type: ignore[arg-type]


def test_the_law() -> None:
    expected = np.array([100.0 * 0.05 + 10.0 * 0.1, 50.0 * -0.02 + 10.0 * -0.05])
    np.testing.assert_allclose(force(), expected)


def test_assistance_gain_zero_is_exactly_zero_and_the_force_scales_linearly() -> None:
    np.testing.assert_array_equal(force(0.0, stiffness=1e6, damping=1e6), [0.0, 0.0])
    full = force(1.0)
    for gain in (0.1, 0.25, 0.5, 0.9):
        np.testing.assert_allclose(force(gain), gain * full, rtol=1e-12)


def test_full_matrices_couple_the_axes() -> None:
    stiffness = np.array([[100.0, 30.0], [30.0, 50.0]])
    np.testing.assert_allclose(force(stiffness=np.diag([100.0, 50.0]), damping=np.eye(2) * 10),
                               force())
    expected = stiffness @ (REFERENCE - POSITION) + 10.0 * (REFERENCE_VELOCITY - VELOCITY)
    np.testing.assert_allclose(force(stiffness=stiffness), expected)


def test_saturation_keeps_the_direction() -> None:
    free = force(stiffness=1000.0, damping=0.0)
    limited = force(stiffness=1000.0, damping=0.0, max_force=5.0)
    assert np.linalg.norm(limited) == pytest.approx(5.0)
    np.testing.assert_allclose(limited / 5.0, free / np.linalg.norm(free))
    per_axis = force(stiffness=1000.0, damping=0.0, max_force_per_axis=[10.0, 100.0])
    np.testing.assert_allclose(per_axis, free * 10.0 / abs(free[0]))
    settings = ImpedanceSettings(max_force=5.0)
    assert impedance_force(settings, REFERENCE, REFERENCE_VELOCITY, POSITION, VELOCITY,
                           1000.0, 0.0).saturated


def test_gain_matrix_forms_and_refusals() -> None:
    np.testing.assert_array_equal(gain_matrix("k", 2.0, 2), 2.0 * np.eye(2))
    np.testing.assert_array_equal(gain_matrix("k", [1.0, 3.0], 2), np.diag([1.0, 3.0]))
    with pytest.raises(ValueError, match=r"stiffness\[1\] = -3.0: must be a finite number >= 0"):
        gain_matrix("stiffness", [1.0, -3.0], 2)
    with pytest.raises(ValueError, match="stiffness must be positive semi-definite"):
        gain_matrix("stiffness", [[1.0, 2.0], [2.0, 1.0]], 2)
    with pytest.raises(ValueError, match="damping must be a symmetric matrix"):
        gain_matrix("damping", [[1.0, 0.5], [0.0, 1.0]], 2)
    with pytest.raises(ValueError, match="damping has NaN/inf"):
        gain_matrix("damping", [1.0, math.nan], 2)


def test_nearest_positive_semidefinite_repairs_an_indefinite_stiffness() -> None:
    indefinite = np.array([[1.0, 2.0], [2.1, 1.0]])
    repaired = nearest_positive_semidefinite(indefinite)
    assert np.linalg.eigvalsh(repaired).min() >= -1e-12
    gain_matrix("stiffness", repaired, 2)  # accepted
    good = np.array([[3.0, 1.0], [1.0, 2.0]])
    np.testing.assert_allclose(nearest_positive_semidefinite(good), good)


@pytest.mark.parametrize("gain", [-0.1, 1.5, math.nan])
def test_assistance_gain_outside_zero_one_is_refused(gain: float) -> None:
    with pytest.raises(ValueError, match="assistance_gain must be in"):
        ImpedanceSettings(assistance_gain=gain)


def test_nan_inputs_raise_naming_the_argument() -> None:
    settings = ImpedanceSettings()
    with pytest.raises(ValueError, match="reference_velocity has a NaN or inf value"):
        impedance_force(settings, REFERENCE, [math.nan, 0.0], POSITION, VELOCITY, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"velocity must have shape \(2,\)"):
        impedance_force(settings, REFERENCE, REFERENCE_VELOCITY, POSITION, [0.0], 1.0, 1.0)
    with pytest.raises(ValueError, match="stiffness has NaN/inf"):
        impedance_force(settings, REFERENCE, REFERENCE_VELOCITY, POSITION, VELOCITY,
                        math.inf, 1.0)


def test_admittance_turns_the_force_into_a_limited_velocity() -> None:
    settings = AdmittanceSettings(damping=[10.0, 20.0])
    out = admittance_velocity(settings, [1.0, -1.0])
    np.testing.assert_allclose(out.velocity, [0.1, -0.05])
    assert not out.saturated
    limited = admittance_velocity(AdmittanceSettings(damping=10.0, max_velocity=0.05),
                                  [3.0, 4.0])
    np.testing.assert_allclose(limited.velocity, [0.03, 0.04])
    assert limited.saturated
    per_axis = admittance_velocity(
        AdmittanceSettings(damping=10.0, max_velocity_per_axis=[0.01, 1.0]), [1.0, 0.5])
    np.testing.assert_allclose(per_axis.velocity, [0.01, 0.005])
    with pytest.raises(ValueError, match=r"damping\[1\] = 0.0: must be a finite number > 0"):
        AdmittanceSettings(damping=[1.0, 0.0])
    with pytest.raises(ValueError, match="force has a NaN or inf value"):
        admittance_velocity(settings, [math.nan, 0.0])
    with pytest.raises(ValueError, match="damping must be a number or 3 numbers"):
        admittance_velocity(settings, [1.0, 2.0, 3.0])


# --- the key claim: assistance helps the child, more as the gain rises -----------------

DT = 0.004
DURATION = 5.0


def pick_and_place() -> ReferenceTrajectory:
    """A planar reach: 0.3 m along x with a 0.1 m arc in y, minimum jerk over 3.5 s."""
    times = np.linspace(0.0, 4.0, 401)
    s = np.clip(times / 3.5, 0.0, 1.0)
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    return ReferenceTrajectory(times, np.column_stack([0.3 * s, 0.1 * np.sin(np.pi * s)]))


def tracking_error(assistance_gain: float | None, seed: int) -> tuple[float, float]:
    """Mean and max distance (m) of the child's arm (2 kg, 8 N s/m per axis) to the
    reference, the child alone (None) or with impedance assistance at that gain."""
    reference = pick_and_place()
    arm = MassDamper(MassDamperSettings(mass=2.0, damping=8.0), reference.positions[0])
    child = ScriptedChild(ChildSettings(gain=20.0, delay=0.3, tremor_amplitude=1.5,
                                        tremor_frequency=4.0, noise_std=0.5, seed=seed), 2)
    settings = ImpedanceSettings(assistance_gain=assistance_gain or 0.0, max_force=40.0)
    distances = []
    for k in range(round(DURATION / DT)):
        time = k * DT
        position, velocity = arm.state
        target, target_velocity = reference.at(time)
        effort = child.effort(time, target, position, velocity)
        if assistance_gain is not None:
            effort = effort + impedance_force(settings, target, target_velocity, position,
                                              velocity, 150.0, 25.0).force
        arm.step(effort, None, DT)
        distances.append(np.linalg.norm(arm.position - reference.at(time + DT)[0]))
    return float(np.mean(distances)), float(np.max(distances))


@pytest.mark.parametrize("seed", [0, 1])
def test_assistance_brings_the_child_closer_and_more_so_as_the_gain_rises(seed: int) -> None:
    alone_mean, alone_max = tracking_error(None, seed)
    zero_mean, _ = tracking_error(0.0, seed)
    assert zero_mean == alone_mean  # gain 0 is no assistance at all
    means, maxima = [alone_mean], [alone_max]
    for gain in (0.25, 0.5, 1.0):
        mean, maximum = tracking_error(gain, seed)
        means.append(mean)
        maxima.append(maximum)
    assert all(later < earlier for earlier, later in itertools.pairwise(means)), means
    assert all(later < earlier for earlier, later in itertools.pairwise(maxima)), maxima
    assert means[-1] < 0.2 * means[0], means  # full assistance: five times closer at least
