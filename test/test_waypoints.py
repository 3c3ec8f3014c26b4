"""The minimum-jerk motion through waypoints (the scripted humans' reference): through every
waypoint at rest, the quintic blend in between, monotone within a segment, sampled at the
rate asked for, and bad waypoints refused naming what is wrong."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_ros.control.scripted_human import ReferenceTrajectory
from lfd_ros.control.waypoints import check_waypoints, minimum_jerk, minimum_jerk_velocity

TIMES = [0.0, 1.0, 2.5]
POSITIONS = [[0.0, 1.0], [0.5, 1.0], [-0.5, 0.0]]


def test_the_motion_passes_every_waypoint_and_samples_at_the_rate() -> None:
    times, positions = minimum_jerk(TIMES, POSITIONS, rate_hz=100.0)
    assert positions.shape == (times.size, 2)
    assert times[0] == 0.0 and times[-1] == 2.5
    assert times.size == 100 + 150 + 1
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)
    for t, x in zip(TIMES, POSITIONS, strict=True):
        k = int(np.flatnonzero(np.isclose(times, t))[0])
        np.testing.assert_allclose(positions[k], x, atol=1e-12)


def test_between_waypoints_it_is_the_quintic_blend() -> None:
    times, positions = minimum_jerk([0.0, 2.0], [[1.0], [3.0]], rate_hz=50.0)
    s = times / 2.0
    np.testing.assert_allclose(positions[:, 0], 1.0 + 2.0 * (10 * s**3 - 15 * s**4 + 6 * s**5),
                               atol=1e-12)
    np.testing.assert_allclose(positions[50, 0], 2.0)  # half way at half time
    assert np.all(np.diff(positions[:, 0]) >= 0.0)  # monotone within the segment


def test_it_is_at_rest_at_every_waypoint_and_the_velocity_matches_the_positions() -> None:
    velocity = minimum_jerk_velocity(TIMES, POSITIONS, [0.0, 1.0, 2.5, -1.0, 3.0])
    np.testing.assert_allclose(velocity, 0.0, atol=1e-12)
    # Peak of a segment: 15/8 of the mean speed, at its middle.
    np.testing.assert_allclose(minimum_jerk_velocity(TIMES, POSITIONS, [0.5])[0],
                               [15 / 8 * 0.5, 0.0])
    times, positions = minimum_jerk(TIMES, POSITIONS, rate_hz=1000.0)
    numeric = np.gradient(positions, times, axis=0)
    np.testing.assert_allclose(minimum_jerk_velocity(TIMES, POSITIONS, times), numeric,
                               atol=2e-3)


def test_a_short_segment_still_gets_a_sample_and_the_reference_takes_the_samples() -> None:
    times, positions = minimum_jerk([0.0, 0.001, 1.0], [0.0, 0.0, 1.0], rate_hz=10.0)
    assert np.all(np.diff(times) > 0) and times[1] == 0.001
    reference = ReferenceTrajectory(times, positions)
    assert reference.n_dims == 1 and reference.duration == 1.0
    np.testing.assert_allclose(reference.at(5.0)[0], [1.0])


@pytest.mark.parametrize(("times", "positions", "message"), [
    ([0.0, 1.0, 1.0], [0.0, 1.0, 2.0], r"times\[2\] = 1.0 after times\[1\] = 1.0"),
    ([0.0], [0.0], "at least 2 waypoints"),
    ([0.0, 1.0], [[0.0], [math.nan]], "positions must be finite"),
    ([0.0, math.inf], [0.0, 1.0], "times must be finite"),
    ([0.0, 1.0], [[0.0, 1.0, 2.0]], r"positions must have shape \(2, D\)"),
])
def test_bad_waypoints_are_refused(times: list, positions: list, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        check_waypoints(times, positions)
    with pytest.raises(ValueError, match=message):
        minimum_jerk(times, positions)


def test_a_bad_rate_is_refused() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        minimum_jerk([0.0, 1.0], [0.0, 1.0], rate_hz=0.0)
