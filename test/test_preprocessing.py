"""Tests of lfd_ros.data.preprocessing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet, Source
from lfd_ros.data.preprocessing import (
    Preprocessing,
    clean_samples,
    differentiate,
    ends_together,
    normalize_time,
    preprocess,
    resample,
    shift_to_target,
    smooth,
    subsample,
    trim_still,
)
from lfd_ros.errors import DemonstrationError

RATE = 100.0
TWO_PI = 2.0 * np.pi


def make_demo(times, positions, label="demo A", **fields) -> Demonstration:
    return Demonstration(
        times=times,
        positions=positions,
        names=fields.pop("names", ()),
        frame_id=fields.pop("frame_id", "base_link"),
        source=fields.pop("source", Source(path="bags/reach", topic="/pose")),
        label=label,
        **fields,
    )


def uniform_times(duration: float, rate: float = RATE, start: float = 0.0) -> np.ndarray:
    return start + np.arange(round(duration * rate) + 1) / rate


def sine_demo() -> Demonstration:
    times = uniform_times(2.0)
    return make_demo(times, np.sin(TWO_PI * times))


def ramp_with_flat_ends(with_velocities: bool = False) -> Demonstration:
    """Still for 1 s at 0, ramp to 1 over 1 s (speed 1/s), still for 1 s at 1."""
    times = uniform_times(3.0)
    x = np.clip(times - 1.0, 0.0, 1.0)
    positions = np.column_stack([x, 2.0 * x])
    velocities = None
    if with_velocities:
        velocities = np.gradient(positions, times, axis=0)
    return make_demo(times, positions, velocities=velocities, names=("x", "y"))


def assert_metadata_kept(result: Demonstration, original: Demonstration) -> None:
    assert result.names == original.names
    assert result.frame_id == original.frame_id
    assert result.source == original.source
    assert result.label == original.label


# --- clean_samples ---------------------------------------------------------------------


def test_clean_samples_sorts_and_averages_duplicates():
    times = [0.3, 0.1, 0.0, 0.1, 0.2]
    positions = [[3.0, 30.0], [1.0, 10.0], [0.0, 0.0], [2.0, 20.0], [2.5, 25.0]]
    velocities = [[0.3], [0.1], [0.0], [0.5], [0.2]]
    t, p, v = clean_samples(times, positions, velocities, label="bag")
    np.testing.assert_array_equal(t, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(p, [[0.0, 0.0], [1.5, 15.0], [2.5, 25.0], [3.0, 30.0]])
    np.testing.assert_allclose(v, [[0.0], [0.3], [0.2], [0.3]])
    Demonstration(t, p, velocities=np.hstack([v, v]))  # now a valid demonstration


def test_clean_samples_keeps_nan_for_demonstration_to_report():
    t, p, v = clean_samples([0.2, 0.0, 0.1], [2.0, np.nan, 1.0])
    assert v is None
    assert p.shape == (3,)
    assert np.isnan(p[0]) and p[1] == 1.0 and p[2] == 2.0
    with pytest.raises(DemonstrationError, match=r"NaN"):
        Demonstration(t, p)


def test_clean_samples_empty_input_passes_through():
    t, p, _ = clean_samples(np.empty(0), np.empty((0, 3)))
    assert t.shape == (0,) and p.shape == (0, 3)


@pytest.mark.parametrize(
    ("times", "positions", "velocities", "match"),
    [
        ([[0.0, 1.0]], [[0.0, 1.0]], None, "times must have shape"),
        ([0.0, 1.0, 2.0], [[0.0], [1.0]], None, "positions must have shape"),
        ([0.0, 1.0], [[0.0], [1.0]], [[0.0]], "velocities must have shape"),
    ],
)
def test_clean_samples_rejects_mismatched_shapes(times, positions, velocities, match):
    with pytest.raises(DemonstrationError, match=rf"^bag 7: {match}"):
        clean_samples(times, positions, velocities, label="bag 7")


@settings(max_examples=40, deadline=None, database=None)
@given(st.lists(st.integers(0, 8), min_size=1, max_size=30))
def test_clean_samples_property_unique_sorted_group_means(stamps):
    times = np.array(stamps, dtype=float) * 0.1
    positions = np.arange(len(stamps), dtype=float)
    t, p, _ = clean_samples(times, positions)
    np.testing.assert_array_equal(t, np.unique(times))
    expected = [positions[times == stamp].mean() for stamp in t]
    np.testing.assert_allclose(p, expected)


# --- resample --------------------------------------------------------------------------


def test_resample_linear_signal_on_exact_grid():
    times = np.array([0.0, 0.013, 0.02, 0.037, 0.09, 0.31, 0.5, 0.77, 1.0])
    demo = make_demo(times, np.column_stack([2.0 * times + 1.0, -times]), names=("a", "b"))
    result = resample(demo, 50.0)
    np.testing.assert_allclose(result.times, np.arange(51) / 50.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(result.positions[:, 0], 2.0 * result.times + 1.0, atol=1e-12)
    np.testing.assert_allclose(result.positions[:, 1], -result.times, atol=1e-12)
    assert_metadata_kept(result, demo)


def test_resample_keeps_end_exactly_and_grid_uniform():
    times = np.sort(np.random.default_rng(0).uniform(0.0, 1.004, 40))
    times = np.concatenate(([0.0], times, [1.004]))
    positions = np.sin(times)[:, None]
    demo = make_demo(times, positions, velocities=np.cos(times)[:, None])
    result = resample(demo, 100.0)
    assert result.n_samples == 101  # round(1.004 * 100) = 100 steps
    assert result.times[-1] == times[-1]
    assert result.positions[-1, 0] == positions[-1, 0]
    assert result.velocities is not None
    assert result.velocities[-1, 0] == np.cos(times[-1])
    steps = np.diff(result.times)
    np.testing.assert_allclose(steps, 1.004 / 100, rtol=1e-9)
    smooth(result)  # uniform enough for Savitzky–Golay


def test_resample_bridges_gap_linearly():
    times = np.concatenate([uniform_times(0.5), 0.7 + uniform_times(0.3)])  # 0.5 -> 0.7 lost
    positions = np.where(times <= 0.5, times, 0.5 + 3.0 * (times - 0.5))[:, None]
    result = resample(make_demo(times, positions), RATE)
    np.testing.assert_allclose(np.diff(result.times), 0.01, rtol=1e-9)
    in_gap = (result.times > 0.5) & (result.times < 0.7)
    assert in_gap.sum() == 19
    np.testing.assert_allclose(
        result.positions[in_gap, 0], 0.5 + 3.0 * (result.times[in_gap] - 0.5), atol=1e-12
    )


def test_resample_refuses_gap_longer_than_max_gap():
    times = np.array([0.0, 0.01, 0.02, 0.5, 0.51])
    with pytest.raises(DemonstrationError, match=r"^demo A: gap of 0\.48 s .*max_gap_s=0\.1"):
        resample(make_demo(times, times), RATE, max_gap_s=0.1)
    assert resample(make_demo(times, times), RATE, max_gap_s=0.5).n_samples == 52


def test_resample_very_low_rate_keeps_both_ends():
    demo = make_demo([0.0, 0.2, 1.0], [0.0, 5.0, 1.0])
    result = resample(demo, 0.1)
    np.testing.assert_array_equal(result.times, [0.0, 1.0])
    np.testing.assert_array_equal(result.positions[:, 0], [0.0, 1.0])


@pytest.mark.parametrize("rate", [0.0, -10.0, np.nan, np.inf, "100", True, None])
def test_resample_rejects_bad_rate(rate):
    with pytest.raises(DemonstrationError, match=r"^demo A: rate_hz must be"):
        resample(sine_demo(), rate)


def test_resample_rejects_bad_max_gap():
    with pytest.raises(DemonstrationError, match=r"^demo A: max_gap_s must be"):
        resample(sine_demo(), RATE, max_gap_s=0.0)


# --- smooth ----------------------------------------------------------------------------


def test_smooth_reduces_noise_and_keeps_line():
    times = uniform_times(3.0)
    line = 0.5 * times + 1.0
    noise = np.random.default_rng(1).normal(0.0, 0.01, times.size)
    demo = make_demo(times, line + noise)
    result = smooth(demo, window_s=0.2)
    residual = result.positions[:, 0] - line
    assert residual.var() < 0.2 * noise.var()
    assert abs(residual.mean()) < 2e-3
    np.testing.assert_array_equal(result.times, demo.times)
    assert_metadata_kept(result, demo)


def test_smooth_leaves_cubic_unchanged_including_ends():
    times = uniform_times(1.0)
    cubic = 2.0 * times**3 - times**2 + 0.5
    result = smooth(make_demo(times, cubic), window_s=0.3, polyorder=3)
    np.testing.assert_allclose(result.positions[:, 0], cubic, atol=1e-12)


def test_smooth_filters_velocities_too():
    times = uniform_times(1.0)
    noisy = np.random.default_rng(2).normal(0.0, 1.0, (times.size, 1))
    demo = make_demo(times, times, velocities=noisy)
    result = smooth(demo)
    assert result.velocities is not None
    assert result.velocities.var() < 0.5 * noisy.var()
    assert result.accelerations is None


def test_smooth_window_clipped_to_short_demo():
    times = uniform_times(0.06)  # 7 samples; a 1 s window is clipped to 7
    result = smooth(make_demo(times, times**2), window_s=1.0, polyorder=2)
    np.testing.assert_allclose(result.positions[:, 0], times**2, atol=1e-12)


def test_smooth_requires_uniform_sampling():
    times = np.array([0.0, 0.01, 0.02, 0.035, 0.04, 0.05, 0.06])
    with pytest.raises(DemonstrationError, match=r"^demo A: smoothing needs uniformly .*resample"):
        smooth(make_demo(times, times))


def test_smooth_rejects_too_short_demo_for_polyorder():
    times = uniform_times(0.03)  # 4 samples; polyorder 3 needs 5
    with pytest.raises(DemonstrationError, match=r"^demo A: too short \(4 samples\).*polyorder=3"):
        smooth(make_demo(times, times))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"window_s": 0.0}, "window_s"),
        ({"window_s": np.nan}, "window_s"),
        ({"polyorder": -1}, "polyorder"),
        ({"polyorder": 2.0}, "polyorder"),
    ],
)
def test_smooth_rejects_bad_parameters(kwargs, match):
    with pytest.raises(DemonstrationError, match=rf"^demo A: {match} must be"):
        smooth(sine_demo(), **kwargs)


# --- differentiate ---------------------------------------------------------------------


def test_differentiate_sine_matches_analytic_derivatives():
    demo = sine_demo()  # sin(2 pi t), 100 Hz, noise-free
    result = differentiate(demo, window_s=0.1, polyorder=3)
    t = demo.times
    assert result.velocities is not None and result.accelerations is not None
    velocity_error = np.abs(result.velocities[:, 0] - TWO_PI * np.cos(TWO_PI * t))
    acceleration_error = np.abs(result.accelerations[:, 0] + TWO_PI**2 * np.sin(TWO_PI * t))
    assert velocity_error.max() < 1e-3 * TWO_PI  # amplitude of the velocity
    assert acceleration_error.max() < 2e-2 * TWO_PI**2  # amplitude of the acceleration
    np.testing.assert_array_equal(result.positions, demo.positions)
    assert_metadata_kept(result, demo)


def test_differentiate_uses_time_step():
    times = uniform_times(1.0, rate=50.0, start=10.0)
    result = differentiate(make_demo(times, 3.0 * times**2))
    assert result.velocities is not None and result.accelerations is not None
    np.testing.assert_allclose(result.velocities[:, 0], 6.0 * times, rtol=1e-9)
    np.testing.assert_allclose(result.accelerations[:, 0], 6.0, rtol=1e-6)


def test_differentiate_requires_uniform_sampling():
    times = np.array([0.0, 0.01, 0.02, 0.03, 0.05, 0.06, 0.07])
    with pytest.raises(DemonstrationError, match=r"^demo A: differentiation needs uniformly"):
        differentiate(make_demo(times, times))


@pytest.mark.parametrize(
    ("kwargs", "match"), [({"polyorder": 1}, "polyorder"), ({"window_s": -0.1}, "window_s")]
)
def test_differentiate_rejects_bad_parameters(kwargs, match):
    with pytest.raises(DemonstrationError, match=rf"^demo A: {match} must be"):
        differentiate(sine_demo(), **kwargs)


# --- trim_still ------------------------------------------------------------------------


@pytest.mark.parametrize("with_velocities", [False, True])
def test_trim_still_removes_flat_ends(with_velocities):
    demo = ramp_with_flat_ends(with_velocities)
    result = trim_still(demo, velocity_threshold=0.1, keep=0)
    # speed at the knees (t = 1 and t = 2) is half the ramp speed: still counted as moving
    assert result.times[0] == pytest.approx(1.0)
    assert result.times[-1] == pytest.approx(2.0)
    kept = trim_still(demo, velocity_threshold=0.1, keep=3)
    assert kept.times[0] == pytest.approx(0.97)
    assert kept.times[-1] == pytest.approx(2.03)
    np.testing.assert_array_equal(kept.positions[[0, -1]], [[0.0, 0.0], [1.0, 2.0]])
    assert_metadata_kept(result, demo)


def test_trim_still_uses_recorded_velocities():
    times = uniform_times(1.0)
    velocities = np.where(times < 0.5, 0.0, 1.0)[:, None]  # claims still until t = 0.5
    demo = make_demo(times, times, velocities=velocities)  # though the positions move
    result = trim_still(demo, 0.5, keep=0)
    assert result.times[0] == pytest.approx(0.5)
    assert result.times[-1] == 1.0
    assert result.velocities is not None and result.velocities.shape == (51, 1)


def test_trim_still_keeps_at_least_two_samples():
    times = uniform_times(1.0)
    velocities = np.zeros((times.size, 1))
    velocities[-1] = 1.0  # only the last sample moves
    demo = make_demo(times, np.zeros(times.size), velocities=velocities)
    result = trim_still(demo, 0.5, keep=0)
    np.testing.assert_allclose(result.times, [0.99, 1.0])


def test_trim_still_rejects_still_demo():
    times = uniform_times(1.0)
    demo = make_demo(times, 1e-4 * times)
    with pytest.raises(DemonstrationError, match=r"^demo A: the whole .*still.*threshold=0\.01"):
        trim_still(demo, 0.01)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"velocity_threshold": 0.0}, "velocity_threshold"),
        ({"velocity_threshold": -1.0}, "velocity_threshold"),
        ({"velocity_threshold": 0.1, "keep": -1}, "keep"),
    ],
)
def test_trim_still_rejects_bad_parameters(kwargs, match):
    with pytest.raises(DemonstrationError, match=rf"^demo A: {match} must be"):
        trim_still(ramp_with_flat_ends(), **kwargs)


# --- shift_to_target / ends_together ---------------------------------------------------


def two_demos() -> DemonstrationSet:
    times = uniform_times(1.0)
    ramp = np.column_stack([times, -times])
    return DemonstrationSet(
        [
            make_demo(times, ramp + np.array([1.0, 2.0]), label="demo A", names=("x", "y")),
            make_demo(times, 2.0 * ramp + np.array([0.0, 1.0]), label="demo B", names=("x", "y")),
        ]
    )


def test_shift_to_mean_of_end_points():
    demos = two_demos()  # ends (2, 1) and (2, -1)
    assert not ends_together(demos, atol=1e-3)
    shifted = shift_to_target(demos)
    assert ends_together(shifted)
    np.testing.assert_allclose(shifted[0].goal, [2.0, 0.0])
    # pure translation: the motion relative to its end is unchanged
    for before, after in zip(demos, shifted, strict=True):
        np.testing.assert_allclose(after.positions - after.goal, before.positions - before.goal)
        assert_metadata_kept(after, before)


def test_shift_to_origin():
    shifted = shift_to_target(two_demos(), np.zeros(2))
    for demo in shifted:
        np.testing.assert_array_equal(demo.goal, [0.0, 0.0])
    assert shifted[1].start == pytest.approx([-2.0, 2.0])


def test_ends_together_tolerance_is_per_dimension_range():
    demos = shift_to_target(two_demos(), [0.0, 0.0])
    moved = DemonstrationSet([demos[0], demos[1].replace(positions=demos[1].positions + 0.01)])
    assert ends_together(moved, atol=0.0101)
    assert not ends_together(moved, atol=0.0099)
    with pytest.raises(ValueError, match=r"atol"):
        ends_together(moved, atol=-1.0)


@pytest.mark.parametrize("target", [[0.0], [0.0, 0.0, 0.0], [np.nan, 0.0]])
def test_shift_to_target_rejects_bad_target(target):
    with pytest.raises(DemonstrationError, match=r"^demo A .*target must"):
        shift_to_target(two_demos(), target)


# --- normalize_time --------------------------------------------------------------------


def test_normalize_time_starts_at_zero():
    demo = make_demo(uniform_times(2.0, start=5.0), uniform_times(2.0))
    result = normalize_time(demo)
    assert result.times[0] == 0.0
    assert result.duration == pytest.approx(2.0)
    np.testing.assert_array_equal(result.positions, demo.positions)


def test_normalize_time_scales_derivatives():
    times = uniform_times(2.0, start=5.0)
    demo = differentiate(make_demo(times, np.sin(times)))
    result = normalize_time(demo, duration=4.0)  # twice as slow
    assert result.times[0] == 0.0 and result.times[-1] == 4.0
    assert result.velocities is not None and demo.velocities is not None
    assert result.accelerations is not None and demo.accelerations is not None
    np.testing.assert_allclose(result.velocities, demo.velocities / 2.0)
    np.testing.assert_allclose(result.accelerations, demo.accelerations / 4.0)
    # consistent with differentiating the slowed-down motion directly
    redone = differentiate(result, window_s=0.2)
    np.testing.assert_allclose(redone.velocities, result.velocities, atol=1e-6)


@pytest.mark.parametrize("duration", [0.0, -1.0, np.inf])
def test_normalize_time_rejects_bad_duration(duration):
    with pytest.raises(DemonstrationError, match=r"^demo A: duration must be"):
        normalize_time(sine_demo(), duration)


# --- subsample -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "indices"),
    [
        ({"step": 3}, [0, 3, 6, 9]),
        ({"step": 4}, [0, 4, 8, 9]),
        ({"step": 20}, [0, 9]),
        ({"n_samples": 4}, [0, 3, 6, 9]),
        ({"n_samples": 3}, [0, 5, 9]),  # 4.5 rounds up
        ({"n_samples": 10}, list(range(10))),
    ],
)
def test_subsample_keeps_last_sample(kwargs, indices):
    times = uniform_times(0.09)
    demo = make_demo(times, times**2, velocities=2.0 * times)
    result = subsample(demo, **kwargs)
    np.testing.assert_array_equal(result.times, times[indices])
    np.testing.assert_array_equal(result.positions[:, 0], times[indices] ** 2)
    assert result.velocities is not None
    np.testing.assert_array_equal(result.velocities[:, 0], 2.0 * times[indices])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({}, "subsample needs exactly one of step and n_samples"),
        ({"step": 2, "n_samples": 3}, "subsample needs exactly one"),
        ({"step": 0}, "step must be"),
        ({"n_samples": 1}, "n_samples must be"),
        ({"n_samples": 500}, "n_samples=500 exceeds"),
    ],
)
def test_subsample_rejects_bad_parameters(kwargs, match):
    with pytest.raises(DemonstrationError, match=rf"^demo A: {match}"):
        subsample(sine_demo(), **kwargs)


# --- pipeline --------------------------------------------------------------------------


def noisy_reach(seed: int, label: str) -> Demonstration:
    """Jittered ~120 Hz samples of a smooth reach from rest, with still ends and noise."""
    rng = np.random.default_rng(seed)
    times = 3.0 + np.cumsum(rng.uniform(0.006, 0.011, 400))
    phase = np.clip((times - times[0] - 0.8) / 1.5, 0.0, 1.0)
    shape = 10 * phase**3 - 15 * phase**4 + 6 * phase**5  # minimum-jerk 0 -> 1
    clean = np.column_stack([0.3 * shape + seed, -0.2 * shape])
    noisy = clean + rng.normal(0.0, 1e-4, clean.shape)
    return make_demo(times, noisy, label=label, names=("x", "y"))


def test_preprocess_pipeline_on_noisy_demos():
    demos = DemonstrationSet([noisy_reach(1, "demo A"), noisy_reach(2, "demo B")])
    config = Preprocessing(shift_to="origin", trim_threshold=0.02, subsample_step=2)
    result = preprocess(demos, config)
    assert len(result) == 2
    for before, after in zip(demos, result, strict=True):
        assert_metadata_kept(after, before)
        assert after.times[0] == 0.0
        np.testing.assert_array_equal(after.goal, [0.0, 0.0])
        assert after.velocities is not None and after.accelerations is not None
        assert after.duration < before.duration - 0.5  # still ends trimmed
        # minimum-jerk speed is 16 s^2 (1 - s)^2 of its peak 0.45 /s, below 0.02 /s for
        # s < 0.056 and s > 0.944: 1.5 s * 0.889 = 1.333 s, plus one kept sample per end
        assert after.duration == pytest.approx(1.353, abs=0.02)
        speed = np.linalg.norm(after.velocities, axis=1)
        assert speed.max() == pytest.approx(1.875 * np.hypot(0.3, 0.2) / 1.5, rel=0.05)
        steps = np.diff(after.times)[:-1]  # every 2nd of ~100 Hz (step fitted to duration)
        np.testing.assert_allclose(steps, steps[0], rtol=1e-9)
        assert steps[0] == pytest.approx(0.02, rel=2e-3)
    assert config.apply(demos)[0].n_samples == result[0].n_samples


def test_preprocess_default_config_and_all_steps_off():
    demos = DemonstrationSet([noisy_reach(3, "demo C")])
    default = preprocess(demos)
    assert default[0].velocities is not None
    assert default[0].mean_rate == pytest.approx(100.0, rel=1e-2)
    off = Preprocessing(
        resample_hz=None,
        smooth_window_s=None,
        trim_threshold=None,
        normalize_time=False,
        differentiate=False,
    )
    unchanged = preprocess(demos, off)
    np.testing.assert_array_equal(unchanged[0].positions, demos[0].positions)
    np.testing.assert_array_equal(unchanged[0].times, demos[0].times)


def test_preprocess_smoothing_without_resampling_fails_on_jittered_demo():
    demos = DemonstrationSet([noisy_reach(4, "demo D")])
    with pytest.raises(DemonstrationError, match=r"^demo D: smoothing needs uniformly"):
        preprocess(demos, Preprocessing(resample_hz=None))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("resample_hz", 0.0),
        ("resample_hz", np.nan),
        ("smooth_window_s", -0.1),
        ("trim_threshold", np.inf),
        ("polyorder", 1),
        ("polyorder", 3.0),
        ("shift_to", "start"),
        ("normalize_time", 1),
        ("differentiate", "yes"),
        ("subsample_step", 0),
        ("subsample_step", 2.0),
    ],
)
def test_preprocessing_config_validation_names_field(field, value):
    with pytest.raises(ValueError, match=rf"^Preprocessing.{field} must"):
        Preprocessing(**{field: value})


def test_preprocessing_low_polyorder_allowed_without_differentiation():
    assert Preprocessing(polyorder=1, differentiate=False).polyorder == 1
