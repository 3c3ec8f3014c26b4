"""One online run of a fitted :class:`~lfd_ros.models.dmp.DMP`, a control tick at a time.

The fitted DMP owns the weights and hyperparameters; a :class:`DMPRunner` owns everything
that changes while it runs: the phase, the reference ``(y, ẏ)``, the start ``y0``, the
goal and the goal filter ``τ ġ_f = α_g (g − g_f)``, τ, and the transition matrices cached
for the current tick.

Implementation of a tick (≈ 4.8 µs at 50 weights). The transformation system is a linear
spring–damper pulled to a moving attractor ``e = g_f + c r`` with ``r = Σ_i ψ_i W'_i`` (the
window's un-normalised sum) and ``c = x / Σ_i ψ_i``. Its exact first-order-hold step
(:func:`lfd_ros.models.transformation.transition`) is

    (y, ẏ)_{k+1} = Φ (y, ẏ)_k + G0 e_k + G1 e_{k+1}

written as one 2×6 matrix product over the buffer rows
``(y, ẏ, g_f, r, g_f', r')``: the matrix is ``[Φ | G | c G | G' | c' G']`` with the
attractor of the previous step in one pair of rows and this step's in the other (they
alternate — the *parity* — so nothing is copied), and only the two ``c`` columns change
per step. Only the ``n`` bases of :class:`PhaseWindow` around the current phase are
evaluated, through a table of ``log ψ`` that avoids cancellation for narrow bases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.models.base import MotionRunner, StepResult
from lfd_ros.models.bases import PhaseBasis
from lfd_ros.models.inputs import check_in_range, check_positive, check_vector
from lfd_ros.models.transformation import transition

if TYPE_CHECKING:
    from lfd_ros.models.dmp import DMP, DMPParameters

FloatArray = NDArray[np.float64]

__all__ = ["TAU_RANGE", "DMPRunner", "PhaseWindow", "StepTransition"]

#: Temporal scaling τ a model may run with, s: shorter is not a motion a robot can make
#: (τ → 0 makes every step divide by it), longer is not one anybody waits for.
TAU_RANGE = (1e-3, 1e4)
#: Relative tolerance under which a goal filter counts as settled (of ``1 + ‖g‖∞``).
GOAL_SETTLED_RTOL = 1e-14


@dataclass(frozen=True, slots=True)
class PhaseWindow:
    """The ``n`` basis functions around a phase that are not negligible, as a table.

    With ``u = 1 + δ = x / c_j`` (``c_j`` the nearest centre) and ``ρ_k = e^{k β}`` for the
    offsets ``k = −(n−1) … n−1`` (β the log-phase spacing of the centres),

        log ψ_{j+k}(x) = −κ (u ρ_k − 1)² = A_k + δ B_k + δ² C_k

    so a window of activations is one ``(n, 3) @ (1, δ, δ²)`` product and one ``exp``.

    Attributes
    ----------
    log_table : ndarray, shape (2n − 1, 3)
        Rows ``(A_k, B_k, C_k)`` for ``k = −(n−1) … n−1``.
    spacing, inverse_spacing : float
        β and 1/β (log-phase between neighbouring centres).
    half_window, size : int
        Bases on each side of the nearest one, and the window size n.
    last_start, last_index : int
        Largest first index of a window, and the last basis index.
    log_phase_end : float
        At or below this log-phase the phase has ended: the forcing term is exactly 0.
    """

    log_table: FloatArray
    spacing: float
    inverse_spacing: float
    half_window: int
    size: int
    last_start: int
    last_index: int
    log_phase_end: float

    @classmethod
    def of(cls, basis: PhaseBasis) -> PhaseWindow:
        """The window of ``basis``."""
        n = basis.n_window
        rho = np.exp(basis.spacing * np.arange(-(n - 1), n))
        kappa = basis.kappa
        table = np.column_stack(
            [-kappa * (rho - 1.0) ** 2, -2.0 * kappa * rho * (rho - 1.0), -kappa * rho * rho]
        )
        return cls(
            log_table=table,
            spacing=basis.spacing,
            inverse_spacing=1.0 / basis.spacing,
            half_window=basis.half_window,
            size=n,
            last_start=basis.n_bases - n,
            last_index=basis.n_bases - 1,
            log_phase_end=basis.log_end * (1.0 - 1e-9),
        )

    def activations(self, log_phase: float, coefficients: FloatArray) -> tuple[FloatArray, int]:
        """Un-normalised ``ψ`` over the window at ``log_phase`` (> :attr:`log_phase_end`),
        shape (n,), and the index of its first basis.

        ``coefficients`` is a scratch array ``(1, δ, δ²)`` of shape (3,), written here."""
        index = int(0.5 - log_phase * self.inverse_spacing)  # nearest centre
        if index > self.last_index:
            index = self.last_index
        first = index - self.half_window
        if first < 0:
            first = 0
        elif first > self.last_start:
            first = self.last_start
        n = self.size
        offset = first - index + n - 1
        delta = math.expm1(log_phase + index * self.spacing)
        coefficients[1] = delta
        coefficients[2] = delta * delta
        return np.exp(self.log_table[offset : offset + n].dot(coefficients)), first


@dataclass(slots=True)
class StepTransition:
    """Everything a tick of ``tick`` seconds needs that depends on the tick and τ only.

    A tick longer than the demonstration's sample step (in phase time, ``dt_ τ / τ_``) is
    split into ``len(substeps)`` equal internal steps of ``h`` s.

    Attributes
    ----------
    tick : float
        The tick it was built for, s.
    substeps : range
        One entry per internal step.
    matrices : tuple of two ndarrays, shape (2, 6)
        ``[Φ | G1 | · | G0 | ·]`` (parity 0: this step's attractor in rows 2, 3) and
        ``[Φ | G0 | · | G1 | ·]`` (parity 1: in rows 4, 5); columns 3 and 5, the ``c``
        columns, are written by every step.
    g0_position, g0_velocity, g1_position, g1_velocity : float
        The components of ``G0`` and ``G1`` (gains of ``e_k`` and ``e_{k+1}`` on y, ẏ).
    log_phase_step : float
        ``α_x h / τ``: the log-phase decrement of an internal step without phase stopping.
    goal_decay : float
        ``exp(−α_g h / τ)``: the goal filter's factor per internal step.
    """

    tick: float
    substeps: range
    matrices: tuple[FloatArray, FloatArray]
    g0_position: float
    g0_velocity: float
    g1_position: float
    g1_velocity: float
    log_phase_step: float
    goal_decay: float

    @classmethod
    def build(cls, tick: float, tau: float, finest: float, params: DMPParameters
              ) -> StepTransition:
        """The transition of a ``tick`` s (> 0) at ``tau`` s with internal steps of at most
        ``finest`` s."""
        count = max(1, math.ceil(check_positive("dt", tick) / finest * (1.0 - 1e-9)))
        h = tick / count
        step = transition(h, tau, params.alpha_z, params.beta_z)
        matrices = np.zeros((2, 2, 6))
        matrices[:, :, :2] = step.phi
        matrices[0, :, 2], matrices[0, :, 4] = step.g1, step.g0
        matrices[1, :, 2], matrices[1, :, 4] = step.g0, step.g1
        return cls(
            tick=tick,
            substeps=range(count),
            matrices=(matrices[0], matrices[1]),
            g0_position=float(step.g0[0]),
            g0_velocity=float(step.g0[1]),
            g1_position=float(step.g1[0]),
            g1_velocity=float(step.g1[1]),
            log_phase_step=params.alpha_x * h / tau,
            goal_decay=math.exp(-params.alpha_goal * h / tau),
        )


class DMPRunner(MotionRunner):
    """The online state of one run of a fitted DMP (see the module docstring).

    Made by :meth:`DMP.runner`; ``model`` is read, never written.

    Parameters
    ----------
    model : DMP
        A fitted DMP.
    """

    __slots__ = (
        "_buffer",
        "_coefficients",
        "_filtered_goal",
        "_goal",
        "_goal_gap",
        "_log_phase",
        "_multiplicative",
        "_params",
        "_parity",
        "_phase_stop_gain",
        "_previous_scale",
        "_shape",
        "_started",
        "_tau",
        "_transition",
        "_weights",
        "_weights_raw",
        "_window",
        "_window_change",
        "_y0",
        "model",
    )

    def __init__(self, model: DMP) -> None:
        model._check_fitted()
        d = model.n_dims
        self.model = model
        self._params = model.params_
        self._window = PhaseWindow.of(model.basis_)
        #: ``[W | 1]``: the raw weights and a column of ones (its sum is ``Σ ψ_i``).
        self._weights_raw = np.ones((model.basis_.n_bases, d + 1))
        self._weights_raw[:, :-1] = model.weights_
        #: ``[W' | 1]``: the weights for the current start and filtered goal.
        self._weights = self._weights_raw.copy()
        self._window_change = np.zeros(d + 1)  # per-step change of [W' | 1] while g_f moves
        self._coefficients = np.ones(3)  # scratch (1, δ, δ²) of PhaseWindow.activations
        self._buffer = np.zeros((6, d))  # y, ẏ, g_f, r, g_f', r' (module docstring)
        self._shape = (d,)
        self._phase_stop_gain = self._params.alpha_phase_stop
        self._multiplicative = self._params.formulation == "ijspeert2013"
        self._tau = model.tau_
        self._goal = model.goal_.copy()
        self._filtered_goal = self._goal.copy()
        self._goal_gap = 0.0
        self._y0 = model.start_.copy()
        self._log_phase = 0.0
        self._parity = 1
        self._previous_scale = 0.0
        self._transition: StepTransition | None = None
        self._started = False
        self._refresh_weights()

    # ------------------------------------------------------------------ state

    @property
    def started(self) -> bool:
        """Whether :meth:`start` was called."""
        return self._started

    @property
    def tau(self) -> float:
        """Temporal scaling τ of this run, s (default the model's ``tau_``); may change
        mid-motion (τ = 2 τ_ is twice as slow).

        Raises
        ------
        ValueError
            τ outside :data:`TAU_RANGE`.
        """
        return self._tau

    @tau.setter
    def tau(self, value: float) -> None:
        self._tau = check_in_range("tau", value, *TAU_RANGE, "s")
        self._transition = None  # the transition matrices depend on τ

    @property
    def goal(self) -> FloatArray:
        """Target goal g of this run, shape (D,) (the filtered goal tends to it)."""
        return self._goal.copy()

    @property
    def filtered_goal(self) -> FloatArray:
        """Goal g_f the transformation system currently uses, shape (D,)."""
        return self._filtered_goal.copy()

    @property
    def phase(self) -> float:
        """Current phase x (1 at start)."""
        return math.exp(self._log_phase)

    @property
    def position(self) -> FloatArray:
        """Current reference position y, shape (D,)."""
        return self._buffer[0].copy()

    @property
    def velocity(self) -> FloatArray:
        """Current reference velocity ẏ, shape (D,)."""
        return self._buffer[1].copy()

    @property
    def attractor(self) -> FloatArray:
        """Current moving attractor ``e = g_f + c r`` (2013: ``e = g_f + f/K``), shape (D,):
        ``ÿ = (K (e − y) − D τ ẏ) / τ²``."""
        row = 4 if self._parity else 2
        return self._buffer[row] + self._previous_scale * self._buffer[row + 1]

    # ------------------------------------------------------------------ goal

    def set_goal(self, goal: ArrayLike) -> None:
        """Change the goal g, shape (D,). Before :meth:`start` it is used as is; during the
        run the transformation system follows it through ``τ ġ_f = α_g (g − g_f)``, so
        position, velocity and acceleration stay continuous."""
        g = check_vector("goal", goal, self.model.n_dims)
        self._goal = g
        if not self._started:
            self._filtered_goal = g.copy()
            self._refresh_weights()
            return
        self._goal_gap = float(np.max(np.abs(g - self._filtered_goal)))

    def _refresh_weights(self) -> None:
        self._weights[:, :-1] = self.model.effective_weights(self._y0, self._filtered_goal)

    def _advance_goal(self, row: int, decay: float) -> FloatArray | None:
        """One step of the goal filter, g_f written into ``buffer[row]``.

        Returns the per-step change of ``[W | 1]`` while g_f moves — a factor
        ``((g_f − y0)/K, 1)`` (2013) or an offset ``(y0 − g_f, 0)`` (2009), shape (D+1,) —
        or None once it has settled (then ``[W' | 1]`` is refreshed, once)."""
        gap = self._goal_gap * decay
        goal = self._goal
        buffer = self._buffer
        if gap <= GOAL_SETTLED_RTOL * (1.0 + float(np.max(np.abs(goal)))):
            self._filtered_goal = goal.copy()
            self._goal_gap = 0.0
            self._refresh_weights()
            buffer[2] = buffer[4] = self._filtered_goal
            return None
        self._filtered_goal = goal + (self._filtered_goal - goal) * decay
        self._goal_gap = gap
        buffer[row] = self._filtered_goal
        change = self._window_change
        if self._multiplicative:
            amplitude = np.where(
                self.model.amplitude_scaled_, self._filtered_goal - self._y0, 1.0
            )
            change[:-1] = amplitude / self._params.stiffness
            change[-1] = 1.0
        else:
            change[:-1] = self._y0 - self._filtered_goal
            change[-1] = 0.0
        return change

    # ------------------------------------------------------------------ running

    def start(
        self,
        state: ArrayLike,
        velocity: ArrayLike | None = None,
        *,
        goal: ArrayLike | None = None,
        tau: float | None = None,
    ) -> None:
        """Begin the run from the measured state.

        Parameters
        ----------
        state : array_like, shape (D,)
            Measured position; becomes y(0) and y0.
        velocity : array_like, shape (D,), optional
            Measured velocity ẏ(0) (default 0).
        goal : array_like, shape (D,), optional
            Goal (default: the current :attr:`goal`, the model's ``goal_`` unless set).
        tau : float, optional
            Temporal scaling τ, s (default: the current :attr:`tau`).
        """
        d = self.model.n_dims
        y0 = check_vector("state", state, d)
        v0 = np.zeros(d) if velocity is None else check_vector("velocity", velocity, d)
        if tau is not None:
            self.tau = tau
        if goal is not None:
            self._goal = check_vector("goal", goal, d)
        self._filtered_goal = self._goal.copy()
        self._goal_gap = 0.0
        self._y0 = y0
        self._refresh_weights()
        self._log_phase = 0.0
        buffer = self._buffer
        buffer[0] = y0
        buffer[1] = v0
        buffer[2] = buffer[4] = self._filtered_goal
        self._parity = 1  # the first step writes rows (2, 3); rows (4, 5) hold t = 0
        self._previous_scale = self._window_sum(0.0, buffer[5])
        self._transition = None
        self._started = True

    def _window_sum(self, log_phase: float, out: FloatArray) -> float:
        """``out ← Σ_i ψ_i W'_i`` over the window (D,); returns ``c = x / Σ_i ψ_i`` (0
        once the phase has ended, so the forcing term is exactly zero)."""
        window = self._window
        if log_phase <= window.log_phase_end:
            return 0.0
        psi, first = window.activations(log_phase, self._coefficients)
        sums = psi.dot(self._weights[first : first + window.size])
        out[:] = sums[:-1]
        return math.exp(log_phase) / sums[-1]

    def _prepare(self, dt: float) -> StepTransition:
        model = self.model
        finest = model.dt_ * self._tau / model.tau_
        self._transition = StepTransition.build(dt, self._tau, finest, self._params)
        return self._transition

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
        # Hot path: Python floats where numpy's per-call overhead would dominate, one
        # 2×6 matrix product per internal step.
        if not self._started:
            raise RuntimeError("call start(state) before step()")
        if state.__class__ is not np.ndarray:
            state = np.asarray(state, dtype=np.float64)
        if state.shape != self._shape:
            raise ValueError(f"state must have shape {self._shape}, got {state.shape}")
        step = self._transition
        if step is None or dt != step.tick:
            step = self._prepare(dt)
        buffer = self._buffer
        window = self._window
        coefficients = self._coefficients
        weights = self._weights
        slowdown = 1.0
        if self._phase_stop_gain:
            error = math.dist(state.tolist(), buffer[0].tolist())  # ‖ỹ − y‖, in C
            if not math.isfinite(error):
                raise ValueError(f"state has a NaN or inf value: {state.tolist()}")
            slowdown = 1.0 + self._phase_stop_gain * error * error
        for _ in step.substeps:  # one internal step unless dt > dt_
            log_phase = self._log_phase - step.log_phase_step / slowdown
            self._log_phase = log_phase
            # This step's g_f, r go to rows (2, 3) (parity 0) or (4, 5) (parity 1); the
            # other pair holds the previous step's.
            parity = self._parity = 1 - self._parity
            matrix = step.matrices[parity]
            row = 2 + 2 * parity
            change = self._advance_goal(row, step.goal_decay) if self._goal_gap else None
            scale = 0.0
            if log_phase > window.log_phase_end:
                psi, first = window.activations(log_phase, coefficients)
                last = first + window.size
                if change is None:
                    sums = psi.dot(weights[first:last])
                elif self._multiplicative:
                    sums = psi.dot(self._weights_raw[first:last] * change)
                else:
                    sums = psi.dot(self._weights_raw[first:last] + change)
                buffer[row + 1] = sums[:-1]
                scale = math.exp(log_phase) / sums[-1]
            previous = self._previous_scale
            self._previous_scale = scale
            new_column = row + 1  # c_{k+1} G1 on this step's r
            old_column = 8 - new_column  # c_k G0 on the previous step's r
            matrix[0, new_column] = step.g1_position * scale
            matrix[1, new_column] = step.g1_velocity * scale
            matrix[0, old_column] = step.g0_position * previous
            matrix[1, old_column] = step.g0_velocity * previous
            new = matrix.dot(buffer)
            buffer[:2] = new
        done = False
        if scale == 0.0 and log_phase <= window.log_phase_end:
            tolerance = self._params.goal_tolerance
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
        check_vector("state", state, self.model.n_dims)
        return self._buffer[1].copy()
