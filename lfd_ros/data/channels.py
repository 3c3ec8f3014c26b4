"""Demonstrations with channels: other recorded signals of the same motion (a reference, a
force) carried as extra columns, so preprocessing resamples and smooths them together.

A model fitted from more than one topic of a recording (the tele-cooperative assistance:
the slave's state, the reference it was pulled to and the coupling force) reads the state
as the demonstrations and each channel topic the same way (the same split into
demonstrations). :func:`attach_channels` interpolates each channel at the state's sample
times and appends its D columns named ``<channel>/<state name>``; :func:`split_channels`
takes them apart again::

    names = (q1, …, qD, reference/q1, …, reference/qD, force/q1, …, force/qD)

A channel's columns are matched to the state's by name when it carries the state's names
(a ``JointState`` of the same joints), else by position when it has D columns (a
``Float64MultiArray`` in the state's order). Each channel is linearly interpolated at the
state's times and held at its first / last value outside its own span.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.errors import DemonstrationError, MissingNameError

FloatArray = NDArray[np.float64]

__all__ = ["SEPARATOR", "attach_channels", "channel_name", "split_channels"]

SEPARATOR = "/"


def channel_name(channel: str, name: str) -> str:
    """The column name of state dimension ``name`` in ``channel``."""
    return f"{channel}{SEPARATOR}{name}"


def _columns(state: Demonstration, other: Demonstration, channel: str) -> FloatArray:
    """``other``'s columns in ``state``'s order (by name, else by position), (T_c, D)."""
    if set(state.names) <= set(other.names):
        return other.select(state.names).positions
    if other.n_dims == state.n_dims:
        return other.positions
    raise MissingNameError(
        f"{other.label}: channel {channel} has dimensions {list(other.names)}; it needs "
        f"the state's {list(state.names)} or {state.n_dims} values in their order")


def attach_channels(demos: DemonstrationSet, channels: Mapping[str, DemonstrationSet]
                    ) -> DemonstrationSet:
    """Each demonstration with every channel's columns appended (see the module docstring).

    Parameters
    ----------
    demos : DemonstrationSet
        N demonstrations of D dimensions (the state).
    channels : mapping of str to DemonstrationSet
        Channel name → its N demonstrations, paired with ``demos`` in order.

    Returns
    -------
    DemonstrationSet
        N demonstrations of D (1 + len(channels)) dimensions; velocities dropped (they are
        estimated again by preprocessing).

    Raises
    ------
    DemonstrationError
        A channel with another number of demonstrations, or whose span does not overlap
        its demonstration's.
    MissingNameError
        A channel whose dimensions match neither the state's names nor their number.
    """
    for channel, others in channels.items():
        if len(others) != len(demos):
            raise DemonstrationError(
                f"channel {channel}: {len(others)} demonstrations on "
                f"{others[0].source.topic or 'its topic'}, but {len(demos)} on the state "
                f"topic {demos[0].source.topic}; both must be cut the same way (split)")
    attached = []
    for index, state in enumerate(demos):
        positions = [state.positions]
        names = list(state.names)
        for channel, others in channels.items():
            other = others[index]
            if other.times[-1] < state.times[0] or other.times[0] > state.times[-1]:
                raise DemonstrationError(
                    f"{other.label}: channel {channel} spans [{other.times[0]:.3f}, "
                    f"{other.times[-1]:.3f}] s, which misses {state.label} "
                    f"[{state.times[0]:.3f}, {state.times[-1]:.3f}] s")
            values = _columns(state, other, channel)
            positions.append(np.column_stack([np.interp(state.times, other.times, column)
                                              for column in values.T]))
            names += [channel_name(channel, name) for name in state.names]
        attached.append(state.replace(positions=np.hstack(positions), names=tuple(names),
                                      velocities=None, accelerations=None))
    return DemonstrationSet(attached)


def split_channels(demo: Demonstration, channels: Sequence[str]
                   ) -> tuple[tuple[str, ...], FloatArray, dict[str, FloatArray]]:
    """The state names, the state positions (T, D) and each channel's (T, D) of a
    demonstration made by :func:`attach_channels`.

    Raises
    ------
    MissingNameError
        A channel column is missing.
    """
    prefixes = tuple(channel + SEPARATOR for channel in channels)
    names = tuple(n for n in demo.names if not n.startswith(prefixes))
    state = demo.select(names).positions
    return names, state, {channel: demo.select([channel_name(channel, n) for n in names])
                          .positions for channel in channels}
