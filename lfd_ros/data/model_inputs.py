"""Demonstrations turned into model inputs, with one velocity policy for every model.

Every model (DMP, Cartesian DMP, SEDS, GMR) fits on positions ``y`` (T, D), velocities
``ẏ`` (T, D) in units/s and, for the DMPs, accelerations ``ÿ`` (T, D) in units/s², on the
demonstration's own times (T,) in s. :func:`model_inputs` computes them for one
demonstration and :func:`model_inputs_set` for a set; both record which velocity source
was used, and :func:`describe_sources` turns that into the short ``velocity_source_``
string the fitted models expose.

Velocity policy, per demonstration (the first branch that applies):

1. ``"recorded"`` — ``demo.velocities`` when present **and consistent** with the positions
   (:func:`~lfd_ros.data.preprocessing.check_velocities`: cosine similarity ≥
   ``MIN_VELOCITY_COSINE`` and magnitude ratio in ``VELOCITY_RATIO_RANGE`` between the
   integrated velocities and the displacements). Inconsistent ones (a sign-inverted
   ``JointState.velocity`` field, wrong units) are reported with a
   :class:`~lfd_ros.errors.VelocityWarning` naming the demonstration and the
   measured cosine, and replaced by the next branches;
2. ``"savitzky_golay"`` — uniformly sampled demonstrations (``UNIFORM_RTOL``): the
   Savitzky–Golay derivatives of :func:`~lfd_ros.data.preprocessing.savgol_derivatives`
   (least-squares polynomial of degree ``polyorder`` over ``window_s`` seconds).
   ``window_s=None`` asks for the shortest window, 5 samples with a quartic: the
   polynomial then interpolates, and the filter is exactly the fourth-order central
   differences ``(y₋₂ − 8y₋₁ + 8y₊₁ − y₊₂)/12h`` and
   ``(−y₋₂ + 16y₋₁ − 30y + 16y₊₁ − y₊₂)/12h²`` (one-sided 5-point stencils at the ends),
   computed in closed form. The DMPs use it: they reproduce their (noise-free)
   demonstration sample by sample, which a smoothing window would bias;
3. ``"gradient"`` — otherwise (non-uniform times, or fewer samples than the smallest
   Savitzky–Golay window, ``savgol_min_samples(polyorder)``, or 5):
   second-order finite differences over the actual times (``numpy.gradient``), and the
   three-point second difference for accelerations.

Accelerations follow the velocities: the recorded ones are kept only with recorded
velocities (consistent) or without any recorded velocities; with recorded velocities they
are otherwise ``d ẏ / dt`` (``numpy.gradient`` over the times); estimated velocities come
with the same estimator's second derivative.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet, FloatArray
from lfd_ros.data.preprocessing import (
    DEFAULT_WINDOW_S,
    VelocityCheck,
    check_velocities,
    is_uniform,
    savgol_derivatives,
    savgol_min_samples,
    velocity_warning,
)

__all__ = [
    "GRADIENT",
    "RECORDED",
    "SAVITZKY_GOLAY",
    "ModelInputs",
    "describe_sources",
    "model_inputs",
    "model_inputs_set",
    "stencil_derivatives",
]

#: Velocity sources of :class:`ModelInputs`.
RECORDED = "recorded"
SAVITZKY_GOLAY = "savitzky_golay"
GRADIENT = "gradient"

#: Samples of the shortest Savitzky–Golay window (``window_s=None``).
_STENCIL_SAMPLES = 5


@dataclass(frozen=True, eq=False)
class ModelInputs:
    """What a model fits on, for one demonstration.

    Attributes
    ----------
    times : ndarray, shape (T,)
        The demonstration's times, s.
    positions : ndarray, shape (T, D)
    velocities : ndarray, shape (T, D)
        Units/s, from ``velocity_source``.
    accelerations : ndarray, shape (T, D) or None
        Units/s² (None when not asked for).
    velocity_source : {"recorded", "savitzky_golay", "gradient"}
    check : VelocityCheck or None
        Consistency of the recorded velocities (None when the demonstration has none).
    label : str
        The demonstration's label.
    """

    times: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray | None
    velocity_source: str
    check: VelocityCheck | None
    label: str

    @property
    def replaced(self) -> bool:
        """Whether recorded velocities were present but rejected as inconsistent."""
        return self.check is not None and not self.check.consistent

    @property
    def derivatives(self) -> tuple[FloatArray, FloatArray]:
        """``(velocities, accelerations)``; ValueError if accelerations were not computed."""
        if self.accelerations is None:
            raise ValueError(f"{self.label}: accelerations were not computed")
        return self.velocities, self.accelerations


def model_inputs(
    demo: Demonstration,
    *,
    index: int | None = None,
    window_s: float | None = DEFAULT_WINDOW_S,
    polyorder: int = 3,
    accelerations: bool = True,
) -> ModelInputs:
    """Positions, velocities and accelerations of ``demo`` by the velocity policy.

    Parameters
    ----------
    demo : Demonstration
    index : int, optional
        Position of ``demo`` in its set, for the warning about inconsistent velocities.
    window_s : float or None
        Savitzky–Golay window, s (> 0); None: the shortest, 5 samples with a quartic
        (fourth-order central differences; module docstring).
    polyorder : int
        Savitzky–Golay degree (≥ 2) when ``window_s`` is given.
    accelerations : bool
        Also compute accelerations (the DS models need velocities only).

    Returns
    -------
    ModelInputs

    Warns
    -----
    VelocityWarning
        The recorded velocities disagree with the positions; estimates are used.

    Raises
    ------
    DemonstrationError
        A bad ``window_s`` or ``polyorder``.
    """
    check = check_velocities(demo)
    if check is not None and check.consistent:
        velocities = demo.velocities
        assert velocities is not None  # check_velocities returned a check
        accel = None
        if accelerations:
            accel = demo.accelerations
            if accel is None:
                accel = (np.gradient(velocities, demo.times, axis=0,
                                     edge_order=2 if demo.n_samples >= 3 else 1)
                         if demo.n_samples >= 2 else np.zeros_like(velocities))
        return ModelInputs(demo.times, demo.positions, velocities, accel, RECORDED, check,
                           demo.label)
    source, velocities, accel = _estimate(demo, window_s, polyorder, accelerations)
    if check is not None:
        velocity_warning(demo, check, index, source)
    elif accelerations and demo.accelerations is not None:
        accel = demo.accelerations  # recorded accelerations without recorded velocities
    return ModelInputs(demo.times, demo.positions, velocities, accel, source, check,
                       demo.label)


def model_inputs_set(
    demos: DemonstrationSet | Iterable[Demonstration],
    *,
    window_s: float | None = DEFAULT_WINDOW_S,
    polyorder: int = 3,
    accelerations: bool = True,
) -> tuple[list[ModelInputs], str]:
    """:func:`model_inputs` of every demonstration, and :func:`describe_sources` of them."""
    items = [model_inputs(demo, index=i, window_s=window_s, polyorder=polyorder,
                          accelerations=accelerations) for i, demo in enumerate(demos)]
    return items, describe_sources(items)


def describe_sources(items: Iterable[ModelInputs]) -> str:
    """Short summary of the velocity sources of a set, for ``velocity_source_``.

    ``"recorded"``, ``"savitzky_golay"`` or ``"gradient"`` when every demonstration used
    the same; ``"recorded (2 of 5 replaced by savitzky_golay: inconsistent with the
    positions)"`` when every demonstration had recorded velocities and some were rejected;
    otherwise the sources with their counts, e.g.
    ``"savitzky_golay (3 of 5), gradient (2 of 5)"``.
    """
    items = list(items)
    n = len(items)
    replaced = [item for item in items if item.replaced]
    if replaced and all(item.check is not None for item in items):
        by = "/".join(sorted({item.velocity_source for item in replaced}))
        return (f"{RECORDED} ({len(replaced)} of {n} replaced by {by}: inconsistent with the "
                f"positions)")
    counts = Counter(item.velocity_source for item in items)
    if len(counts) == 1:
        return next(iter(counts))
    return ", ".join(f"{source} ({count} of {n})" for source, count in counts.items())


def _estimate(
    demo: Demonstration, window_s: float | None, polyorder: int, accelerations: bool
) -> tuple[str, FloatArray, FloatArray | None]:
    """Branches 2 and 3 of the policy: (source, velocities, accelerations or None)."""
    n = demo.n_samples
    if n >= _STENCIL_SAMPLES and is_uniform(demo):
        if window_s is None:
            velocities, accel = stencil_derivatives(demo.positions, demo.duration / (n - 1))
            return SAVITZKY_GOLAY, velocities, accel if accelerations else None
        if not isinstance(polyorder, int) or n >= savgol_min_samples(polyorder):
            derivs = savgol_derivatives(demo, window_s, polyorder,
                                        (1, 2) if accelerations else (1,))
            return SAVITZKY_GOLAY, derivs[0], derivs[1] if accelerations else None
    velocities = np.gradient(demo.positions, demo.times, axis=0, edge_order=2 if n >= 3 else 1)
    if not accelerations:
        return GRADIENT, velocities, None
    if n < 3:
        return GRADIENT, velocities, np.zeros_like(velocities)
    return GRADIENT, velocities, _second_difference(demo.times, demo.positions)


def stencil_derivatives(y: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
    """Savitzky–Golay with the shortest window (5 samples, quartic), in closed form.

    Inside: ``ẏ = (y₋₂ − 8y₋₁ + 8y₊₁ − y₊₂)/12h`` and
    ``ÿ = (−y₋₂ + 16y₋₁ − 30y + 16y₊₁ − y₊₂)/12h²``; the first and last two samples use
    the derivatives of the quartic through the first or last five (as
    ``savgol_filter(y, 5, 4, mode="interp")``). ``y`` (T, D) with T ≥ 5, step ``h`` s;
    returns two (T, D) arrays.
    """
    velocities = np.empty_like(y)
    accelerations = np.empty_like(y)
    outer = y[4:] - y[:-4]
    inner = y[3:-1] - y[1:-3]
    velocities[2:-2] = (8.0 * inner - outer) / (12.0 * h)
    accelerations[2:-2] = (
        16.0 * (y[3:-1] + y[1:-3]) - 30.0 * y[2:-2] - (y[4:] + y[:-4])
    ) / (12.0 * h * h)
    head, tail = y[:5], y[-1:-6:-1]  # the first five, and the last five from the end
    for rows, sign, first, second in ((head, 1.0, 0, 1), (tail, -1.0, -1, -2)):
        velocities[first] = sign * (_D1_END @ rows) / (12.0 * h)
        velocities[second] = sign * (_D1_NEXT @ rows) / (12.0 * h)
        accelerations[first] = (_D2_END @ rows) / (12.0 * h * h)
        accelerations[second] = (_D2_NEXT @ rows) / (12.0 * h * h)
    return velocities, accelerations


# Derivatives of the quartic through y₀ … y₄ (unit step) at samples 0 and 1, times 12.
_D1_END = np.array([-25.0, 48.0, -36.0, 16.0, -3.0])
_D1_NEXT = np.array([-3.0, -10.0, 18.0, -6.0, 1.0])
_D2_END = np.array([35.0, -104.0, 114.0, -56.0, 11.0])
_D2_NEXT = np.array([11.0, -20.0, 6.0, 4.0, -1.0])


def _second_difference(times: FloatArray, positions: FloatArray) -> FloatArray:
    """Three-point second derivative on any grid (T ≥ 3), ends extrapolated linearly:
    ``ÿ_i = 2 [(y₊ − y)/h₊ − (y − y₋)/h₋] / (h₊ + h₋)``."""
    steps = np.diff(times)[:, None]
    slopes = np.diff(positions, axis=0) / steps
    accelerations = np.empty_like(positions)
    accelerations[1:-1] = 2.0 * np.diff(slopes, axis=0) / (steps[1:] + steps[:-1])
    if positions.shape[0] >= 4:
        accelerations[0] = 2.0 * accelerations[1] - accelerations[2]
        accelerations[-1] = 2.0 * accelerations[-2] - accelerations[-3]
    else:
        accelerations[0] = accelerations[-1] = accelerations[1]
    return accelerations
