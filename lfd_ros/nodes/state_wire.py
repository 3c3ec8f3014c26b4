"""Robot-state messages read straight from their serialized (CDR) bytes.

Converting a taken ``sensor_msgs/JointState`` into its Python message builds some twenty
Python objects and runs every field's setter checks: ~100 µs per message inside the
generator's tick on the 2-core machine, against ~30 µs for taking the bytes alone
(``benchmarks/bench_generator.py``). The generator needs the header stamp, the joint
names and positions (or the pose), so it takes the bytes and reads just those here.

The format is the ROS 2 wire format, plain CDR (XCDR1, what every ROS 2 RMW sends for
these types): a 4-byte encapsulation header (``00 01`` little-endian, ``00 00``
big-endian), then the fields in order, each aligned to its size counted from the end of
that header; strings are a ``uint32`` length (with the NUL) and the bytes; sequences a
``uint32`` count and the elements. Anything else raises :class:`WireFormatError` and the
caller deserializes the message the ordinary way. Pinned against rclpy's own serializer by
``test/test_state_wire.py``.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from lfd_ros.errors import LfdError

FloatArray = NDArray[np.float64]

__all__ = ["JointStateDecoder", "JointStateWire", "PoseWire", "WireFormatError",
           "decode_joint_state", "decode_pose_stamped"]


class _Format(NamedTuple):
    """Readers for one byte order."""

    u32: Callable[[bytes, int], tuple[int]]
    #: The header: int32 sec, uint32 nanosec, uint32 length of the frame id (with its NUL).
    header: Callable[[bytes, int], tuple[int, int, int]]
    double: np.dtype


#: Encapsulation header (CDR_LE, CDR_BE) → its readers.
_FORMATS = {
    b"\x00\x01": _Format(struct.Struct("<I").unpack_from, struct.Struct("<iII").unpack_from,
                         np.dtype("<f8")),
    b"\x00\x00": _Format(struct.Struct(">I").unpack_from, struct.Struct(">iII").unpack_from,
                         np.dtype(">f8")),
}
_ORIGIN = 4  # alignment counts from the end of the encapsulation header


class WireFormatError(LfdError):
    """The bytes are not plain CDR of the expected message (deserialize them instead)."""


class JointStateWire(NamedTuple):
    """What the generator reads of a ``sensor_msgs/JointState``.

    Attributes
    ----------
    stamp : float
        Header stamp, s (0.0 when the publisher left it unset).
    name : list of str
        Joint names.
    position : ndarray, shape (N,)
        Positions (read-only view of the message bytes).
    velocity : ndarray, shape (M,)
        Velocities (often empty).
    """

    stamp: float
    name: list[str]
    position: FloatArray
    velocity: FloatArray


class PoseWire(NamedTuple):
    """What the generator reads of a ``geometry_msgs/PoseStamped``: the header ``stamp``
    (s, 0.0 if unset) and ``pose`` (7,), ``(x, y, z, qx, qy, qz, qw)``."""

    stamp: float
    pose: FloatArray


def _format(data: bytes) -> _Format:
    wire = _FORMATS.get(data[:2])
    if wire is None:
        raise WireFormatError(f"encapsulation {data[:2].hex()} is not plain CDR")
    return wire


def _header(data: bytes, wire: _Format) -> tuple[float, int]:
    """Header stamp (s) and the offset after the frame id."""
    sec, nanosec, length = wire.header(data, _ORIGIN)
    return sec + nanosec * 1e-9, _ORIGIN + 12 + length


def _aligned(offset: int, size: int) -> int:
    return offset + (-(offset - _ORIGIN) % size)


def _doubles(data: bytes, offset: int, wire: _Format) -> tuple[FloatArray, int]:
    """A float64 sequence at ``offset`` and the offset after it."""
    offset = _aligned(offset, 4)
    (count,) = wire.u32(data, offset)
    offset += 4
    if count:
        offset = _aligned(offset, 8)
    values = np.frombuffer(data, dtype=wire.double, count=count, offset=offset)
    return values, offset + 8 * count


class JointStateDecoder:
    """Decodes serialized ``sensor_msgs/JointState`` messages of one publisher.

    The joint names are decoded only when their bytes change: while a publisher keeps its
    joints, each message's names section is compared with the previous one's as bytes,
    and the same ``name`` list object is returned (so callers can cache on identity).
    """

    def __init__(self) -> None:
        self._names_at = -1
        self._names_bytes = b""
        self._names: list[str] = []

    def __call__(self, data: bytes) -> JointStateWire:
        """Stamp, names, positions and velocities of ``data``.

        Raises
        ------
        WireFormatError
            Not plain CDR, or shorter than its fields say.
        """
        wire = _format(data)
        try:
            stamp, start = _header(data, wire)
            start = _aligned(start, 4)
            end = start + len(self._names_bytes)
            if start == self._names_at and data[start:end] == self._names_bytes:
                names = self._names
            else:
                names, end = _strings(data, start, wire)
                self._names_at, self._names_bytes, self._names = start, data[start:end], names
            position, offset = _doubles(data, end, wire)
            velocity, _ = _doubles(data, offset, wire)
        except (struct.error, ValueError, UnicodeDecodeError) as err:
            raise WireFormatError(f"JointState bytes: {err}") from err
        return JointStateWire(stamp, names, position, velocity)


def _strings(data: bytes, offset: int, wire: _Format) -> tuple[list[str], int]:
    """A string sequence at ``offset`` (4-aligned) and the offset after it."""
    (count,) = wire.u32(data, offset)
    offset += 4
    names = []
    for _ in range(count):
        offset = _aligned(offset, 4)
        (length,) = wire.u32(data, offset)
        if length < 1 or offset + 4 + length > len(data):
            raise WireFormatError(f"a string of {length} bytes at {offset}")
        names.append(data[offset + 4:offset + 3 + length].decode())
        offset += 4 + length
    return names, offset


def decode_joint_state(data: bytes) -> JointStateWire:
    """Stamp, names, positions and velocities of a serialized ``sensor_msgs/JointState``
    (:class:`JointStateDecoder` without its cache).

    Raises
    ------
    WireFormatError
        Not plain CDR, or shorter than its fields say.
    """
    return JointStateDecoder()(data)


def decode_pose_stamped(data: bytes) -> PoseWire:
    """Stamp and pose of a serialized ``geometry_msgs/PoseStamped``.

    Raises
    ------
    WireFormatError
        Not plain CDR, or shorter than its fields say.
    """
    wire = _format(data)
    try:
        stamp, offset = _header(data, wire)
        pose = np.frombuffer(data, dtype=wire.double, count=7, offset=_aligned(offset, 8))
    except (struct.error, ValueError) as err:
        raise WireFormatError(f"PoseStamped bytes: {err}") from err
    return PoseWire(stamp, pose)
