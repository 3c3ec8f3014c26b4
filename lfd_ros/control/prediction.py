"""Delay handling for the control loop: how old a state sample is, and where the robot
is *now* given the commands sent since it was measured.

A velocity-commanded robot is an integrator: ``ẋ(t) = u(t − d_a)`` with an actuation
delay ``d_a``, observed through a state that arrives ``d_s`` late, ``y(t) = x(t − d_s)``.
The state the next command acts on, at ``now + d_a``, is then (a Smith predictor for an
integrating plant)::

    x̂ = y + ∫_{t_y − d_a}^{now} u(t) dt,        t_y = now − d_s (when y was measured)

with ``u`` the piecewise-constant commands already sent. :class:`CommandHistory` keeps
those commands and their running integral; :class:`lfd_ros.inbound.StampCheck` turns a
message's header stamp and arrival into ``t_y``.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = ["CommandHistory"]

class CommandHistory:
    """The velocity commands sent over the last ``horizon`` seconds, each held until the
    next (what a forward velocity controller does), with their running integral.

    Parameters
    ----------
    n_dims : int
        Command dimension D.
    horizon : float
        How far back :meth:`displacement` may be asked, s (older entries are dropped).
    """

    def __init__(self, n_dims: int, horizon: float) -> None:
        if not (horizon > 0 and math.isfinite(horizon)):
            raise ValueError(f"horizon must be a finite number > 0 s, got {horizon!r}")
        self.n_dims = n_dims
        self.horizon = float(horizon)
        self._times: list[float] = []  # when each command was sent, s (increasing)
        self._commands: list[FloatArray] = []  # (D,) each
        self._integrals: list[FloatArray] = []  # ∫ u from the first entry to _times[i]

    def __len__(self) -> int:
        return len(self._times)

    def clear(self) -> None:
        """Forget every command (e.g. after a stop: nothing sent is still acting)."""
        self._times.clear()
        self._commands.clear()
        self._integrals.clear()

    def add(self, time: float, command: ArrayLike) -> None:
        """Record ``command`` (D,) sent at ``time`` (s, not before the previous one)."""
        u = np.asarray(command, dtype=np.float64)
        if self._times:
            last = self._times[-1]
            if time < last:
                time = last
            integral = self._integrals[-1] + self._commands[-1] * (time - last)
        else:
            integral = np.zeros(self.n_dims)
        self._times.append(time)
        self._commands.append(u)
        self._integrals.append(integral)
        self._prune(time)

    def _prune(self, now: float) -> None:
        # Keep the newest entry at or before now − horizon: it covers the window's start.
        cut = bisect.bisect_right(self._times, now - self.horizon) - 1
        if cut > 0:
            del self._times[:cut]
            del self._commands[:cut]
            del self._integrals[:cut]

    def _integral_at(self, time: float) -> FloatArray:
        """∫ u from the first entry to ``time`` (0 before it: nothing was commanded)."""
        index = bisect.bisect_right(self._times, time) - 1
        if index < 0:
            return self._integrals[0] if self._integrals else np.zeros(self.n_dims)
        return self._integrals[index] + self._commands[index] * (time - self._times[index])

    def displacement(self, since: float, until: float) -> FloatArray:
        """``∫_since^until u(t) dt``, shape (D,): how far the commands sent in that window
        move the robot (units of the state). Zero for an empty window or history."""
        if not self._times or until <= since:
            return np.zeros(self.n_dims)
        return self._integral_at(until) - self._integral_at(since)
