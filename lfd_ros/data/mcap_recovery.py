"""Recovering the messages of an MCAP file that was cut off (SIGKILL, power loss): written
clean-room from the MCAP specification (https://mcap.dev/spec), independent of the readers
in ``rosbags`` and ``mcap``.

A file being written has the leading magic ``\\x89MCAP0\\r\\n``, a Header record, then data
records — Schema (``0x03``), Channel (``0x04``), Message (``0x05``) and Chunk (``0x06``)
records, a Chunk holding compressed Schema / Channel / Message records, each chunk followed
by its Message Index records (``0x07``) — and, only once it is closed, Data End (``0x0F``),
the summary section, the Footer (``0x02``) and the trailing magic. Every record is an
opcode (uint8), a length (uint64, little-endian) and that many bytes.

:func:`recover_mcap` reads the records from the start and stops at the first one that is
cut off or does not decode: what came before (every complete chunk whose CRC, when set,
matches) is recovered; the record cut in the middle (typically the last chunk, still being
filled) is lost, with what its header tells of it (its messages' time span) when that much
was written.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

# The chunk decompressors rosbags itself reads MCAP with (its own dependencies).
from rosbags.rosbag2 import storage_mcap

__all__ = [
    "MAGIC",
    "McapChannel",
    "McapMessage",
    "McapSchema",
    "RecoveredMcap",
    "TruncatedBagWarning",
    "recover_mcap",
]

#: The first and last 8 bytes of an MCAP file (format version 0).
MAGIC = b"\x89MCAP0\r\n"

_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _DATA_END = (
    0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F)
_RECORD_PREFIX = 9  # opcode uint8 + length uint64


class TruncatedBagWarning(UserWarning):
    """A bag was cut off while being written; only part of it could be read."""


@dataclass(frozen=True)
class McapSchema:
    """A Schema record: ``name`` (the message type), ``encoding`` (``ros2msg``…), ``data``."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class McapChannel:
    """A Channel record: a topic with its schema and message encoding (``cdr``)."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class McapMessage:
    """A Message record: ``log_time`` and ``publish_time`` in ns, ``data`` the payload."""

    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class RecoveredMcap:
    """What :func:`recover_mcap` read from a (possibly cut) MCAP file.

    Attributes
    ----------
    complete : bool
        The data section is whole (its Data End or the Footer was read): at most the
        summary or the footer was cut.
    chunks : int
        Complete chunks read.
    recovered_bytes, total_bytes : int
        Bytes up to the end of the last record read, and the file's size.
    lost : str
        What is known of the record that was cut off ("" when nothing was).
    """

    schemas: dict[int, McapSchema] = field(default_factory=dict)
    channels: dict[int, McapChannel] = field(default_factory=dict)
    messages: list[McapMessage] = field(default_factory=list)
    complete: bool = False
    chunks: int = 0
    recovered_bytes: int = 0
    total_bytes: int = 0
    lost: str = ""

    def counts(self) -> dict[str, int]:
        """Messages per topic (topics of channels without messages included, as 0)."""
        counts = {channel.topic: 0 for channel in self.channels.values()}
        for message in self.messages:
            channel = self.channels.get(message.channel_id)
            if channel is not None:
                counts[channel.topic] += 1
        return counts

    def summary(self) -> str:
        """One line: messages and topics recovered, and what was lost."""
        counts = self.counts()
        listed = ", ".join(f"{topic} {count}" for topic, count in sorted(counts.items()))
        text = (f"recovered {len(self.messages)} messages on {len(counts)} topics "
                f"({listed or 'none'}) from {self.chunks} complete chunks, "
                f"{self.recovered_bytes} of {self.total_bytes} bytes")
        if self.messages:
            times = [m.log_time for m in self.messages]
            text += f", log times {min(times) * 1e-9:.3f}–{max(times) * 1e-9:.3f} s"
        return text + f"; lost: {self.lost or 'nothing of the data'}"


class _CutError(Exception):
    """A record ends beyond the data (internal: stops the scan)."""


class _Reader:
    """Little-endian fields of one record's bytes."""

    def __init__(self, data: bytes | memoryview) -> None:
        self.data = memoryview(data)
        self.at = 0

    def take(self, size: int) -> memoryview:
        if size < 0 or self.at + size > len(self.data):
            raise _CutError(f"a field of {size} bytes at {self.at} overruns the record "
                       f"({len(self.data)} bytes)")
        piece = self.data[self.at:self.at + size]
        self.at += size
        return piece

    def u16(self) -> int:
        return int(struct.unpack("<H", self.take(2))[0])

    def u32(self) -> int:
        return int(struct.unpack("<I", self.take(4))[0])

    def u64(self) -> int:
        return int(struct.unpack("<Q", self.take(8))[0])

    def string(self) -> str:
        return bytes(self.take(self.u32())).decode("utf-8")

    def rest(self) -> bytes:
        return bytes(self.take(len(self.data) - self.at))


def _records(data: memoryview) -> list[tuple[int, memoryview, int]]:
    """``(opcode, body, end offset)`` of the complete records in ``data`` (from its start),
    up to the first one that is cut."""
    records, at = [], 0
    while at + _RECORD_PREFIX <= len(data):
        opcode = data[at]
        (length,) = struct.unpack_from("<Q", data, at + 1)
        end = at + _RECORD_PREFIX + length
        if end > len(data):
            break
        records.append((opcode, data[at + _RECORD_PREFIX:end], end))
        at = end
    return records


def _metadata(reader: _Reader) -> dict[str, str]:
    pairs = _Reader(reader.take(reader.u32()))
    result = {}
    while pairs.at < len(pairs.data):
        key = pairs.string()
        result[key] = pairs.string()
    return result


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        return bytes(storage_mcap.zstd.decompress(data))
    if compression == "lz4":
        return bytes(storage_mcap.lz4_decompress(data))
    raise ValueError(f"unsupported chunk compression {compression!r}")


class _Scan:
    """The state of one file's scan."""

    def __init__(self, result: RecoveredMcap) -> None:
        self.result = result

    def data_record(self, opcode: int, body: memoryview) -> None:
        """A Schema, Channel or Message record (top level or inside a chunk)."""
        reader = _Reader(body)
        if opcode == _SCHEMA:
            schema_id, name, encoding = reader.u16(), reader.string(), reader.string()
            self.result.schemas[schema_id] = McapSchema(schema_id, name, encoding,
                                                        bytes(reader.take(reader.u32())))
        elif opcode == _CHANNEL:
            channel_id, schema_id = reader.u16(), reader.u16()
            topic, encoding = reader.string(), reader.string()
            self.result.channels[channel_id] = McapChannel(channel_id, schema_id, topic,
                                                           encoding, _metadata(reader))
        elif opcode == _MESSAGE:
            channel_id, sequence = reader.u16(), reader.u32()
            log_time, publish_time = reader.u64(), reader.u64()
            self.result.messages.append(McapMessage(channel_id, sequence, log_time,
                                                    publish_time, reader.rest()))

    def chunk(self, body: memoryview) -> None:
        """A Chunk: its records, after the CRC check (all or nothing)."""
        reader = _Reader(body)
        reader.u64(), reader.u64()  # message start / end time
        size, crc = reader.u64(), reader.u32()
        compression = reader.string()
        raw = _decompress(compression, bytes(reader.take(reader.u64())), size)
        if len(raw) != size:
            raise ValueError(f"chunk decompresses to {len(raw)} bytes, not {size}")
        if crc and zlib.crc32(raw) != crc:
            raise ValueError("chunk CRC mismatch")
        inner = memoryview(raw)
        records = _records(inner)
        if (records[-1][2] if records else 0) != len(inner):
            raise ValueError("chunk ends inside a record")
        saved = (dict(self.result.schemas), dict(self.result.channels),
                 len(self.result.messages))
        try:
            for opcode, record, _ in records:
                self.data_record(opcode, record)
        except (_CutError, UnicodeDecodeError):
            self.result.schemas, self.result.channels = saved[0], saved[1]
            del self.result.messages[saved[2]:]
            raise
        self.result.chunks += 1


_NAMES = {_SCHEMA: "schema", _CHANNEL: "channel", _MESSAGE: "message",
          0x07: "message index, no message lost", 0x08: "chunk index",
          0x0B: "statistics", 0x0C: "metadata", 0x0D: "metadata index"}


def _describe_cut(data: memoryview, at: int) -> str:
    """What the bytes from ``at`` (a record that does not decode or is cut) tell."""
    left = len(data) - at
    if left < _RECORD_PREFIX or data[at] != _CHUNK:
        name = _NAMES.get(data[at], "") if left else ""
        return f"the last {left} bytes (an incomplete {name or 'record'})"
    body = data[at + _RECORD_PREFIX:]
    text = f"the last {left} bytes (an incomplete chunk"
    if len(body) >= 16:
        start, end = struct.unpack_from("<QQ", body, 0)
        if start <= end:
            text += f" of messages logged {start * 1e-9:.3f}–{end * 1e-9:.3f} s"
    return text + ")"


def recover_mcap(path: str | Path) -> RecoveredMcap:
    """Every message of ``path`` up to its first cut or undecodable record.

    Parameters
    ----------
    path : str or Path
        An ``.mcap`` file, complete or cut off.

    Returns
    -------
    RecoveredMcap
        Schemas, channels and messages (file order) of the complete records, and what was
        lost.

    Raises
    ------
    ValueError
        The file does not start with the MCAP magic and a Header record (naming the file).
    """
    path = Path(path)
    data = memoryview(path.read_bytes())
    result = RecoveredMcap(total_bytes=len(data))
    if bytes(data[:len(MAGIC)]) != MAGIC:
        raise ValueError(f"{path}: not an MCAP file (no leading magic)")
    records = _records(data[len(MAGIC):])
    if not records or records[0][0] != _HEADER:
        raise ValueError(f"{path}: not an MCAP file (no Header record after the magic)")
    scan = _Scan(result)
    at = len(MAGIC) + records[0][2]
    result.recovered_bytes = at
    for opcode, body, end in records[1:]:
        if opcode in (_DATA_END, _FOOTER):
            result.complete = True
            result.recovered_bytes = at = len(MAGIC) + end
            if opcode == _DATA_END and bytes(data[-len(MAGIC):]) != MAGIC:
                result.lost = "nothing of the data (the summary section or footer is cut)"
            return result
        try:
            if opcode == _CHUNK:
                scan.chunk(body)
            else:
                scan.data_record(opcode, body)
        except (_CutError, UnicodeDecodeError, ValueError, storage_mcap.zstd.ZstdError) as err:
            result.lost = f"{_describe_cut(data, at)}: {err}"
            return result
        at = len(MAGIC) + end
        result.recovered_bytes = at
    if at < len(data):
        result.lost = _describe_cut(data, at)
    return result
