"""Tests of lfd_ros.data.synthetic: reproducibility, timing, rest at the ends, common goals,
shape geometry, quaternions, joint velocities and lay-out in time."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.data.synthetic import (
    FINGER_CLOSED,
    FINGER_OPEN,
    PANDA_ARM_JOINTS,
    PANDA_FINGER_JOINTS,
    PANDA_GOAL_CONFIGURATION,
    PANDA_LOWER_LIMITS,
    PANDA_UPPER_LIMITS,
    PANDA_VELOCITY_LIMITS,
    PLANAR_SHAPES,
    REACH_GOAL_ORIENTATION,
    REACH_GOAL_POSITION,
    REACH_NAMES,
    joint_motion_7dof,
    lay_out,
    minimum_jerk,
    planar_shape,
    reach_3d,
)

SEED = 1234
STILL_CHECK_S = 0.15  # shorter than the shortest default rest (0.2 s)


def _generate(kind: str, **kwargs: object) -> list[Demonstration]:
    if kind in PLANAR_SHAPES:
        return planar_shape(kind, **kwargs)  # type: ignore[arg-type]
    if kind == "reach":
        return reach_3d(**kwargs)  # type: ignore[arg-type]
    return joint_motion_7dof(**kwargs)  # type: ignore[arg-type]


NOISE_FREE = {
    "c_shape": {"position_noise": 0.0},
    "s_shape": {"position_noise": 0.0},
    "reach": {"position_noise": 0.0, "quaternion_noise": 0.0},
    "joints": {"position_noise": 0.0, "velocity_noise": 0.0, "finger_noise": 0.0},
}
KINDS = list(NOISE_FREE)
RATES = {"c_shape": 100.0, "s_shape": 100.0, "reach": 100.0, "joints": 500.0}


def _signed_curvature(demo: Demonstration) -> np.ndarray:
    """Signed curvature of a planar path where it moves (speed above 2 % of peak)."""
    d1 = np.gradient(demo.positions, demo.times, axis=0)
    d2 = np.gradient(d1, demo.times, axis=0)
    speed = np.linalg.norm(d1, axis=1)
    moving = speed > 0.02 * speed.max()
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return cross[moving] / speed[moving] ** 3


# ----------------------------------------------------------------------- profile


def test_minimum_jerk_values_and_derivatives() -> None:
    tau = np.linspace(0.0, 1.0, 2001)
    s = minimum_jerk(tau)
    np.testing.assert_allclose(s, 10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    assert s[0] == 0.0 and s[-1] == 1.0 and minimum_jerk(0.5) == pytest.approx(0.5)
    np.testing.assert_allclose(minimum_jerk(tau, 1)[1:-1], np.gradient(s, tau)[1:-1],
                               atol=1e-5)
    np.testing.assert_allclose(minimum_jerk(tau, 2)[1:-1],
                               np.gradient(minimum_jerk(tau, 1), tau)[1:-1], atol=1e-3)
    assert minimum_jerk(1.0, 1) == 0.0 and minimum_jerk(0.0, 2) == 0.0
    np.testing.assert_array_equal(minimum_jerk([-1.0, 2.0]), [0.0, 1.0])  # rest outside
    with pytest.raises(ValueError):
        minimum_jerk(tau, 3)


# ----------------------------------------------------------------------- common


@pytest.mark.parametrize("kind", KINDS)
def test_reproducible_with_seed(kind: str) -> None:
    first = _generate(kind, rng=SEED)
    again = _generate(kind, rng=np.random.default_rng(SEED))
    other = _generate(kind, rng=SEED + 1)
    assert len(first) == len(again)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.times, b.times)
        np.testing.assert_array_equal(a.positions, b.positions)
        if a.velocities is not None:
            np.testing.assert_array_equal(a.velocities, b.velocities)
    assert not np.array_equal(first[0].positions[:10], other[0].positions[:10])


@pytest.mark.parametrize("kind", KINDS)
def test_rate_t0_and_durations(kind: str) -> None:
    rate = RATES[kind]
    demos = _generate(kind, rng=SEED, t0=12.5)
    for demo in demos:
        assert demo.times[0] == 12.5
        np.testing.assert_allclose(np.diff(demo.times), 1.0 / rate, rtol=1e-9)
        assert demo.mean_rate == pytest.approx(rate)
        # rest 0.2-0.4 s each side, move 2.5 s +- 15 %
        assert 0.4 + 2.5 * 0.85 - 0.01 <= demo.duration <= 0.8 + 2.5 * 1.15 + 0.02
        assert demo.source.path == "synthetic"
        assert demo.source.start_time == demo.times[0]
        assert demo.source.end_time == demo.times[-1]
    durations = [demo.duration for demo in demos]
    assert np.ptp(durations) > 0.05  # durations vary between demonstrations
    DemonstrationSet(demos)  # consistent names across the set


@pytest.mark.parametrize("kind", KINDS)
def test_noise_free_call_is_ground_truth(kind: str) -> None:
    noisy = _generate(kind, rng=SEED)
    clean = _generate(kind, rng=SEED, **NOISE_FREE[kind])
    expected_std = {"c_shape": 2e-4, "s_shape": 2e-4, "reach": 5e-4, "joints": 1e-4}[kind]
    for a, b in zip(noisy, clean, strict=True):
        np.testing.assert_array_equal(a.times, b.times)
        residual = (a.positions - b.positions)[:, :3 if kind == "reach" else 2]
        assert np.std(residual) == pytest.approx(expected_std, rel=0.15)
        assert abs(np.mean(residual)) < expected_std / 5


@pytest.mark.parametrize("kind", KINDS)
def test_starts_and_ends_at_rest(kind: str) -> None:
    for clean, noisy in zip(_generate(kind, rng=SEED, **NOISE_FREE[kind]),
                            _generate(kind, rng=SEED), strict=True):
        n_still = int(STILL_CHECK_S * RATES[kind])
        # ground truth: exactly at rest during the still segments
        np.testing.assert_array_equal(clean.positions[:n_still], clean.positions[[0] * n_still])
        np.testing.assert_array_equal(clean.positions[-n_still:],
                                      clean.positions[[-1] * n_still])
        if clean.velocities is not None:
            assert np.abs(clean.velocities[:n_still]).max() == 0.0
            assert np.abs(clean.velocities[-n_still:]).max() == 0.0
        # noisy: a straight-line fit over each still segment has (nearly) zero slope
        peak = np.linalg.norm(np.gradient(clean.positions[:, :3], clean.times, axis=0), axis=1)
        for segment in (slice(0, n_still), slice(-n_still, None)):
            slope = np.polyfit(noisy.times[segment], noisy.positions[segment, :3], 1)[0]
            assert np.linalg.norm(slope) < 0.05 * peak.max()


@pytest.mark.parametrize("kind", KINDS)
def test_bell_shaped_speed(kind: str) -> None:
    for demo in _generate(kind, rng=SEED, **NOISE_FREE[kind]):
        arm = demo.select(demo.names[:3])
        speed = np.linalg.norm(np.gradient(arm.positions, arm.times, axis=0), axis=1)
        moving = np.flatnonzero(speed > 1e-9)
        rising = np.diff(speed[moving[0]:moving[-1] + 1]) > 0
        # one peak: rising then falling, a single change of sign
        if kind in PLANAR_SHAPES:  # speed = L s'(tau) / T exactly
            assert np.count_nonzero(rising[1:] != rising[:-1]) == 1
        else:  # the arc and the wobble bend the bell a little; it is small at the ends
            span = moving[-1] - moving[0]
            ends = np.r_[speed[moving[0]:moving[0] + span // 10], speed[moving[-1] - span // 10:]]
            assert ends.max() < 0.25 * speed.max()
        peak_time = arm.times[np.argmax(speed)]
        middle = 0.5 * (arm.times[moving[0]] + arm.times[moving[-1]])
        assert abs(peak_time - middle) < 0.25 * (arm.times[moving[-1]] - arm.times[moving[0]])


def test_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="unknown shape"):
        planar_shape("o_shape", rng=0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_demos"):
        reach_3d(n_demos=0, rng=0)
    with pytest.raises(ValueError, match="rate_hz"):
        joint_motion_7dof(rate_hz=0.0, rng=0)
    with pytest.raises(ValueError, match="still_s"):
        planar_shape("c_shape", rng=0, still_s=(0.4, 0.2))


# ----------------------------------------------------------------------- planar


@pytest.mark.parametrize("shape", PLANAR_SHAPES)
def test_planar_names_shapes_and_common_target(shape: str) -> None:
    demos = planar_shape(shape, rng=SEED)
    assert len(demos) == 7
    for demo in demos:
        assert demo.names == ("x", "y")
        assert demo.frame_id == "table"
        assert demo.positions.shape == (demo.n_samples, 2)
        assert demo.velocities is None
        extent = np.ptp(demo.positions, axis=0).max()
        assert 0.1 <= extent <= 0.2
        # the common target (0, 0), within the 0.2 mm noise
        assert np.abs(demo.goal).max() < 5 * 2e-4
        assert np.abs(demo.positions[-20:].mean(axis=0)).max() < 2e-4
    for demo in planar_shape(shape, rng=SEED, position_noise=0.0):
        np.testing.assert_allclose(demo.goal, [0.0, 0.0], atol=1e-12)
    starts = np.array([demo.start for demo in demos])
    spread = np.linalg.norm(starts - starts.mean(axis=0), axis=1)
    assert 0.003 < spread.max() < 0.06  # starts vary by a few cm


def test_c_curvature_keeps_its_sign_and_opens_to_the_right() -> None:
    for demo in planar_shape("c_shape", rng=SEED, position_noise=0.0):
        curvature = _signed_curvature(demo)
        assert (curvature > 0).all()  # counter-clockwise throughout
        leftmost = demo.positions[:, 0].min()
        assert demo.start[0] - leftmost > 0.06 and demo.goal[0] - leftmost > 0.06


def test_s_curvature_changes_sign_once() -> None:
    for demo in planar_shape("s_shape", rng=SEED, position_noise=0.0):
        curvature = _signed_curvature(demo)
        half = curvature.size // 2
        assert np.mean(curvature[: half // 2] > 0) == 1.0  # top lobe counter-clockwise
        assert np.mean(curvature[-half // 2:] < 0) == 1.0  # bottom lobe clockwise
        sign = np.sign(curvature)
        assert np.count_nonzero(sign[1:] != sign[:-1]) == 1
        assert demo.start[1] - demo.goal[1] > 0.07  # drawn from the top down


def _heading_deg(demo: Demonstration, spacing: float = 0.01) -> np.ndarray:
    """Unwrapped heading of a noisy planar path, resampled every ``spacing`` m of its length."""
    kernel = np.ones(5) / 5
    smooth = np.stack([np.convolve(c, kernel, mode="valid") for c in demo.positions.T], 1)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(smooth, axis=0), axis=1))])
    at = np.arange(0.0, arc[-1], spacing)
    points = np.stack([np.interp(at, arc, smooth[:, 0]), np.interp(at, arc, smooth[:, 1])], 1)
    step = np.diff(points, axis=0)
    return np.degrees(np.unwrap(np.arctan2(step[:, 1], step[:, 0])))


def test_c_and_s_differ_on_noisy_paths() -> None:
    for demo in planar_shape("c_shape", rng=SEED):
        heading = _heading_deg(demo)
        assert heading[-1] - heading[0] > 200.0  # turns left ...
        assert (np.maximum.accumulate(heading) - heading).max() < 20.0  # ... and never right
    for demo in planar_shape("s_shape", rng=SEED):
        heading = _heading_deg(demo)
        top = int(np.argmax(heading))
        assert heading[top] - heading[0] > 150.0  # turns left, then ...
        assert heading[top] - heading[-1] > 150.0  # ... turns right as much


# ----------------------------------------------------------------------- reach


def test_reach_names_unit_quaternions_and_continuity() -> None:
    for demo in reach_3d(rng=SEED):
        assert demo.names == REACH_NAMES
        assert demo.frame_id == "base_link"
        assert demo.positions.shape == (demo.n_samples, 7)
        quaternion = demo.positions[:, 3:]
        np.testing.assert_allclose(np.linalg.norm(quaternion, axis=1), 1.0, atol=1e-12)
        assert (quaternion[:, 3] >= 0).all()
        assert (np.sum(quaternion[1:] * quaternion[:-1], axis=1) > 0.99).all()


def test_reach_goal_distance_rotation_and_lift() -> None:
    goal = np.asarray(REACH_GOAL_POSITION)
    goal_q = np.asarray(REACH_GOAL_ORIENTATION)
    for noisy, clean in zip(reach_3d(rng=SEED),
                            reach_3d(rng=SEED, position_noise=0.0, quaternion_noise=0.0),
                            strict=True):
        assert np.linalg.norm(noisy.goal[:3] - goal) < 5 * 5e-4 * np.sqrt(3)
        assert abs(np.dot(noisy.goal[3:], goal_q)) > 1 - 1e-4
        np.testing.assert_allclose(clean.goal[:3], goal, atol=1e-12)
        np.testing.assert_allclose(clean.goal[3:], goal_q, atol=1e-12)
        assert 0.3 - 0.01 <= np.linalg.norm(clean.start[:3] - goal) <= 0.5 + 0.01
        angle = 2 * np.degrees(np.arccos(min(1.0, abs(np.dot(clean.start[3:], goal_q)))))
        assert 30.0 - 0.5 <= angle <= 60.0 + 0.5
        # slight arc: half-way along, the hand is above the straight line
        z = clean.positions[:, 2]
        middle = np.argmin(np.abs(np.linalg.norm(clean.positions[:, :3] - clean.start[:3], axis=1)
                                  - np.linalg.norm(clean.positions[:, :3] - goal, axis=1)))
        assert z[middle] - 0.5 * (clean.start[2] + goal[2]) > 0.02
    axes = []
    for demo in reach_3d(rng=SEED, position_noise=0.0, quaternion_noise=0.0):
        turn = Rotation.from_quat(demo.start[3:]) * Rotation.from_quat(demo.goal[3:]).inv()
        assert 30.0 - 0.5 <= np.degrees(turn.magnitude()) <= 60.0 + 0.5
        axes.append(turn.as_rotvec() / turn.magnitude())
    assert np.ptp(np.array(axes), axis=0).max() > 0.5  # the rotation axis varies


def test_reach_orientation_follows_a_slerp() -> None:
    for demo in reach_3d(rng=SEED, position_noise=0.0, quaternion_noise=0.0):
        rotations = Rotation.from_quat(demo.positions[:, 3:])
        start, goal = rotations[0], rotations[-1]
        total = (start.inv() * goal).magnitude()
        # the angle from the start grows monotonically (up to the small wobble) to the total
        from_start = (start.inv() * rotations).magnitude()
        assert from_start[-1] == pytest.approx(total)
        assert np.diff(from_start).min() > -np.radians(0.2)
        # and stays close to the geodesic between start and goal
        fraction = from_start / total
        geodesic = start * Rotation.from_rotvec(
            fraction[:, None] * (start.inv() * goal).as_rotvec())
        assert np.degrees((geodesic.inv() * rotations).magnitude()).max() < 3.0


# ----------------------------------------------------------------------- joints


def test_joint_names_shapes_and_limits() -> None:
    demos = joint_motion_7dof(rng=SEED)
    arm_only = joint_motion_7dof(rng=SEED, with_gripper=False)
    lower, upper = np.asarray(PANDA_LOWER_LIMITS), np.asarray(PANDA_UPPER_LIMITS)
    for demo, arm in zip(demos, arm_only, strict=True):
        assert demo.names == PANDA_ARM_JOINTS + PANDA_FINGER_JOINTS
        assert arm.names == PANDA_ARM_JOINTS
        assert demo.positions.shape == demo.velocities.shape == (demo.n_samples, 9)
        assert arm.positions.shape == (arm.n_samples, 7)
        assert demo.frame_id == ""
        selected = demo.select(PANDA_ARM_JOINTS)
        np.testing.assert_array_equal(selected.positions, arm.positions)
        np.testing.assert_array_equal(selected.velocities, arm.velocities)
        assert (arm.positions > lower).all() and (arm.positions < upper).all()
        assert (np.abs(arm.velocities) < 0.8 * np.asarray(PANDA_VELOCITY_LIMITS)).all()
        assert np.abs(arm.goal - PANDA_GOAL_CONFIGURATION).max() < 5e-4
    starts = np.array([demo.start[:7] for demo in arm_only])
    assert np.ptp(starts, axis=0).mean() > 0.15  # varied start configurations


def test_joint_velocities_agree_with_positions() -> None:
    clean = joint_motion_7dof(rng=SEED, position_noise=0.0, velocity_noise=0.0,
                              finger_noise=0.0)
    for demo in clean:
        numeric = np.gradient(demo.positions, demo.times, axis=0)
        np.testing.assert_allclose(numeric[1:-1], demo.velocities[1:-1], atol=1e-4)
    for noisy, truth in zip(joint_motion_7dof(rng=SEED), clean, strict=True):
        arm = noisy.select(PANDA_ARM_JOINTS)
        noise = arm.velocities - truth.select(PANDA_ARM_JOINTS).velocities
        assert np.std(noise) == pytest.approx(1e-3, rel=0.1)
        # integrating the measured velocities tracks the measured positions
        dt = np.diff(arm.times)[:, None]
        steps = 0.5 * (arm.velocities[1:] + arm.velocities[:-1]) * dt
        integral = arm.positions[0] + np.concatenate([np.zeros((1, 7)), np.cumsum(steps, 0)])
        assert np.abs(integral - arm.positions).max() < 2e-3


def test_gripper_closes_during_the_motion() -> None:
    for demo in joint_motion_7dof(rng=SEED):
        fingers = demo.select(PANDA_FINGER_JOINTS)
        arm_speed = np.linalg.norm(demo.select(PANDA_ARM_JOINTS).velocities, axis=1)
        np.testing.assert_allclose(fingers.start, FINGER_OPEN, atol=1e-4)
        np.testing.assert_allclose(fingers.goal, FINGER_CLOSED, atol=1e-4)
        assert (fingers.positions > 0.0).all() and (fingers.positions < 0.04).all()
        closing = np.flatnonzero(np.abs(fingers.velocities[:, 0]) > 1e-3)
        moving = np.flatnonzero(arm_speed > 0.05)
        assert moving[0] < closing[0] and closing[-1] < demo.n_samples - 1
        # the two fingers mirror each other
        assert np.abs(fingers.positions[:, 0] - fingers.positions[:, 1]).max() < 1e-4


# ----------------------------------------------------------------------- lay-out


def test_lay_out_puts_demonstrations_one_after_another() -> None:
    demos = planar_shape("c_shape", n_demos=3, rng=SEED, t0=5.0)
    laid = lay_out(demos, gap_s=1.5, t0=100.0)
    assert laid[0].times[0] == pytest.approx(100.0)
    for before, after in itertools.pairwise(laid):
        assert after.times[0] - before.times[-1] == pytest.approx(1.5)
    for original, moved in zip(demos, laid, strict=True):
        np.testing.assert_allclose(np.diff(moved.times), np.diff(original.times), atol=1e-9)
        np.testing.assert_array_equal(moved.positions, original.positions)
        assert moved.source.start_time == moved.times[0]
        assert moved.source.end_time == moved.times[-1]
        assert moved.label == original.label
    default = lay_out(demos)  # keeps the first start, 1 s gaps
    assert default[0].times[0] == demos[0].times[0]
    assert default[1].times[0] - default[0].times[-1] == pytest.approx(1.0)
    assert lay_out([]) == []
    with pytest.raises(ValueError, match="gap_s"):
        lay_out(demos, gap_s=0.0)


@pytest.mark.parametrize("kind", KINDS)
def test_generators_lay_out_with_gap(kind: str) -> None:
    laid = _generate(kind, rng=SEED, t0=3.0, gap_s=2.0)
    reference = lay_out(_generate(kind, rng=SEED), gap_s=2.0, t0=3.0)
    for a, b in zip(laid, reference, strict=True):
        np.testing.assert_allclose(a.times, b.times, atol=1e-9)
        np.testing.assert_array_equal(a.positions, b.positions)
    assert laid[0].times[0] == pytest.approx(3.0)
    all_times = np.concatenate([demo.times for demo in laid])
    assert (np.diff(all_times) > 0).all()  # one increasing clock, as in a bag
