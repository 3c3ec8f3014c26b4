"""Rolling statistics of a control loop's ticks: achieved rate, compute and whole-tick time,
state-to-command latency, feedback delay and speed factor (ROS-free)."""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["TickStatistics"]


class TickStatistics:
    """Tick start times and durations over the last ``window`` ticks.

    Parameters
    ----------
    window : int
        Ticks kept (the oldest are dropped).

    Attributes
    ----------
    starts : deque of float
        Tick start times, s (monotonic).
    durations : deque of float
        Compute time: state → model → safety → command vector, s.
    totals : deque of float
        Whole tick, with building and publishing the messages, s.
    latencies : deque of float
        Age of the state when its command was published: arrival → publish, s.
    delays : deque of float
        Feedback delay the control step measured (state age + actuation delay), s.
    speeds : deque of float
        Speed factor the control step ran at, in (0, 1].
    """

    def __init__(self, window: int) -> None:
        self.starts: deque[float] = deque(maxlen=window)
        self.durations: deque[float] = deque(maxlen=window)
        self.totals: deque[float] = deque(maxlen=window)
        self.latencies: deque[float] = deque(maxlen=window)
        self.delays: deque[float] = deque(maxlen=window)
        self.speeds: deque[float] = deque(maxlen=window)

    def add(self, start: float, compute: float, total: float, latency: float,
            delay: float = 0.0, speed: float = 1.0) -> None:
        """Record a tick that started at ``start`` (s, monotonic), computed its command in
        ``compute`` s, finished publishing after ``total`` s, ``latency`` s after its state
        arrived, with feedback delay ``delay`` s and speed factor ``speed``."""
        self.starts.append(start)
        self.durations.append(compute)
        self.totals.append(total)
        self.latencies.append(latency)
        self.delays.append(delay)
        self.speeds.append(speed)

    def achieved_rate(self) -> float:
        """Ticks per second over the window (0 before two ticks)."""
        if len(self.starts) < 2:
            return 0.0
        return (len(self.starts) - 1) / (self.starts[-1] - self.starts[0])

    def percentiles(self, which: str = "durations") -> tuple[float, float, float]:
        """p50, p99 and max of the tick compute time (or ``"totals"``, ``"latencies"``,
        ``"delays"``, ``"speeds"``), s."""
        samples = getattr(self, which)
        if not samples:
            return 0.0, 0.0, 0.0
        values = np.fromiter(samples, dtype=np.float64)
        p50, p99 = np.percentile(values, [50, 99])
        return float(p50), float(p99), float(values.max())

    def summary(self) -> dict[str, float]:
        """Over the window: achieved rate (Hz), tick compute time p50/p99/max (state →
        command vector, s), whole tick with publishing p50/p99 (s), feedback delay p50/p99
        (s) and the newest speed factor."""
        p50, p99, worst = self.percentiles()
        total_p50, total_p99, _ = self.percentiles("totals")
        delay_p50, delay_p99, _ = self.percentiles("delays")
        return {"achieved_rate_hz": self.achieved_rate(), "tick_p50_s": p50,
                "tick_p99_s": p99, "tick_max_s": worst, "tick_total_p50_s": total_p50,
                "tick_total_p99_s": total_p99, "delay_p50_s": delay_p50,
                "delay_p99_s": delay_p99,
                "speed_factor": self.speeds[-1] if self.speeds else 1.0}
