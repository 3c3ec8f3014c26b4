"""The safety layer: NaN rejection, speed scaling, velocity/acceleration limits, workspace."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_ros.control.safety import SafetyFilter, SafetyLimits


def test_nonfinite_command_becomes_zero() -> None:
    safety = SafetyFilter(SafetyLimits(), 2)
    out = safety.filter(np.zeros(2), np.array([np.nan, 1.0]), 0.01)
    np.testing.assert_array_equal(out, [0.0, 0.0])
    assert safety.rejected_nonfinite
    out = safety.filter(np.zeros(2), np.array([np.inf, 1.0]), 0.01)
    assert np.isfinite(out).all() and safety.rejected_nonfinite


def test_velocity_limit_keeps_direction() -> None:
    safety = SafetyFilter(SafetyLimits(max_velocity=[1.0, 0.5]), 2)
    out = safety.filter(np.zeros(2), np.array([2.0, 2.0]), 0.01)
    np.testing.assert_allclose(out, [0.5, 0.5])
    assert safety.limited
    inside = safety.filter(np.zeros(2), np.array([0.2, 0.1]), 0.01)
    np.testing.assert_allclose(inside, [0.2, 0.1])


def test_speed_scale() -> None:
    safety = SafetyFilter(SafetyLimits(speed_scale=0.25), 1)
    np.testing.assert_allclose(safety.filter(np.zeros(1), np.array([2.0]), 0.01), [0.5])


def test_acceleration_limit_ramps_a_velocity_step() -> None:
    safety = SafetyFilter(SafetyLimits(max_acceleration=10.0), 2)
    commands = [safety.filter(np.zeros(2), np.array([1.0, -0.5]), 0.01) for _ in range(20)]
    steps = np.abs(np.diff(np.vstack([np.zeros(2), *commands]), axis=0))
    assert steps.max() <= 10.0 * 0.01 + 1e-12
    np.testing.assert_allclose(commands[-1], [1.0, -0.5])  # reached after 10 ticks
    np.testing.assert_allclose(commands[0], [0.1, -0.05])  # direction of the change kept


def test_workspace_blocks_only_motion_further_out() -> None:
    safety = SafetyFilter(SafetyLimits(workspace_lower=[-1, -1], workspace_upper=[1, 1]), 2)
    out = safety.filter(np.array([0.999, 0.0]), np.array([1.0, 1.0]), 0.01)
    np.testing.assert_allclose(out, [0.0, 1.0])
    back = safety.filter(np.array([1.5, 0.0]), np.array([-1.0, 0.0]), 0.01)
    np.testing.assert_allclose(back, [-1.0, 0.0])  # moving back inside is allowed


def test_stop_is_immediate_and_resets_the_history() -> None:
    safety = SafetyFilter(SafetyLimits(max_acceleration=1.0), 1)
    safety.reset([2.0])
    np.testing.assert_array_equal(safety.stop(), [0.0])
    np.testing.assert_allclose(safety.filter(np.zeros(1), np.array([2.0]), 0.1), [0.1])


@pytest.mark.parametrize(
    ("limits", "message"),
    [
        ({"max_velocity": [1.0, 0.0]}, "max_velocity must be > 0"),
        ({"max_acceleration": -1.0}, "max_acceleration must be > 0"),
        ({"speed_scale": 1.5}, "speed_scale must be in"),
        ({"workspace_lower": [1, 1], "workspace_upper": [0, 2]}, "workspace_lower must not"),
    ],
)
def test_bad_limits(limits: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SafetyFilter(SafetyLimits(**limits), 2)  # type: ignore[arg-type]


def test_norm_group_limits_the_cartesian_speed_not_each_axis() -> None:
    safety = SafetyFilter(SafetyLimits(max_velocity=[0.5], norm_groups=((0, 1),)), 3)
    out = safety.filter(np.zeros(3), np.array([1.0, 1.0, 0.2]), 0.01)
    assert np.linalg.norm(out[:2]) == pytest.approx(0.5)  # not 0.5·√2
    np.testing.assert_allclose(out[0], out[1])  # direction kept
    single = SafetyFilter(SafetyLimits(max_velocity=[0.5]), 3)
    assert np.linalg.norm(single.filter(np.zeros(3), np.array([1.0, 1.0, 0.2]), 0.01)[:2]) \
        == pytest.approx(0.5 * np.sqrt(2))
    with pytest.raises(ValueError, match="norm group"):
        SafetyFilter(SafetyLimits(norm_groups=((0, 5),)), 3)


def test_acceleration_limit_allows_no_change_without_time() -> None:
    safety = SafetyFilter(SafetyLimits(max_acceleration=[1.0]), 2)
    out = safety.filter(np.zeros(2), np.array([1.0, 0.0]), 0.0)
    np.testing.assert_array_equal(out, [0.0, 0.0])
    out = safety.filter(np.zeros(2), np.array([1.0, 0.0]), 0.01)
    np.testing.assert_allclose(out, [0.01, 0.0])


def test_reset_starts_the_ramp_from_the_given_velocity_or_zero() -> None:
    safety = SafetyFilter(SafetyLimits(max_acceleration=1.0), 2)
    safety.filter(np.zeros(2), np.array([0.05, 0.05]), 0.1)
    safety.reset([0.5, -0.5])  # measured: the robot moves at this
    np.testing.assert_allclose(safety.filter(np.zeros(2), np.array([2.0, -2.0]), 0.1),
                               [0.6, -0.6])
    safety.reset()  # from rest
    np.testing.assert_allclose(safety.filter(np.zeros(2), np.array([2.0, -2.0]), 0.1),
                               [0.1, -0.1])
