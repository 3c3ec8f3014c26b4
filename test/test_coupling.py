"""Force feedback to the master: it points from the master toward the slave, damps the
master, reflects the slave's contact force, saturates keeping its direction, and is
exactly zero whenever an input is stale or missing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_ros.control.coupling import ACTIVE, STALE, CouplingSettings, ForceCoupling
from lfd_ros.control.mapping import PoseMapping
from lfd_ros.control.mass_damper import MassDamper, MassDamperSettings

ZERO = np.zeros(3)


def coupling(**change: object) -> ForceCoupling:
    settings: dict = {"stiffness": 200.0, "damping": 5.0, "timeout": 0.1}
    return ForceCoupling(CouplingSettings(**{**settings, **change}), 3)


def test_the_force_points_from_the_master_toward_the_slave() -> None:
    master, slave = np.array([0.1, 0.2, 0.0]), np.array([0.15, 0.1, 0.02])
    out = coupling().force(slave, master, ZERO)
    assert out.status == ACTIVE and out.reason == "" and not out.saturated
    np.testing.assert_allclose(out.force, 200.0 * (slave - master))
    direction = (slave - master) / np.linalg.norm(slave - master)
    assert out.force.dot(direction) == pytest.approx(np.linalg.norm(out.force))


def test_the_force_pulls_a_free_master_onto_the_slave() -> None:
    master = MassDamper(MassDamperSettings(mass=0.5, damping=1.0), [0.0, 0.0, 0.0])
    slave = np.array([0.05, -0.03, 0.01])
    feedback = coupling(damping=10.0)
    distances = []
    for _ in range(1500):
        force = feedback.force(slave, master.position, master.velocity).force
        master.step(force, None, 0.002)
        distances.append(np.linalg.norm(slave - master.position))
    assert distances[-1] < 1e-3 * distances[0] + 1e-6
    assert max(distances) <= np.linalg.norm(slave) + 1e-12


def test_damping_opposes_the_master_velocity() -> None:
    out = coupling().force(ZERO, ZERO, [0.2, -0.4, 0.0])
    np.testing.assert_allclose(out.force, [-1.0, 2.0, 0.0])


def test_full_stiffness_matrix() -> None:
    stiffness = np.array([[100.0, 20.0, 0.0], [20.0, 50.0, 0.0], [0.0, 0.0, 10.0]])
    out = coupling(stiffness=stiffness, damping=0.0).force([0.01, 0.0, 0.0], ZERO, ZERO)
    np.testing.assert_allclose(out.force, [1.0, 0.2, 0.0])


def test_the_slave_contact_force_is_reflected_with_its_scale() -> None:
    out = coupling(contact_force_scale=0.5).force(ZERO, ZERO, ZERO, [2.0, 0.0, -4.0])
    np.testing.assert_allclose(out.force, [1.0, 0.0, -2.0])


def test_contact_force_in_the_slave_base_is_felt_the_right_way_round() -> None:
    # The slave base is the master's turned a half turn about z: a push along the
    # slave's +x is along the master's −x.
    mapping = PoseMapping(rotation=(0.0, 0.0, 1.0, 0.0))
    contact, _ = mapping.to_master_wrench([3.0, 0.0, 0.0])
    slave_in_master = mapping.to_master_position([0.0, 0.1, 0.0])
    out = coupling(stiffness=0.0, damping=0.0).force(slave_in_master, ZERO, ZERO, contact)
    np.testing.assert_allclose(out.force, [-3.0, 0.0, 0.0], atol=1e-12)
    out = coupling(damping=0.0).force(slave_in_master, ZERO, ZERO)
    np.testing.assert_allclose(out.force, [0.0, -20.0, 0.0], atol=1e-12)


def test_saturation_by_norm_keeps_the_direction() -> None:
    slave = np.array([0.3, 0.4, 0.0])
    out = coupling(max_force=10.0).force(slave, ZERO, ZERO)
    assert out.saturated
    assert np.linalg.norm(out.force) == pytest.approx(10.0)
    np.testing.assert_allclose(out.force, [6.0, 8.0, 0.0])


def test_saturation_per_axis_keeps_the_direction() -> None:
    out = coupling(max_force_per_axis=[5.0, 100.0, 100.0]).force([0.1, 0.05, 0.0], ZERO, ZERO)
    assert out.saturated
    np.testing.assert_allclose(out.force, [5.0, 2.5, 0.0])


def test_stale_flag_gives_exactly_zero() -> None:
    out = coupling().force([1.0, 1.0, 1.0], ZERO, [1.0, 0.0, 0.0], [5.0, 5.0, 5.0], stale=True)
    assert out.status == STALE
    np.testing.assert_array_equal(out.force, ZERO)
    assert not out.saturated


@pytest.mark.parametrize("age", [0.1001, 5.0, math.nan, math.inf])
def test_an_input_older_than_the_timeout_gives_exactly_zero(age: float) -> None:
    ages = {"master state": 0.01, "slave state": age}
    out = coupling().force([1.0, 1.0, 1.0], ZERO, ZERO, ages=ages)
    assert out.status == STALE and "slave state" in out.reason
    np.testing.assert_array_equal(out.force, ZERO)


def test_fresh_ages_keep_the_force() -> None:
    ages = {"master state": 0.1, "slave state": 0.0, "contact wrench": 0.05}
    out = coupling().force([0.01, 0.0, 0.0], ZERO, ZERO, ages=ages)
    assert out.status == ACTIVE and out.force[0] == pytest.approx(2.0)


def test_a_missing_state_gives_exactly_zero() -> None:
    out = coupling().force(None, ZERO, ZERO)
    assert out.status == STALE and out.reason == "no slave position"
    np.testing.assert_array_equal(out.force, ZERO)
    assert coupling().force(ZERO, ZERO, None).reason == "no master velocity"


def test_nan_inputs_raise_naming_the_argument() -> None:
    with pytest.raises(ValueError, match="slave_position has a NaN or inf value"):
        coupling().force([math.nan, 0, 0], ZERO, ZERO)
    with pytest.raises(ValueError, match="contact_force has a NaN or inf value"):
        coupling().force(ZERO, ZERO, ZERO, [0, math.inf, 0])
    with pytest.raises(ValueError, match=r"master_position must have shape \(3,\)"):
        coupling().force(ZERO, np.zeros(2), ZERO)


@pytest.mark.parametrize(("change", "message"), [
    ({"stiffness": -1.0}, "stiffness = -1.0: must be a finite number >= 0"),
    ({"stiffness": [1.0, -2.0, 1.0]}, r"stiffness\[1\] = -2.0"),
    ({"stiffness": [[1, 2, 0], [2, 1, 0], [0, 0, 1]]}, "stiffness must be positive semi-def"),
    ({"stiffness": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "stiffness must be a symmetric"),
    ({"damping": [1.0, 2.0]}, "damping must be a number, \\(3,\\) or \\(3, 3\\)"),
    ({"contact_force_scale": -0.5}, "contact_force_scale"),
    ({"max_force": 0.0}, "max_force = 0.0: must be a number > 0"),
    ({"max_force_per_axis": [1.0, 2.0]}, "max_force_per_axis must be a number or 3"),
    ({"timeout": 0.0}, "timeout must be > 0"),
])
def test_bad_settings_are_refused_naming_the_field(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        coupling(**change)
