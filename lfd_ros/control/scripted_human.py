"""Scripted humans for tests and the demo of tele-cooperative assistance (ROS-free,
simulated time, deterministic given the seed): a therapist on the master and a child on
the slave.

**Reference** (:class:`ReferenceTrajectory`): samples ``(t_k, x_k)``, linear
interpolation between them, the velocity from ``numpy.gradient`` interpolated the same
way; before the first sample it holds the first, after the last the last (at rest).

**Therapist** (:class:`ScriptedTherapist`), efforts on the master, all in the master's
space (D axes; N and m)::

    u_th = K_t (x_ref − x_m) + D_t (ẋ_ref − ẋ_m)          moves the master along the motion
         + K_c(t) (x_ref − x_s) + D_c (ẋ_ref − ẋ_s)       corrects the slave's deviation

The correcting part pushes the master further where the slave (held back by the child)
lags, so the slave's tracking controller pulls the child back toward the reference;
``K_c(t)`` may vary along the motion (one value per reference sample), and the recorded
demonstrations then carry the therapist's correcting stiffness.

**Child** (:class:`ScriptedChild`), its own effort on the slave::

    u_ch(t) = k (r(t − δ) − x(t − δ)) − d ẋ(t − δ) + A sin(2π f t + φ) + n(t)

weak (a small gain k), late (the target and its own state are perceived δ s late: a
buffer of the calls' inputs; nothing is perceived during the first δ s), with tremor (a
sinusoid of amplitude A, N, at f Hz, phases φ drawn from the seed) and noise
``n ~ N(0, σ²)`` drawn from ``numpy.random.default_rng(seed)`` once per call.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.control.impedance import saturate
from lfd_ros.models.inputs import (
    check_limit,
    check_nonnegative,
    check_per_axis,
    check_positive,
    check_vector,
)

FloatArray = NDArray[np.float64]

__all__ = [
    "ChildSettings",
    "ReferenceTrajectory",
    "ScriptedChild",
    "ScriptedTherapist",
    "TherapistEffort",
    "TherapistSettings",
]


def _time(name: str, value: float) -> float:
    if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


class ReferenceTrajectory:
    """A sampled reference motion (see the module docstring).

    Parameters
    ----------
    times : array_like, shape (T,)
        Strictly increasing sample times, s (T ≥ 2).
    positions : array_like, shape (T, D)
        The positions at those times.
    """

    def __init__(self, times: ArrayLike, positions: ArrayLike) -> None:
        t = np.asarray(times, dtype=np.float64)
        x = np.asarray(positions, dtype=np.float64)
        if t.ndim != 1 or t.size < 2:
            raise ValueError(f"times must be a vector of at least 2 samples, got shape "
                             f"{t.shape}")
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[0] != t.size:
            raise ValueError(f"positions must have shape ({t.size}, D), got {x.shape}")
        if not (np.isfinite(t).all() and np.isfinite(x).all()):
            raise ValueError("times and positions must be finite")
        steps = np.diff(t)
        if (steps <= 0).any():
            k = int(np.flatnonzero(steps <= 0)[0])
            raise ValueError(f"times must increase strictly: times[{k + 1}] = {t[k + 1]} "
                             f"after times[{k}] = {t[k]}")
        self.times = t
        self.positions = x
        self.velocities = np.gradient(x, t, axis=0)
        self.n_dims = int(x.shape[1])

    @property
    def duration(self) -> float:
        """Last minus first sample time, s."""
        return float(self.times[-1] - self.times[0])

    def interpolate(self, values: FloatArray, time: float) -> FloatArray:
        """Per-sample ``values`` (T, D) linearly interpolated at ``time`` (s) → (D,)."""
        return np.array([np.interp(time, self.times, values[:, i])
                         for i in range(values.shape[1])])

    def at(self, time: float) -> tuple[FloatArray, FloatArray]:
        """``(x_ref, ẋ_ref)`` at ``time`` (s), each (D,) (at rest outside the samples)."""
        time = _time("time", time)
        position = self.interpolate(self.positions, time)
        if time <= self.times[0] or time >= self.times[-1]:
            return position, np.zeros(self.n_dims)
        return position, self.interpolate(self.velocities, time)


@dataclass(frozen=True)
class TherapistSettings:
    """Gains of :class:`ScriptedTherapist` (scalars: every axis).

    Attributes
    ----------
    tracking_stiffness, tracking_damping : float or array_like (D,)
        K_t ≥ 0 (N/m), D_t ≥ 0 (N s/m): the hand moving the master along the motion.
    correction_stiffness : float, array_like (D,) or (T, D)
        K_c ≥ 0, N/m, on the slave's deviation; (T, D): one value per reference sample,
        interpolated in time.
    correction_damping : float or array_like (D,)
        D_c ≥ 0, N s/m.
    max_effort : float, optional
        Limit on ‖u_th‖, N (None: none).
    """

    tracking_stiffness: float | ArrayLike = 200.0
    tracking_damping: float | ArrayLike = 30.0
    correction_stiffness: float | ArrayLike = 100.0
    correction_damping: float | ArrayLike = 0.0
    max_effort: float | None = None

    def __post_init__(self) -> None:
        for name in ("tracking_stiffness", "tracking_damping", "correction_stiffness",
                     "correction_damping"):
            check_per_axis(name, getattr(self, name), None)
        check_limit("max_effort", self.max_effort)


class TherapistEffort(NamedTuple):
    """``effort`` (D,), N, the therapist's total push on the master; ``correction`` (D,),
    its part on the slave's deviation; ``stiffness`` (D,), the K_c(t) used."""

    effort: FloatArray
    correction: FloatArray
    stiffness: FloatArray


class ScriptedTherapist:
    """The therapist of the module docstring.

    Parameters
    ----------
    reference : ReferenceTrajectory
        The motion to demonstrate, in the master's space.
    settings : TherapistSettings
    """

    def __init__(self, reference: ReferenceTrajectory, settings: TherapistSettings) -> None:
        n_dims, n_samples = reference.n_dims, reference.times.size
        self.reference = reference
        self.settings = settings
        self._kt = check_per_axis("tracking_stiffness", settings.tracking_stiffness, n_dims)
        self._dt = check_per_axis("tracking_damping", settings.tracking_damping, n_dims)
        self._kc = check_per_axis("correction_stiffness", settings.correction_stiffness,
                                  (n_samples, n_dims))
        self._dc = check_per_axis("correction_damping", settings.correction_damping, n_dims)

    def stiffness_at(self, time: float) -> FloatArray:
        """``K_c(t)`` (D,), N/m."""
        return self.reference.interpolate(self._kc, _time("time", time))

    def effort(self, time: float, master_position: ArrayLike, master_velocity: ArrayLike,
               slave_position: ArrayLike, slave_velocity: ArrayLike | None = None
               ) -> TherapistEffort:
        """The push on the master at ``time`` (s) for the two arms' states (D,) each (the
        slave's in the master's space; ``slave_velocity`` None: no damping on it)."""
        n_dims = self.reference.n_dims
        x_m = check_vector("master_position", master_position, n_dims)
        v_m = check_vector("master_velocity", master_velocity, n_dims)
        x_s = check_vector("slave_position", slave_position, n_dims)
        x_ref, v_ref = self.reference.at(time)
        stiffness = self.stiffness_at(time)
        correction = stiffness * (x_ref - x_s)
        if slave_velocity is not None:
            v_s = check_vector("slave_velocity", slave_velocity, n_dims)
            correction = correction + self._dc * (v_ref - v_s)
        effort = self._kt * (x_ref - x_m) + self._dt * (v_ref - v_m) + correction
        if not np.isfinite(effort).all():
            raise ValueError("the therapist's effort overflowed: the inputs are too large")
        effort, _ = saturate(effort, self.settings.max_effort)
        return TherapistEffort(effort, correction, stiffness)


@dataclass(frozen=True)
class ChildSettings:
    """Parameters of :class:`ScriptedChild` (scalars: every axis).

    Attributes
    ----------
    gain : float or array_like (D,)
        k ≥ 0, N/m: how (weakly) the child pulls toward the target.
    damping : float or array_like (D,)
        d ≥ 0, N s/m, on its own (perceived) velocity.
    delay : float
        δ ≥ 0, s.
    tremor_amplitude : float or array_like (D,)
        A ≥ 0, N.
    tremor_frequency : float
        f > 0, Hz.
    noise_std : float
        σ ≥ 0, N.
    seed : int
        Seed of the tremor phases and the noise.
    max_effort : float, optional
        Limit on ‖u_ch‖, N (None: none).
    """

    gain: float | ArrayLike = 20.0
    damping: float | ArrayLike = 0.0
    delay: float = 0.3
    tremor_amplitude: float | ArrayLike = 1.0
    tremor_frequency: float = 4.0
    noise_std: float = 0.3
    seed: int = 0
    max_effort: float | None = None

    def __post_init__(self) -> None:
        for name in ("gain", "damping", "tremor_amplitude"):
            check_per_axis(name, getattr(self, name), None)
        check_nonnegative("delay", self.delay)
        check_nonnegative("noise_std", self.noise_std)
        check_positive("tremor_frequency", self.tremor_frequency)
        check_limit("max_effort", self.max_effort)


class _Perception(NamedTuple):
    time: float
    error: FloatArray
    velocity: FloatArray


class ScriptedChild:
    """The child of the module docstring, D axes.

    Parameters
    ----------
    settings : ChildSettings
    n_dims : int
        D.
    """

    def __init__(self, settings: ChildSettings, n_dims: int) -> None:
        if n_dims < 1:
            raise ValueError(f"n_dims must be >= 1, got {n_dims}")
        self.settings = settings
        self.n_dims = n_dims
        self._gain = check_per_axis("gain", settings.gain, n_dims)
        self._damping = check_per_axis("damping", settings.damping, n_dims)
        self._amplitude = check_per_axis("tremor_amplitude", settings.tremor_amplitude, n_dims)
        self.reset()

    def reset(self) -> None:
        """Start again: an empty perception buffer and the seed's first draw."""
        self._rng = np.random.default_rng(self.settings.seed)
        self._phase = self._rng.uniform(0.0, 2.0 * math.pi, self.n_dims)
        self._buffer: deque[_Perception] = deque()

    def tremor(self, time: float) -> FloatArray:
        """The tremor sinusoid ``A sin(2π f t + φ)`` (D,), N, at ``time`` (s)."""
        frequency = self.settings.tremor_frequency
        return self._amplitude * np.sin(2.0 * math.pi * frequency * time + self._phase)

    def effort(self, time: float, target: ArrayLike, position: ArrayLike,
               velocity: ArrayLike) -> FloatArray:
        """The child's effort (D,), N, at ``time`` (s), given the ``target`` and its own
        ``position`` and ``velocity`` now (D,) each (they are perceived δ s later).

        Raises
        ------
        ValueError
            NaN/inf or wrongly shaped inputs, or a ``time`` earlier than the last call's.
        """
        time = _time("time", time)
        n_dims = self.n_dims
        error = (check_vector("target", target, n_dims)
                 - check_vector("position", position, n_dims))
        own_velocity = check_vector("velocity", velocity, n_dims)
        buffer = self._buffer
        if buffer and time < buffer[-1].time:
            raise ValueError(f"time {time} is earlier than the last call's {buffer[-1].time}")
        buffer.append(_Perception(time, error, own_velocity))
        perceived_at = time - self.settings.delay
        while len(buffer) > 1 and buffer[1].time <= perceived_at:
            buffer.popleft()
        effort = self.tremor(time)
        if self.settings.noise_std > 0:
            effort = effort + self._rng.normal(0.0, self.settings.noise_std, n_dims)
        if buffer[0].time <= perceived_at:
            seen = buffer[0]
            effort = effort + self._gain * seen.error - self._damping * seen.velocity
        if not np.isfinite(effort).all():
            raise ValueError("the child's effort overflowed: the inputs are too large")
        effort, _ = saturate(effort, self.settings.max_effort)
        return effort
