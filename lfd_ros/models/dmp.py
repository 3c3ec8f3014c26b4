"""Discrete Dynamic Movement Primitives (DMPs), multi-DoF, fitted offline and run online.

Formulation (Ijspeert, Nakanishi, Hoffmann, Pastor & Schaal 2013, *Neural Computation* 25,
eqs. 1–4), one transformation system per dimension, all sharing one canonical system::

    τ ż = α_z (β_z (g − y) − z) + f(x)          τ ẏ = z
    τ ẋ = −α_x x / (1 + α_e ‖ỹ − y‖²)           (phase stopping, α_e = 0 by default)
    f(x) = (Σ_i ψ_i(x) w_i / Σ_i ψ_i(x)) · x · (g − y0)
    ψ_i(x) = exp(−h_i (x − c_i)²)

Defaults ``α_z = 25``, ``β_z = α_z / 4`` (critical damping), ``α_x = ln 100 ≈ 4.605`` so that
``x(τ) = 0.01``. Centres are evenly spaced in time over ``[0, τ]``,
``c_i = exp(−α_x i / (N − 1))``, and the widths follow from the overlap of neighbours, bounded
by the demonstrations' sample step ``Δt`` (``dt_``; :mod:`lfd_ros.models.bases`)::

    h_i = 4 ln(1/overlap) / (c_i² (1 − e^{−β_h})²),   β_h = α_x max(1 / (N − 1), Δt / τ)

With ``N − 1 ≤ τ / Δt`` (no more bases than samples) this is the classical rule, ``ψ_i``
falling to ``overlap`` halfway to its neighbour; with more bases than samples no basis is
narrower than the sample step, so the forcing term is interpolated smoothly between the
sample phases and the reproduction stays on its plateau up to N = 100 000 and beyond.

The reference paper (lfd-assessment, Sec. III.A, eqs. 2–5) contains typos; this module
follows the literature instead:

* eq. (3) normalises the forcing term by ``Σ w_i``; it is ``Σ ψ_i`` (Ijspeert 2013, eq. 2);
* eqs. (2) and (4) write ``k(g − d)``; the spring acts on the position: ``α_z β_z (g − y)``;
* the basis width is written ``2 μ_h²``; it is a width ``2 σ²`` (here ``1 / h_i``, the
  rule above);
* eq. (5) writes the phase term of the LWR problem as ``q_t``; it is
  ``s_t = x_t (g − y0)`` (Ijspeert 2013, eq. 10).

Degenerate amplitude. In the 2013 formulation the forcing term is scaled by ``g − y0``; a
dimension whose demonstrated displacement ``|g − y0|`` is below ``amplitude_tolerance``
times its range of motion (e.g. a joint that returns to its start) cannot be learned that
way (it comes out flat, or with huge weights that explode when the goal moves). Such a
dimension is handled explicitly: its forcing term is learned and replayed *unscaled*
(``(g − y0)`` replaced by 1) and ``amplitude_scaled_`` is False for it. The alternative
``formulation="pastor2009"`` (Hoffmann et al. 2009; Pastor et al. 2009) avoids the
degeneracy altogether: ``τ ż = K (g − y) − D z − K (g − y0) x + K f(x)``,
``f(x) = Σ ψ_i w_i / Σ ψ_i · x`` (goal-relative, no amplitude scaling).

Implementation. Both formulations are one linear spring–damper per dimension pulled to a
moving attractor ``e(t)`` (``e = g + f/K`` or ``e = g − (g − y0) x + f``). It is discretised
exactly (matrix exponential, first-order hold of ``e``; :mod:`lfd_ros.models.transformation`):
a rollout is one IIR filter run by :func:`scipy.signal.lfilter`, a control step one 2×4
matrix product (:class:`~lfd_ros.models.dmp_runner.DMPRunner`, which owns the state of an
online run: :meth:`DMP.runner`), and the phase is evaluated exactly on the demonstration's
own grid (no one-step-ahead shift). The forcing term is exactly zero once the phase has ended
(``x ≤ exp(−α_x)``, i.e. ``t ≥ τ`` without phase stopping), so nothing drifts after τ.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.data.model_inputs import ModelInputs, describe_sources, model_inputs
from lfd_ros.models.base import MotionModel
from lfd_ros.models.bases import ALPHA_X, PhaseBasis, log_phase
from lfd_ros.models.dmp_runner import TAU_RANGE, DMPRunner
from lfd_ros.models.fitting import lwr_weights, ridge_weights
from lfd_ros.models.inputs import (
    DemonstrationsLike,
    as_demonstration_set,
    check_in_range,
    check_nonnegative,
    check_positive,
    check_vector,
)
from lfd_ros.models.transformation import simulate, simulate_nonuniform, transition

FloatArray = NDArray[np.float64]

FORMULATIONS = ("ijspeert2013", "pastor2009")
REGRESSIONS = ("ridge", "lwr")
TYPE = "dmp"  # its name in the model registry (files before it said "DMP")
VERSION = 1
#: Relative tolerance on the grid step under which a time grid counts as uniform.
UNIFORM_GRID_RTOL = 1e-9


@dataclass(frozen=True)
class DMPParameters:
    """Validated, resolved hyperparameters of a :class:`DMP` (see its docstring)."""

    n_weights: int
    formulation: str
    regression: str
    regularization: float
    alpha_z: float
    beta_z: float
    alpha_x: float
    overlap: float
    alpha_goal: float
    alpha_phase_stop: float
    goal_tolerance: float
    amplitude_tolerance: float

    @property
    def stiffness(self) -> float:
        """``K = α_z β_z``."""
        return self.alpha_z * self.beta_z


class DMPHyperparameters:
    """The hyperparameters shared by :class:`DMP` and
    :class:`~lfd_ros.models.cartesian_dmp.CartesianDMP` (see :class:`DMP` for their
    meaning), stored as given, scikit-learn style."""

    def __init__(
        self,
        n_weights: int = 50,
        *,
        formulation: str = "ijspeert2013",
        regression: str = "ridge",
        regularization: float = 1e-10,
        alpha_z: float = 25.0,
        beta_z: float | None = None,
        alpha_x: float = ALPHA_X,
        overlap: float = 0.7,
        alpha_goal: float | None = None,
        alpha_phase_stop: float = 0.0,
        goal_tolerance: float = 1e-3,
        amplitude_tolerance: float = 1e-2,
    ) -> None:
        self.n_weights = n_weights
        self.formulation = formulation
        self.regression = regression
        self.regularization = regularization
        self.alpha_z = alpha_z
        self.beta_z = beta_z
        self.alpha_x = alpha_x
        self.overlap = overlap
        self.alpha_goal = alpha_goal
        self.alpha_phase_stop = alpha_phase_stop
        self.goal_tolerance = goal_tolerance
        self.amplitude_tolerance = amplitude_tolerance

    # ------------------------------------------------------------------ hyperparameters

    _PARAM_NAMES = (
        "n_weights", "formulation", "regression", "regularization", "alpha_z", "beta_z",
        "alpha_x", "overlap", "alpha_goal", "alpha_phase_stop", "goal_tolerance",
        "amplitude_tolerance",
    )

    def get_params(self) -> dict[str, Any]:
        """Hyperparameters as given to ``__init__`` (scikit-learn convention)."""
        return {name: getattr(self, name) for name in self._PARAM_NAMES}

    def json_params(self) -> dict[str, Any]:
        """:meth:`get_params` with numpy scalars as plain Python numbers (JSON-safe)."""
        return {
            key: (value.item() if isinstance(value, np.generic) else value)
            for key, value in self.get_params().items()
        }

    def __repr__(self) -> str:
        args = ", ".join(f"{key}={value!r}" for key, value in self.get_params().items())
        return f"{type(self).__name__}({args})"


class DMP(DMPHyperparameters, MotionModel):
    """Discrete DMP for any number of dimensions (Ijspeert et al. 2013).

    Parameters
    ----------
    n_weights : int
        Number of basis functions N ≥ 1 per dimension (see
        :func:`lfd_ros.models.selection.select_n_weights` to choose it by the DTW elbow).
    formulation : {"ijspeert2013", "pastor2009"}
        Forcing term scaled by ``g − y0`` (2013), or goal-relative (Hoffmann/Pastor 2009).
    regression : {"ridge", "lwr"}
        Ridge regression (global, λ > 0, Cholesky solve) or locally weighted regression
        (the reference paper's eq. 5).
    regularization : float
        Ridge λ > 0 of ``‖F − Φ w‖² / T + λ ‖w‖²`` (unused by LWR).
    alpha_z : float
        Damping gain α_z (default 25).
    beta_z : float, optional
        Spring gain β_z; default ``α_z / 4`` (critically damped).
    alpha_x : float
        Canonical-system gain; default ``ln 100 ≈ 4.605`` so ``x(τ) = 0.01``.
    overlap : float
        Activation of a basis halfway to its neighbour, in (0, 1) (halfway to a
        neighbour one sample step away once there are more bases than samples).
    alpha_goal : float, optional
        Goal filter ``τ ġ_f = α_g (g − g_f)`` used by :meth:`DMPRunner.set_goal
        <lfd_ros.models.dmp_runner.DMPRunner.set_goal>` mid-motion; default
        ``α_z / 2`` (time constant ``τ / α_g``).
    alpha_phase_stop : float
        α_e ≥ 0 of phase stopping, 1/unit²; 0 disables it.
    goal_tolerance : float
        ``done`` once the phase has ended and measured and reference positions are within
        this distance (∞-norm, units of the state) of the goal.
    amplitude_tolerance : float
        2013 formulation: dimensions with ``|g − y0| ≤ amplitude_tolerance × range`` are
        learned unscaled (see module docstring).

    Attributes
    ----------
    names_ : tuple of str
        Dimension names (D).
    weights_ : ndarray, shape (N, D)
        Weights; units of ``τ ż`` per unit of ``g − y0`` (2013) or of the state (2009).
    start_, goal_ : ndarray, shape (D,)
        Mean start and goal of the demonstrations.
    tau_ : float
        Mean demonstrated duration, s.
    dt_ : float
        Mean sample step of the demonstrations, s (default rollout step).
    amplitude_scaled_ : ndarray of bool, shape (D,)
        Whether the forcing term of each dimension is scaled by ``g − y0``.
    n_demonstrations_ : int
        Number of demonstrations fitted.
    basis_ : PhaseBasis
        The basis functions.
    velocity_source_ : str
        Where the fitting velocities came from
        (:func:`~lfd_ros.data.model_inputs.describe_sources`). Set by ``fit`` only.
    """

    def _check_params(self) -> DMPParameters:
        n = self.n_weights
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
            raise ValueError(f"n_weights must be an integer ≥ 1, got {n!r}")
        if n < 1:
            raise ValueError(f"n_weights must be at least 1, got {n}")
        if self.formulation not in FORMULATIONS:
            raise ValueError(
                f"formulation must be one of {FORMULATIONS}, got {self.formulation!r}"
            )
        if self.regression not in REGRESSIONS:
            raise ValueError(f"regression must be one of {REGRESSIONS}, got {self.regression!r}")
        alpha_z = check_positive("alpha_z", self.alpha_z)
        beta_z = alpha_z / 4.0 if self.beta_z is None else check_positive("beta_z", self.beta_z)
        alpha_goal = (
            alpha_z / 2.0 if self.alpha_goal is None
            else check_positive("alpha_goal", self.alpha_goal)
        )
        overlap = check_positive("overlap", self.overlap)
        if overlap >= 1.0:
            raise ValueError(f"overlap must be in (0, 1), got {self.overlap!r}")
        return DMPParameters(
            n_weights=int(n),
            formulation=self.formulation,
            regression=self.regression,
            regularization=check_positive("regularization", self.regularization),
            alpha_z=alpha_z,
            beta_z=beta_z,
            alpha_x=check_positive("alpha_x", self.alpha_x),
            overlap=overlap,
            alpha_goal=alpha_goal,
            alpha_phase_stop=check_nonnegative("alpha_phase_stop", self.alpha_phase_stop),
            goal_tolerance=check_positive("goal_tolerance", self.goal_tolerance),
            amplitude_tolerance=check_nonnegative(
                "amplitude_tolerance", self.amplitude_tolerance
            ),
        )

    # ------------------------------------------------------------------ fitting

    def fit(self, demonstrations: DemonstrationsLike, positions: ArrayLike | None = None) -> DMP:
        """Learn the weights from one or several demonstrations of one skill.

        Parameters
        ----------
        demonstrations : Demonstration, DemonstrationSet, sequence of Demonstration, or
            array_like of shape (T,)
            The demonstrations; or the sample times (s) when ``positions`` is given.
        positions : array_like, shape (T, D), optional
            Positions for raw-array input ``fit(times, positions)``.

        Each demonstration's time runs from its first sample; τ is its duration, y0 and g
        its first and last positions. Velocities and accelerations are the
        demonstration's own when present, else second-order finite differences. The
        forcing target is ``f_t = τ² ÿ + α_z τ ẏ − α_z β_z (g − y)`` (2013; eq. 4 of the
        paper with its typo fixed), divided by the amplitude, regressed on
        ``x_t ψ̄(x_t)`` over all samples of all demonstrations before their end.

        Returns
        -------
        DMP
            ``self``, fitted.

        Raises
        ------
        ValueError
            Bad hyperparameter (named), or invalid demonstrations
            (:class:`~lfd_ros.errors.DemonstrationError`: empty, NaN/inf, shapes...).
        """
        params = self._check_params()
        demos = as_demonstration_set(demonstrations, positions)
        count = len(demos)
        tau = sum(demo.duration for demo in demos) / count
        dt = sum(demo.duration / (demo.n_samples - 1) for demo in demos) / count
        basis = _basis(params, dt, tau)
        scaled = self._amplitude_scaled(demos, params)
        phases, targets, inputs = [], [], []
        for index, demo in enumerate(demos):
            # the velocity policy every model shares, with the shortest Savitzky–Golay window
            # (fourth-order central differences): the forcing term needs the accelerations
            prepared = model_inputs(demo, index=index, window_s=None)
            lx, target = self._forcing_targets(demo, prepared, basis, scaled, params)
            phases.append(lx)
            targets.append(target)
            inputs.append(prepared)
        lx_all = np.concatenate(phases)
        target_all = np.concatenate(targets)
        if params.regression == "ridge":
            weights = ridge_weights(basis, lx_all, target_all, params.regularization)
        else:
            weights = lwr_weights(basis, lx_all, target_all)
        self._set_fitted(
            params,
            basis=basis,
            names=demos.names,
            weights=weights,
            start=sum(demo.start for demo in demos) / count,
            goal=sum(demo.goal for demo in demos) / count,
            tau=tau,
            dt=dt,
            scaled=scaled,
            n_demonstrations=len(demos),
        )
        self.velocity_source_ = describe_sources(inputs)
        return self

    @staticmethod
    def _amplitude_scaled(demos: DemonstrationSet, params: DMPParameters) -> NDArray[np.bool_]:
        if params.formulation != "ijspeert2013":
            return np.zeros(demos.n_dims, dtype=bool)
        scaled = np.ones(demos.n_dims, dtype=bool)
        for demo in demos:
            columns = np.ascontiguousarray(demo.positions.T)  # fast reductions
            extent = columns.max(axis=1) - columns.min(axis=1)
            displacement = np.abs(demo.goal - demo.start)
            scaled &= (displacement > params.amplitude_tolerance * extent) & (extent > 0.0)
        return scaled

    @staticmethod
    def _forcing_targets(
        demo: Demonstration,
        prepared: ModelInputs,
        basis: PhaseBasis,
        scaled: NDArray[np.bool_],
        params: DMPParameters,
    ) -> tuple[FloatArray, FloatArray]:
        """Log-phases (T',) and regression targets (T', D) of the samples before the end."""
        times = demo.times - demo.times[0]
        tau = demo.duration
        velocities, accelerations = prepared.derivatives
        lx = log_phase(times, tau, params.alpha_x)
        n = int(np.count_nonzero(basis.is_active(lx)))  # times increase: a prefix
        lx = lx[:n]
        g, y0 = demo.goal, demo.start
        k = params.stiffness
        # Demonstrated forcing in units of τ ż: τ² ÿ + D τ ẏ − K (g − y).
        forcing = accelerations[:n] * (tau * tau)
        forcing += velocities[:n] * (params.alpha_z * tau)
        forcing += demo.positions[:n] * k
        forcing -= k * g
        if params.formulation == "ijspeert2013":
            forcing /= np.where(scaled, g - y0, 1.0)
            return lx, forcing
        # Pastor 2009: τ ż = K(g − y) − D z − K(g − y0) x + K f  ⇒  f = forcing/K + (g − y0) x.
        forcing /= k
        forcing += np.exp(lx)[:, None] * (g - y0)
        return lx, forcing

    def _set_fitted(
        self,
        params: DMPParameters,
        *,
        basis: PhaseBasis | None = None,
        names: tuple[str, ...],
        weights: FloatArray,
        start: FloatArray,
        goal: FloatArray,
        tau: float,
        dt: float,
        scaled: NDArray[np.bool_],
        n_demonstrations: int,
    ) -> None:
        self.params_ = params
        self.basis_ = basis or _basis(params, float(dt), float(tau))
        self.names_ = tuple(names)
        self.weights_ = np.array(weights, dtype=np.float64)
        self.start_ = np.array(start, dtype=np.float64)
        self.goal_ = np.array(goal, dtype=np.float64)
        self.tau_ = float(tau)
        self.dt_ = float(dt)
        self.amplitude_scaled_ = np.array(scaled, dtype=bool)
        self.n_demonstrations_ = int(n_demonstrations)

    def _check_fitted(self) -> None:
        if not hasattr(self, "weights_"):
            raise ValueError(f"this {type(self).__name__} is not fitted: call fit() or from_dict()")

    # ------------------------------------------------------------------ open loop

    def effective_weights(self, start: FloatArray, goal: FloatArray) -> FloatArray:
        """Weights W', shape (N, D), of the attractor ``e = g + x Σ ψ̄_i W'_i`` for this
        start y0 (D,) and goal g (D,): ``W (g − y0) / K`` (2013) or ``W + y0 − g`` (2009)."""
        p = self.params_
        if p.formulation == "ijspeert2013":
            amplitude = np.where(self.amplitude_scaled_, goal - start, 1.0)
            return self.weights_ * (amplitude / p.stiffness)
        return self.weights_ + (start - goal)

    def forcing(
        self, phase: ArrayLike, *, start: ArrayLike | None = None, goal: ArrayLike | None = None
    ) -> FloatArray:
        """Forcing term f(x), shape (T, D), exactly 0 for ``x ≤ exp(−α_x)``.

        Parameters
        ----------
        phase : array_like, shape (T,)
            Phase values x in (0, 1].
        start, goal : array_like, shape (D,), optional
            y0 and g (default the fitted ones).

        Returns
        -------
        ndarray, shape (T, D)
            2013: ``Σψ̄w · x · (g − y0)`` in units of ``τ ż``; 2009: ``Σψ̄w · x``
            (state units).
        """
        self._check_fitted()
        x = np.asarray(phase, dtype=np.float64).reshape(-1)
        if x.size and not (np.isfinite(x).all() and (x > 0).all()):
            raise ValueError("phase must hold finite values > 0")
        y0 = self.start_ if start is None else check_vector("start", start, self.n_dims)
        g = self.goal_ if goal is None else check_vector("goal", goal, self.n_dims)
        if self.params_.formulation == "ijspeert2013":
            weights = self.weights_ * np.where(self.amplitude_scaled_, g - y0, 1.0)
        else:
            weights = self.weights_
        return self.basis_.shape_function(np.log(x), weights)

    def rollout(
        self,
        times: ArrayLike | None = None,
        *,
        dt: float | None = None,
        duration: float | None = None,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        tau: float | None = None,
        start_velocity: ArrayLike | None = None,
    ) -> Demonstration:
        """Open-loop reproduction, exact on the given grid.

        Parameters
        ----------
        times : array_like, shape (T,), optional
            Times since the start of the motion, s, increasing from 0 (e.g.
            ``demo.times - demo.times[0]``). Default ``0, dt, …`` up to ``duration``.
        dt : float, optional
            Step of the default grid, s (default ``dt_``).
        duration : float, optional
            End of the default grid, s (default τ).
        start, goal : array_like, shape (D,), optional
            y0 and g (default ``start_``, ``goal_``).
        tau : float, optional
            Temporal scaling τ > 0, s (default ``tau_``).
        start_velocity : array_like, shape (D,), optional
            ẏ(0) (default 0).

        Returns
        -------
        Demonstration
            ``times`` (T,), ``positions``, ``velocities`` and ``accelerations`` (T, D).
        """
        self._check_fitted()
        tau = self.tau_ if tau is None else check_positive("tau", tau)
        grid = self._grid(times, dt, duration, tau)
        y0 = self.start_ if start is None else check_vector("start", start, self.n_dims)
        g = self.goal_ if goal is None else check_vector("goal", goal, self.n_dims)
        v0 = (
            np.zeros(self.n_dims) if start_velocity is None
            else check_vector("start_velocity", start_velocity, self.n_dims)
        )
        p = self.params_
        lx = log_phase(grid, tau, p.alpha_x)
        attractor = self.basis_.shape_function(lx, self.effective_weights(y0, g))
        attractor += g
        if grid.size == 1:
            y, v = y0[None, :].copy(), v0[None, :].copy()
            a = (p.stiffness * (attractor - y) - p.alpha_z * tau * v) / (tau * tau)
        else:
            fine, keep = self._refined(grid, tau)
            if fine is not grid:
                attractor = self.basis_.shape_function(
                    log_phase(fine, tau, p.alpha_x), self.effective_weights(y0, g)
                )
                attractor += g
            steps = np.diff(fine)
            h = (fine[-1] - fine[0]) / (fine.size - 1)
            if np.ptp(steps) <= UNIFORM_GRID_RTOL * h:
                y, v, a = simulate(attractor, y0, v0, transition(h, tau, p.alpha_z, p.beta_z))
            else:
                y, v, a = simulate_nonuniform(attractor, y0, v0, fine, tau, p.alpha_z, p.beta_z)
            y, v, a = y[keep], v[keep], a[keep]
        return Demonstration(
            times=grid, positions=y, names=self.names_, velocities=v, accelerations=a,
            label="DMP rollout",
        )

    def _refined(self, grid: FloatArray, tau: float) -> tuple[FloatArray, slice | FloatArray]:
        """Grid with every step split into internal steps no longer than the
        demonstration's sample step (in phase time), and where the requested samples are.

        The attractor is held first order between internal steps; on grids coarser than
        the demonstration that keeps the rollout as accurate as on the demonstration's."""
        steps = np.diff(grid)
        finest = self.dt_ * tau / self.tau_
        counts = np.maximum(1, np.ceil(steps / finest * (1.0 - 1e-9))).astype(np.intp)
        if (counts == 1).all():
            return grid, slice(None)
        if (counts == counts[0]).all() and np.ptp(steps) <= UNIFORM_GRID_RTOL * steps[0]:
            m = int(counts[0])
            fine = grid[0] + np.arange((grid.size - 1) * m + 1) * ((grid[-1] - grid[0]) / (
                (grid.size - 1) * m))
            return fine, slice(None, None, m)
        ends = np.concatenate([[0], np.cumsum(counts)])
        interval = np.repeat(np.arange(steps.size), counts)
        fraction = (np.arange(ends[-1]) - ends[interval]) / counts[interval]
        fine = np.concatenate([grid[interval] + fraction * steps[interval], grid[-1:]])
        return fine, ends

    def _grid(
        self, times: ArrayLike | None, dt: float | None, duration: float | None, tau: float
    ) -> FloatArray:
        if times is not None:
            if dt is not None or duration is not None:
                raise ValueError("times: give either times or dt/duration, not both")
            grid = np.asarray(times, dtype=np.float64)
            if grid.ndim != 1 or grid.size == 0:
                raise ValueError(f"times must be a non-empty 1-D array, got shape {grid.shape}")
            if not np.isfinite(grid).all():
                raise ValueError("times has a NaN or inf value")
            if grid[0] != 0.0:
                raise ValueError(f"times must start at 0 (motion start), got {grid[0]}")
            if (np.diff(grid) <= 0).any():
                raise ValueError("times must be strictly increasing")
            return grid
        step = self.dt_ if dt is None else check_positive("dt", dt)
        end = tau if duration is None else check_nonnegative("duration", duration)
        n = round(end / step)
        if n > 50_000_000:
            raise ValueError(f"duration / dt = {end / step:.3g} steps is too many")
        return np.arange(n + 1) * step

    # ------------------------------------------------------------------ online

    @property
    def goal(self) -> FloatArray:
        """The demonstrated goal ``goal_``, shape (D,) (a copy; a run's goal is its
        runner's)."""
        self._check_fitted()
        return self.goal_.copy()

    def runner(self) -> DMPRunner:
        """A fresh online run of this DMP (:class:`~lfd_ros.models.dmp_runner.DMPRunner`);
        running it leaves the model unchanged.

        Raises
        ------
        ValueError
            The DMP is not fitted.
        """
        return DMPRunner(self)

    # ------------------------------------------------------------------ serialization

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: type, version, hyperparameters, fitted arrays as lists."""
        self._check_fitted()
        return {
            "type": TYPE,
            "version": VERSION,
            "hyperparameters": self.json_params(),
            "names": list(self.names_),
            "weights": self.weights_.tolist(),
            "start": self.start_.tolist(),
            "goal": self.goal_.tolist(),
            "tau": self.tau_,
            "dt": self.dt_,
            "amplitude_scaled": self.amplitude_scaled_.tolist(),
            "n_demonstrations": self.n_demonstrations_,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DMP:
        """Inverse of :meth:`to_dict`.

        Raises
        ------
        ValueError
            Missing or invalid field, named in the message.
        """
        if not isinstance(data, dict):
            raise ValueError(f"DMP data must be a dict, got {type(data).__name__}")
        _require(data, "type")
        if data["type"] != TYPE:
            raise ValueError(f"type: expected {TYPE!r}, got {data['type']!r}")
        _require(data, "version")
        if data["version"] != VERSION:
            raise ValueError(f"version: expected {VERSION}, got {data['version']!r}")
        hyper = _require(data, "hyperparameters")
        if not isinstance(hyper, dict):
            raise ValueError("hyperparameters: must be a dict")
        unknown = set(hyper) - set(cls._PARAM_NAMES)
        if unknown:
            raise ValueError(f"hyperparameters: unknown keys {sorted(unknown)}")
        model = cls(**hyper)
        try:
            params = model._check_params()
        except ValueError as error:
            raise ValueError(f"hyperparameters: {error}") from error
        names = _require(data, "names")
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise ValueError("names: must be a non-empty list of strings")
        d = len(names)
        weights = np.asarray(_require(data, "weights"), dtype=np.float64)
        if weights.shape != (params.n_weights, d):
            raise ValueError(
                f"weights: expected shape ({params.n_weights}, {d}), got {weights.shape}"
            )
        if not np.isfinite(weights).all():
            raise ValueError("weights: has a NaN or inf value")
        scaled = _require(data, "amplitude_scaled")
        if not isinstance(scaled, list) or len(scaled) != d:
            raise ValueError(f"amplitude_scaled: must be a list of {d} booleans")
        n_demos = _require(data, "n_demonstrations")
        if isinstance(n_demos, bool) or not isinstance(n_demos, int) or n_demos < 1:
            raise ValueError(f"n_demonstrations: must be an integer ≥ 1, got {n_demos!r}")
        model._set_fitted(
            params,
            names=tuple(names),
            weights=weights,
            start=check_vector("start", _require(data, "start"), d),
            goal=check_vector("goal", _require(data, "goal"), d),
            tau=check_in_range("tau", _require(data, "tau"), *TAU_RANGE, "s"),
            dt=check_positive("dt", _require(data, "dt")),
            scaled=np.array([bool(s) for s in scaled]),
            n_demonstrations=n_demos,
        )
        return model


def _basis(params: DMPParameters, dt: float, tau: float) -> PhaseBasis:
    """The bases of a DMP fitted on samples ``dt`` apart over a duration ``tau``: no basis
    narrower in time than the sample step (``min_step = dt / tau``)."""
    return PhaseBasis(
        params.n_weights, params.alpha_x, params.overlap, min_step=min(1.0, dt / tau)
    )


def _require(data: dict[str, Any], key: str) -> Any:
    if key not in data:
        raise ValueError(f"{key}: missing field")
    return data[key]
