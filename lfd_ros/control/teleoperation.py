"""One tick of joint-space tele-cooperation (ROS-free): master state → slave command, and
the slave's deviation → force on the master, with the watchdog and the dead-man.

Master with M joints, slave with N (:class:`~lfd_ros.control.mapping.JointMapping`)::

    q_ref  = clip(A q_m + o)                   the slave reference, rad
    q̇_ref  = A q̇_m                             its velocity (the master's, mapped), rad/s
    u      = PID(q_ref, q_s) + q̇_ref           velocity interface (feedforward), rad/s
    u      = PID(q_ref, q_s)                   effort interface, N m
    q_cmd  = clip(q_s + u_v · dt, lower, upper) position interface (u_v: the velocity law)
    f_s    = sat(K (q_s − q_ref) − D q̇_ref + c τ_contact)   coupling, slave joint space
    τ_m    = sat(Aᵀ f_s)                       force feedback on the master joints, N m

``τ_contact = Jᵀ w`` (N,) reflects the slave's contact wrench ``w`` (6,) through a fixed
(N, 6) matrix ``Jᵀ`` (None: the wrench is watched and recorded, not reflected). The
PID's output limits are the command limits (velocity or effort); ``Aᵀ`` may add the
efforts of several slave joints on one master joint, so the master effort is saturated
again, per master joint.

**Holding.** Disabled (the dead-man released), any input older than ``state_timeout``
(every input the caller names, with its age), a missing input, or a non-finite /
malformed one: the slave *holds* (zero velocity, zero effort, or the position it had
when the hold began) and the master force is exactly zero; the PID is reset, so
resuming starts without a stored integral. The tick never reads a clock: the caller
passes the ages. Nothing non-finite is ever returned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.control.coupling import CouplingSettings, ForceCoupling
from lfd_ros.control.impedance import saturate
from lfd_ros.control.mapping import JointMapping
from lfd_ros.control.pid import PID, PIDGains
from lfd_ros.models.inputs import check_limit, check_vector, finite_or_none

FloatArray = NDArray[np.float64]

__all__ = ["COMMAND_INTERFACES", "HOLD", "TRACK", "JointTeleoperation", "TeleopInputs",
           "TeleopOutput", "TeleopSettings"]

COMMAND_INTERFACES = ("velocity", "position", "effort")
TRACK, HOLD = "tracking", "holding"


@dataclass(frozen=True)
class TeleopSettings:
    """Everything :class:`JointTeleoperation` needs.

    Attributes
    ----------
    mapping : JointMapping
        Master (M) → slave (N) joints.
    gains : PIDGains
        The slave's tracking PID; its output limits are the command limits (rad/s for
        velocity and position, N m for effort).
    coupling : CouplingSettings
        The force feedback, in slave joint space (N m/rad, N m s/rad).
    command_interface : str
        ``velocity``, ``position`` or ``effort``.
    period : float
        Tick, s.
    state_timeout : float
        An input older than this (s) makes the slave hold and the force zero (every
        input named in :attr:`TeleopInputs.ages`).
    max_master_effort : float or array_like (M,), optional
        Limit on each master joint effort after the mapping, N m (None: none).
    contact_effort_matrix : array_like (N, 6), optional
        ``Jᵀ``: slave joint efforts per contact wrench component (fx fy fz tx ty tz).
    """

    mapping: JointMapping
    gains: PIDGains
    coupling: CouplingSettings
    command_interface: str = "velocity"
    period: float = 0.01
    state_timeout: float = 0.1
    max_master_effort: float | ArrayLike | None = None
    contact_effort_matrix: ArrayLike | None = None

    def __post_init__(self) -> None:
        if self.command_interface not in COMMAND_INTERFACES:
            raise ValueError(f"command_interface = {self.command_interface!r}: must be one of "
                             f"{', '.join(COMMAND_INTERFACES)}")
        for name in ("period", "state_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        check_limit("max_master_effort", self.max_master_effort,
                    self.mapping.n_master_joints)
        if self.contact_effort_matrix is not None:
            matrix = np.asarray(self.contact_effort_matrix, dtype=np.float64)
            shape = (self.mapping.n_slave_joints, 6)
            if matrix.shape != shape:
                raise ValueError(f"contact_effort_matrix has shape {matrix.shape}, needs "
                                 f"{shape} (one row per slave joint, fx fy fz tx ty tz)")
            if not np.isfinite(matrix).all():
                raise ValueError("contact_effort_matrix has a NaN/inf entry")


class TeleopInputs(NamedTuple):
    """The newest inputs of one tick (None: none yet).

    Attributes
    ----------
    master_position, master_velocity : array_like (M,) or None
        rad, rad/s (velocity None: taken as zero).
    slave_position : array_like (N,) or None
        rad.
    contact_wrench : array_like (6,) or None
        N, N m in the slave's sensor frame.
    ages : dict of str to float
        Input name → age, s (inf: never received).
    """

    master_position: ArrayLike | None
    master_velocity: ArrayLike | None
    slave_position: ArrayLike | None
    contact_wrench: ArrayLike | None
    ages: dict[str, float]


class TeleopOutput(NamedTuple):
    """One tick's result.

    Attributes
    ----------
    command : ndarray (N,) or None
        The slave command (velocity, position or effort); None when the position
        interface must hold but no slave position is known yet (publish nothing).
    master_effort : ndarray (M,)
        Force feedback on the master joints, N m (zero while holding).
    slave_force : ndarray (N,)
        The coupling in slave joint space before the mapping back, N m.
    reference : ndarray (N,) or None
        The mapped slave reference (None while holding).
    status : str
        ``tracking`` or ``holding``.
    reason : str
        Why it holds ("" while tracking).
    saturated : bool
        The force was scaled down by a limit.
    """

    command: FloatArray | None
    master_effort: FloatArray
    slave_force: FloatArray
    reference: FloatArray | None
    status: str
    reason: str
    saturated: bool


class JointTeleoperation:
    """The tick of the module docstring.

    Parameters
    ----------
    settings : TeleopSettings
    """

    def __init__(self, settings: TeleopSettings) -> None:
        self.settings = settings
        self.mapping = settings.mapping
        self.n_master = settings.mapping.n_master_joints
        self.n_slave = settings.mapping.n_slave_joints
        self.pid = PID(settings.gains, self.n_slave)
        self.coupling = ForceCoupling(settings.coupling, self.n_slave)
        self._contact = (None if settings.contact_effort_matrix is None
                         else np.asarray(settings.contact_effort_matrix, dtype=np.float64))
        self._lower, self._upper = settings.mapping.limits
        self._held_position: FloatArray | None = None
        self.status, self.reason = HOLD, "not started"

    @property
    def expects_wrench(self) -> bool:
        """A contact wrench is reflected (the inputs must then carry one: none, and the
        slave holds)."""
        return self._contact is not None

    def hold(self, reason: str, slave_position: ArrayLike | None = None) -> TeleopOutput:
        """The holding output (see the module docstring), with ``reason``; the PID is
        reset. ``slave_position``: the slave's newest position, if finite (the position
        interface holds the one it had when the hold began)."""
        self.pid.reset()
        if self.status != HOLD or self._held_position is None:
            self._held_position = finite_or_none(slave_position, self.n_slave)
        self.status, self.reason = HOLD, reason
        if self.settings.command_interface == "position":
            command = None if self._held_position is None else self._held_position.copy()
        else:
            command = np.zeros(self.n_slave)
        return TeleopOutput(command, np.zeros(self.n_master), np.zeros(self.n_slave), None,
                            HOLD, reason, False)

    def tick(self, inputs: TeleopInputs, enabled: bool = True) -> TeleopOutput:
        """One control tick (see the module docstring); never raises on bad inputs (it
        holds, naming the reason) and never returns NaN/inf."""
        if not enabled:
            return self.hold("disabled", inputs.slave_position)
        timeout = self.settings.state_timeout
        for name, age in inputs.ages.items():
            if not age <= timeout:  # NaN and inf are stale too
                what = "never received" if age == math.inf else f"{age:.3f} s old"
                return self.hold(f"{name} {what} (state_timeout {timeout} s)",
                                 inputs.slave_position)
        try:
            return self._track(inputs)
        except ValueError as err:  # a NaN/inf or a malformed input, named by the core
            return self.hold(str(err), inputs.slave_position)

    def _track(self, inputs: TeleopInputs) -> TeleopOutput:
        if inputs.master_position is None:
            return self.hold("no master state", inputs.slave_position)
        if inputs.slave_position is None:
            return self.hold("no slave state")
        q_slave = check_vector("slave position", inputs.slave_position, self.n_slave)
        q_master = check_vector("master position", inputs.master_position, self.n_master)
        v_master = (np.zeros(self.n_master) if inputs.master_velocity is None else
                    check_vector("master velocity", inputs.master_velocity, self.n_master))
        reference = self.mapping.map(q_master)
        v_reference = self.mapping.map_velocity(v_master)
        contact = None
        if self._contact is not None:
            if inputs.contact_wrench is None:
                raise ValueError("no contact wrench")
            contact = self._contact @ check_vector("contact wrench", inputs.contact_wrench, 6)
        dt = self.settings.period
        interface = self.settings.command_interface
        feedforward = None if interface == "effort" else v_reference
        output = self.pid.update(reference, q_slave, dt, feedforward)
        if interface == "position":
            output = np.clip(q_slave + output * dt, self._lower, self._upper)
        coupled = self.coupling.force(q_slave, reference, v_reference, contact)
        master_effort, saturated = saturate(self.mapping.to_master(coupled.force), None,
                                            self.settings.max_master_effort)
        if not (np.isfinite(output).all() and np.isfinite(master_effort).all()):
            raise ValueError("the command or the force is not finite")
        self.status, self.reason, self._held_position = TRACK, "", None
        return TeleopOutput(output, master_effort, coupled.force, reference, TRACK, "",
                            saturated or coupled.saturated)

