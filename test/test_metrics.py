"""DTW and RMSE against brute force and known cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd_ros.evaluation.metrics import dtw_distance, rmse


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
    from lfd_ros.evaluation.metrics import dtw

    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(70, 2)), rng.normal(size=(55, 2))
    assert dtw_distance(a, b) == pytest.approx(brute_force_dtw(a, b), rel=1e-12)
    assert dtw is dtw_distance
    t = np.linspace(0.0, 1.0, 2000)
    demo = Demonstration(t, np.column_stack([t, t**2]))
    assert dtw_distance(demo, demo.positions) == 0.0
    # the cost matrix is processed in blocks of rows: compare with a one-block reference
    from lfd_ros.evaluation import metrics

    x = demo.positions[::3] + 0.01
    blocked = dtw_distance(x, demo)
    saved = metrics._BLOCK_CELLS
    metrics._BLOCK_CELLS = 10**9
    try:
        assert blocked == pytest.approx(dtw_distance(x, demo), rel=1e-12)
    finally:
        metrics._BLOCK_CELLS = saved
    assert blocked > 0.0
