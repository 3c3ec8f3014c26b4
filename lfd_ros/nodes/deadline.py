"""Absolute-deadline control loop: a tick at ``t0 + k·T``, an executor served in between.

An rclpy timer wakes the executor at its deadline, and the executor then spends ~150 µs
of Python (wait-set rebuild, dispatch; p99 300–450 µs) before the callback starts; on a
busy 2-core machine that variable delay doubles the p99 period error of the tick compared
with a plain ``time.sleep`` loop (``benchmarks/bench_generator.py``). :class:`DeadlineLoop`
keeps the executor for everything else (services, subscriptions, slow timers) but serves
it only until ``guard`` seconds before the next deadline, then sleeps to the deadline and
calls the tick itself::

    ... spin_once(timeout = d_k − guard − now) ... | sleep(d_k − now) | tick() | ...
    d_{k+1} = d_k + T

A tick that starts late (a callback ran across its deadline, or the process was not
scheduled) does not move the grid: the ticks that follow run at once until the loop is
back on it, as a plain ``time.sleep`` loop does, so the rate holds. Only when the loop
is more than ``max_lag`` behind are the deadlines in between dropped (``skipped``), so a
long stall is not followed by a long burst.
The generator executable runs its tick this way
(:func:`lfd_ros.nodes.runner.run` with ``deadline_tick=True``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from rclpy.executors import Executor

__all__ = ["DeadlineLoop", "next_deadline"]

#: Largest guard interval, s: the executor is not waited on within it before a deadline.
#: It must cover how far ``spin_once(timeout)`` overruns its timeout: the executor's Python
#: before and after the wait, measured for the generator node at p50 ~150 µs and p99
#: 310–440 µs on the 2-core machine (``docs/generator.md``).
MAX_GUARD = 2e-3


def next_deadline(deadline: float, now: float, period: float, max_lag: float) -> float:
    """The deadline after ``deadline`` on the grid ``deadline + k·period`` (s).

    ``deadline + period`` unless that is more than ``max_lag`` seconds in the past at
    ``now``; then the first grid point not in the past (the ones before it are dropped).
    """
    following = deadline + period
    if now - following <= max_lag:
        return following
    # The relative tolerance keeps "now exactly on a grid point" on it despite rounding.
    return deadline + math.ceil((now - deadline) / period - 1e-9) * period


class DeadlineLoop:
    """Call ``tick`` every ``period`` seconds at absolute deadlines, serving ``executor``
    between ticks.

    Parameters
    ----------
    executor : rclpy.executors.Executor
        The executor of the nodes (including the one that owns ``tick``).
    period : float
        Tick period T, s (> 0).
    tick : callable
        The control callback (e.g. :meth:`GeneratorNode.detach_control_timer`'s result).
    guard : float, optional
        Time before each deadline in which the executor is not waited on, s; default
        ``min(2 ms, T/2)`` (2 ms at 100 Hz, 1 ms at 500 Hz, 0.5 ms at 1 kHz). A callback
        ready within it waits for the tick.
    max_lag : float, optional
        How far behind the grid the loop may fall and still run every missed tick, s;
        default ``10 T``.

    Attributes
    ----------
    ticks : int
        Ticks called so far.
    skipped : int
        Deadlines dropped because the loop was more than ``max_lag`` behind.
    """

    def __init__(self, executor: Executor, period: float, tick: Callable[[], None],
                 guard: float | None = None, max_lag: float | None = None) -> None:
        if not (period > 0 and math.isfinite(period)):
            raise ValueError(f"period must be a finite number > 0 s, got {period!r}")
        self.executor = executor
        self.period = float(period)
        self.tick = tick
        self.guard = min(MAX_GUARD, 0.5 * self.period) if guard is None else float(guard)
        self.max_lag = 10.0 * self.period if max_lag is None else float(max_lag)
        for name in ("guard", "max_lag"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0 s, got {value!r}")
        self.ticks = 0
        self.skipped = 0
        self._deadline: float | None = None

    @property
    def deadline(self) -> float | None:
        """The ``time.perf_counter`` deadline of the tick running now (inside the tick) or
        of the next one (between ticks); None before the first :meth:`spin_once`."""
        return self._deadline

    def reset(self) -> None:
        """Start a new grid: the next :meth:`spin_once` ticks one period from then (after
        a pause in which the loop was not spun)."""
        self._deadline = None

    def spin_once(self) -> None:
        """Serve the executor until the next deadline, sleep to it, and tick once."""
        now = time.perf_counter()
        if self._deadline is None:
            self._deadline = now + self.period
        deadline = self._deadline
        while True:
            remaining = deadline - time.perf_counter()
            if remaining <= self.guard:
                break
            self.executor.spin_once(timeout_sec=remaining - self.guard)
        remaining = deadline - time.perf_counter()
        if remaining > 0:
            time.sleep(remaining)
        self.tick()
        self.ticks += 1
        following = next_deadline(deadline, time.perf_counter(), self.period, self.max_lag)
        self.skipped += round((following - deadline) / self.period) - 1
        self._deadline = following

    def spin_until(self, condition: Callable[[], bool], timeout: float = math.inf) -> bool:
        """Tick until ``condition()`` holds (True) or ``timeout`` seconds pass (False)."""
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                return False
            self.spin_once()
        return True
