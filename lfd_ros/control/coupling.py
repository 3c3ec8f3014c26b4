"""Force feedback to the master of a tele-cooperative pair (ROS-free): the therapist feels
where the slave (and the child holding it) is, and what the slave touches.

D axes in one common space, the master's (Cartesian: N and m; joints: N m and rad): the
caller brings the slave's position and contact force there first (with
:meth:`lfd_ros.control.mapping.PoseMapping.to_master_position` and
:meth:`~lfd_ros.control.mapping.PoseMapping.to_master_wrench`, or a joint map)::

    f = sat( K (x_slave − x_master) − D ẋ_master + c · f_contact )

- ``K (x_slave − x_master)`` pulls the master toward the slave (a spring between the
  two arms), ``K`` (N/m) a scalar, per axis (D,) or a symmetric positive semi-definite
  matrix (D, D);
- ``− D ẋ_master`` damps the master's motion, ``D`` (N s/m) likewise;
- ``c · f_contact`` reflects the slave's measured contact force (the force the
  environment, or the child, exerts on the slave), scaled by ``c ≥ 0``;
- ``sat`` scales the whole vector by ``min(1, f_max / ‖f‖, min_i f_max,i / |f_i|)`` (its
  direction is kept).

**Stale inputs give exactly zero.** The function never reads a clock: the caller passes
``stale=True`` or the ages (s) of the inputs, and any age beyond ``timeout`` (or a
missing input) makes the force zero, with the reason. NaN/inf or wrongly shaped inputs
raise ValueError naming the argument (the node turns that into zero and a log line).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.control.impedance import gain_matrix, saturate
from lfd_ros.models.inputs import check_limit, check_nonnegative, check_vector

FloatArray = NDArray[np.float64]

__all__ = ["ACTIVE", "STALE", "CouplingOutput", "CouplingSettings", "ForceCoupling"]

ACTIVE, STALE = "active", "stale"


@dataclass(frozen=True)
class CouplingSettings:
    """Parameters of :class:`ForceCoupling`.

    Attributes
    ----------
    stiffness : float, array_like (D,) or (D, D)
        K ≥ 0, N/m (N m/rad in joint space).
    damping : float, array_like (D,) or (D, D)
        D ≥ 0, N s/m.
    contact_force_scale : float
        c ≥ 0: how much of the slave's contact force the master feels.
    max_force : float, optional
        Limit on ‖f‖, N (None: none).
    max_force_per_axis : float or array_like (D,), optional
        Limit on each |f_i|, N (None: none).
    timeout : float
        An input older than this (s) is stale: zero force.
    """

    stiffness: float | ArrayLike
    damping: float | ArrayLike = 0.0
    contact_force_scale: float = 1.0
    max_force: float | None = None
    max_force_per_axis: float | ArrayLike | None = None
    timeout: float = math.inf

    def __post_init__(self) -> None:
        check_nonnegative("contact_force_scale", self.contact_force_scale)
        if not (self.timeout > 0):
            raise ValueError(f"timeout must be > 0 (inf: never stale), got {self.timeout!r}")
        check_limit("max_force", self.max_force)
        check_limit("max_force_per_axis", self.max_force_per_axis)


class CouplingOutput(NamedTuple):
    """One coupling force.

    Attributes
    ----------
    force : ndarray, shape (D,)
        f, N, to command to the master (finite; zero unless ``status`` is active).
    saturated : bool
        The limits scaled it down.
    status : str
        ``active`` or ``stale``.
    reason : str
        Why it is zero ("" while active).
    """

    force: FloatArray
    saturated: bool
    status: str
    reason: str


class ForceCoupling:
    """The coupling of the module docstring for D axes.

    Parameters
    ----------
    settings : CouplingSettings
    n_dims : int
        D.
    """

    def __init__(self, settings: CouplingSettings, n_dims: int) -> None:
        if n_dims < 1:
            raise ValueError(f"n_dims must be >= 1, got {n_dims}")
        self.settings = settings
        self.n_dims = n_dims
        self._stiffness = gain_matrix("stiffness", settings.stiffness, n_dims)
        self._damping = gain_matrix("damping", settings.damping, n_dims)
        check_limit("max_force_per_axis", settings.max_force_per_axis, n_dims)

    def _zero(self, reason: str) -> CouplingOutput:
        return CouplingOutput(np.zeros(self.n_dims), False, STALE, reason)

    def force(self, slave_position: ArrayLike | None, master_position: ArrayLike | None,
              master_velocity: ArrayLike | None, contact_force: ArrayLike | None = None, *,
              stale: bool = False, ages: Mapping[str, float] | None = None
              ) -> CouplingOutput:
        """The force on the master.

        Parameters
        ----------
        slave_position : array_like (D,) or None
            ``x_slave`` in the master's space (None: no slave state yet → zero).
        master_position, master_velocity : array_like (D,) or None
            ``x_master``, ``ẋ_master`` (None: no master state yet → zero).
        contact_force : array_like (D,), optional
            ``f_contact`` in the master's space, N (None: no sensor, nothing reflected).
        stale : bool
            The caller already knows an input is stale → zero.
        ages : mapping of str to float, optional
            Input name → its age, s; any age > ``timeout`` (or NaN) → zero, naming it.

        Returns
        -------
        CouplingOutput
        """
        if stale:
            return self._zero("an input is stale")
        timeout = self.settings.timeout
        for name, age in (ages or {}).items():
            if not age <= timeout:  # NaN is stale too
                return self._zero(f"{name} is {age:.3f} s old (timeout {timeout} s)")
        states = {"slave_position": slave_position, "master_position": master_position,
                  "master_velocity": master_velocity}
        for name, value in states.items():
            if value is None:
                return self._zero(f"no {name.replace('_', ' ')}")
        x_slave, x_master, v_master = (check_vector(name, value, self.n_dims, copy=False)
                                       for name, value in states.items()
                                       if value is not None)
        force = self._stiffness @ (x_slave - x_master) - self._damping @ v_master
        if contact_force is not None:
            reflected = check_vector("contact_force", contact_force, self.n_dims, copy=False)
            force = force + self.settings.contact_force_scale * reflected
        if not np.isfinite(force).all():
            raise ValueError("the coupling force overflowed")
        force, saturated = saturate(force, self.settings.max_force,
                                    self.settings.max_force_per_axis)
        return CouplingOutput(force, saturated, ACTIVE, "")
