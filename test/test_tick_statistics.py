"""Rolling tick statistics (:mod:`lfd_ros.control.tick_statistics`)."""

from __future__ import annotations

import pytest

from lfd_ros.control.tick_statistics import TickStatistics


def test_rate_percentiles_and_window() -> None:
    statistics = TickStatistics(window=100)
    assert statistics.summary()["achieved_rate_hz"] == 0.0
    assert statistics.summary()["speed_factor"] == 1.0
    for k in range(150):  # 100 Hz; the first 50 ticks fall out of the window
        statistics.add(k * 0.01, compute=1e-4 if k < 149 else 1e-3, total=2e-4, latency=3e-3,
                       delay=5e-3, speed=0.5)
    summary = statistics.summary()
    assert len(statistics.starts) == 100
    assert summary["achieved_rate_hz"] == pytest.approx(100.0)
    assert summary["tick_p50_s"] == pytest.approx(1e-4)
    assert summary["tick_max_s"] == pytest.approx(1e-3)
    assert summary["tick_total_p99_s"] == pytest.approx(2e-4)
    assert summary["delay_p50_s"] == pytest.approx(5e-3)
    assert summary["speed_factor"] == 0.5
    assert statistics.percentiles("latencies") == pytest.approx((3e-3, 3e-3, 3e-3))
