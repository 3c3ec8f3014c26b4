"""A simulated robot for closed-loop tests of the control step, in simulated time (no
ROS, no wall clock): a velocity-commanded kinematic robot with actuation delay,
measurement delay, velocity limits, noise and pauses.

Model (D dimensions, simulated time t in s, integrated in steps of at most ``h``)::

    ẋ(t) = clip(u(t − d_a), −v_max, v_max)        the robot, d_a the actuation delay
    y(t) = x(t − d_s) + n,   n ~ N(0, σ²)          the state it reports, d_s late

:func:`run_closed_loop` drives a :class:`~lfd_ros.control.ControlStep` against it at a
fixed period, with optional windows in which the state stops arriving or the controller
stops ticking, and records what a safety test needs.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.control.step import ControlStep, StateSample

FloatArray = NDArray[np.float64]

__all__ = ["ClosedLoopRun", "DelayedRobot", "run_closed_loop"]


class DelayedRobot:
    """The robot of the module docstring.

    Parameters
    ----------
    start : array_like, shape (D,)
        Initial position.
    actuation_delay, state_delay : float
        d_a and d_s, s.
    max_velocity : float or array_like (D,), optional
        The robot's own velocity limit (None: none).
    noise_std : float
        σ of the measurement noise, units of the state.
    step : float
        Integration step h, s.
    seed : int
        Noise seed.
    """

    def __init__(self, start: ArrayLike, *, actuation_delay: float = 0.0,
                 state_delay: float = 0.0, max_velocity: float | ArrayLike | None = None,
                 noise_std: float = 0.0, step: float = 1e-3, seed: int = 0) -> None:
        self.position = np.array(start, dtype=np.float64)
        self.time = 0.0
        self.actuation_delay = float(actuation_delay)
        self.state_delay = float(state_delay)
        self.max_velocity = (np.inf if max_velocity is None
                             else np.asarray(max_velocity, dtype=np.float64))
        self.noise_std = float(noise_std)
        self.step = float(step)
        self._rng = np.random.default_rng(seed)
        self._command_times: list[float] = [-np.inf]
        self._commands: list[FloatArray] = [np.zeros_like(self.position)]
        self._past_times: list[float] = [0.0]
        self._past_positions: list[FloatArray] = [self.position.copy()]

    def command(self, time: float, velocity: ArrayLike) -> None:
        """A velocity command sent at ``time`` (s); it acts from ``time + d_a`` on."""
        self._command_times.append(time + self.actuation_delay)
        self._commands.append(np.asarray(velocity, dtype=np.float64).copy())

    def _velocity_at(self, time: float) -> FloatArray:
        index = bisect.bisect_right(self._command_times, time) - 1
        return np.clip(self._commands[index], -self.max_velocity, self.max_velocity)

    def advance(self, time: float) -> None:
        """Integrate the motion up to ``time`` (s)."""
        while self.time < time - 1e-12:
            h = min(self.step, time - self.time)
            self.position = self.position + self._velocity_at(self.time) * h
            self.time += h
            self._past_times.append(self.time)
            self._past_positions.append(self.position.copy())

    def measure(self, time: float) -> StateSample:
        """The state reported at ``time``: the position at ``time − d_s`` (plus noise),
        stamped with when it was measured."""
        self.advance(time)
        measured_at = time - self.state_delay  # before 0: the robot stood at its start
        index = max(0, bisect.bisect_right(self._past_times, measured_at) - 1)
        position = self._past_positions[index]
        if self.noise_std > 0:
            position = position + self._rng.normal(0.0, self.noise_std, position.shape)
        return StateSample(np.array(position), measured_at)


@dataclass
class ClosedLoopRun:
    """What :func:`run_closed_loop` recorded, one row per tick (times in s)."""

    times: list[float] = field(default_factory=list)
    positions: list[FloatArray] = field(default_factory=list)  # true robot position
    commands: list[FloatArray] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    done_at: float | None = None

    def array(self, name: str) -> FloatArray:
        """A recorded list as an array: ``times`` (N,), ``positions`` / ``commands``
        (N, D)."""
        return np.array(getattr(self, name), dtype=np.float64)


def _inside(time: float, windows: list[tuple[float, float]]) -> bool:
    return any(start <= time < end for start, end in windows)


def run_closed_loop(controller: ControlStep, robot: DelayedRobot, duration: float, *,
                    state_pauses: list[tuple[float, float]] | None = None,
                    control_pauses: list[tuple[float, float]] | None = None,
                    state_period: float | None = None) -> ClosedLoopRun:
    """Tick ``controller`` every ``controller.settings.period`` s of simulated time for
    ``duration`` s (or until it reports done), sending each command to ``robot``.

    ``state_pauses``: windows ``(start, end)`` in which no new state arrives (the
    controller keeps the last sample, which ages). ``control_pauses``: windows in which
    the controller does not tick (a starved process: the last command stands).
    ``state_period``: how often the robot reports (default: every tick).
    """
    period = controller.settings.period
    state_every = period if state_period is None else state_period
    run = ClosedLoopRun()
    sample = robot.measure(0.0)
    controller.begin(sample, 0.0)
    next_state = state_every
    tick = 0
    while True:
        tick += 1
        now = tick * period
        if now > duration:
            break
        robot.advance(now)
        if _inside(now, control_pauses or []):
            continue
        while next_state <= now + 1e-12:
            if not _inside(next_state, state_pauses or []):
                sample = robot.measure(next_state)
            next_state += state_every
        output = controller.tick(sample, now)
        robot.command(now, output.command)
        run.times.append(now)
        run.positions.append(robot.position.copy())
        run.commands.append(output.command.copy())
        run.statuses.append(output.status)
        if output.status == "done":
            run.done_at = now
            break
    return run
