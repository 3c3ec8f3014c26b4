"""Preprocessing of demonstrations: cleaning, resampling, smoothing, differentiation,
trimming, alignment of end points, time normalisation and subsampling.

Every function takes a :class:`~lfd_ros.data.demonstration.Demonstration` (or a
:class:`~lfd_ros.data.demonstration.DemonstrationSet`) and returns a new one built with
``demo.replace(...)``, so names, frame, source and label are kept and the result is
validated again. Nothing here loops over samples in Python.

Units follow the demonstration: times in s, positions in the source's units (rad, m,
...), velocities in units/s, accelerations in units/s².

Errors about a demonstration, or about a parameter applied to one, are
:class:`~lfd_ros.errors.DemonstrationError` (a ``ValueError``) with a one-line message
that starts with the demonstration's label. Invalid :class:`Preprocessing` fields raise
a plain ``ValueError`` naming the field.

The usual order, as applied by :func:`preprocess`, is::

    resample -> smooth -> differentiate -> trim_still -> shift_to_target
             -> normalize_time -> subsample
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from numbers import Real
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import savgol_filter

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet, FloatArray
from lfd_ros.errors import DemonstrationError, VelocityWarning

__all__ = [
    "DEFAULT_WINDOW_S",
    "MIN_VELOCITY_COSINE",
    "UNIFORM_RTOL",
    "VELOCITY_RATIO_RANGE",
    "Preprocessing",
    "ShiftTo",
    "VelocityCheck",
    "VelocityWarning",
    "check_velocities",
    "clean_samples",
    "differentiate",
    "ends_together",
    "is_uniform",
    "normalize_time",
    "preprocess",
    "resample",
    "savgol_derivatives",
    "savgol_min_samples",
    "shift_to_target",
    "smooth",
    "subsample",
    "trim_still",
    "velocity_warning",
]

#: Default Savitzky–Golay window in seconds (11 samples at 100 Hz).
DEFAULT_WINDOW_S = 0.1

#: Largest relative deviation of a time step from the mean step, ``|Δt_i - Δt| / Δt``,
#: for which a demonstration counts as uniformly sampled.
UNIFORM_RTOL = 1e-3

#: Smallest cosine similarity between recorded velocities and the positions' derivative for
#: the recorded ones to count as consistent (:func:`check_velocities`).
MIN_VELOCITY_COSINE = 0.9

#: Range of the magnitude ratio ``‖recorded‖ / ‖derivative‖`` for consistent velocities.
VELOCITY_RATIO_RANGE = (0.5, 2.0)

#: Window over which :func:`check_velocities` compares displacements, s.
CHECK_WINDOW_S = 0.05

#: Where :func:`preprocess` moves the end points: nowhere, their mean, or the origin.
ShiftTo = Literal["none", "mean", "origin"]

_SHIFT_CHOICES: tuple[str, ...] = ("none", "mean", "origin")


# ---------------------------------------------------------------------------------------
# Parameter checks
# ---------------------------------------------------------------------------------------


def _positive_float(name: str, value: object, label: str) -> float:
    """``value`` as a float, or DemonstrationError if it is not a finite number > 0."""
    number = _finite_or_none(value)
    if number is None or number <= 0:
        raise DemonstrationError(f"{label}: {name} must be a finite number > 0, got {value!r}")
    return number


def _finite_or_none(value: object) -> float | None:
    """``value`` as a float if it is a finite real number (not a bool or a string), else None."""
    if not isinstance(value, Real) or isinstance(value, (bool, np.bool_)):
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _int_at_least(name: str, value: object, minimum: int, label: str) -> int:
    """``value`` as an int, or DemonstrationError if it is not an integer >= ``minimum``."""
    if not _is_int(value) or int(value) < minimum:  # type: ignore[call-overload]
        raise DemonstrationError(f"{label}: {name} must be an integer >= {minimum}, got {value!r}")
    return int(value)  # type: ignore[call-overload]


def _uniform_step(demo: Demonstration, operation: str) -> float:
    """Mean time step ``duration / (T - 1)`` in s, after checking the sampling is uniform.

    Raises
    ------
    DemonstrationError
        Some step deviates from the mean step by more than ``UNIFORM_RTOL`` of it.
    """
    steps = np.diff(demo.times)
    dt = demo.duration / (demo.n_samples - 1)
    if np.max(np.abs(steps - dt)) > UNIFORM_RTOL * dt:
        raise DemonstrationError(
            f"{demo.label}: {operation} needs uniformly sampled times, but time steps range "
            f"from {steps.min():.6g} s to {steps.max():.6g} s; resample it first "
            f"(resample(demo, rate_hz))"
        )
    return dt


def savgol_min_samples(polyorder: int) -> int:
    """Fewest samples of a Savitzky–Golay window of degree ``polyorder`` that smooths rather
    than interpolates: the smallest odd count ``> polyorder + 1``."""
    return polyorder + 2 if polyorder % 2 == 1 else polyorder + 3


def _window_length(demo: Demonstration, window_s: float, dt: float, polyorder: int) -> int:
    """Odd Savitzky–Golay window length in samples for a window of ``window_s`` seconds.

    ``window_s`` spans ``window_s / dt`` steps; the length is the nearest odd count
    ``2 * round(window_s / (2 dt)) + 1``, raised to at least the smallest odd count
    ``> polyorder + 1`` (so the fit smooths rather than interpolates) and clipped to the
    largest odd count ``<= T``.

    Raises
    ------
    DemonstrationError
        The demonstration has too few samples for a window longer than ``polyorder + 1``.
    """
    half_steps = math.floor(window_s / (2.0 * dt) + 0.5)
    length = 2 * half_steps + 1
    smallest = savgol_min_samples(polyorder)
    largest = demo.n_samples if demo.n_samples % 2 == 1 else demo.n_samples - 1
    if largest < smallest:
        raise DemonstrationError(
            f"{demo.label}: too short ({demo.n_samples} samples) for a Savitzky–Golay filter "
            f"with polyorder={polyorder}; at least {smallest} samples are needed"
        )
    return min(max(length, smallest), largest)


def _interpolate_rows(new_times: FloatArray, times: FloatArray, values: FloatArray) -> FloatArray:
    """Piecewise-linear interpolation of every column of ``values`` at ``new_times``.

    For ``t_i <= t <= t_{i+1}``: ``v(t) = (1 - w) v_i + w v_{i+1}``,
    ``w = (t - t_i) / (t_{i+1} - t_i)``. Points outside ``[t_0, t_{T-1}]`` are
    extrapolated from the first or last segment. Samples on an original time (including
    both ends) are reproduced exactly.

    Shapes: ``new_times`` (M,), ``times`` (T,) strictly increasing with T >= 2,
    ``values`` (T, D); returns (M, D).
    """
    index = np.clip(np.searchsorted(times, new_times, side="right") - 1, 0, times.size - 2)
    weight = ((new_times - times[index]) / (times[index + 1] - times[index]))[:, None]
    return values[index] * (1.0 - weight) + values[index + 1] * weight


# ---------------------------------------------------------------------------------------
# Raw samples
# ---------------------------------------------------------------------------------------


def clean_samples(
    times: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike | None = None,
    *,
    label: str = "samples",
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """Sort raw samples by time and merge samples that share a time stamp.

    Meant for arrays as read from a bag, before they become a :class:`Demonstration`:
    messages may arrive out of order, and several may carry the same stamp.

    Sorting is stable. Samples with equal stamps are replaced by one sample at that stamp
    whose values are the mean of theirs, ``x̄ = (1/k) Σ_j x_j``. Nothing else is changed:
    NaN or inf values are kept (a NaN in a merged group makes the merged value NaN), so
    that building the :class:`Demonstration` reports them with their sample index, and
    NaN stamps are sorted last and never merged.

    Parameters
    ----------
    times : array_like, shape (T,)
        Stamps in seconds, in any order.
    positions : array_like, shape (T, D) or (T,)
        Positions, one row per stamp. The number of dimensions is kept.
    velocities : array_like, shape like ``positions``, optional
        Velocities in units/s, one row per stamp.
    label : str
        Name used in error messages.

    Returns
    -------
    times : ndarray, shape (N,)
        Sorted stamps without repeats (N <= T), float64.
    positions : ndarray, shape (N, D) or (N,)
        Positions of the sorted, merged samples, float64.
    velocities : ndarray or None
        Velocities likewise, or None if none were given.

    Raises
    ------
    DemonstrationError
        ``times`` is not one-dimensional, or ``positions`` / ``velocities`` do not have
        one row per stamp.
    """
    stamps = np.asarray(times, dtype=np.float64)
    if stamps.ndim != 1:
        raise DemonstrationError(f"{label}: times must have shape (T,), got {stamps.shape}")
    arrays = {"positions": np.asarray(positions, dtype=np.float64)}
    if velocities is not None:
        arrays["velocities"] = np.asarray(velocities, dtype=np.float64)
    for name, array in arrays.items():
        if array.ndim not in (1, 2) or array.shape[0] != stamps.size:
            raise DemonstrationError(
                f"{label}: {name} must have shape ({stamps.size}, D) to match times, "
                f"got {array.shape}"
            )
    if stamps.size == 0:
        return stamps, arrays["positions"], arrays.get("velocities")

    order = np.argsort(stamps, kind="stable")
    stamps = stamps[order]
    # A group of equal stamps starts wherever the stamp differs from the previous one
    # (NaN != NaN, so NaN stamps each form their own group).
    starts = np.flatnonzero(np.concatenate(([True], stamps[1:] != stamps[:-1])))
    counts = np.diff(np.append(starts, stamps.size))
    merged = {}
    for name, array in arrays.items():
        sums = np.add.reduceat(array[order], starts, axis=0)
        merged[name] = sums / counts.reshape((-1,) + (1,) * (array.ndim - 1))
    return stamps[starts], merged["positions"], merged.get("velocities")


# ---------------------------------------------------------------------------------------
# One demonstration
# ---------------------------------------------------------------------------------------


def resample(
    demo: Demonstration, rate_hz: float, *, max_gap_s: float | None = None
) -> Demonstration:
    """Resample onto a uniform time grid by linear interpolation.

    The grid runs from ``times[0]`` to ``times[-1]``, both kept exactly, in
    ``K = max(1, round(duration * rate_hz))`` equal steps::

        t_k = t_0 + k * duration / K,   k = 0 … K

    so the step is ``1 / rate_hz`` whenever the duration is a whole number of steps, and
    otherwise is stretched or shrunk by at most half a step spread over the whole
    demonstration (relative change ≤ ``1 / (2K)``). This keeps the grid exactly uniform,
    as :func:`smooth` and :func:`differentiate` need, and keeps the final sample (the
    goal of the motion) exactly. The actual rate is ``result.mean_rate``.

    Positions, and velocities and accelerations when present, are interpolated linearly
    between the neighbouring samples, which bridges gaps left by dropped messages.

    Parameters
    ----------
    demo : Demonstration
        T samples, any (increasing) spacing.
    rate_hz : float
        Target sample rate in Hz, > 0.
    max_gap_s : float, optional
        If given, refuse to bridge a gap between consecutive samples longer than this
        many seconds (a long gap is lost data, not a dropped message).

    Returns
    -------
    Demonstration
        K + 1 samples, uniformly spaced.

    Raises
    ------
    DemonstrationError
        ``rate_hz`` or ``max_gap_s`` is not a finite number > 0, or a gap exceeds
        ``max_gap_s``.
    """
    rate = _positive_float("rate_hz", rate_hz, demo.label)
    steps = np.diff(demo.times)
    if max_gap_s is not None:
        gap_limit = _positive_float("max_gap_s", max_gap_s, demo.label)
        if steps.max() > gap_limit:
            where = int(np.argmax(steps))
            raise DemonstrationError(
                f"{demo.label}: gap of {steps[where]:.6g} s after t={demo.times[where]:.6f} s "
                f"exceeds max_gap_s={gap_limit:g}"
            )
    n_steps = max(1, round(demo.duration * rate))
    grid = np.linspace(demo.times[0], demo.times[-1], n_steps + 1)

    def interpolate(values: FloatArray | None) -> FloatArray | None:
        return None if values is None else _interpolate_rows(grid, demo.times, values)

    return demo.replace(
        times=grid,
        positions=interpolate(demo.positions),
        velocities=interpolate(demo.velocities),
        accelerations=interpolate(demo.accelerations),
    )


def smooth(
    demo: Demonstration, window_s: float = DEFAULT_WINDOW_S, polyorder: int = 3
) -> Demonstration:
    """Savitzky–Golay smoothing of the positions.

    Each sample is replaced by the value at its time of the least-squares polynomial of
    degree ``polyorder`` fitted to the ``N`` samples of the window centred on it
    (``scipy.signal.savgol_filter``, ``mode="interp"``: near the ends, the polynomial
    fitted to the first or last ``N`` samples is evaluated instead, so there is no
    padding). The filter is zero-phase and leaves polynomials of degree ≤ ``polyorder``
    unchanged. Velocities and accelerations, when present, are smoothed with the same
    filter so they stay consistent with the positions.

    The window length is ``N = 2 * round(window_s / (2 Δt)) + 1`` samples, at least the
    smallest odd number > ``polyorder + 1`` and at most the demonstration length.

    Parameters
    ----------
    demo : Demonstration
        Uniformly sampled (see :func:`resample`), time step ``Δt`` s.
    window_s : float
        Window length in seconds, > 0.
    polyorder : int
        Degree of the fitted polynomial, >= 0.

    Returns
    -------
    Demonstration
        Same times; smoothed positions, shape (T, D).

    Raises
    ------
    DemonstrationError
        Non-uniform sampling (resample first), ``window_s`` not a finite number > 0,
        ``polyorder`` not an integer >= 0, or too few samples for ``polyorder``.
    """
    window = _positive_float("window_s", window_s, demo.label)
    order = _int_at_least("polyorder", polyorder, 0, demo.label)
    dt = _uniform_step(demo, "smoothing")
    length = _window_length(demo, window, dt, order)

    def filtered(values: FloatArray | None) -> FloatArray | None:
        if values is None:
            return None
        return savgol_filter(values, length, order, axis=0, mode="interp")

    return demo.replace(
        positions=filtered(demo.positions),
        velocities=filtered(demo.velocities),
        accelerations=filtered(demo.accelerations),
    )


def is_uniform(demo: Demonstration) -> bool:
    """Whether every time step is within ``UNIFORM_RTOL`` of the mean step ``duration/(T−1)``."""
    steps = np.diff(demo.times)
    dt = demo.duration / (demo.n_samples - 1)
    return bool(np.max(np.abs(steps - dt)) <= UNIFORM_RTOL * dt)


def savgol_derivatives(
    demo: Demonstration,
    window_s: float = DEFAULT_WINDOW_S,
    polyorder: int = 3,
    derivs: tuple[int, ...] = (1, 2),
) -> list[FloatArray]:
    """Savitzky–Golay derivatives of the positions, one (T, D) array per order in ``derivs``.

    The least-squares polynomial of degree ``polyorder`` over the window around each
    sample is differentiated ``deriv`` times (``scipy.signal.savgol_filter``,
    ``delta = Δt``, ``mode="interp"``: near the ends the polynomial of the first or last
    window). Units: positions/s for ``deriv = 1``, positions/s² for ``deriv = 2``.

    Raises
    ------
    DemonstrationError
        Non-uniform sampling, a bad ``window_s`` or ``polyorder`` (an integer ≥ 2), or
        too few samples for ``polyorder``.
    """
    window = _positive_float("window_s", window_s, demo.label)
    order = _int_at_least("polyorder", polyorder, 2, demo.label)
    dt = _uniform_step(demo, "differentiation")
    length = _window_length(demo, window, dt, order)
    return [
        savgol_filter(demo.positions, length, order, deriv=deriv, delta=dt, axis=0, mode="interp")
        for deriv in derivs
    ]


@dataclass(frozen=True)
class VelocityCheck:
    """How well a demonstration's recorded velocities agree with its positions.

    Attributes
    ----------
    cosine : float
        Cosine similarity ``Σ Δyᵀ ΔV / (‖Δy‖ ‖ΔV‖)`` over all windows and dimensions, in
        [−1, 1]: ≈ 1 consistent, ≈ −1 sign inverted.
    ratio : float
        Magnitude ratio ``‖ΔV‖ / ‖Δy‖``: ≈ 1 consistent; far from 1 wrong units or scale.
    consistent : bool
        ``cosine ≥ MIN_VELOCITY_COSINE`` and ``ratio`` within ``VELOCITY_RATIO_RANGE``.
    """

    cosine: float
    ratio: float
    consistent: bool

    def describe(self) -> str:
        """E.g. ``"cosine -0.991, magnitude ratio 1.01 (sign inverted?)"``."""
        text = f"cosine {self.cosine:+.3f}, magnitude ratio {self.ratio:.3g}"
        if self.cosine < -MIN_VELOCITY_COSINE:
            text += " (sign inverted?)"
        elif not self.consistent and self.cosine >= MIN_VELOCITY_COSINE:
            text += " (wrong units or scale?)"
        return text


def check_velocities(demo: Demonstration) -> VelocityCheck | None:
    """Compare ``demo.velocities`` with the positions' derivative (None without velocities).

    The recorded velocities are integrated by the trapezoidal rule,
    ``V_i = Σ_{j<i} ½ (v_j + v_{j+1}) (t_{j+1} − t_j)``, and their increments
    ``ΔV`` over consecutive windows of ``k ≈ CHECK_WINDOW_S / Δt`` samples are compared
    with the displacements ``Δy`` of the positions over the same windows: consistent
    velocities give ``ΔV ≈ Δy`` whatever the sampling (uniform or not), and the window
    keeps position noise from dominating the displacements (no derivative of the noisy
    positions is formed). Cost: one cumulative sum over the (T, D) samples.

    Returns
    -------
    VelocityCheck or None
        ``cosine``, ``ratio`` and ``consistent``. A demonstration whose positions and
        integrated velocities both stay exactly constant counts as consistent.
    """
    if demo.velocities is None:
        return None
    times, positions, velocities = demo.times, demo.positions, demo.velocities
    n = demo.n_samples
    step = max(1, min(round(CHECK_WINDOW_S * (n - 1) / demo.duration), (n - 1) // 2 or 1))
    index = np.arange(0, n, step)
    if index[-1] != n - 1:
        index = np.append(index, n - 1)
    increments = 0.5 * (velocities[1:] + velocities[:-1]) * np.diff(times)[:, None]
    integral = np.concatenate([np.zeros((1, demo.n_dims)), np.cumsum(increments, axis=0)])
    dy = np.diff(positions[index], axis=0)
    dv = np.diff(integral[index], axis=0)
    norm_y = float(np.sqrt(np.sum(dy * dy)))
    norm_v = float(np.sqrt(np.sum(dv * dv)))
    if norm_y == 0.0 or norm_v == 0.0:
        same = norm_y == norm_v
        return VelocityCheck(1.0 if same else 0.0, 1.0 if same else (
            math.inf if norm_y == 0.0 else 0.0), same)
    cosine = float(np.sum(dy * dv)) / (norm_y * norm_v)
    ratio = norm_v / norm_y
    low, high = VELOCITY_RATIO_RANGE
    return VelocityCheck(cosine, ratio, cosine >= MIN_VELOCITY_COSINE and low <= ratio <= high)


def velocity_warning(demo: Demonstration, check: VelocityCheck, index: int | None,
                     replacement: str) -> None:
    """``warnings.warn`` (:class:`VelocityWarning`) that ``demo``'s recorded velocities are
    inconsistent with its positions and replaced by ``replacement``."""
    where = demo.label if index is None else f"demonstration {index} ({demo.label})"
    origin = demo.source.describe() if demo.source.path or demo.source.topic else ""
    low, high = VELOCITY_RATIO_RANGE
    warnings.warn(
        f"{where}{' from ' + origin if origin else ''}: the recorded velocities disagree "
        f"with the derivative of the positions ({check.describe()}; consistent needs cosine "
        f">= {MIN_VELOCITY_COSINE:g} and ratio in [{low:g}, {high:g}]); using {replacement} "
        f"estimates instead",
        VelocityWarning,
        stacklevel=3,
    )


def differentiate(
    demo: Demonstration, window_s: float = DEFAULT_WINDOW_S, polyorder: int = 3
) -> Demonstration:
    """Velocities and accelerations from Savitzky–Golay derivatives of the positions.

    For each sample, the least-squares polynomial ``p`` of degree ``polyorder`` fitted
    to the window around it is differentiated: ``v = p'(t)``, ``a = p''(t)``
    (``scipy.signal.savgol_filter`` with ``deriv=1`` and ``deriv=2``, ``delta=Δt``,
    ``mode="interp"``). The window length in samples is chosen as in :func:`smooth`.
    Positions are left unchanged; measured velocities or accelerations are replaced.

    Parameters
    ----------
    demo : Demonstration
        Uniformly sampled (see :func:`resample`), time step ``Δt`` s.
    window_s : float
        Window length in seconds, > 0. Wider windows give less noisy but more rounded
        derivatives.
    polyorder : int
        Degree of the fitted polynomial, >= 2 (a lower degree has no second derivative).

    Returns
    -------
    Demonstration
        Same times and positions; velocities (units/s) and accelerations (units/s²),
        shape (T, D).

    Raises
    ------
    DemonstrationError
        Non-uniform sampling (resample first), ``window_s`` not a finite number > 0,
        ``polyorder`` not an integer >= 2, or too few samples for ``polyorder``.
    """
    velocities, accelerations = savgol_derivatives(demo, window_s, polyorder, (1, 2))
    return demo.replace(velocities=velocities, accelerations=accelerations)


def _speeds(demo: Demonstration) -> FloatArray:
    """Speed ``‖v_t‖`` (Euclidean norm over dimensions) per sample, shape (T,), units/s.

    Uses ``demo.velocities`` when present, otherwise ``numpy.gradient`` of the positions
    over the actual times (second-order central differences inside, one-sided at the
    ends), which is valid for non-uniform sampling.
    """
    velocities = demo.velocities
    if velocities is None:
        velocities = np.gradient(demo.positions, demo.times, axis=0)
    return np.linalg.norm(velocities, axis=1)


def trim_still(demo: Demonstration, velocity_threshold: float, *, keep: int = 1) -> Demonstration:
    """Remove the still segments at the start and end of a demonstration.

    A sample is still when its speed ``‖v_t‖ < velocity_threshold``, with ``v_t`` from
    ``demo.velocities`` when present and finite differences of the positions otherwise.
    Everything before the first moving sample and after the last moving sample is
    removed, except ``keep`` still samples on each side, so the trimmed motion starts
    and ends at rest. Still samples in the middle of the motion are kept. Times are not
    shifted (see :func:`normalize_time`). At least 2 samples always remain: if fewer
    would, the next sample after (or before) the kept ones is added.

    Parameters
    ----------
    demo : Demonstration
        T samples.
    velocity_threshold : float
        Speed below which a sample is still, in position units/s (rad/s for joints,
        m/s for Cartesian positions), > 0.
    keep : int
        Number of still samples kept before the motion and after it, >= 0.

    Returns
    -------
    Demonstration
        A contiguous slice of the samples (and of velocities/accelerations).

    Raises
    ------
    DemonstrationError
        Every sample is still, ``velocity_threshold`` is not a finite number > 0, or
        ``keep`` is not an integer >= 0.
    """
    threshold = _positive_float("velocity_threshold", velocity_threshold, demo.label)
    margin = _int_at_least("keep", keep, 0, demo.label)
    speeds = _speeds(demo)
    moving = speeds >= threshold
    if not moving.any():
        raise DemonstrationError(
            f"{demo.label}: the whole demonstration is still (peak speed {speeds.max():.6g} "
            f"units/s is below velocity_threshold={threshold:g} units/s)"
        )
    n = demo.n_samples
    first = int(np.argmax(moving))
    last = n - 1 - int(np.argmax(moving[::-1]))
    start = max(0, first - margin)
    stop = min(n, last + 1 + margin)
    if stop - start < 2:  # one moving sample and keep=0: take a neighbour too
        if stop < n:
            stop += 1
        else:
            start -= 1
    return _take(demo, slice(start, stop))


def _take(demo: Demonstration, index: slice | np.ndarray) -> Demonstration:
    """The samples at ``index`` (a slice or an increasing index array)."""

    def pick(values: FloatArray | None) -> FloatArray | None:
        return None if values is None else values[index]

    return demo.replace(
        times=demo.times[index],
        positions=demo.positions[index],
        velocities=pick(demo.velocities),
        accelerations=pick(demo.accelerations),
    )


def normalize_time(demo: Demonstration, duration: float | None = None) -> Demonstration:
    """Start the time at 0 and optionally stretch the demonstration to a given duration.

    With ``T_old = times[-1] - times[0]`` and ``s = duration / T_old``::

        t' = (t - t_0) * s,   v' = v / s,   a' = a / s²

    i.e. velocities scale by ``T_old / T_new`` and accelerations by ``(T_old / T_new)²``,
    so they remain the derivatives of the unchanged positions over the new times. The
    last time is set to exactly ``duration``. Without ``duration``, ``s = 1``.

    Parameters
    ----------
    demo : Demonstration
        T samples.
    duration : float, optional
        New duration ``T_new`` in seconds, > 0.

    Returns
    -------
    Demonstration
        Times from 0 to ``duration`` (or to ``T_old``); positions unchanged.

    Raises
    ------
    DemonstrationError
        ``duration`` is not a finite number > 0.
    """
    times = demo.times - demo.times[0]
    if duration is None:
        return demo.replace(times=times)
    new_duration = _positive_float("duration", duration, demo.label)
    scale = new_duration / demo.duration
    times = times * scale
    times[-1] = new_duration
    return demo.replace(
        times=times,
        velocities=None if demo.velocities is None else demo.velocities / scale,
        accelerations=None if demo.accelerations is None else demo.accelerations / scale**2,
    )


def subsample(
    demo: Demonstration, step: int | None = None, n_samples: int | None = None
) -> Demonstration:
    """Keep a subset of the samples, always including the first and the last.

    Give exactly one of:

    - ``step``: samples ``0, step, 2 step, …`` and then ``T - 1`` if it is not among
      them (so the last interval may be shorter than the others);
    - ``n_samples``: the ``n`` indices ``i_k = round(k (T - 1) / (n - 1))``,
      ``k = 0 … n - 1``, as evenly spread as whole indices allow.

    No filtering is applied; smooth first if the subsampled signal would alias.

    Parameters
    ----------
    demo : Demonstration
        T samples.
    step : int, optional
        Keep every ``step``-th sample, >= 1.
    n_samples : int, optional
        Number of samples to keep, 2 <= n_samples <= T.

    Returns
    -------
    Demonstration
        The chosen samples (and velocities/accelerations).

    Raises
    ------
    DemonstrationError
        Neither or both of ``step`` and ``n_samples`` given, or a value out of range.
    """
    if (step is None) == (n_samples is None):
        raise DemonstrationError(
            f"{demo.label}: subsample needs exactly one of step and n_samples, got "
            f"step={step!r}, n_samples={n_samples!r}"
        )
    last = demo.n_samples - 1
    if step is not None:
        stride = _int_at_least("step", step, 1, demo.label)
        index = np.arange(0, demo.n_samples, stride)
        if index[-1] != last:
            index = np.append(index, last)
    else:
        count = _int_at_least("n_samples", n_samples, 2, demo.label)
        if count > demo.n_samples:
            raise DemonstrationError(
                f"{demo.label}: n_samples={count} exceeds the {demo.n_samples} samples "
                f"of the demonstration"
            )
        k = np.arange(count)
        # Exact integer rounding (half up) of k * last / (count - 1).
        index = (2 * k * last + (count - 1)) // (2 * (count - 1))
    return _take(demo, index)


# ---------------------------------------------------------------------------------------
# Sets of demonstrations
# ---------------------------------------------------------------------------------------


def shift_to_target(demos: DemonstrationSet, target: ArrayLike | None = None) -> DemonstrationSet:
    """Translate every demonstration so that it ends at ``target``.

    ``x'_t = x_t - x_end + target`` for each demonstration; velocities and
    accelerations are unchanged. Dynamical-system learners such as SEDS assume every
    demonstration ends at the same attractor, usually the origin: pass
    ``target=np.zeros(D)`` for that.

    The translation applies to every dimension. For poses, select the position
    dimensions first (translating quaternion components is meaningless).

    Parameters
    ----------
    demos : DemonstrationSet
        Demonstrations with D dimensions.
    target : array_like, shape (D,), optional
        Common end point, in position units. Default: the mean of the demonstrations'
        last positions, ``(1/M) Σ_m x_end^(m)``.

    Returns
    -------
    DemonstrationSet
        The translated demonstrations, same order; ``ends_together`` holds for it.

    Raises
    ------
    DemonstrationError
        ``target`` has the wrong shape or is not finite.
    """
    goals = np.stack([demo.goal for demo in demos])
    if target is None:
        goal = goals.mean(axis=0)
    else:
        goal = np.asarray(target, dtype=np.float64)
        if goal.shape != (demos.n_dims,):
            raise DemonstrationError(
                f"{demos[0].label} and the rest of its set: target must have shape "
                f"({demos.n_dims},) for dimensions {list(demos.names)}, got {goal.shape}"
            )
        if not np.isfinite(goal).all():
            raise DemonstrationError(
                f"{demos[0].label} and the rest of its set: target must be finite, got "
                f"{goal.tolist()}"
            )
    return demos.map(lambda demo: demo.replace(positions=demo.positions - demo.goal + goal))


def ends_together(demos: DemonstrationSet, atol: float = 1e-9) -> bool:
    """Whether all demonstrations end at the same point, within ``atol``.

    True when, in every dimension, ``max_m x_end^(m) - min_m x_end^(m) <= atol``, i.e.
    every pair of end points is within ``atol`` in the max norm.

    Parameters
    ----------
    demos : DemonstrationSet
        M demonstrations.
    atol : float
        Tolerance in position units, >= 0.

    Raises
    ------
    ValueError
        ``atol`` is negative or not finite.
    """
    tolerance = _finite_or_none(atol)
    if tolerance is None or tolerance < 0:
        raise ValueError(f"ends_together: atol must be a finite number >= 0, got {atol!r}")
    goals = np.stack([demo.goal for demo in demos])
    return bool(np.all(np.ptp(goals, axis=0) <= tolerance))


# ---------------------------------------------------------------------------------------
# Pipeline
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Preprocessing:
    """Settings of :func:`preprocess`. A ``None`` (or ``False``) field skips its step.

    The defaults suit demonstrations recorded at tens to hundreds of Hz from joint
    encoders or motion capture: resample to 100 Hz, smooth over 0.1 s with cubics,
    estimate velocities and accelerations, trim still ends below 0.01 units/s (0.01 rad/s
    or 1 cm/s) and start every demonstration at t = 0.

    Attributes
    ----------
    resample_hz : float or None
        Rate for :func:`resample`, Hz, > 0. Smoothing and differentiation need uniform
        sampling, so leave it on unless the input already is uniform.
    smooth_window_s : float or None
        Window for :func:`smooth`, s, > 0. Also the window of :func:`differentiate`
        (``DEFAULT_WINDOW_S`` if smoothing is off).
    polyorder : int
        Savitzky–Golay polynomial degree, >= 0, and >= 2 when ``differentiate``.
    trim_threshold : float or None
        ``velocity_threshold`` of :func:`trim_still`, units/s, > 0.
    shift_to : {"none", "mean", "origin"}
        Where :func:`shift_to_target` moves the end points: not at all, to their mean,
        or to the origin (SEDS convention).
    normalize_time : bool
        Start every demonstration's time at 0 (:func:`normalize_time`, no rescaling).
    subsample_step : int or None
        ``step`` of :func:`subsample`, >= 1.
    differentiate : bool
        Fill velocities and accelerations with :func:`differentiate`.

    Raises
    ------
    ValueError
        A field has an invalid value; the message names the field.
    """

    resample_hz: float | None = 100.0
    smooth_window_s: float | None = DEFAULT_WINDOW_S
    polyorder: int = 3
    trim_threshold: float | None = 0.01
    shift_to: ShiftTo = "none"
    normalize_time: bool = True
    subsample_step: int | None = None
    differentiate: bool = True

    def __post_init__(self) -> None:
        for name in ("resample_hz", "smooth_window_s", "trim_threshold"):
            value = getattr(self, name)
            if value is None:
                continue
            number = _finite_or_none(value)
            if number is None or number <= 0:
                raise ValueError(
                    f"Preprocessing.{name} must be None or a finite number > 0, got {value!r}"
                )
        for name in ("normalize_time", "differentiate"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(
                    f"Preprocessing.{name} must be True or False, got {getattr(self, name)!r}"
                )
        lowest = 2 if self.differentiate else 0
        if not _is_int(self.polyorder) or self.polyorder < lowest:
            why = " when differentiate is True" if self.differentiate else ""
            raise ValueError(
                f"Preprocessing.polyorder must be an integer >= {lowest}{why}, "
                f"got {self.polyorder!r}"
            )
        if self.shift_to not in _SHIFT_CHOICES:
            raise ValueError(
                f"Preprocessing.shift_to must be one of {', '.join(_SHIFT_CHOICES)}, "
                f"got {self.shift_to!r}"
            )
        step = self.subsample_step
        if step is not None and (not _is_int(step) or step < 1):
            raise ValueError(
                f"Preprocessing.subsample_step must be None or an integer >= 1, got {step!r}"
            )

    def apply(self, demos: DemonstrationSet) -> DemonstrationSet:
        """``preprocess(demos, self)``."""
        return preprocess(demos, self)


def preprocess(demos: DemonstrationSet, config: Preprocessing | None = None) -> DemonstrationSet:
    """Apply the enabled preprocessing steps to every demonstration, in this order.

    1. :func:`resample` to ``resample_hz`` — uniform sampling, gaps bridged;
    2. :func:`smooth` over ``smooth_window_s`` — remove noise before differentiating;
    3. :func:`differentiate` — velocities and accelerations from the smoothed positions
       (window ``smooth_window_s``, or ``DEFAULT_WINDOW_S`` if smoothing is off); recorded
       velocities that disagree with the positions (:func:`check_velocities`, e.g. a
       sign-inverted field) are reported first with a :class:`VelocityWarning`;
    4. :func:`trim_still` at ``trim_threshold`` — uses those velocities when present;
    5. :func:`shift_to_target` per ``shift_to`` — on the trimmed end points;
    6. :func:`normalize_time` — times start at 0;
    7. :func:`subsample` with ``subsample_step`` — last, so filters see the full rate.

    Parameters
    ----------
    demos : DemonstrationSet
        Demonstrations of one skill.
    config : Preprocessing, optional
        Settings; default ``Preprocessing()``.

    Returns
    -------
    DemonstrationSet
        The preprocessed demonstrations, same order, names, frames and sources.

    Raises
    ------
    DemonstrationError
        A step fails for a demonstration (e.g. smoothing without uniform sampling, or a
        demonstration that is still throughout); the message names it.
    """
    cfg = Preprocessing() if config is None else config
    window = DEFAULT_WINDOW_S if cfg.smooth_window_s is None else cfg.smooth_window_s
    if cfg.differentiate:  # the recorded velocities are replaced: say so if they were wrong
        for index, demo in enumerate(demos):
            check = check_velocities(demo)
            if check is not None and not check.consistent:
                velocity_warning(demo, check, index, "Savitzky–Golay (preprocessing)")
    result = demos
    if cfg.resample_hz is not None:
        rate = cfg.resample_hz
        result = result.map(lambda demo: resample(demo, rate))
    if cfg.smooth_window_s is not None:
        result = result.map(lambda demo: smooth(demo, window, cfg.polyorder))
    if cfg.differentiate:
        result = result.map(lambda demo: differentiate(demo, window, cfg.polyorder))
    if cfg.trim_threshold is not None:
        threshold = cfg.trim_threshold
        result = result.map(lambda demo: trim_still(demo, threshold))
    if cfg.shift_to == "mean":
        result = shift_to_target(result)
    elif cfg.shift_to == "origin":
        result = shift_to_target(result, np.zeros(result.n_dims))
    if cfg.normalize_time:
        result = result.map(normalize_time)
    if cfg.subsample_step is not None:
        result = result.map(lambda demo: subsample(demo, step=cfg.subsample_step))
    return result
