"""The mass–damper plant: its exact step agrees with a fine Euler integration, does not
depend on the step size, reaches the terminal velocity (u + f)/b, handles b = 0 and
tiny b without losing digits, stops at its limits, and refuses bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_ros.control.mass_damper import MassDamper, MassDamperSettings


def euler(mass: float, damping: float, force: float, x: float, v: float, duration: float,
          h: float = 1e-5) -> tuple[float, float]:
    """Semi-implicit Euler with a fine step (plain floats: only the check, not the plant)."""
    for _ in range(round(duration / h)):
        v += h * (force - damping * v) / mass
        x += h * v
    return x, v


def test_exact_step_matches_a_fine_euler_integration() -> None:
    plant = MassDamper(MassDamperSettings(mass=[2.0, 0.5], damping=[3.0, 0.2]), [0.1, -0.2],
                       [0.5, 1.0])
    position, velocity = plant.step([1.0, -0.5], [0.5, 0.0], 0.3)
    for axis, (mass, damping, force, x, v) in enumerate([(2.0, 3.0, 1.5, 0.1, 0.5),
                                                         (0.5, 0.2, -0.5, -0.2, 1.0)]):
        x_euler, v_euler = euler(mass, damping, force, x, v, 0.3)
        assert position[axis] == pytest.approx(x_euler, abs=1e-5)
        assert velocity[axis] == pytest.approx(v_euler, abs=1e-5)


def test_one_long_step_equals_many_short_ones() -> None:
    settings = MassDamperSettings(mass=1.5, damping=4.0)
    long, short = MassDamper(settings, [0.0], [0.3]), MassDamper(settings, [0.0], [0.3])
    long.step([2.0], [-0.5], 0.5)
    for _ in range(100):
        short.step([2.0], [-0.5], 0.005)
    np.testing.assert_allclose(long.position, short.position, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(long.velocity, short.velocity, rtol=1e-12, atol=1e-14)
    assert short.time == pytest.approx(0.5)


def test_terminal_velocity_is_force_over_damping() -> None:
    plant = MassDamper(MassDamperSettings(mass=2.0, damping=[4.0, 0.5]), [0.0, 0.0])
    for _ in range(200):
        plant.step([2.0, -1.0], [1.0, 0.0], 0.5)  # 100 s ≫ m/b = 4 s
    np.testing.assert_allclose(plant.velocity, [3.0 / 4.0, -1.0 / 0.5], rtol=1e-10)


def test_zero_and_tiny_damping_are_exact_and_continuous() -> None:
    free = MassDamper(MassDamperSettings(mass=2.0, damping=0.0), [1.0], [0.5])
    position, velocity = free.step([4.0], None, 0.1)
    assert position[0] == pytest.approx(1.0 + 0.5 * 0.1 + 0.5 * 2.0 * 0.01, rel=1e-15)
    assert velocity[0] == pytest.approx(0.5 + 2.0 * 0.1, rel=1e-15)
    for damping in (1e-12, 1e-6, 1e-3):  # around the series switch at λ dt = 1e-4
        plant = MassDamper(MassDamperSettings(mass=2.0, damping=damping), [1.0], [0.5])
        x, v = plant.step([4.0], None, 0.1)
        assert x[0] == pytest.approx(position[0], abs=1e-2 * damping + 1e-15)
        assert v[0] == pytest.approx(velocity[0], abs=1e-1 * damping + 1e-15)
        x_euler, _ = euler(2.0, damping, 4.0, 1.0, 0.5, 0.1, h=1e-6)
        assert x[0] == pytest.approx(x_euler, abs=1e-6)


def test_stops_at_the_limit_and_leaves_it_when_pulled_back() -> None:
    plant = MassDamper(MassDamperSettings(mass=1.0, damping=1.0, lower=[-1.0, -0.2],
                                          upper=[0.1, 0.2]), [0.0, 0.0])
    for _ in range(100):
        position, velocity = plant.step([5.0, -5.0], None, 0.01)
    np.testing.assert_array_equal(position, [0.1, -0.2])
    np.testing.assert_array_equal(velocity, [0.0, 0.0])  # no velocity into the limits
    position, velocity = plant.step([-5.0, 5.0], None, 0.01)
    assert position[0] < 0.1 and velocity[0] < 0.0
    assert position[1] > -0.2 and velocity[1] > 0.0


def test_external_force_adds_to_the_effort() -> None:
    settings = MassDamperSettings(mass=1.0, damping=2.0)
    both, summed = MassDamper(settings, [0.0]), MassDamper(settings, [0.0])
    both.step([1.0], [0.5], 0.1)
    summed.step([1.5], None, 0.1)
    np.testing.assert_array_equal(both.position, summed.position)


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf])
def test_bad_dt_is_refused_naming_dt(dt: float) -> None:
    plant = MassDamper(MassDamperSettings(), [0.0])
    with pytest.raises(ValueError, match="dt must be a finite number > 0"):
        plant.step([1.0], None, dt)


def test_bad_inputs_are_refused_and_leave_the_state_alone() -> None:
    plant = MassDamper(MassDamperSettings(mass=1.0, damping=1.0), [0.0, 0.0], [0.1, 0.0])
    with pytest.raises(ValueError, match="effort has a NaN or inf value"):
        plant.step([math.nan, 0.0], None, 0.01)
    with pytest.raises(ValueError, match="external_force has a NaN or inf value"):
        plant.step([0.0, 0.0], [0.0, math.inf], 0.01)
    with pytest.raises(ValueError, match=r"effort must have shape \(2,\)"):
        plant.step([0.0], None, 0.01)
    with pytest.raises(ValueError, match="overflowed"):
        plant.step([1e308, 0.0], [1e308, 0.0], 0.01)
    with pytest.raises(ValueError, match="overflowed"):
        plant.step([1e300, 0.0], None, 1e10)
    position, velocity = plant.state
    np.testing.assert_array_equal(position, [0.0, 0.0])
    np.testing.assert_array_equal(velocity, [0.1, 0.0])
    assert plant.time == 0.0


@pytest.mark.parametrize(("settings", "start", "message"), [
    ({"mass": 0.0}, [0.0], "mass = 0.0: must be a finite number > 0"),
    ({"mass": [1.0, -1.0]}, [0.0, 0.0], "mass"),
    ({"damping": -0.1}, [0.0], "damping = -0.1: must be a finite number >= 0"),
    ({"lower": 1.0, "upper": 0.0}, [0.5], r"lower\[0\] = 1.0 > upper\[0\] = 0.0"),
    ({"upper": 0.5}, [1.0], r"position\[0\] = 1.0 is outside the limits"),
    ({"mass": [1.0, 2.0, 3.0]}, [0.0, 0.0], "mass must be a number or 2 numbers"),
    ({}, [math.nan], "position has a NaN or inf value"),
])
def test_bad_settings_are_refused(settings: dict, start: list, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        MassDamper(MassDamperSettings(**settings), start)
