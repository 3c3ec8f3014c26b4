"""Robotic assistance (ROS-free): the assistance runner advances the phase at the
demonstrated pace; AssistanceControl commands the learned impedance as effort, admittance
velocity or position, scaled by the assistance gain, holds (zero) on stale, missing,
disabled and NaN inputs without advancing the phase, refuses models that do not fit the
slave; and the scripted child, assisted, stays closer to the reference than alone, closer
the higher the gain."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_assistance import demonstration

from lfd_ros.control.assistance_control import (
    AssistanceControl,
    AssistanceSettings,
    check_model,
)
from lfd_ros.control.mass_damper import MassDamper, MassDamperSettings
from lfd_ros.control.scripted_human import ChildSettings, ScriptedChild
from lfd_ros.control.teleoperation import HOLD, TRACK
from lfd_ros.models.assistance import AssistanceModel
from lfd_ros.models.dmp import DMP

DT = 0.01
NAMES = ("j1", "j2")


@pytest.fixture(scope="module")
def model() -> AssistanceModel:
    times, reference, slave, force = zip(*(demonstration(seed) for seed in range(4)))
    return AssistanceModel(n_components=8).fit(list(times), list(reference), list(slave),
                                               list(force), names=NAMES)


def control(model: AssistanceModel, **settings: object) -> AssistanceControl:
    return AssistanceControl(model, AssistanceSettings(period=DT, state_timeout=0.1,
                                                       **settings))  # type: ignore[arg-type]


def test_the_runner_advances_the_phase_at_the_demonstrated_pace(
        model: AssistanceModel) -> None:
    runner = model.runner()
    assert not runner.started and runner.phase == 0.0
    runner.start(np.zeros(2))
    half = 0.5 * model.mean_duration_
    step = runner.step(np.zeros(2), half)
    assert runner.phase == pytest.approx(0.5) and not step.done
    np.testing.assert_allclose(step.position, model.assistance_at(0.5).reference)
    step = runner.step(np.zeros(2), 2 * half)
    assert runner.phase == 1.0 and step.done
    np.testing.assert_allclose(step.position, model.goal)
    with pytest.raises(ValueError, match="cannot be changed"):
        runner.set_goal(np.ones(2))
    with pytest.raises(ValueError, match="goal"):
        runner.set_goal(np.ones(3))
    assert model.names_ == NAMES and model.n_dims == 2


def test_effort_is_the_learned_impedance_scaled_by_the_gain(model: AssistanceModel) -> None:
    x, v = np.array([0.05, -0.02]), np.array([0.1, 0.0])
    outputs = {}
    for gain in (0.0, 0.5, 1.0):
        core = control(model, assistance_gain=gain)
        outputs[gain] = core.tick(x, v, age=0.0, dt=5 * DT)
        assert outputs[gain].status == TRACK and core.phase == pytest.approx(
            5 * DT / model.mean_duration_)
    # a starved tick advances at most 10 periods
    core.tick(x, v, age=0.0, dt=1.0)
    assert core.phase == pytest.approx(15 * DT / model.mean_duration_)
    expected = model.assistance_at(5 * DT / model.mean_duration_)
    force = expected.stiffness * (expected.reference - x) + expected.damping * (
        expected.reference_velocity - v)
    np.testing.assert_allclose(outputs[1.0].command, force, rtol=1e-9)
    np.testing.assert_allclose(outputs[0.5].command, 0.5 * force, rtol=1e-9)
    assert not outputs[0.0].command.any() and not outputs[0.0].force.any()


def test_admittance_and_position_interfaces_yield_to_the_force(
        model: AssistanceModel) -> None:
    x = np.array([0.05, -0.02])
    effort = control(model).tick(x, np.zeros(2), 0.0, DT)
    velocity = control(model, command_interface="velocity",
                       admittance_damping=[10.0, 40.0]).tick(x, np.zeros(2), 0.0, DT)
    np.testing.assert_allclose(velocity.command, effort.force / [10.0, 40.0], rtol=1e-9)
    position = control(model, command_interface="position", admittance_damping=10.0,
                       upper=[0.05 + 1e-4, 1.0]).tick(x, np.zeros(2), 0.0, DT)
    unclipped = x + effort.force / 10.0 * DT
    assert position.command[0] <= 0.05 + 1e-4 + 1e-12
    assert position.command[1] == pytest.approx(unclipped[1])
    limited = control(model, command_interface="velocity", admittance_damping=0.01,
                      max_velocity=0.2).tick(x, np.zeros(2), 0.0, DT)
    assert limited.saturated and np.abs(limited.command).max() == pytest.approx(0.2)


def test_the_effort_saturates_keeping_its_direction(model: AssistanceModel) -> None:
    far = np.array([3.0, -2.0])
    free = control(model).tick(far, np.zeros(2), 0.0, DT)
    capped = control(model, max_force=1.0).tick(far, np.zeros(2), 0.0, DT)
    assert capped.saturated and np.abs(capped.command).max() == pytest.approx(1.0)
    np.testing.assert_allclose(capped.command / np.linalg.norm(capped.command),
                               free.command / np.linalg.norm(free.command), atol=1e-12)


@pytest.mark.parametrize("interface", ["effort", "velocity", "position"])
def test_stale_missing_disabled_and_nan_hold_without_advancing_the_phase(
        model: AssistanceModel, interface: str) -> None:
    core = control(model, command_interface=interface)
    x = np.array([0.01, 0.02])
    core.tick(x, np.zeros(2), 0.0, 0.5)
    phase = core.phase
    for position, velocity, age, enabled, reason in [
            (x, None, 0.2, True, "0.200 s old"),
            (x, None, math.inf, True, "never received"),
            (None, None, 0.0, True, "no slave state"),
            (x, None, 0.0, False, "disabled"),
            (np.array([math.nan, 0.0]), None, 0.0, True, "NaN"),
            (x, np.array([0.0, math.inf]), 0.0, True, "inf")]:
        out = core.tick(position, velocity, age, 0.5, enabled)
        assert out.status == HOLD and reason in out.reason, (reason, out.reason)
        assert not out.force.any() and core.phase == phase
        if interface == "position":
            np.testing.assert_array_equal(out.command, x)  # the position the hold began at
        else:
            assert not out.command.any()
        assert np.isfinite(out.command).all()
    assert core.tick(x, None, 0.0, 0.5).status == TRACK and core.phase > phase
    core.restart()
    assert core.phase == 0.0


def test_the_velocity_is_differentiated_when_the_state_has_none(
        model: AssistanceModel) -> None:
    core = control(model, assistance_gain=1.0)
    first = core.tick(np.zeros(2), None, 0.0, DT)  # no previous position: ẋ = 0
    assistance = model.assistance_at(core.phase)
    np.testing.assert_allclose(first.force, assistance.stiffness * assistance.reference
                               + assistance.damping * assistance.reference_velocity)
    second = core.tick(np.array([0.001, 0.0]), None, 0.0, DT)
    assistance = model.assistance_at(core.phase)
    v = np.array([0.1, 0.0])  # 1 mm in 10 ms
    expected = (assistance.stiffness * (assistance.reference - [0.001, 0.0])
                + assistance.damping * (assistance.reference_velocity - v))
    np.testing.assert_allclose(second.force, expected, rtol=1e-9)


def test_models_that_do_not_fit_the_slave_are_refused(model: AssistanceModel) -> None:
    assert check_model(model, ["j1", "j2"]) is model
    with pytest.raises(ValueError, match=r"2 axes .* 3 joints"):
        check_model(model, ["j1", "j2", "j3"])
    with pytest.raises(ValueError, match="are not the slave's joints"):
        check_model(model, ["a", "b"])
    times = np.linspace(0.0, 1.0, 20)
    dmp = DMP(n_weights=5).fit(times, times[:, None] * np.ones(2))
    with pytest.raises(ValueError, match="an assistance model is needed, got a DMP"):
        check_model(dmp, ["j1", "j2"])
    with pytest.raises(ValueError, match="assistance_gain"):
        AssistanceSettings(assistance_gain=1.5)
    with pytest.raises(ValueError, match="admittance_damping"):
        AssistanceSettings(admittance_damping=0.0)


def child_alone(model: AssistanceModel, gain: float, seed: int) -> np.ndarray:
    """The scripted child's distance to the task's reference (demonstration 1's) over one
    run of the assistance at ``gain`` on a 2 kg mass–damper slave."""
    times, reference, _, _ = demonstration(1)
    arm = MassDamper(MassDamperSettings(mass=2.0, damping=8.0), reference[0])
    child = ScriptedChild(ChildSettings(gain=20.0, delay=0.3, tremor_amplitude=1.5,
                                        noise_std=0.5, seed=seed), 2)
    core = control(model, assistance_gain=gain)
    distances = []
    for k, time in enumerate(times):
        x, v = arm.state
        assist = core.tick(x, v, 0.0, 0.0 if k == 0 else DT).command
        arm.step(assist + child.effort(time, reference[k], x, v), None, DT)
        distances.append(float(np.linalg.norm(arm.position - reference[k])))
    return np.array(distances)


def test_assistance_brings_the_child_closer_and_more_with_a_higher_gain(
        model: AssistanceModel) -> None:
    means = {}
    for gain in (0.0, 0.5, 1.0):
        errors = [child_alone(model, gain, seed) for seed in (3, 4)]
        means[gain] = float(np.mean([e.mean() for e in errors]))
    assert means[0.5] < 0.8 * means[0.0], means
    assert means[1.0] < 0.9 * means[0.5], means
