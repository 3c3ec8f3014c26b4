"""Model fits perturbed, for a check that no test depends on an optimiser's incidental
result (which another CPU's BLAS changes): ``--perturb-fits SPEC`` or
``LFD_PERTURB_FITS=SPEC`` (test/conftest.py; subprocesses through
test/perturbed_subprocesses/sitecustomize.py). ``SPEC`` is a comma-separated list of

``seed=N``
    every integer ``random_state`` that reaches :meth:`GaussianMixture.fit` (the EM and
    k-means++ seeding that SEDS, GMR, the assistance model and the plain mixtures start
    from, whatever passed it: a test, a model default, the pipeline's ``random_state``)
    is shifted by ``N``;
``maxiter=P``
    the iteration limits of SEDS's L-BFGS-B and of EM change by ``P`` percent (rounded;
    limits under 10, which tests use to force a non-converged fit, are kept);
``jitter=E``
    the samples every optimiser fits (SEDS's scaled positions and velocities, EM's
    samples) are multiplied by ``1 + E·z``, ``z`` standard normal (fixed seed).

The patches live in test/ only; production code has no test hook.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The environment variable of the specification (also how subprocesses receive it).
PERTURB_ENV = "LFD_PERTURB_FITS"
#: Iteration limits below this are kept by ``maxiter=P``.
SMALLEST_PERTURBED_LIMIT = 10


class PerturbationError(ValueError):
    """A specification that cannot be parsed."""


@dataclass(frozen=True)
class FitPerturbation:
    """What is changed; the zero values change nothing.

    Attributes
    ----------
    seed : int
        Shift of every integer EM ``random_state``.
    maxiter_percent : float
        Change of the L-BFGS-B and EM iteration limits, percent.
    jitter : float
        Relative standard deviation of the noise on the fitted samples (unitless).
    """

    seed: int = 0
    maxiter_percent: float = 0.0
    jitter: float = 0.0

    @classmethod
    def parse(cls, spec: str) -> FitPerturbation:
        """Parse ``"seed=1,maxiter=-10,jitter=1e-9"`` (any subset; "" = none).

        Raises
        ------
        PerturbationError
            An unknown key or a value that is not a number.
        """
        values: dict[str, Any] = {}
        fields = {"seed": ("seed", int), "maxiter": ("maxiter_percent", float),
                  "jitter": ("jitter", float)}
        for item in filter(None, (part.strip() for part in spec.split(","))):
            key, _, text = item.partition("=")
            if key not in fields:
                raise PerturbationError(f"{PERTURB_ENV}: unknown key {key!r} in {spec!r} "
                                        f"(known: {', '.join(fields)})")
            name, kind = fields[key]
            try:
                values[name] = kind(text)
            except ValueError:
                raise PerturbationError(f"{PERTURB_ENV}: {key} needs a {kind.__name__}, "
                                        f"got {text!r} in {spec!r}") from None
        return cls(**values)

    def __bool__(self) -> bool:
        return bool(self.seed or self.maxiter_percent or self.jitter)

    def limit(self, value: Any) -> Any:
        """An iteration limit changed by ``maxiter_percent``; small limits, and values that
        are not integers (which the model refuses), are kept."""
        if (isinstance(value, bool) or not isinstance(value, (int, np.integer))
                or value < SMALLEST_PERTURBED_LIMIT):
            return value
        return max(1, round(int(value) * (1.0 + self.maxiter_percent / 100.0)))

    def jittered(self, samples: np.ndarray, salt: int) -> np.ndarray:
        """``samples`` times ``1 + jitter·z``, shape kept (same noise for the same shape and
        salt)."""
        if not self.jitter:
            return samples
        rng = np.random.default_rng([samples.size, salt])
        return samples * (1.0 + self.jitter * rng.standard_normal(samples.shape))

    def jittered_samples(self, x: Any) -> Any:
        """EM's samples jittered; input the mixture must refuse (not a finite (N, D) array
        of numbers) is passed on unchanged, so that its error stays the mixture's own."""
        if not self.jitter:
            return x
        try:
            samples = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            return x
        if samples.ndim != 2 or not np.isfinite(samples).all():
            return x
        return self.jittered(samples, 1)


def perturb_fits(perturbation: FitPerturbation) -> None:
    """Patch :meth:`GaussianMixture.fit`, SEDS's L-BFGS-B call and SEDS's problem data for
    the rest of this process (nothing when ``perturbation`` is empty)."""
    if not perturbation:
        return
    from lfd_ros.models import gmm, seds

    original_fit: Callable[..., Any] = gmm.GaussianMixture.fit

    @functools.wraps(original_fit)
    def fit(self: gmm.GaussianMixture, x: Any) -> gmm.GaussianMixture:
        seed, limit = self.random_state, self.max_iter
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            self.random_state = int(seed) + perturbation.seed
        self.max_iter = perturbation.limit(limit)
        try:
            return original_fit(self, perturbation.jittered_samples(x))
        finally:  # the hyperparameters are the caller's again (to_dict, repr)
            self.random_state, self.max_iter = seed, limit

    original_minimize = seds.minimize

    @functools.wraps(original_minimize)
    def minimize(*args: Any, options: dict[str, Any], **kwargs: Any) -> Any:
        options = {**options, "maxiter": perturbation.limit(options["maxiter"])}
        return original_minimize(*args, options=options, **kwargs)

    original_problem = seds._Problem.__init__

    @functools.wraps(original_problem)
    def problem(self: Any, x: np.ndarray, v: np.ndarray, *args: Any, **kwargs: Any) -> None:
        original_problem(self, perturbation.jittered(x, 2), perturbation.jittered(v, 3),
                         *args, **kwargs)

    gmm.GaussianMixture.fit = fit  # type: ignore[method-assign]
    seds.minimize = minimize
    seds._Problem.__init__ = problem  # type: ignore[method-assign]
