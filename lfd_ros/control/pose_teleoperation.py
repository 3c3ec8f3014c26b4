"""One tick of task-space tele-cooperation (ROS-free): master pose → slave pose target and
command, and the slave's deviation → force on the master, with the watchdog and the
dead-man of :mod:`lfd_ros.control.teleoperation`.

With the :class:`~lfd_ros.control.mapping.PoseMapping` ``(p_s*, q_s*) = map(p_m, q_m)``
(scaling, base rotation and offset, workspace clipping; orientation passed, fixed or
ignored) and the slave's measured pose ``(p_s, q_s)``::

    v      = PID(p_s*, p_s) + R S ṗ_m                   linear velocity, m/s (feedforward)
    ω      = sat(k_ω · 2 log(q_s* ⊗ q̄_s))              angular velocity, rad/s, base frame
    pose   = (p_s + v dt,  q_s*)                        position interface (ignore: q_s)
    f_m    = sat(K (S⁻¹ Rᵀ (p_s − t) − p_m) − D ṗ_m + c S Rᵀ f_contact)   N, master base

so the therapist feels a spring to where the slave (and the child) is, in the master's
space (a target clipped by the workspace box is felt as that box), plus the slave's
contact force. Torques are not fed back (zero). Disabled, stale, missing or non-finite
inputs: the slave holds (zero twist, or the pose it had) and the force is exactly zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.control.coupling import CouplingSettings, ForceCoupling
from lfd_ros.control.impedance import saturate
from lfd_ros.control.mapping import PoseMapping, quaternion_multiply
from lfd_ros.control.pid import PID, PIDGains
from lfd_ros.control.teleoperation import HOLD, TRACK
from lfd_ros.models.inputs import check_limit, check_nonnegative, check_vector

FloatArray = NDArray[np.float64]

__all__ = ["POSE_COMMAND_INTERFACES", "PoseInputs", "PoseOutput", "PoseTeleopSettings",
           "PoseTeleoperation", "orientation_error"]

POSE_COMMAND_INTERFACES = ("velocity", "position")


def orientation_error(target: FloatArray, current: FloatArray) -> FloatArray:
    """The rotation vector (3,), rad, that turns ``current`` into ``target`` (unit
    quaternions (x, y, z, w)) in the base frame: ``2 log(target ⊗ current̄)``, the short
    way round."""
    conjugate = np.array([-current[0], -current[1], -current[2], current[3]])
    error = quaternion_multiply(target, conjugate)
    if error[3] < 0:
        error = -error
    vector = error[:3]
    norm = float(np.linalg.norm(vector))
    if norm < 1e-12:
        return np.zeros(3)
    return vector / norm * 2.0 * math.atan2(norm, float(error[3]))


@dataclass(frozen=True)
class PoseTeleopSettings:
    """Everything :class:`PoseTeleoperation` needs.

    Attributes
    ----------
    mapping : PoseMapping
    gains : PIDGains
        The slave's position PID (3 axes, m/s per m); output limits: m/s per axis.
    coupling : CouplingSettings
        The force feedback in the master base (3 axes, N/m, N s/m).
    command_interface : str
        ``velocity`` (a twist) or ``position`` (a pose target).
    period, state_timeout : float
        s.
    orientation_gain : float
        k_ω ≥ 0, 1/s.
    max_angular_velocity : float, optional
        Limit on ‖ω‖, rad/s (None: none).
    """

    mapping: PoseMapping
    gains: PIDGains
    coupling: CouplingSettings
    command_interface: str = "velocity"
    period: float = 0.01
    state_timeout: float = 0.1
    orientation_gain: float = 2.0
    max_angular_velocity: float | None = 1.0

    def __post_init__(self) -> None:
        if self.command_interface not in POSE_COMMAND_INTERFACES:
            raise ValueError(f"command_interface = {self.command_interface!r}: a pose mapping "
                             f"takes {' or '.join(POSE_COMMAND_INTERFACES)}")
        for name in ("period", "state_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        check_nonnegative("orientation_gain", self.orientation_gain)
        check_limit("max_angular_velocity", self.max_angular_velocity)


class PoseInputs(NamedTuple):
    """The newest inputs of one tick (None: none yet).

    Attributes
    ----------
    master_pose, slave_pose : array_like (7,) or None
        x y z (m) qx qy qz qw, each in its own base.
    master_velocity : array_like (3,) or None
        ṗ_m, m/s (None: zero).
    contact_force : array_like (3,) or None
        The slave's contact force in the slave base, N.
    ages : dict of str to float
        Input name → age, s.
    """

    master_pose: ArrayLike | None
    master_velocity: ArrayLike | None
    slave_pose: ArrayLike | None
    contact_force: ArrayLike | None
    ages: dict[str, float]


class PoseOutput(NamedTuple):
    """One tick's result.

    Attributes
    ----------
    command : ndarray or None
        Twist (6,) (linear m/s, angular rad/s, slave base) or pose (7,); None: the
        position interface must hold but no slave pose is known (publish nothing).
    master_force : ndarray (3,)
        N, master base (zero while holding).
    target : ndarray (7,) or None
        The mapped slave pose target (None while holding).
    status, reason : str
    saturated : bool
    """

    command: FloatArray | None
    master_force: FloatArray
    target: FloatArray | None
    status: str
    reason: str
    saturated: bool


class PoseTeleoperation:
    """The tick of the module docstring."""

    def __init__(self, settings: PoseTeleopSettings) -> None:
        self.settings = settings
        self.mapping = settings.mapping
        self.pid = PID(settings.gains, 3)
        self.coupling = ForceCoupling(settings.coupling, 3)
        self._held: FloatArray | None = None
        self.status, self.reason = HOLD, "not started"

    def hold(self, reason: str, slave_pose: ArrayLike | None = None) -> PoseOutput:
        """Zero twist (or the pose held since the hold began) and zero force."""
        self.pid.reset()
        if self.status != HOLD or self._held is None:
            try:
                self._held = None if slave_pose is None else check_vector(
                    "slave pose", slave_pose, 7).copy()
            except ValueError:
                self._held = None
        self.status, self.reason = HOLD, reason
        if self.settings.command_interface == "position":
            command = None if self._held is None else self._held.copy()
        else:
            command = np.zeros(6)
        return PoseOutput(command, np.zeros(3), None, HOLD, reason, False)

    def tick(self, inputs: PoseInputs, enabled: bool = True) -> PoseOutput:
        """One control tick; never raises on bad inputs (it holds, naming the reason)."""
        if not enabled:
            return self.hold("disabled", inputs.slave_pose)
        timeout = self.settings.state_timeout
        for name, age in inputs.ages.items():
            if not age <= timeout:
                what = "never received" if age == math.inf else f"{age:.3f} s old"
                return self.hold(f"{name} {what} (state_timeout {timeout} s)",
                                 inputs.slave_pose)
        if inputs.master_pose is None:
            return self.hold("no master pose", inputs.slave_pose)
        if inputs.slave_pose is None:
            return self.hold("no slave pose")
        try:
            return self._track(inputs)
        except ValueError as err:
            return self.hold(str(err), inputs.slave_pose)

    def _track(self, inputs: PoseInputs) -> PoseOutput:
        slave = check_vector("slave pose", inputs.slave_pose, 7)  # type: ignore[arg-type]
        master = check_vector("master pose", inputs.master_pose, 7)  # type: ignore[arg-type]
        v_master = (np.zeros(3) if inputs.master_velocity is None else
                    check_vector("master velocity", inputs.master_velocity, 3))
        q_slave = slave[3:] / np.linalg.norm(slave[3:])
        target = self.mapping.map(master[:3], master[3:])
        v_target, _ = self.mapping.map_velocity(v_master)
        dt = self.settings.period
        linear = self.pid.update(target.position, slave[:3], dt, v_target)
        orientation = q_slave if target.orientation is None else target.orientation
        if self.settings.command_interface == "velocity":
            angular = np.zeros(3)
            if target.orientation is not None:
                angular, _ = saturate(self.settings.orientation_gain
                                      * orientation_error(target.orientation, q_slave),
                                      self.settings.max_angular_velocity)
            command = np.concatenate([linear, angular])
        else:
            command = np.concatenate([slave[:3] + linear * dt, orientation])
        contact = None
        if inputs.contact_force is not None:
            contact, _ = self.mapping.to_master_wrench(
                check_vector("contact force", inputs.contact_force, 3))
        coupled = self.coupling.force(self.mapping.to_master_position(slave[:3]),
                                      master[:3], v_master, contact)
        if not (np.isfinite(command).all() and np.isfinite(coupled.force).all()):
            raise ValueError("the command or the force is not finite")
        self.status, self.reason, self._held = TRACK, "", None
        return PoseOutput(command, coupled.force,
                          np.concatenate([target.position, orientation]), TRACK, "",
                          coupled.saturated)
