"""The safety layer between a motion model and the robot: what every velocity command passes
through before it is published.

Per tick, in this order (D = command dimension, units of the state per second):

1. a command with a NaN or inf is replaced by zero (and reported);
2. speed scaling: ``v ← s · v`` with ``0 ≤ s ≤ 1``;
3. velocity limits: ``v ← v · min(1, min_i v_max,i / |v_i|, min_g v_max,g / ‖v_g‖)`` —
   one factor for every component, so the direction of motion is kept. Components in a
   *norm group* g (e.g. the x, y, z of a Cartesian model) are limited together, as a
   speed ``‖v_g‖ ≤ v_max,g`` (the smallest limit of the group's members), not each on
   its own (which would let a diagonal motion reach ``√3 · v_max``);
4. acceleration limits: ``Δv = v − v_prev`` is scaled the same way so that
   ``|Δv_i| ≤ a_max,i · dt`` (``‖Δv_g‖ ≤ a_max,g · dt`` in a norm group); this also
   smooths a goal change, and ramps a start, a model hot swap and a resume after a
   watchdog stop up from zero (the filter's memory is zero after :meth:`SafetyFilter.stop`
   and :meth:`SafetyFilter.reset`, which ``lfd_ros.control.step.ControlStep.begin`` calls);
5. workspace bounds: components that would carry ``x + v·dt`` further outside
   ``[lower, upper]`` are zeroed.

Zero commands for stop, watchdog and done (:meth:`SafetyFilter.stop`) are immediate, as a
safety stop should be, and do not pass the acceleration limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _limit_vector(name: str, value: ArrayLike | None, n_dims: int) -> FloatArray | None:
    if value is None:
        return None
    array = np.broadcast_to(np.asarray(value, dtype=np.float64), (n_dims,)).copy()
    if np.isnan(array).any() or (array <= 0).any():
        raise ValueError(f"{name} must be > 0 (inf for no limit), got {array.tolist()}")
    return array


@dataclass(frozen=True)
class SafetyLimits:
    """Limits applied to velocity commands.

    Attributes
    ----------
    max_velocity : float or array_like (D,), optional
        Per-dimension speed limit, units/s (None: no limit).
    max_acceleration : float or array_like (D,), optional
        Per-dimension limit on the change of command, units/s² (None: no limit).
    workspace_lower, workspace_upper : array_like (D,), optional
        Box the state must stay in (``-inf`` / ``inf`` entries leave a dimension free).
    speed_scale : float
        Factor in [0, 1] applied to every command (a speed override).
    norm_groups : sequence of sequence of int
        Index groups whose velocity and acceleration are limited as a Euclidean norm
        (e.g. ``[[0, 1, 2]]`` for the x, y, z of a pose model).
    """

    max_velocity: float | ArrayLike | None = None
    max_acceleration: float | ArrayLike | None = None
    workspace_lower: ArrayLike | None = None
    workspace_upper: ArrayLike | None = None
    speed_scale: float = 1.0
    norm_groups: tuple[tuple[int, ...], ...] = ()

    def __post_init__(self) -> None:
        if not 0.0 <= self.speed_scale <= 1.0:
            raise ValueError(f"speed_scale must be in [0, 1], got {self.speed_scale}")


class SafetyFilter:
    """Applies :class:`SafetyLimits` to a stream of velocity commands of dimension D.

    Keeps the last command sent, so acceleration limits hold across goal changes; a stop,
    and :meth:`reset` at the start of a run (a restart, a model swap), set it to zero or to
    the measured velocity, so the ramp after a gap starts from what the robot does, not
    from a command that stood meanwhile.
    """

    def __init__(self, limits: SafetyLimits, n_dims: int) -> None:
        self.limits = limits
        self.n_dims = n_dims
        self._max_velocity = _limit_vector("max_velocity", limits.max_velocity, n_dims)
        self._max_acceleration = _limit_vector(
            "max_acceleration", limits.max_acceleration, n_dims
        )
        lower = -np.inf if limits.workspace_lower is None else limits.workspace_lower
        upper = np.inf if limits.workspace_upper is None else limits.workspace_upper
        self._lower = np.broadcast_to(np.asarray(lower, dtype=np.float64), (n_dims,)).copy()
        self._upper = np.broadcast_to(np.asarray(upper, dtype=np.float64), (n_dims,)).copy()
        if (self._lower > self._upper).any():
            raise ValueError("workspace_lower must not exceed workspace_upper")
        self._bounded = bool(np.isfinite(self._lower).any() or np.isfinite(self._upper).any())
        self._speed_scale = float(limits.speed_scale)
        self._groups = tuple(list(group) for group in limits.norm_groups if len(group) > 1)
        for group in self._groups:
            if min(group) < 0 or max(group) >= n_dims:
                raise ValueError(f"norm group {group} is outside the {n_dims} dimensions")
        self._singles = None
        if self._groups:
            grouped = {i for group in self._groups for i in group}
            self._singles = [i for i in range(n_dims) if i not in grouped]
        self.last_command = np.zeros(n_dims)
        #: True when the last :meth:`filter` call replaced a non-finite command by zero.
        self.rejected_nonfinite = False
        #: True when the last call changed the command to respect a limit.
        self.limited = False

    @property
    def lower(self) -> FloatArray:
        """Lower workspace bound per dimension, shape (D,) (``-inf``: none)."""
        return self._lower

    @property
    def upper(self) -> FloatArray:
        """Upper workspace bound per dimension, shape (D,) (``inf``: none)."""
        return self._upper

    def reset(self, velocity: ArrayLike | None = None) -> None:
        """Forget the last command: the ramp starts from zero, or from ``velocity`` (D,),
        units/s, when the robot is measured to move at it."""
        self.last_command = (
            np.zeros(self.n_dims) if velocity is None else np.asarray(velocity, dtype=np.float64)
        )

    def filter(self, position: FloatArray, velocity: FloatArray, dt: float) -> FloatArray:
        """The command to send for a desired ``velocity`` (D,) at ``position`` (D,) over a
        tick of ``dt`` seconds; always finite. (Runs every control tick: scalar checks
        first, numpy only where a limit applies.)"""
        desired = np.asarray(velocity, dtype=np.float64)
        # ‖v‖² is NaN or inf exactly when some component is.
        self.rejected_nonfinite = not math.isfinite(float(desired.dot(desired)))
        if self.rejected_nonfinite:
            desired = np.zeros(self.n_dims)
        command = desired * self._speed_scale if self._speed_scale != 1.0 else desired
        limited = self._speed_scale != 1.0
        if self._max_velocity is not None:
            factor = self._shrink(command, self._max_velocity)
            if factor < 1.0:
                command, limited = command * factor, True
        if self._max_acceleration is not None:
            change = command - self.last_command
            if dt > 0:
                factor = self._shrink(change, self._max_acceleration * dt)
            else:  # no time, no change
                factor = 0.0 if change.any() else 1.0
            if factor < 1.0:
                command, limited = self.last_command + change * factor, True
        if self._bounded and math.isfinite(float(position.dot(position))):
            ahead = position + command * dt
            below = (ahead < self._lower) & (command < 0)
            leaving = below | ((ahead > self._upper) & (command > 0))
            if leaving.any():
                command, limited = np.where(leaving, 0.0, command), True
        self.limited = limited
        self.last_command = command
        return command

    def stop(self) -> FloatArray:
        """A zero command (recorded as the last one)."""
        self.last_command = np.zeros(self.n_dims)
        return self.last_command.copy()

    def _shrink(self, vector: FloatArray, bound: FloatArray) -> float:
        """Largest factor in (0, 1] that brings every single component and every norm
        group of ``vector`` within ``bound``."""
        if self._singles is None:
            return _shrink(vector, bound)
        ratio = 0.0
        if self._singles:
            ratio = float(np.max(np.abs(vector[self._singles]) / bound[self._singles]))
        for group in self._groups:
            ratio = max(ratio, float(np.linalg.norm(vector[group])) / float(bound[group].min()))
        return 1.0 / ratio if ratio > 1.0 else 1.0


def _shrink(vector: FloatArray, bound: FloatArray) -> float:
    """Largest factor in (0, 1] with ``|factor · vector_i| ≤ bound_i`` for every i."""
    ratio = float(np.max(np.abs(vector) / bound))
    return 1.0 / ratio if ratio > 1.0 else 1.0
