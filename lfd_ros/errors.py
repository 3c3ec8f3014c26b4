"""Typed exceptions of lfd_ros.

Every error names the file, topic, joint, frame, demonstration or field that is wrong
and says what is wrong, in one line, so the CLI can print it without a traceback and a
node can log it and keep its last good state.
"""

from __future__ import annotations


class LfdError(Exception):
    """Base class of every error lfd_ros raises on bad input."""


class BagError(LfdError):
    """A bag path is missing, holds no bag, or cannot be read (truncated or corrupt)."""


class TopicNotFoundError(BagError, KeyError):
    """A requested topic is not in the bag; the message lists the topics that are."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class UnsupportedMessageTypeError(BagError, TypeError):
    """A topic's message type cannot be read as demonstrations."""


class MissingNameError(LfdError, KeyError):
    """A requested joint, dimension or TF frame is not present in the data."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class DemonstrationError(LfdError, ValueError):
    """A demonstration's samples are invalid: empty, too short, NaN/inf, non-monotonic time,
    or arrays whose shapes do not agree."""


class InputError(LfdError, ValueError):
    """An inbound message, service request, model text or parameter value is refused.

    The message is one line: ``<source>: <field>[<index>]: <reason>``, e.g.
    ``/joint_states: name[3]: 'joint_2' is named twice (also at 1): nothing tells which
    value is true``. :mod:`lfd_ros.inbound` raises it for everything a node takes.

    Attributes
    ----------
    source : str
        The topic, service, file or parameter the input came from.
    field : str
        The message field (``name``, ``position``, ``pose.orientation``, ``data``, …).
    index : int or None
        The element of ``field`` that is wrong, when one is.
    reason : str
        What is wrong.
    """

    def __init__(self, source: str, field: str, reason: str, index: int | None = None) -> None:
        where = field if index is None else f"{field}[{index}]"
        super().__init__(f"{source}: {where}: {reason}" if source else f"{where}: {reason}")
        self.source, self.field, self.index, self.reason = source, field, index, reason

    def __reduce__(self) -> tuple[type, tuple[str, str, str, int | None]]:
        return type(self), (self.source, self.field, self.reason, self.index)


class ConvergenceWarning(UserWarning):
    """An iterative fit (EM, the SEDS optimiser) stopped before meeting its tolerance: the
    model is usable, but may fit the demonstrations worse than it could (``converged_`` is
    False and the fit summary says so)."""


class VelocityWarning(UserWarning):
    """A demonstration's recorded velocities disagree with its positions and are not used."""


class RobotDescriptionError(LfdError, ValueError):
    """A robot description (URDF, DH table) cannot give the kinematic chain asked for: not
    parseable, a link or joint missing, no path from the base to the tip, a joint type or
    value the chain cannot take. The message names the description and the element."""
