"""Named joints out of ``sensor_msgs/JointState`` messages, in a fixed order: the one
selector of the package, for live messages (:mod:`lfd_ros.inbound.joint_state`, every
node) and for recorded ones (:mod:`lfd_ros.data.bags`).

A message is taken only when it can mean one thing:

- every name is there once — a joint named twice is refused (nothing tells which of its
  two values is true; taking the first drove a joint into its limit);
- one position per name, finite (a NaN in any joint makes a live message malformed, even
  in a joint the node does not use; a bag reader passes non-finite samples on to its
  cleaning, ``finite_positions=False``, which drops them with a warning);
- velocities and efforts are either one finite value per name (used) or ignored
  (``None``): many drivers leave them empty or publish fewer.

The message is duck-typed: anything with ``name``, ``position`` and ``velocity``
(``effort`` optional) — an rclpy message, a rosbags message,
:class:`lfd_ros.nodes.state_wire.JointStateWire`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from lfd_ros.data.conversions import check_names
from lfd_ros.errors import InputError, MissingNameError

FloatArray = NDArray[np.float64]

__all__ = ["JointReading", "JointSelector"]


class JointReading(NamedTuple):
    """The joints a node uses, in its order.

    Attributes
    ----------
    position : ndarray, shape (J,)
        rad (revolute) or m (prismatic); finite.
    velocity : ndarray, shape (J,) or None
        rad/s or m/s; None when the message has none per name or one is NaN/inf.
    effort : ndarray, shape (J,) or None
        N m or N; None likewise.
    """

    position: FloatArray
    velocity: FloatArray | None
    effort: FloatArray | None


class JointSelector:
    """Picks the joints ``wanted``, in that order, out of JointState messages.

    The name → index look-up (and the duplicate check) runs only when a message's name
    list differs from the previous one's, so a control loop pays for it only when the
    publisher changes its joints.

    Parameters
    ----------
    wanted : sequence of str
        The joints the node uses, in its order.
    source : str
        Where the messages come from (the topic, or the bag and topic), for the errors.
    finite_positions : bool, optional
        Refuse a message with a NaN/inf position (default; live messages). False: pass
        them on (a bag reader cleans them itself).

    Raises
    ------
    InputError
        From :meth:`__call__`: a repeated name, a position count that is not the name
        count, or a NaN/inf position (with ``finite_positions``).
    MissingNameError
        From :meth:`__call__`: a wanted joint is not in the message (an :class:`InputError`
        too would not say more: it names the joints that are).
    """

    def __init__(self, wanted: Sequence[str], source: str,
                 finite_positions: bool = True) -> None:
        self.wanted = tuple(wanted)
        self.source = source
        self.finite_positions = finite_positions
        self._names: Any = None
        self._index = np.empty(0, dtype=np.intp)

    def _bind(self, names: Sequence[str]) -> None:
        check_names(names, self.source)
        missing = [n for n in self.wanted if n not in names]
        if missing:
            raise MissingNameError(f"{self.source}: no joint named {', '.join(missing)}; "
                                   f"joints: {', '.join(names)}")
        position_of = {name: i for i, name in enumerate(names)}
        self._index = np.array([position_of[n] for n in self.wanted], dtype=np.intp)
        self._names = names

    def _pick(self, values: Any, n_names: int) -> FloatArray | None:
        array = np.asarray(values, dtype=np.float64)
        if array.shape != (n_names,):
            return None
        picked = array.take(self._index)
        return picked if np.isfinite(picked).all() else None

    def positions(self, msg: Any) -> FloatArray:
        """The wanted joints' positions (J,) of ``msg`` (what a control tick needs); see
        the class docstring for what is refused."""
        names = msg.name
        if names is not self._names and names != self._names:
            self._names = None
            self._bind(names)
        n_names = len(names)
        position = np.asarray(msg.position, dtype=np.float64)
        if position.shape != (n_names,):
            raise InputError(self.source, "position",
                             f"{position.size} values for {n_names} names")
        if self.finite_positions and not np.isfinite(position).all():
            bad = int(np.flatnonzero(~np.isfinite(position))[0])
            raise InputError(self.source, "position", f"{names[bad]!r} is "
                             f"{position[bad]}", index=bad)
        return position.take(self._index)

    def __call__(self, msg: Any) -> JointReading:
        """The wanted joints' positions, velocities and efforts of ``msg``."""
        position = self.positions(msg)
        n_names = len(msg.name)
        return JointReading(position, self._pick(msg.velocity, n_names),
                            self._pick(getattr(msg, "effort", ()), n_names))
