"""Discrete Dynamic Movement Primitives (DMPs), multi-DoF, fitted offline and run online.

Formulation (Ijspeert, Nakanishi, Hoffmann, Pastor & Schaal 2013, *Neural Computation* 25,
eqs. 1–4), one transformation system per dimension, all sharing one canonical system::

    τ ż = α_z (β_z (g − y) − z) + f(x)          τ ẏ = z
    τ ẋ = −α_x x / (1 + α_e ‖ỹ − y‖²)           (phase stopping, α_e = 0 by default)
    f(x) = (Σ_i ψ_i(x) w_i / Σ_i ψ_i(x)) · x · (g − y0)
    ψ_i(x) = exp(−h_i (x − c_i)²)

Defaults ``α_z = 25``, ``β_z = α_z / 4`` (critical damping), ``α_x = ln 100 ≈ 4.605`` so that
``x(τ) = 0.01``. Centres are evenly spaced in time over ``[0, τ]`` and widths follow from the
overlap of neighbours (:mod:`lfd_ros.models.bases`).

The reference paper (lfd-assessment, Sec. III.A, eqs. 2–5) contains typos; this module
follows the literature instead:

* eq. (3) normalises the forcing term by ``Σ w_i``; it is ``Σ ψ_i`` (Ijspeert 2013, eq. 2);
* eqs. (2) and (4) write ``k(g − d)``; the spring acts on the position: ``α_z β_z (g − y)``;
* the basis width is written ``2 μ_h²``; it is a width ``2 σ²`` (here ``1 / h_i``);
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
matrix product, and the phase is evaluated exactly on the demonstration's own grid (no
one-step-ahead shift). The forcing term is exactly zero once the phase has ended
(``x ≤ exp(−α_x)``, i.e. ``t ≥ τ`` without phase stopping), so nothing drifts after τ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.models.base import MotionModel, StepResult
from lfd_ros.models.bases import ALPHA_X, PhaseBasis, log_phase
from lfd_ros.models.fitting import lwr_weights, ridge_weights
from lfd_ros.models.inputs import (
    DemonstrationsLike,
    as_demonstration_set,
    check_in_range,
    check_nonnegative,
    check_positive,
    check_vector,
    derivatives,
)
from lfd_ros.models.transformation import simulate, simulate_nonuniform, transition

FloatArray = NDArray[np.float64]

FORMULATIONS = ("ijspeert2013", "pastor2009")
REGRESSIONS = ("ridge", "lwr")
TYPE = "DMP"
VERSION = 1
#: Temporal scaling τ a model may run with, s: shorter is not a motion a robot can make
#: (τ → 0 makes every step divide by it), longer is not one anybody waits for.
TAU_RANGE = (1e-3, 1e4)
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
        self._started = False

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
        Activation of a basis halfway to its neighbour, in (0, 1).
    alpha_goal : float, optional
        Goal filter ``τ ġ_f = α_g (g − g_f)`` used by :meth:`set_goal` mid-motion; default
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
        basis = PhaseBasis(params.n_weights, params.alpha_x, params.overlap)
        scaled = self._amplitude_scaled(demos, params)
        phases, targets = [], []
        for demo in demos:
            lx, target = self._forcing_targets(demo, basis, scaled, params)
            phases.append(lx)
            targets.append(target)
        lx_all = np.concatenate(phases)
        target_all = np.concatenate(targets)
        if params.regression == "ridge":
            weights = ridge_weights(basis, lx_all, target_all, params.regularization)
        else:
            weights = lwr_weights(basis, lx_all, target_all)
        count = len(demos)
        self._set_fitted(
            params,
            basis=basis,
            names=demos.names,
            weights=weights,
            start=sum(demo.start for demo in demos) / count,
            goal=sum(demo.goal for demo in demos) / count,
            tau=sum(demo.duration for demo in demos) / count,
            dt=sum(demo.duration / (demo.n_samples - 1) for demo in demos) / count,
            scaled=scaled,
            n_demonstrations=len(demos),
        )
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
        basis: PhaseBasis,
        scaled: NDArray[np.bool_],
        params: DMPParameters,
    ) -> tuple[FloatArray, FloatArray]:
        """Log-phases (T',) and regression targets (T', D) of the samples before the end."""
        times = demo.times - demo.times[0]
        tau = demo.duration
        velocities, accelerations = derivatives(demo)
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
        self.basis_ = basis or PhaseBasis(params.n_weights, params.alpha_x, params.overlap)
        self.names_ = tuple(names)
        self.weights_ = np.array(weights, dtype=np.float64)
        self.start_ = np.array(start, dtype=np.float64)
        self.goal_ = np.array(goal, dtype=np.float64)
        self.tau_ = float(tau)
        self.dt_ = float(dt)
        self.amplitude_scaled_ = np.array(scaled, dtype=bool)
        self.n_demonstrations_ = int(n_demonstrations)
        self._prepare_online()

    def _check_fitted(self) -> None:
        if not hasattr(self, "weights_"):
            raise ValueError(f"this {type(self).__name__} is not fitted: call fit() or from_dict()")

    # ------------------------------------------------------------------ open loop

    def _effective_weights(self, start: FloatArray, goal: FloatArray) -> FloatArray:
        """Weights W' with attractor ``e = g + x Σ ψ̄_i W'_i`` for this start and goal."""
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
            Temporal scaling τ > 0, s (default :attr:`tau`, itself ``tau_`` unless set).
        start_velocity : array_like, shape (D,), optional
            ẏ(0) (default 0).

        Returns
        -------
        Demonstration
            ``times`` (T,), ``positions``, ``velocities`` and ``accelerations`` (T, D).
        """
        self._check_fitted()
        tau = self._tau if tau is None else check_positive("tau", tau)
        grid = self._grid(times, dt, duration, tau)
        y0 = self.start_ if start is None else check_vector("start", start, self.n_dims)
        g = self.goal_ if goal is None else check_vector("goal", goal, self.n_dims)
        v0 = (
            np.zeros(self.n_dims) if start_velocity is None
            else check_vector("start_velocity", start_velocity, self.n_dims)
        )
        p = self.params_
        lx = log_phase(grid, tau, p.alpha_x)
        attractor = self.basis_.shape_function(lx, self._effective_weights(y0, g))
        attractor += g
        if grid.size == 1:
            y, v = y0[None, :].copy(), v0[None, :].copy()
            a = (p.stiffness * (attractor - y) - p.alpha_z * tau * v) / (tau * tau)
        else:
            fine, keep = self._refined(grid, tau)
            if fine is not grid:
                attractor = self.basis_.shape_function(
                    log_phase(fine, tau, p.alpha_x), self._effective_weights(y0, g)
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
    #
    # The run state lives in one buffer (6, D) so that a tick is one 2×6 matrix product:
    # rows y, ẏ, g_f(k), r(k), g_f(k+1), r(k+1), with the attractor e = g_f + c r where
    # r = Σ_i ψ_i W'_i (un-normalised window sum) and c = x / Σ_i ψ_i. The matrix is
    # [Φ | G0 | c_k G0 | G1 | c_{k+1} G1]; only its two c-columns change per tick.

    def _prepare_online(self) -> None:
        """Precompute everything :meth:`step` needs; reset the run state."""
        d = self.n_dims
        basis = self.basis_
        n = basis.n_window
        self._tau = self.tau_
        self._goal = self.goal_.copy()
        self._filtered_goal = self.goal_.copy()
        self._y0 = self.start_.copy()
        self._buffer = np.zeros((6, d))
        self._weights_raw = np.ones((basis.n_bases, d + 1))  # [W | 1]
        self._weights_raw[:, :-1] = self.weights_
        self._weights_aug = self._weights_raw.copy()  # [W' | 1] for the current goal
        self._window_change = np.zeros(d + 1)  # per-tick change of W' while g_f moves
        # lψ_k = −κ(u ρ_k − 1)² = A_k + δ B_k + δ² C_k, u = 1 + δ = x / c_nearest and
        # ρ_k = e^{kβ} for the offsets k = −(n−1) … n−1 (no cancellation for large κ).
        rho = np.exp(basis.spacing * np.arange(-(n - 1), n))
        kappa = basis.kappa
        self._log_table = np.column_stack(
            [-kappa * (rho - 1.0) ** 2, -2.0 * kappa * rho * (rho - 1.0), -kappa * rho * rho]
        )  # (2n − 1, 3)
        self._shape = (d,)
        self._multiplicative = self.params_.formulation == "ijspeert2013"
        self._parity = 1
        self._coefficients = np.ones(3)
        self._spacing = basis.spacing
        self._inv_spacing = 1.0 / basis.spacing
        self._half_window = basis.half_window
        self._n_window = n
        self._last_start = basis.n_bases - n
        self._last_index = basis.n_bases - 1
        self._lx_active = basis.log_end * (1.0 - 1e-9)
        self._alpha_e = self.params_.alpha_phase_stop
        self._step_dt = -1.0
        self._goal_gap = 0.0
        self._log_phase = 0.0
        self._scale_prev = 0.0
        self._started = False
        self._refresh_weights()

    def _refresh_weights(self) -> None:
        self._weights_aug[:, :-1] = self._effective_weights(self._y0, self._filtered_goal)

    def _substep_count(self, h: float) -> int:
        """Internal steps per step of ``h`` s, so that the attractor is held (first order)
        over at most the demonstration's sample step in phase time (``dt_ τ / τ_``)."""
        finest = self.dt_ * self._tau / self.tau_
        return max(1, math.ceil(h / finest * (1.0 - 1e-9)))

    def _prepare_step(self, dt: float) -> None:
        dt_checked = check_positive("dt", dt)
        p = self.params_
        substeps = self._substep_count(dt_checked)
        self._substeps = range(substeps)
        dt_checked /= substeps
        step = transition(dt_checked, self._tau, p.alpha_z, p.beta_z)
        matrices = np.zeros((2, 2, 6))
        matrices[:, :, :2] = step.phi
        # Parity 0 writes rows (2, 3): G1 there, G0 on the previous tick's rows (4, 5).
        matrices[0, :, 2], matrices[0, :, 4] = step.g1, step.g0
        matrices[1, :, 2], matrices[1, :, 4] = step.g0, step.g1
        self._matrices = matrices
        self._g0 = (float(step.g0[0]), float(step.g0[1]))
        self._g1 = (float(step.g1[0]), float(step.g1[1]))
        self._dlx = p.alpha_x * dt_checked / self._tau
        self._goal_decay = math.exp(-p.alpha_goal * dt_checked / self._tau)
        self._step_dt = dt
        self._update_hot()

    def __getstate__(self) -> dict[str, Any]:
        """Copies (``copy.deepcopy``) drop the bundle of views used by :meth:`step`; it is
        rebuilt from the copy's own arrays at its next step."""
        state = self.__dict__.copy()
        state.pop("_hot", None)
        state["_step_dt"] = -1.0
        return state

    def _update_hot(self) -> None:
        """Bundle what :meth:`step` reads every tick (one attribute load instead of 18)."""
        self._hot = (
            self._buffer, self._buffer[0], (self._matrices[0], self._matrices[1]),
            (self._matrices[0].reshape(-1), self._matrices[1].reshape(-1)),
            self._log_table, self._coefficients,
            self._weights_aug, self._alpha_e, self._dlx, self._lx_active,
            self._inv_spacing, self._spacing, self._last_index, self._half_window,
            self._last_start, self._n_window, *self._g0, *self._g1,
        )

    @property
    def tau(self) -> float:
        """Temporal scaling τ, s, used by :meth:`step` and :meth:`rollout` (default
        ``tau_``); may be changed mid-motion (τ = 2 τ_ is twice as slow)."""
        self._check_fitted()
        return self._tau

    @tau.setter
    def tau(self, value: float) -> None:
        self._check_fitted()
        self._tau = check_in_range("tau", value, *TAU_RANGE, "s")
        self._step_dt = -1.0  # transition matrices depend on τ

    @property
    def goal(self) -> FloatArray:
        """Target goal g, shape (D,) (the filtered goal tends to it)."""
        self._check_fitted()
        return self._goal.copy()

    @property
    def filtered_goal(self) -> FloatArray:
        """Goal g_f the transformation system currently uses, shape (D,)."""
        self._check_fitted()
        return self._filtered_goal.copy()

    @property
    def phase(self) -> float:
        """Current phase x of the online run (1 at start)."""
        return math.exp(self._log_phase)

    @property
    def position(self) -> FloatArray:
        """Current reference position y of the online run, shape (D,)."""
        return self._buffer[0].copy()

    @property
    def velocity(self) -> FloatArray:
        """Current reference velocity ẏ of the online run, shape (D,)."""
        return self._buffer[1].copy()

    @property
    def attractor(self) -> FloatArray:
        """Current moving attractor e of the run (``e = g_f + f/K`` in the 2013
        formulation), shape (D,): ``ÿ = (K (e − y) − D τ ẏ) / τ²``."""
        row = 4 if self._parity else 2
        return self._buffer[row] + self._scale_prev * self._buffer[row + 1]

    def set_goal(self, goal: ArrayLike) -> None:
        """Change the goal. Before :meth:`start` it is used as is; during a run the
        transformation system follows it through the filter ``τ ġ_f = α_g (g − g_f)``, so
        position, velocity and acceleration stay continuous."""
        self._check_fitted()
        g = check_vector("goal", goal, self.n_dims)
        self._goal = g
        if not self._started:
            self._filtered_goal = g.copy()
            self._refresh_weights()
            return
        self._goal_gap = float(np.max(np.abs(g - self._filtered_goal)))

    def _advance_goal(self, row: int) -> FloatArray | None:
        """One tick of the goal filter into ``buffer[row]``.

        Returns the per-tick correction of the raw window ``[W | 1]`` while g_f moves —
        a factor ``(g_f − y0)/K`` (2013) or an offset ``y0 − g_f`` (2009), shape (D+1,) —
        or None once it has settled (then the precomputed W' is refreshed, once)."""
        decay = self._goal_decay
        gap = self._goal_gap * decay
        goal = self._goal
        buffer = self._buffer
        if gap <= 1e-14 * (1.0 + float(np.max(np.abs(goal)))):
            self._filtered_goal = goal.copy()
            self._goal_gap = 0.0
            self._refresh_weights()
            buffer[2] = buffer[4] = self._filtered_goal
            return None
        self._filtered_goal = goal + (self._filtered_goal - goal) * decay
        self._goal_gap = gap
        buffer[row] = self._filtered_goal
        change = self._window_change
        p = self.params_
        if p.formulation == "ijspeert2013":
            amplitude = np.where(self.amplitude_scaled_, self._filtered_goal - self._y0, 1.0)
            change[:-1] = amplitude / p.stiffness
            change[-1] = 1.0
        else:
            change[:-1] = self._y0 - self._filtered_goal
            change[-1] = 0.0
        return change

    def start(
        self,
        state: ArrayLike,
        velocity: ArrayLike | None = None,
        *,
        goal: ArrayLike | None = None,
        tau: float | None = None,
    ) -> None:
        """Begin an online run from the measured state.

        Parameters
        ----------
        state : array_like, shape (D,)
            Measured position; becomes y(0) and y0.
        velocity : array_like, shape (D,), optional
            Measured velocity ẏ(0) (default 0).
        goal : array_like, shape (D,), optional
            Goal (default: the current :attr:`goal`, ``goal_`` after fitting).
        tau : float, optional
            Temporal scaling τ (default: the current :attr:`tau`).
        """
        self._check_fitted()
        y0 = check_vector("state", state, self.n_dims)
        v0 = (
            np.zeros(self.n_dims) if velocity is None
            else check_vector("velocity", velocity, self.n_dims)
        )
        if tau is not None:
            self.tau = tau
        if goal is not None:
            self._goal = check_vector("goal", goal, self.n_dims)
        self._filtered_goal = self._goal.copy()
        self._goal_gap = 0.0
        self._y0 = y0
        self._refresh_weights()
        self._log_phase = 0.0
        buffer = self._buffer
        buffer[0] = y0
        buffer[1] = v0
        buffer[2] = buffer[4] = self._filtered_goal
        self._parity = 1  # the first tick writes rows (2, 3); rows (4, 5) hold t = 0
        self._scale_prev = self._window_sum(0.0, self._weights_aug, buffer[5])
        self._step_dt = -1.0
        self._started = True

    def _window_sum(self, lx: float, weights: FloatArray, out: FloatArray) -> float:
        """``out ← Σ_i ψ_i(x) W_i`` over the window; returns ``c = x / Σ_i ψ_i`` (0 once
        the phase has ended, so the forcing term is exactly zero)."""
        if lx <= self._lx_active:
            return 0.0
        index = int(0.5 - lx * self._inv_spacing)
        if index > self._last_index:
            index = self._last_index
        first = index - self._half_window
        if first < 0:
            first = 0
        elif first > self._last_start:
            first = self._last_start
        n = self._n_window
        offset = first - index + n - 1
        delta = math.expm1(lx + index * self._spacing)
        coefficients = self._coefficients
        coefficients[1] = delta
        coefficients[2] = delta * delta
        psi = np.exp(self._log_table[offset : offset + n].dot(coefficients))
        sums = psi.dot(weights[first : first + n])
        out[:] = sums[:-1]
        return math.exp(lx) / sums[-1]

    def step(self, state: FloatArray, dt: float) -> StepResult:
        """Advance the run by one control tick.

        Parameters
        ----------
        state : ndarray, shape (D,)
            Measured position ỹ; drives phase stopping ``τ ẋ = −α_x x / (1 + α_e ‖ỹ − y‖²)``
            with y the reference of the previous tick (when ``alpha_phase_stop > 0``).
        dt : float
            Tick, s (> 0); the transition is cached while dt and τ stay the same. A tick
            longer than the demonstration's sample step is split into equal internal
            steps (the measured state is used once), so any rate gives the same motion.

        Returns
        -------
        StepResult
            ``position`` and ``velocity``: the reference y, ẏ at the end of the tick;
            ``done``: phase ended and both ỹ and y within ``goal_tolerance`` of g.

        Raises
        ------
        RuntimeError
            :meth:`start` was not called.
        ValueError
            ``dt ≤ 0``, or a state of the wrong shape or (with phase stopping) not finite.
        """
        # Hot path (≈ 4 µs): everything is precomputed, Python floats where numpy's
        # per-call overhead would dominate, one 2×6 matrix product for the transition.
        if not self._started:
            raise RuntimeError("call start(state) before step()")
        if state.__class__ is not np.ndarray:
            state = np.asarray(state, dtype=np.float64)
        if state.shape != self._shape:
            raise ValueError(f"state must have shape ({self.n_dims},), got {state.shape}")
        if dt != self._step_dt:
            self._prepare_step(dt)
        (
            buffer, reference, matrices, flats, table, coefficients, weights, alpha_e, dlx,
            lx_active, inv_spacing, spacing, last_index, half_window, last_start, n,
            g0a, g0b, g1a, g1b,
        ) = self._hot
        slowdown = 1.0
        if alpha_e:
            error = math.dist(state.tolist(), reference.tolist())  # ‖ỹ − y‖, in C
            if not math.isfinite(error):
                raise ValueError(f"state has a NaN or inf value: {state.tolist()}")
            slowdown = 1.0 + alpha_e * error * error
        for _ in self._substeps:  # one internal step unless dt > dt_
            lx = self._log_phase - dlx / slowdown
            self._log_phase = lx
            # Ping-pong: this step writes g_f, r into rows (2, 3) or (4, 5), the other
            # pair holds the previous step's; the matching matrix has G1 / G0 there.
            parity = self._parity = 1 - self._parity
            matrix = matrices[parity]
            row = 2 + 2 * parity
            change = self._advance_goal(row) if self._goal_gap else None
            scale = 0.0
            if lx > lx_active:
                index = int(0.5 - lx * inv_spacing)
                if index > last_index:
                    index = last_index
                first = index - half_window
                if first < 0:
                    first = 0
                elif first > last_start:
                    first = last_start
                offset = first - index + n - 1
                delta = math.expm1(lx + index * spacing)
                coefficients[1] = delta
                coefficients[2] = delta * delta
                psi = np.exp(table[offset : offset + n].dot(coefficients))
                if change is None:
                    sums = psi.dot(weights[first : first + n])
                elif self._multiplicative:
                    sums = psi.dot(self._weights_raw[first : first + n] * change)
                else:
                    sums = psi.dot(self._weights_raw[first : first + n] + change)
                buffer[row + 1] = sums[:-1]
                scale = math.exp(lx) / sums[-1]
            previous = self._scale_prev
            self._scale_prev = scale
            flat = flats[parity]  # flat view of matrix; c-columns 3 and 5 (+6: 2nd row)
            if parity:  # new data in rows 4, 5
                flat[5] = g1a * scale
                flat[11] = g1b * scale
                flat[3] = g0a * previous
                flat[9] = g0b * previous
            else:
                flat[3] = g1a * scale
                flat[9] = g1b * scale
                flat[5] = g0a * previous
                flat[11] = g0b * previous
            new = matrix.dot(buffer)
            buffer[:2] = new
        done = False
        if scale == 0.0 and lx <= lx_active:
            tolerance = self.params_.goal_tolerance
            done = bool(
                np.max(np.abs(new[0] - self._goal)) <= tolerance
                and np.max(np.abs(state - self._goal)) <= tolerance
            )
        return StepResult(new[0], new[1], done)

    def velocity_at(self, state: ArrayLike) -> FloatArray:
        """Reference velocity ẏ the run commands now, shape (D,).

        A DMP's velocity is part of its own state, not a function of the measured one;
        ``state`` is only checked for shape (it drives phase stopping in :meth:`step`).
        """
        self._check_fitted()
        check_vector("state", state, self.n_dims)
        return self._buffer[1].copy()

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
            raise ValueError(f"hyperparameters: {error}") from None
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


def _require(data: dict[str, Any], key: str) -> Any:
    if key not in data:
        raise ValueError(f"{key}: missing field")
    return data[key]
