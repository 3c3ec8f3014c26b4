"""One tick of robotic assistance (ROS-free): the slave alone gives the learned therapist's
help to the user holding it.

With a fitted :class:`~lfd_ros.models.assistance.AssistanceModel` (D axes, the slave's
joints) each tick advances the task phase by the elapsed time
(:class:`~lfd_ros.models.assistance_runner.AssistanceRunner`: ``φ ← min(1, φ + dt/T)``) and
applies the impedance along the learned reference
(:func:`~lfd_ros.control.impedance.impedance_force`)::

    F = sat( g · [ K(φ) (x_ref(φ) − x) + D(φ) (ẋ_ref(φ) − ẋ) ] )       N m (or N)

with ``g`` the ``assistance_gain`` ∈ [0, 1] (0: no help, exactly zero; fade it as the user
improves). It is commanded

* ``effort``: ``u = F`` (a forward effort controller);
* ``velocity``: the admittance ``u = sat(F / d_adm)`` (a velocity-controlled robot yields
  like a damper ``d_adm`` pushed by ``F``);
* ``position``: ``u = clip(x + sat(F / d_adm) dt, lower, upper)``.

``ẋ`` is the measured velocity, or (when the state carries none) the finite difference of
the last two positions over the elapsed time.

**Holding.** Disabled, a slave state older than ``state_timeout``, missing, malformed or
non-finite: zero effort / zero velocity / the position held when the hold began, and the
phase does not advance (the run resumes where it was). Nothing non-finite is returned.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.control.impedance import (
    AdmittanceSettings,
    ImpedanceSettings,
    admittance_velocity,
    impedance_force,
)
from lfd_ros.control.teleoperation import COMMAND_INTERFACES, HOLD, TRACK
from lfd_ros.models.assistance import AssistanceModel
from lfd_ros.models.inputs import check_limit, check_per_axis, check_vector, finite_or_none

FloatArray = NDArray[np.float64]

__all__ = ["ASSISTING", "AssistanceControl", "AssistanceOutput", "AssistanceSettings",
           "check_model"]

#: Status while assisting (the teleoperation's "tracking").
ASSISTING = TRACK


@dataclass(frozen=True)
class AssistanceSettings:
    """Everything :class:`AssistanceControl` needs besides the model.

    Attributes
    ----------
    command_interface : str
        ``effort``, ``velocity`` or ``position`` (see the module docstring).
    assistance_gain : float
        g ∈ [0, 1].
    max_force : float or array_like (D,), optional
        Limit on each |F_i|, N m (None: none); the whole vector is scaled (direction kept).
    admittance_damping : float or array_like (D,)
        d_adm > 0, N m s/rad (velocity and position interfaces).
    max_velocity : float or array_like (D,), optional
        Limit on each commanded |u_i|, rad/s (velocity and position interfaces).
    lower, upper : array_like (D,), optional
        Position limits of the position interface (None: none).
    period : float
        The tick, s (the elapsed time of a tick is capped at 10 periods).
    state_timeout : float
        A slave state older than this (s) makes the slave hold.
    """

    command_interface: str = "effort"
    assistance_gain: float = 1.0
    max_force: float | ArrayLike | None = None
    admittance_damping: float | ArrayLike = 20.0
    max_velocity: float | ArrayLike | None = None
    lower: ArrayLike | None = None
    upper: ArrayLike | None = None
    period: float = 0.01
    state_timeout: float = 0.1

    def __post_init__(self) -> None:
        if self.command_interface not in COMMAND_INTERFACES:
            raise ValueError(f"command_interface = {self.command_interface!r}: must be one of "
                             f"{', '.join(COMMAND_INTERFACES)}")
        ImpedanceSettings(self.assistance_gain)  # checks the gain
        check_limit("max_force", self.max_force)
        check_per_axis("admittance_damping", self.admittance_damping, None, low_open=True)
        check_limit("max_velocity", self.max_velocity)
        for name in ("period", "state_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


class AssistanceOutput(NamedTuple):
    """One tick's result.

    Attributes
    ----------
    command : ndarray (D,) or None
        Effort, velocity or position target; None when the position interface must hold
        but no position is known yet (publish nothing).
    force : ndarray (D,)
        The assistance ``F`` (zero while holding), N m.
    reference : ndarray (D,) or None
        ``x_ref(φ)`` (None while holding).
    phase : float
        φ after the tick.
    status : str
        ``tracking`` (assisting) or ``holding``.
    reason : str
        Why it holds ("" while assisting).
    saturated : bool
        A limit scaled the force or the velocity down.
    """

    command: FloatArray | None
    force: FloatArray
    reference: FloatArray | None
    phase: float
    status: str
    reason: str
    saturated: bool


def check_model(model: object, names: Sequence[str]) -> AssistanceModel:
    """``model`` if it is a fitted assistance model for the joints ``names``.

    Its axes must be as many as ``names``; when it was fitted with names (not the default
    ``q0 …``), they must be ``names`` in order.

    Raises
    ------
    ValueError
        Another model type, or dimensions that do not match, naming both.
    """
    if not isinstance(model, AssistanceModel):
        raise ValueError(f"an assistance model is needed, got a {type(model).__name__}")
    model_names = tuple(model.names_)
    wanted = tuple(names)
    if len(model_names) != len(wanted):
        raise ValueError(f"the model has {len(model_names)} axes {list(model_names)}, the "
                         f"slave {len(wanted)} joints {list(wanted)}")
    default = tuple(f"q{i}" for i in range(len(model_names)))
    if model_names not in (wanted, default):
        raise ValueError(f"the model's axes {list(model_names)} are not the slave's joints "
                         f"{list(wanted)}")
    return model


class AssistanceControl:
    """The tick of the module docstring for one model.

    Parameters
    ----------
    model : AssistanceModel
        Fitted, D axes.
    settings : AssistanceSettings
    """

    def __init__(self, model: AssistanceModel, settings: AssistanceSettings) -> None:
        self.model = model
        self.settings = settings
        n_dims = model.n_dims
        self.n_dims = n_dims
        self._impedance = ImpedanceSettings(settings.assistance_gain,
                                            max_force_per_axis=_limit(settings.max_force,
                                                                      n_dims, "max_force"))
        self._admittance = AdmittanceSettings(
            check_per_axis("admittance_damping", settings.admittance_damping, n_dims,
                           low_open=True),
            max_velocity_per_axis=_limit(settings.max_velocity, n_dims, "max_velocity"))
        self._lower = (np.full(n_dims, -np.inf) if settings.lower is None
                       else check_vector("lower", settings.lower, n_dims))
        self._upper = (np.full(n_dims, np.inf) if settings.upper is None
                       else check_vector("upper", settings.upper, n_dims))
        self.runner = model.runner()
        self._previous: FloatArray | None = None
        self._held: FloatArray | None = None
        self.status, self.reason = HOLD, "not started"

    @property
    def phase(self) -> float:
        """φ of the run."""
        return self.runner.phase

    def restart(self) -> None:
        """Begin the run again at φ = 0."""
        self.runner.restart()
        self._previous = None

    def hold(self, reason: str, position: ArrayLike | None = None) -> AssistanceOutput:
        """The holding output with ``reason`` (the phase stays)."""
        if self.status != HOLD or self._held is None:
            self._held = finite_or_none(position, self.n_dims)
        self.status, self.reason = HOLD, reason
        self._previous = None
        if self.settings.command_interface == "position":
            command = None if self._held is None else self._held.copy()
        else:
            command = np.zeros(self.n_dims)
        return AssistanceOutput(command, np.zeros(self.n_dims), None, self.runner.phase, HOLD,
                                reason, False)

    def tick(self, position: ArrayLike | None, velocity: ArrayLike | None, age: float,
             dt: float, enabled: bool = True) -> AssistanceOutput:
        """One tick: the slave's newest ``position`` (D,) and ``velocity`` (D,) or None,
        their ``age`` (s), the elapsed time ``dt`` (s) since the last tick. Never raises on
        bad inputs (it holds, naming the reason), never returns NaN/inf."""
        if not enabled:
            return self.hold("disabled", position)
        timeout = self.settings.state_timeout
        if not age <= timeout:
            what = "never received" if age == math.inf else f"{age:.3f} s old"
            return self.hold(f"slave state {what} (state_timeout {timeout} s)", position)
        if position is None:
            return self.hold("no slave state")
        try:
            return self._assist(position, velocity, dt)
        except ValueError as err:
            return self.hold(str(err), position)

    def _assist(self, position: ArrayLike, velocity: ArrayLike | None, dt: float
                ) -> AssistanceOutput:
        x = check_vector("slave position", position, self.n_dims)
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"the elapsed time is not a number >= 0 ({dt!r})")
        dt = min(dt, 10.0 * self.settings.period)
        if velocity is not None:
            v = check_vector("slave velocity", velocity, self.n_dims)
        elif self._previous is not None and dt > 0:
            v = (x - self._previous) / dt
        else:
            v = np.zeros(self.n_dims)
        assistance = self.runner.advance(dt)
        force, saturated = impedance_force(
            self._impedance, assistance.reference, assistance.reference_velocity, x, v,
            assistance.stiffness, assistance.damping)
        interface = self.settings.command_interface
        if interface == "effort":
            command = force
        else:
            command, limited = admittance_velocity(self._admittance, force)
            saturated = saturated or limited
            if interface == "position":
                command = np.clip(x + command * self.settings.period, self._lower, self._upper)
        if not (np.isfinite(command).all() and np.isfinite(force).all()):
            raise ValueError("the assistance command is not finite")
        self._previous = x
        self.status, self.reason, self._held = ASSISTING, "", None
        return AssistanceOutput(command, force, assistance.reference, self.runner.phase,
                                ASSISTING, "", saturated)


def _limit(value: float | ArrayLike | None, n_dims: int, name: str) -> FloatArray | None:
    return None if value is None else check_per_axis(name, value, n_dims)

