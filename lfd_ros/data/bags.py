"""Reading demonstrations from bags and writing bags, on ``rosbags``: the one module that
touches bag files.

Readable: rosbag2 folders (mcap or sqlite3 storage), bare ``.mcap`` / ``.db3`` files, and
ROS 1 ``.bag`` files. Message types read as demonstrations:

========================================  ===============================================
``sensor_msgs/msg/JointState``            joints selected and ordered by name; velocities
                                          when every message has them
``geometry_msgs/msg/PoseStamped``         ``x, y, z, qx, qy, qz, qw``
``geometry_msgs/msg/PointStamped``        ``x, y, z``
``nav_msgs/msg/Path``                     each message is one demonstration
``std_msgs/msg/Float64MultiArray``        ``q0 … q{D-1}``, receive times
``tf2_msgs/msg/TFMessage`` (``/tf``)      pose of a child frame in a parent frame,
                                          composed along the chain (``/tf_static`` too)
========================================  ===============================================

Sample times are header stamps, or the bag's receive time where a stamp is zero.

An mcap bag cut off while being written (SIGKILL, power loss: no summary, no footer, no
``metadata.yaml``, e.g. left in a recorder's ``.writing/`` folder) is read up to its last
complete chunk (:mod:`lfd_ros.data.mcap_recovery`), with a :class:`TruncatedBagWarning`
saying how many messages on which topics were recovered and what was lost.
Written bags are rosbag2 (metadata version 9, Jazzy; mcap with zstd chunks by default,
or sqlite3) or ROS 1, serialised with the ``Stores.ROS2_JAZZY`` / ``ROS1_NOETIC`` typestores.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import sqlite3
import struct
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag1 import ReaderError as Ros1ReaderError
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import ReaderError as Ros2ReaderError
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.rosbag2 import storage_mcap, storage_sqlite3
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, TypesysError, get_typestore

from lfd_ros.data import conversions as conv
from lfd_ros.data import quaternion
from lfd_ros.data.demonstration import Demonstration, DemonstrationSet, Source
from lfd_ros.data.joint_selector import JointSelector
from lfd_ros.data.mcap_recovery import RecoveredMcap, TruncatedBagWarning, recover_mcap

__all__ = ["TruncatedBagWarning"]  # re-exported: what readers of cut-off bags warn
from lfd_ros.data.preprocessing import clean_samples
from lfd_ros.data.segmentation import split_on_gaps, split_on_markers
from lfd_ros.data.tf_tree import TransformSeries, TransformTree
from lfd_ros.errors import (
    BagError,
    DemonstrationError,
    LfdError,
    MissingNameError,
    TopicNotFoundError,
    UnsupportedMessageTypeError,
)

FloatArray = NDArray[np.float64]
PathLike = str | Path
SplitMode = Literal["gap", "marker", "none"]

BAG_SUFFIXES = (".mcap", ".db3", ".bag")
READABLE_TYPES = (
    conv.JOINT_STATE,
    conv.POSE_STAMPED,
    conv.POINT_STAMPED,
    conv.PATH,
    conv.FLOAT64_MULTI_ARRAY,
    conv.TF_MESSAGE,
)
DEFAULT_TOPIC = "/joint_states"
DEFAULT_MAX_GAP = 0.5
TF_TOPICS = ("/tf", "/tf_static")
_ROS2_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


# --------------------------------------------------------------------------- opening


def find_bags(path: PathLike) -> list[Path]:
    """The bags at ``path``: the bag itself, or the bags directly inside a folder.

    Raises
    ------
    BagError
        The path is missing, is a file that is not a bag, or a folder with no bag.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such file or folder")
    if path.is_file():
        if path.suffix not in BAG_SUFFIXES:
            raise BagError(
                f"{path}: not a bag (expected a rosbag2 folder, .mcap, .db3 or .bag file)"
            )
        return [path]
    if (path / "metadata.yaml").exists():
        return [path]
    inside = sorted(
        child
        for child in path.iterdir()
        if (child.is_dir() and (child / "metadata.yaml").exists())
        or (child.is_file() and child.suffix in (".mcap", ".bag"))
    )
    if not inside:
        raise BagError(
            f"{path}: folder holds no bag (no metadata.yaml, and no bag folders, .mcap or "
            ".bag files inside)"
        )
    return inside


#: What reading a truncated or corrupt bag raises: rosbags' own errors, its decompressors'
#: (zstd, lz4: RuntimeError), sqlite3/apsw for .db3, the OS, the value, index, struct
#: and overflow errors of parsing cut or overwritten records, and the memory error of an
#: overwritten length that asks for petabytes (found by fuzzing the bundled bags). Anything
#: else is a bug and is not reported as a bad bag.
BAG_READ_ERRORS: tuple[type[BaseException], ...] = (
    AnyReaderError, Ros1ReaderError, Ros2ReaderError, SerdeError, TypesysError,
    # the zstd module and apsw as rosbags imports them (rosbags is pinned to 0.11)
    storage_mcap.zstd.ZstdError, storage_sqlite3.apsw.Error, RuntimeError, sqlite3.Error,
    OSError, EOFError, struct.error, ValueError, IndexError, KeyError, OverflowError,
    MemoryError,
)

@contextmanager
def open_bag(path: PathLike) -> Iterator[AnyReader]:
    """Open one bag with ``rosbags.highlevel.AnyReader``, turning its failures into
    :class:`BagError` naming the bag.

    Bags without embedded message definitions are read with the Jazzy typestore.
    """
    path = Path(path)
    bags = find_bags(path)
    if len(bags) != 1 or bags[0] != path:
        raise BagError(f"{path}: a folder of {len(bags)} bags, not one bag; name one of them")
    try:
        reader = AnyReader([path], default_typestore=_ROS2_TYPESTORE)
        reader.open()
    except BAG_READ_ERRORS as err:
        repaired = _recovered_copy(path, err)
        if repaired is None:
            raise BagError(
                f"{path}: cannot open the bag, it is truncated or corrupt ({err})") from err
        reader = AnyReader([repaired], default_typestore=_ROS2_TYPESTORE)
        reader.open()
    try:
        yield reader
    except LfdError:
        raise
    except BAG_READ_ERRORS as err:
        raise BagError(f"{path}: cannot read the bag, it is truncated or corrupt ({err})") from err
    finally:
        reader.close()


#: Recovered copies of cut-off bags, by (path, size, mtime): made once per process.
_RECOVERED: dict[tuple[str, int, int], tuple[tempfile.TemporaryDirectory[str], Path, str]] = {}


def _mcap_file(path: Path) -> Path | None:
    """The .mcap file of a bag (the file itself, or the one .mcap in a bag folder)."""
    if path.is_file():
        return path if path.suffix == ".mcap" else None
    files = sorted(path.glob("*.mcap"))
    return files[0] if len(files) == 1 else None


def _recovered_copy(path: Path, error: BaseException) -> Path | None:
    """A rosbag2 copy of the complete chunks of an mcap bag rosbags cannot open (warning
    :class:`TruncatedBagWarning`), or None when ``path`` is no mcap file.

    Raises
    ------
    BagError
        The bag was cut off before its first complete chunk: nothing to read.
    """
    mcap = _mcap_file(path)
    if mcap is None:
        return None
    status = mcap.stat()
    key = (str(mcap.resolve()), status.st_size, status.st_mtime_ns)
    if key not in _RECOVERED:
        try:
            recovered = recover_mcap(mcap)
        except (OSError, ValueError):
            return None
        if not recovered.messages:
            raise BagError(f"{path}: cannot open the bag, it is truncated or corrupt ({error}); "
                           "cut off before its first complete chunk, nothing to recover "
                           f"({recovered.summary()})") from error
        folder = tempfile.TemporaryDirectory(prefix="lfd_recovered_")
        repaired = Path(folder.name) / mcap.stem
        _write_recovered(recovered, repaired)
        _RECOVERED[key] = (folder, repaired, recovered.summary())
    _, repaired, summary = _RECOVERED[key]
    warnings.warn(f"{path}: truncated bag (cut off while being written, or damaged; rosbags "
                  f"could not open it: {error}): {summary}", TruncatedBagWarning, stacklevel=4)
    return repaired


def _write_recovered(recovered: RecoveredMcap, path: Path) -> None:
    """The recovered messages as a complete rosbag2 mcap bag at ``path``."""
    writer = Ros2Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        connections = {}
        for channel in recovered.channels.values():
            if not any(m.channel_id == channel.id for m in recovered.messages):
                continue
            schema = recovered.schemas.get(channel.schema_id)
            msgtype = schema.name if schema is not None else ""
            if msgtype in _ROS2_TYPESTORE.types:
                connections[channel.id] = writer.add_connection(
                    channel.topic, msgtype, typestore=_ROS2_TYPESTORE)
            elif schema is not None and schema.encoding == "ros2msg":
                connections[channel.id] = writer.add_connection(
                    channel.topic, msgtype, msgdef=schema.data.decode(), rihs01="")
        for message in recovered.messages:
            connection = connections.get(message.channel_id)
            if connection is not None:
                writer.write(connection, message.log_time, message.data)
    finally:
        writer.close()


# --------------------------------------------------------------------------- inspecting


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: ``rate_hz`` is ``1 / median`` period of its receive times, so
    pauses between demonstrations do not lower it (0 with fewer than two messages)."""

    name: str
    msgtype: str
    count: int
    rate_hz: float


@dataclass(frozen=True)
class BagInfo:
    """Summary of one bag: times in seconds of the bag clock."""

    path: Path
    storage: str
    start_time: float
    end_time: float
    topics: tuple[TopicInfo, ...] = field(default_factory=tuple)

    @property
    def duration(self) -> float:
        """``end_time − start_time`` in seconds."""
        return self.end_time - self.start_time

    @property
    def message_count(self) -> int:
        """Messages in the bag."""
        return sum(topic.count for topic in self.topics)

    def topic(self, name: str) -> TopicInfo:
        """The topic called ``name``; :class:`TopicNotFoundError` listing the others."""
        for topic in self.topics:
            if topic.name == name:
                return topic
        raise TopicNotFoundError(_no_topic_message(self.path, name, self.topics))


def _no_topic_message(path: Path, name: str, topics: Sequence[TopicInfo]) -> str:
    listed = ", ".join(f"{t.name} ({t.msgtype})" for t in topics) or "none"
    return f"{path}: topic {name!r} is not in the bag; topics: {listed}"


def _storage_of(path: Path) -> str:
    if path.suffix == ".bag":
        return "ros1"
    if path.suffix == ".db3" or any(path.glob("*.db3")):
        return "sqlite3"
    return "mcap"


def bag_info(path: PathLike) -> BagInfo:
    """Topics, types, message counts and rates of one bag (no message is deserialised)."""
    path = Path(path)
    with open_bag(path) as reader:
        stamps: dict[str, list[int]] = {}
        for connection, timestamp, _ in reader.messages():
            stamps.setdefault(connection.topic, []).append(timestamp)
        topics = []
        for name, info in sorted(reader.topics.items()):
            times = np.sort(np.asarray(stamps.get(name, []), dtype=np.float64)) * 1e-9
            period = float(np.median(np.diff(times))) if times.size > 1 else 0.0
            rate = 1.0 / period if period > 0 else 0.0
            topics.append(TopicInfo(name, info.msgtype or "?", int(times.size), rate))
        every = np.concatenate([np.asarray(v, dtype=np.float64) for v in stamps.values()])
        start = float(every.min()) * 1e-9 if every.size else 0.0
        end = float(every.max()) * 1e-9 if every.size else 0.0
    return BagInfo(path, _storage_of(path), start, end, tuple(topics))


def default_topic(path: PathLike, topics: Sequence[tuple[str, str]]) -> str:
    """``/joint_states`` if present, else the first readable ``(name, msgtype)`` that is
    not TF."""
    if any(name == DEFAULT_TOPIC for name, _ in topics):
        return DEFAULT_TOPIC
    for name, msgtype in topics:
        if msgtype in READABLE_TYPES and name not in TF_TOPICS:
            return name
    raise TopicNotFoundError(
        f"{path}: no topic of a readable type; readable types: {', '.join(READABLE_TYPES)}"
    )


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class Recording:
    """Raw samples of one topic (before splitting): times sorted, duplicates merged.
    ``whole`` recordings (a ``nav_msgs/Path`` message) are one demonstration each."""

    times: FloatArray
    positions: FloatArray
    velocities: FloatArray | None
    names: tuple[str, ...]
    frame_id: str
    whole: bool = False


def _sample_time(msg: Any, receive_ns: int) -> float:
    stamp = msg.header.stamp
    if stamp.sec == 0 and stamp.nanosec == 0:
        return receive_ns * 1e-9
    return conv.stamp_to_seconds(stamp)


def _connections(reader: AnyReader, path: Path, topic: str) -> list[Any]:
    connections = [c for c in reader.connections if c.topic == topic]
    if not connections:
        topics = [
            TopicInfo(name, info.msgtype or "?", info.msgcount, 0.0)
            for name, info in sorted(reader.topics.items())
        ]
        raise TopicNotFoundError(_no_topic_message(path, topic, topics))
    return connections


def _check_type(path: Path, topic: str, msgtype: str, allowed: Sequence[str]) -> None:
    if msgtype not in allowed:
        raise UnsupportedMessageTypeError(
            f"{path}: topic {topic} has type {msgtype}, which cannot be read here; "
            f"readable types: {', '.join(allowed)}"
        )


def _recording(
    times: list[float],
    rows: list[FloatArray] | FloatArray,
    velocity_rows: list[FloatArray] | None,
    names: tuple[str, ...],
    frame_id: str,
    where: str,
) -> Recording:
    if not times:
        raise DemonstrationError(f"{where}: the topic has no messages (empty demonstration)")
    positions = np.asarray(rows, dtype=np.float64).reshape(len(times), -1)
    velocities = None
    if velocity_rows is not None:
        velocities = np.asarray(velocity_rows, dtype=np.float64).reshape(len(times), -1)
    t, p, v = clean_samples(np.asarray(times), positions, velocities, label=where)
    return Recording(t, p, v, names, frame_id)


def _read_joint_states(
    reader: AnyReader, connections: list[Any], where: str, joints: Sequence[str] | None
) -> Recording:
    times: list[float] = []
    rows: list[FloatArray] = []
    velocity_rows: list[FloatArray] | None = []
    select: JointSelector | None = None
    for connection, timestamp, raw in reader.messages(connections):
        msg = reader.deserialize(raw, connection.msgtype)
        if select is None:  # default: every joint of the first message, in its order
            select = JointSelector(joints or list(msg.name), where, finite_positions=False)
        positions, velocities, _ = select(msg)
        times.append(_sample_time(msg, timestamp))
        rows.append(positions)
        if velocity_rows is not None and velocities is not None:
            velocity_rows.append(velocities)
        else:
            velocity_rows = None
    names = select.wanted if select is not None else ()
    return _recording(times, rows, velocity_rows, names, "", where)


def _read_stamped(
    reader: AnyReader, connections: list[Any], where: str, msgtype: str
) -> Recording:
    times: list[float] = []
    rows: list[FloatArray] = []
    frame_id = ""
    is_pose = msgtype == conv.POSE_STAMPED
    for connection, timestamp, raw in reader.messages(connections):
        msg = reader.deserialize(raw, connection.msgtype)
        times.append(_sample_time(msg, timestamp))
        frame_id = msg.header.frame_id
        rows.append(conv.pose_to_array(msg.pose) if is_pose else conv.point_to_array(msg.point))
    names = conv.POSE_NAMES if is_pose else conv.POINT_NAMES
    recording = _recording(times, rows, None, names, frame_id, where)
    if is_pose:
        recording.positions[:, 3:] = quaternion.make_continuous(recording.positions[:, 3:])
    return recording


def _read_multi_array(reader: AnyReader, connections: list[Any], where: str) -> Recording:
    times: list[float] = []
    rows: list[FloatArray] = []
    for connection, timestamp, raw in reader.messages(connections):
        rows.append(conv.multi_array_to_array(reader.deserialize(raw, connection.msgtype)))
        times.append(timestamp * 1e-9)
    sizes = {row.size for row in rows}
    if len(sizes) > 1:
        raise DemonstrationError(f"{where}: messages carry {sorted(sizes)} values (mixed sizes)")
    width = sizes.pop() if sizes else 0
    return _recording(times, rows, None, tuple(f"q{i}" for i in range(width)), "", where)


def _read_paths(
    reader: AnyReader, connections: list[Any], where: str, path_rate_hz: float
) -> list[Recording]:
    recordings = []
    for number, (connection, timestamp, raw) in enumerate(reader.messages(connections)):
        msg = reader.deserialize(raw, connection.msgtype)
        label = f"{where} message {number}"
        times = [conv.stamp_to_seconds(p.header.stamp) for p in msg.poses]
        if times and not any(times):  # unstamped poses: evenly spaced from receive time
            times = list(timestamp * 1e-9 + np.arange(len(times)) / path_rate_hz)
        rows = [conv.pose_to_array(p.pose) for p in msg.poses]
        recording = _recording(times, rows, None, conv.POSE_NAMES, msg.header.frame_id, label)
        recording.positions[:, 3:] = quaternion.make_continuous(recording.positions[:, 3:])
        recordings.append(dataclasses.replace(recording, whole=True))
    return recordings


def read_tf_tree(path: PathLike) -> TransformTree:
    """Every transform on ``/tf`` and ``/tf_static`` of one bag, as a :class:`TransformTree`."""
    path = Path(path)
    samples: dict[tuple[str, str, bool], tuple[list[float], list[FloatArray]]] = {}
    with open_bag(path) as reader:
        connections = [c for c in reader.connections if c.topic in TF_TOPICS]
        if not connections:
            raise TopicNotFoundError(
                f"{path}: no /tf or /tf_static topic; topics: {', '.join(sorted(reader.topics))}"
            )
        for connection in connections:
            _check_type(path, connection.topic, connection.msgtype, (conv.TF_MESSAGE,))
        for connection, timestamp, raw in reader.messages(connections):
            static = connection.topic == "/tf_static"
            for transform in reader.deserialize(raw, connection.msgtype).transforms:
                key = (transform.header.frame_id, transform.child_frame_id, static)
                times, rows = samples.setdefault(key, ([], []))
                times.append(_sample_time(transform, timestamp))
                rows.append(conv.transform_to_array(transform.transform))
    tree = TransformTree()
    for (parent, child, static), (times, rows) in samples.items():
        label = f"{path} TF {parent}->{child}"
        t, p, _ = clean_samples(np.asarray(times), np.asarray(rows), label=label)
        p[:, 3:] /= np.linalg.norm(p[:, 3:], axis=1, keepdims=True)
        tree.add(TransformSeries(parent, child, t, p, static))
    return tree


def read_recordings(
    path: PathLike,
    topic: str | None = None,
    *,
    joints: Sequence[str] | None = None,
    parent_frame: str | None = None,
    child_frame: str | None = None,
    path_rate_hz: float = 100.0,
) -> tuple[str, list[Recording]]:
    """Raw samples of ``topic`` in one bag; a ``nav_msgs/Path`` topic gives one recording
    per message, every other type one recording.

    Returns the topic read (the default one when ``topic`` is None) and the recordings.

    Parameters
    ----------
    topic : str, optional
        Default: ``/joint_states`` if present, else the first readable topic.
    joints : sequence of str, optional
        JointState only: joints to keep, in this order (default: all, in message order).
    parent_frame, child_frame : str
        ``/tf`` only: the pose of ``child_frame`` in ``parent_frame`` is read.
    path_rate_hz : float
        Path only: spacing of poses whose stamps are all zero.
    """
    path = Path(path)
    if topic in TF_TOPICS:
        if not parent_frame or not child_frame:
            tree = read_tf_tree(path)
            edges = ", ".join(f"{e.parent}->{e.child}" for e in tree.edges)
            raise MissingNameError(
                f"{path}: reading {topic} needs a parent and a child frame; transforms: {edges}"
            )
        times, poses = read_tf_tree(path).lookup(parent_frame, child_frame)
        where = f"{path} {topic} {parent_frame}->{child_frame}"
        if times.size == 1:
            raise DemonstrationError(f"{where}: only static transforms, no motion recorded")
        return topic, [Recording(times, poses, None, conv.POSE_NAMES, parent_frame)]
    with open_bag(path) as reader:
        if topic is None:
            topic = default_topic(
                path, [(name, info.msgtype or "") for name, info in reader.topics.items()]
            )
        connections = _connections(reader, path, topic)
        msgtype = connections[0].msgtype
        _check_type(path, topic, msgtype, READABLE_TYPES[:-1])
        where = f"{path} topic {topic}"
        if msgtype == conv.JOINT_STATE:
            return topic, [_read_joint_states(reader, connections, where, joints)]
        if joints is not None:
            raise MissingNameError(f"{where}: joints are selected on JointState only ({msgtype})")
        if msgtype == conv.PATH:
            return topic, _read_paths(reader, connections, where, path_rate_hz)
        if msgtype == conv.FLOAT64_MULTI_ARRAY:
            return topic, [_read_multi_array(reader, connections, where)]
        return topic, [_read_stamped(reader, connections, where, msgtype)]


def read_markers(path: PathLike, topic: str) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Receive times (s) and values of a ``std_msgs/Bool`` start/stop marker topic."""
    path = Path(path)
    with open_bag(path) as reader:
        connections = _connections(reader, path, topic)
        _check_type(path, topic, connections[0].msgtype, (conv.BOOL,))
        times, values = [], []
        for connection, timestamp, raw in reader.messages(connections):
            times.append(timestamp * 1e-9)
            values.append(bool(reader.deserialize(raw, connection.msgtype).data))
    order = np.argsort(times, kind="stable")
    return np.asarray(times)[order], np.asarray(values, dtype=bool)[order]


def read_demonstrations(
    paths: PathLike | Sequence[PathLike],
    topic: str | None = None,
    *,
    joints: Sequence[str] | None = None,
    dims: Sequence[str] | None = None,
    parent_frame: str | None = None,
    child_frame: str | None = None,
    split: SplitMode = "gap",
    max_gap: float = DEFAULT_MAX_GAP,
    marker_topic: str | None = None,
    min_samples: int = 2,
    path_rate_hz: float = 100.0,
) -> DemonstrationSet:
    """Demonstrations of one skill from one or more bags.

    Parameters
    ----------
    paths : path or sequence of paths
        Bags (rosbag2 folders, .mcap, .db3, .bag) or folders of bags.
    topic : str, optional
        Topic to read (default: ``/joint_states`` if present, else the first readable one).
        ``/tf`` needs ``parent_frame`` and ``child_frame``.
    joints : sequence of str, optional
        JointState: joints to keep, in order; extra joints (gripper fingers) are ignored.
    dims : sequence of str, optional
        Dimensions to keep by name after reading, e.g. ``["x", "y"]`` of a PointStamped.
    split : {"gap", "marker", "none"}
        ``gap``: a new demonstration after a pause longer than ``max_gap`` s; ``marker``:
        samples between ``True`` and ``False`` on the ``std_msgs/Bool`` ``marker_topic``;
        ``none``: each bag (each Path message) is one demonstration.
    min_samples : int
        Segments shorter than this are dropped as noise (e.g. a stray message).

    Raises
    ------
    BagError, TopicNotFoundError, UnsupportedMessageTypeError, MissingNameError,
    DemonstrationError
        With a one-line message naming the bag, topic, joint or frame.
    """
    if isinstance(paths, str | Path):
        paths = [paths]
    if split not in ("gap", "marker", "none"):
        raise ValueError(f"split must be 'gap', 'marker' or 'none', got {split!r}")
    if split == "marker" and not marker_topic:
        raise ValueError("split='marker' needs marker_topic (a std_msgs/Bool topic)")
    bags = [bag for path in paths for bag in find_bags(path)]
    if not bags:
        raise BagError("no bag given")
    demos: list[Demonstration] = []
    for bag in bags:
        bag_topic, recordings = read_recordings(
            bag,
            topic,
            joints=joints,
            parent_frame=parent_frame,
            child_frame=child_frame,
            path_rate_hz=path_rate_hz,
        )
        for recording in recordings:
            if split == "none" or recording.whole:
                pieces = [slice(0, recording.times.size)]
            elif split == "gap":
                pieces = split_on_gaps(recording.times, max_gap)
            else:
                assert marker_topic is not None
                pieces = split_on_markers(recording.times, *read_markers(bag, marker_topic))
            for piece in pieces:
                if piece.stop - piece.start < min_samples:
                    continue
                number = len(demos)
                times = recording.times[piece]
                velocities = recording.velocities
                demo = Demonstration(
                    times=times,
                    positions=recording.positions[piece],
                    names=recording.names,
                    velocities=None if velocities is None else velocities[piece],
                    frame_id=recording.frame_id,
                    source=Source(str(bag), bag_topic, float(times[0]), float(times[-1])),
                    label=f"demonstration {number} ({bag} {bag_topic} at {times[0]:.3f} s)",
                )
                demos.append(demo.select(dims) if dims is not None else demo)
    if not demos:
        where = ", ".join(str(b) for b in bags)
        raise DemonstrationError(f"{where}: no demonstration found on topic {topic or '(default)'}")
    return DemonstrationSet(demos)


# --------------------------------------------------------------------------- writing


StorageName = Literal["mcap", "sqlite3", "ros1"]


class BagWriter:
    """Write messages to a new bag.

    Parameters
    ----------
    path : path
        rosbag2 folder to create (``mcap``/``sqlite3``), or a ``.bag`` file (``ros1``).
    storage : {"mcap", "sqlite3", "ros1"}
        Storage format; ``mcap`` chunks are zstd-compressed.
    version : {8, 9}
        rosbag2 metadata version: 9 for Jazzy, 8 if Humble must read the bag.
    overwrite : bool
        Remove an existing bag at ``path`` first.

    Examples
    --------
    >>> with BagWriter("out") as bag:                              # doctest: +SKIP
    ...     msg = conv.make_bool(bag.types, True)
    ...     bag.write("/recording", conv.BOOL, msg, seconds=1.5)
    """

    def __init__(
        self,
        path: PathLike,
        *,
        storage: StorageName = "mcap",
        version: Literal[8, 9] = 9,
        overwrite: bool = False,
    ) -> None:
        self.path = Path(path)
        self.storage = storage
        if storage not in ("mcap", "sqlite3", "ros1"):
            raise ValueError(f"storage must be 'mcap', 'sqlite3' or 'ros1', got {storage!r}")
        if storage == "ros1" and self.path.suffix != ".bag":
            raise ValueError(f"{self.path}: a ROS 1 bag path must end in .bag")
        if self.path.exists():
            if not overwrite:
                raise BagError(f"{self.path}: already exists (pass overwrite=True to replace it)")
            if self.path.is_dir():
                shutil.rmtree(self.path)
            else:
                self.path.unlink()
        store = Stores.ROS1_NOETIC if storage == "ros1" else Stores.ROS2_JAZZY
        self.typestore = get_typestore(store)
        self._writer: Ros1Writer | Ros2Writer
        if storage == "ros1":
            self._writer = Ros1Writer(self.path)
        else:
            plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
            self._writer = Ros2Writer(self.path, version=version, storage_plugin=plugin)
            if storage == "mcap":
                self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._connections: dict[str, Any] = {}

    @property
    def types(self) -> Any:
        """Message classes of this bag's typestore, keyed ``"pkg/msg/Name"``."""
        return self.typestore.types

    def __enter__(self) -> BagWriter:
        self._writer.open()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._writer.close()

    def _connection(self, topic: str, msgtype: str) -> Any:
        connection = self._connections.get(topic)
        if connection is None:
            connection = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
            self._connections[topic] = connection
        elif connection.msgtype != msgtype:
            raise ValueError(f"topic {topic} was added as {connection.msgtype}, not {msgtype}")
        return connection

    def write(self, topic: str, msgtype: str, msg: Any, seconds: float) -> None:
        """Serialise ``msg`` (a message of this bag's typestore) and record it at ``seconds``."""
        connection = self._connection(topic, msgtype)
        if self.storage == "ros1":
            data = self.typestore.serialize_ros1(msg, msgtype)
        else:
            data = self.typestore.serialize_cdr(msg, msgtype)
        self._writer.write(connection, round(seconds * 1e9), data)

    def write_serialized(self, topic: str, msgtype: str, data: bytes,
                         nanoseconds: int) -> None:
        """Record ``data``, a message already serialised for this bag (CDR for rosbag2, as
        a ROS 2 subscription receives it), at ``nanoseconds`` (bag time, ns)."""
        self._writer.write(self._connection(topic, msgtype), int(nanoseconds), data)

    def flush(self) -> None:
        """Write the messages so far to the disk (mcap: close the pending chunk, flush and
        fsync the file): a bag cut off later (SIGKILL, power loss) still holds them, readable
        up to its last complete chunk. Other storages: nothing (they are written at close)."""
        storage = getattr(self._writer, "storage", None)
        if self.storage != "mcap" or not isinstance(storage, storage_mcap.McapWriter):
            return
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())
