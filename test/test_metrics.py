"""DTW, FastDTW, RMSE, e-dot and SEA against brute force, reference packages and known
cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd_ros.metrics import dtw_distance, fastdtw_distance, rmse


def brute_force_dtw(a: np.ndarray, b: np.ndarray) -> float:
    n, m = len(a), len(b)
    table = np.full((n + 1, m + 1), np.inf)
    table[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            cost = np.linalg.norm(a[i - 1] - b[j - 1])
            table[i, j] = cost + min(table[i - 1, j], table[i, j - 1], table[i - 1, j - 1])
    return float(table[n, m])


@settings(max_examples=40, deadline=None, database=None)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(1, 3), st.integers(0, 10_000))
def test_dtw_matches_brute_force(n: int, m: int, dims: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n, dims)), rng.normal(size=(m, dims))
    assert dtw_distance(a, b) == pytest.approx(brute_force_dtw(a, b), rel=1e-12, abs=1e-12)


def test_dtw_ignores_time_warping_and_is_symmetric() -> None:
    t = np.linspace(0, 1, 50)
    curve = np.stack([np.sin(3 * t), t], axis=1)
    stretched = np.repeat(curve, 3, axis=0)  # same path, three times slower
    assert dtw_distance(curve, stretched) == pytest.approx(0.0, abs=1e-12)
    other = curve + 0.1
    assert dtw_distance(curve, other) == pytest.approx(dtw_distance(other, curve))
    assert dtw_distance(curve, other) > 0.1 * 49


def test_rmse_and_bad_input() -> None:
    a = np.zeros((4, 2))
    b = np.tile([3.0, 4.0], (4, 1))
    assert rmse(a, b) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="one time grid"):
        rmse(a, b[:3])
    with pytest.raises(ValueError, match="a has 2 dimensions but b has 1"):
        dtw_distance(a, np.zeros((3, 1)))
    with pytest.raises(ValueError, match="NaN"):
        dtw_distance(a, np.full((3, 2), np.nan))
    with pytest.raises(ValueError, match="T >= 1"):
        dtw_distance(np.zeros((0, 2)), a)


def test_dtw_of_long_trajectories_and_demonstrations() -> None:
    from lfd_ros.data.demonstration import Demonstration
    from lfd_ros.metrics import dtw

    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(70, 2)), rng.normal(size=(55, 2))
    assert dtw_distance(a, b) == pytest.approx(brute_force_dtw(a, b), rel=1e-12)
    assert dtw is dtw_distance
    t = np.linspace(0.0, 1.0, 2000)
    demo = Demonstration(t, np.column_stack([t, t**2]))
    assert dtw_distance(demo, demo.positions) == 0.0
    # the cost matrix is processed in blocks of rows: compare with a one-block reference
    from lfd_ros.metrics import time_warping

    x = demo.positions[::3] + 0.01
    blocked = dtw_distance(x, demo)
    saved = time_warping._BLOCK_CELLS
    time_warping._BLOCK_CELLS = 10**9
    try:
        assert blocked == pytest.approx(dtw_distance(x, demo), rel=1e-12)
    finally:
        time_warping._BLOCK_CELLS = saved
    assert blocked > 0.0


# ---------------------------------------------------------------------- reference packages
# dtw-python (`dtw`) and fastdtw are test-only reference implementations
# (requirements-dev.txt); the tests that need them are skipped when they are missing.


def smooth_pair(n: int, m: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Two 2-D curves of the same shape, b time-warped and slightly noisy."""
    ta = np.linspace(0.0, 1.0, n)
    tb = np.linspace(0.0, 1.0, m) ** rng.uniform(0.6, 1.6)
    f = rng.uniform(1.0, 3.0, 2)
    a = np.column_stack([np.sin(3 * f[0] * ta), np.cos(2 * f[1] * ta)])
    b = np.column_stack([np.sin(3 * f[0] * tb), np.cos(2 * f[1] * tb)])
    return a, b + 0.02 * rng.normal(size=b.shape)


@pytest.mark.parametrize("n, m, dims", [(1, 1, 1), (1, 9, 2), (17, 5, 3), (64, 64, 2),
                                        (100, 37, 7), (250, 300, 3)])
def test_dtw_matches_dtw_python(n: int, m: int, dims: int) -> None:
    dtw_python = pytest.importorskip("dtw")
    rng = np.random.default_rng(n * 1000 + m)
    walks = np.cumsum(rng.normal(size=(n, dims)), 0), np.cumsum(rng.normal(size=(m, dims)), 0)
    for a, b in [(rng.normal(size=(n, dims)), rng.normal(size=(m, dims))), walks]:
        # symmetric1: g[i, j] = d(i, j) + min(g[i−1, j−1], g[i−1, j], g[i, j−1]), weight 1
        # on every step (symmetric2, dtw-python's default, weighs the diagonal 2).
        reference = dtw_python.dtw(a, b, dist_method="euclidean",
                                   step_pattern=dtw_python.symmetric1).distance
        assert dtw_distance(a, b) == pytest.approx(reference, rel=1e-9, abs=1e-12)


def coarse_dilated_fastdtw(x: np.ndarray, y: np.ndarray, radius: int) -> float:
    """FastDTW whose window dilates the low-resolution path by ``radius`` cells *before*
    projecting it (the fastdtw package's behaviour as observed on its outputs), with
    lfd_ros' own coarsening and windowed DTW; only for powers of two lengths (no odd
    sample)."""
    from lfd_ros.metrics import time_warping

    n, m = len(x), len(y)
    if n <= radius + 2 or m <= radius + 2:
        return dtw_distance(x, y)

    def path_of(u: np.ndarray, v: np.ndarray) -> list[tuple[int, int]]:
        if len(u) <= radius + 2 or len(v) <= radius + 2:
            full = np.full(len(u), len(v) - 1)
            return time_warping._windowed_dtw(u, v, np.zeros(len(u), np.intp), full)[1]
        coarse = np.array(path_of(time_warping._halve(u), time_warping._halve(v)))
        low = np.full(len(u), len(v)); high = np.full(len(u), -1)  # noqa: E702
        for i, j in coarse:
            rows = np.arange(2 * (i - radius), 2 * (i + radius) + 2)
            rows = rows[(rows >= 0) & (rows < len(u))]
            np.minimum.at(low, rows, max(2 * (j - radius), 0))
            np.maximum.at(high, rows, min(2 * (j + radius) + 1, len(v) - 1))
        return time_warping._windowed_dtw(u, v, low.astype(np.intp), high.astype(np.intp))[1]

    path = np.array(path_of(x, y))
    return float(np.linalg.norm(x[path[:, 0]] - y[path[:, 1]], axis=1).sum())


def test_fastdtw_against_the_fastdtw_package() -> None:
    fastdtw = pytest.importorskip("fastdtw")
    from scipy.spatial.distance import euclidean

    # What holds between our FastDTW and the package (0.3.4, pure-Python build):
    # * Both follow Salvador & Chan: halve by averaging pairs, exact DTW once a series has
    #   <= radius + 2 samples, DTW in a window around the projected path; both return the
    #   summed Euclidean cost of the path found.
    # * The window differs for radius >= 1: we expand the *projected* path by `radius`
    #   fine cells (the paper's Sec. 3.2); the package dilates the low-resolution path by
    #   `radius` coarse cells and then projects it, a window about twice as wide. With that
    #   one change (coarse_dilated_fastdtw) we reproduce the package to rounding on lengths
    #   that are powers of two; with radius 0 both windows are the same, so the package
    #   and fastdtw_distance agree to rounding.
    # * For odd lengths at some level the package drops the last sample when halving and
    #   often fails with IndexError (slaypni/fastdtw issue #17, open); we keep it alone.
    #   Such cases are compared only when the package returns.
    # * Both are >= exact DTW, and exact for a large radius.
    rng = np.random.default_rng(12)
    compared = 0
    for _ in range(16):
        n, m = 2 ** int(rng.integers(2, 7)), 2 ** int(rng.integers(2, 7))
        random = rng.normal(size=(n, 2)), rng.normal(size=(m, 2))
        for a, b in (random, smooth_pair(n, m, rng)):
            exact = dtw_distance(a, b)
            for radius in (0, 1, 3):
                theirs = fastdtw.fastdtw(a, b, radius=radius, dist=euclidean)[0]
                ours = fastdtw_distance(a, b, radius)
                assert coarse_dilated_fastdtw(a, b, radius) == pytest.approx(theirs, rel=1e-9)
                if radius == 0:
                    assert ours == pytest.approx(theirs, rel=1e-9)
                assert ours >= exact * (1 - 1e-12) and theirs >= exact * (1 - 1e-12)
            big = max(n, m)
            assert fastdtw_distance(a, b, big) == pytest.approx(exact, rel=1e-12)
            assert fastdtw.fastdtw(a, b, radius=big, dist=euclidean)[0] == pytest.approx(
                exact, rel=1e-9)
    # smooth, warped curves of any length: both within 1 % of exact from radius 1 on
    for _ in range(12):
        n, m = (int(k) for k in rng.integers(30, 130, 2))
        a, b = smooth_pair(n, m, rng)
        exact = dtw_distance(a, b)
        for radius in (1, 3, 10):
            ours = fastdtw_distance(a, b, radius)
            assert exact * (1 - 1e-12) <= ours <= 1.01 * exact
            try:
                theirs = fastdtw.fastdtw(a, b, radius=radius, dist=euclidean)[0]
            except IndexError:  # the package's odd-length bug, see above
                continue
            compared += 1
            assert exact * (1 - 1e-12) <= theirs <= 1.01 * exact
    assert compared > 0


# ---------------------------------------------------------------------- FastDTW properties


@settings(max_examples=60, deadline=None, database=None)
@given(st.integers(1, 40), st.integers(1, 40), st.integers(1, 3), st.integers(0, 6),
       st.integers(0, 10_000))
def test_fastdtw_properties(n: int, m: int, dims: int, radius: int, seed: int) -> None:
    from lfd_ros.metrics import fastdtw_path

    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n, dims)), rng.normal(size=(m, dims))
    distance, path = fastdtw_path(a, b, radius)
    steps = np.diff(np.array(path), axis=0)
    assert path[0] == (0, 0) and path[-1] == (n - 1, m - 1)
    assert all(tuple(step) in {(1, 1), (1, 0), (0, 1)} for step in steps)
    along = float(sum(np.linalg.norm(a[i] - b[j]) for i, j in path))
    assert distance == pytest.approx(along, rel=1e-12, abs=1e-12)
    assert fastdtw_distance(a, b, radius) == distance
    exact = brute_force_dtw(a, b)
    assert distance >= exact - 1e-12 * max(1.0, exact)
    if radius + 2 >= min(n, m):  # solved exactly at full resolution
        assert distance == pytest.approx(exact, rel=1e-12, abs=1e-12)


def test_fastdtw_exact_cases_and_inputs() -> None:
    from lfd_ros.data.demonstration import Demonstration

    t = np.linspace(0, 1, 300)
    curve = np.column_stack([np.sin(4 * t), t])
    assert fastdtw_distance(curve, np.repeat(curve, 2, axis=0), 1) == pytest.approx(0.0)
    demo = Demonstration(t, curve)
    shifted = curve[::2] + 0.05
    assert fastdtw_distance(demo, shifted, radius=np.int64(2)) == fastdtw_distance(
        curve, shifted, 2)
    assert fastdtw_distance(curve, shifted, 400) == pytest.approx(dtw_distance(curve, shifted))
    for radius in (-1, 1.5, "2", True, None):
        with pytest.raises(ValueError, match="radius"):
            fastdtw_distance(curve, shifted, radius)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="b has a NaN"):
        fastdtw_distance(curve, np.full((3, 2), np.nan))
    with pytest.raises(ValueError, match="a has 2 dimensions but b has 3"):
        fastdtw_distance(curve, np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"a must have shape \(T, D\)"):
        fastdtw_distance(np.zeros((2, 2, 2)), curve)


# ---------------------------------------------------------------------- e-dot


def test_edot_known_values_and_invariances() -> None:
    from lfd_ros.metrics import edot

    rng = np.random.default_rng(3)
    v = rng.normal(size=(50, 3))
    assert edot(v, v) == pytest.approx(0.0, abs=1e-9)
    # opposite, same speed: r (1 + 1)² + q ‖2v‖² / ‖v‖² = 4r + 4q → sqrt(4) for r + q = 1
    assert edot(v, -v) == pytest.approx(2.0, rel=1e-9)
    assert edot(v, -v, r=1.0, q=0.0) == pytest.approx(2.0, rel=1e-9)
    # orthogonal, same speed (a 90° rotation in the plane): r + 2q
    planar = np.array([[1.0, 0.0], [0.0, 2.0], [3.0, 4.0]])
    rotated = planar @ np.array([[0.0, 1.0], [-1.0, 0.0]])
    assert edot(planar, rotated) == pytest.approx(np.sqrt(0.6 + 2 * 0.4), rel=1e-9)
    # same direction, twice the speed: 0 + q ‖v‖² / (2 ‖v‖²) = q / 2
    assert edot(v, 2 * v) == pytest.approx(np.sqrt(0.4 / 2), rel=1e-9)
    # mean over samples
    mixed = np.vstack([v[:1], v[:1]])
    assert edot(mixed, np.vstack([v[:1], -v[:1]])) == pytest.approx(1.0, rel=1e-9)
    # invariant to a common scaling and to a common rotation
    w = v + 0.3 * rng.normal(size=v.shape)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    assert edot(7.5 * v, 7.5 * w) == pytest.approx(edot(v, w), rel=1e-9)
    assert edot(v @ rotation.T, w @ rotation.T) == pytest.approx(edot(v, w), rel=1e-9)
    # at rest, both zero: the formula gives sqrt(r) (documented)
    assert edot(np.zeros((2, 2)), np.zeros((2, 2))) == pytest.approx(np.sqrt(0.6))
    # 1-D arrays are one dimension
    assert edot(np.array([1.0, 2.0]), np.array([-1.0, -2.0])) == pytest.approx(2.0)


def test_edot_bad_inputs() -> None:
    from lfd_ros.data.demonstration import Demonstration
    from lfd_ros.metrics import edot

    v = np.ones((4, 2))
    with pytest.raises(ValueError, match="predicted must be a velocity array"):
        edot(v, Demonstration(np.arange(4.0), v))
    with pytest.raises(ValueError, match=r"velocities has shape .* but predicted"):
        edot(v, v[:3])
    with pytest.raises(ValueError, match="predicted has a NaN"):
        edot(v, np.full((4, 2), np.nan))
    with pytest.raises(ValueError, match="velocities has a NaN"):
        edot(np.full((4, 2), np.inf), v)
    for name in ("r", "q", "eps"):
        with pytest.raises(ValueError, match=f"^{name} must be"):
            edot(v, v, **{name: -1.0})
        with pytest.raises(ValueError, match=f"^{name} must be"):
            edot(v, v, **{name: np.nan})


# ---------------------------------------------------------------------- swept error area


def test_swept_error_area_known_areas() -> None:
    from lfd_ros.data.demonstration import Demonstration
    from lfd_ros.metrics import swept_error_area

    t = np.linspace(0.0, 2.0, 21)
    line = np.column_stack([t, np.zeros_like(t)])
    up = np.array([0.0, 0.25])
    assert swept_error_area(line, line) == 0.0
    # a 2 × 0.25 rectangle between two parallel lines
    assert swept_error_area(line + up, line) == pytest.approx(0.5, rel=1e-12)
    # a triangle with base 2 and height 2: from the same start, the reproduction climbs
    climb = np.column_stack([t, t])
    assert swept_error_area(climb, line) == pytest.approx(2.0, rel=1e-12)
    # in 3-D, the same rectangle tilted out of the plane keeps its area
    tilted = np.column_stack([t, np.full_like(t, 0.25 * 0.6), np.full_like(t, 0.25 * 0.8)])
    flat = np.column_stack([line, np.zeros_like(t)])
    assert swept_error_area(tilted, flat) == pytest.approx(0.5, rel=1e-12)
    # a reproduction of another length is resampled by index to the demonstration's 21
    longer = np.column_stack([np.linspace(0.0, 2.0, 57), np.full(57, 0.25)])
    assert swept_error_area(longer, line) == pytest.approx(0.5, rel=1e-12)
    two = np.array([[0.0, 0.25], [2.0, 0.25]])  # two samples, interpolated to 21
    assert swept_error_area(two, line) == pytest.approx(0.5, rel=1e-12)
    # by index, not by arc length: a reproduction that lingers at the start sweeps more
    lingering = np.column_stack([t**2 / 2.0, np.zeros_like(t)])
    assert swept_error_area(lingering, line) == pytest.approx(0.0, abs=1e-12)  # collinear
    arc = np.column_stack([np.cos(t), np.sin(t)])
    late = np.column_stack([np.cos(t**2 / 2.0), np.sin(t**2 / 2.0)])  # same arc, warped
    assert swept_error_area(late, arc) > 0.05  # (0 if it were resampled by arc length)
    demo = Demonstration(t, line)
    assert swept_error_area(Demonstration(t, line + up), demo) == pytest.approx(0.5)


def test_swept_error_area_bad_inputs() -> None:
    from lfd_ros.metrics import swept_error_area

    line = np.column_stack([np.arange(5.0), np.zeros(5)])
    with pytest.raises(ValueError, match="D >= 2"):
        swept_error_area(np.arange(5.0), np.arange(5.0))
    with pytest.raises(ValueError, match="reproduction has 3 dimensions but demonstration has 2"):
        swept_error_area(np.zeros((5, 3)), line)
    with pytest.raises(ValueError, match="T >= 2"):
        swept_error_area(line, line[:1])
    with pytest.raises(ValueError, match="reproduction has a NaN"):
        swept_error_area(np.full((5, 2), np.nan), line)
    with pytest.raises(ValueError, match="demonstration is empty"):
        swept_error_area(line, np.zeros((0, 2)))
