"""The model topic in a process of its own: a model message is received, parsed and checked
there, and only the result crosses to the node's process.

Why a process: a 139 MB model message (a DMP with 10⁶ weights per joint) holds the GIL in
the node's process for 0.36 s while rclpy takes it (0.52 s taken as raw bytes) and for
seconds in ``json.loads``, measured on the 2-core machine; no thread keeps a 200 Hz tick
going through that (docs/generator.md). Here the subscription, the take and the parse run
in a child (``python -m lfd_ros.nodes.model_receiver DOMAIN TOPIC NAME NAMESPACE``), which
writes one frame per model to its stdout: a JSON header ``["model", data]`` — the
model's dict, checked by the inbound layer (:mod:`lfd_ros.inbound.model_json`: size,
parser, builder), its large numeric lists replaced by references to float64 buffers that
follow the header as raw bytes, so the node reads them into their buffers with the GIL
released and never builds millions of Python floats (no pickle: frames are data) — or
``["refused", reason]``. The node rebuilds the model from ``data``
(:func:`~lfd_ros.models.serialization.model_from_dict`) on a worker thread
(:mod:`lfd_ros.nodes.model_intake`).

The child takes the newest message (depth 1, latched) after each parse, so a model that
arrives while another is parsed supersedes whatever came between. It exits when its stdin
closes (the node stopped or died) or on SIGINT/SIGTERM. With ``--file PATH MAX_BYTES`` it
reads that model file instead, writes its one frame and exits (a model file set while the
node runs is read here too, not on the control thread).
"""

from __future__ import annotations

import io
import json
import os
import struct
import sys
import threading
from typing import Any, BinaryIO

import numpy as np

from lfd_ros.inbound.model_json import (
    MAX_MODEL_BYTES,
    build_model,
    parse_model_data,
    read_model_data,
)
from lfd_ros.models.serialization import ModelFormatError

__all__ = ["ARRAY_MIN_SIZE", "NICENESS", "arrays_for_lists", "parse", "parse_file", "read_frame",
           "write_frame"]

#: The child's niceness: parsing a large model must not take the CPU from the control loop
#: (2 cores).
NICENESS = 10
#: Numeric lists with at least this many numbers travel as float64 arrays.
ARRAY_MIN_SIZE = 256
_HEADER = struct.Struct("<QQ")  # JSON header length, number of array buffers
_ARRAY = "__array__"
_LENGTH = struct.Struct("<Q")


def _numeric_array(value: list[Any]) -> np.ndarray | None:
    """``value`` as a float64 array when it is a (nested, rectangular) list of numbers."""
    probe: Any = value
    while isinstance(probe, list) and probe:
        probe = probe[0]
    if isinstance(probe, bool) or not isinstance(probe, (int, float)):
        return None
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):  # ragged or mixed: stays a list
        return None
    return array if array.size >= ARRAY_MIN_SIZE else None


def arrays_for_lists(data: Any, where: str) -> Any:
    """``data`` (a parsed model JSON) with every large numeric list as a float64 array.

    Raises
    ------
    ModelFormatError
        A converted list holds NaN or inf (named by its path in ``where``).
    """
    if isinstance(data, dict):
        return {key: arrays_for_lists(item, f"{where}.{key}") for key, item in data.items()}
    if isinstance(data, list):
        array = _numeric_array(data) if len(data) else None
        if array is not None:
            if not np.isfinite(array).all():
                raise ModelFormatError(f"{where} has a non-finite value: model values must "
                                       f"be finite")
            return array
        return [arrays_for_lists(item, f"{where}[{index}]") for index, item in enumerate(data)]
    return data


def parse(message: bytes, source: str, max_bytes: int = MAX_MODEL_BYTES) -> tuple[str, Any]:
    """A ``std_msgs/String`` message's CDR bytes → ``("model", data)`` or
    ``("refused", reason)``: the inbound checks of model text
    (:mod:`lfd_ros.inbound.model_json`: the size before anything is decoded, then any
    parser or builder failure), the large numeric lists as arrays."""
    try:
        if len(message) > max_bytes + 8:  # the CDR header and length around the text
            raise ModelFormatError(f"{source}: the model is {len(message) - 8} bytes, over "
                                   f"the limit of {max_bytes} bytes (max_model_bytes)")
        data = arrays_for_lists(parse_model_data(_cdr_string(message), source, max_bytes),
                                source)
        build_model(data, source)  # the model's own checks, with the arrays
        return "model", data
    except Exception as err:  # any failure is a refusal with its reason
        return "refused", str(err) if isinstance(err, ModelFormatError) else (
            f"{source}: {type(err).__name__}: {err}")


def parse_file(path: str, max_bytes: int = MAX_MODEL_BYTES) -> tuple[str, Any]:
    """The model file ``path`` → ``("model", data)`` or ``("refused", reason)``, as
    :func:`parse` does for a message (:func:`~lfd_ros.inbound.model_json.read_model_data`:
    readable, the size before it is read, the parser; then the builder)."""
    try:
        data = arrays_for_lists(read_model_data(path, max_bytes), path)
        build_model(data, path)
        return "model", data
    except Exception as err:  # any failure is a refusal with its reason
        return "refused", str(err) if isinstance(err, ModelFormatError) else (
            f"{path}: {type(err).__name__}: {err}")


def _cdr_string(message: bytes) -> str:
    """The text of a serialized ``std_msgs/String`` (encapsulation header, uint32 length
    with the terminating NUL, the bytes)."""
    if len(message) < 8:
        raise ModelFormatError(f"not a std_msgs/String message ({len(message)} bytes)")
    order = "<" if message[1] == 1 else ">"
    (length,) = struct.unpack_from(f"{order}I", message, 4)
    if length == 0 or 8 + length > len(message):
        raise ModelFormatError("not a std_msgs/String message (bad length)")
    return message[8:8 + length - 1].decode("utf-8")


def _encode(payload: Any, buffers: list[np.ndarray]) -> Any:
    """``payload`` with each array replaced by ``{"__array__": index, "shape": …}`` (its
    bytes appended to ``buffers``): plain JSON data, never pickle."""
    if isinstance(payload, np.ndarray):
        buffers.append(np.ascontiguousarray(payload, dtype="<f8"))
        return {_ARRAY: len(buffers) - 1, "shape": list(payload.shape)}
    if isinstance(payload, dict):
        return {key: _encode(item, buffers) for key, item in payload.items()}
    if isinstance(payload, (list, tuple)):
        return [_encode(item, buffers) for item in payload]
    return payload


def _decode(header: Any, buffers: list[np.ndarray]) -> Any:
    if isinstance(header, dict):
        if _ARRAY in header:
            return buffers[int(header[_ARRAY])].view("<f8").reshape(header["shape"])
        return {key: _decode(item, buffers) for key, item in header.items()}
    if isinstance(header, list):
        return [_decode(item, buffers) for item in header]
    return header


def write_frame(stream: BinaryIO, kind: str, payload: Any) -> None:
    """One frame: a JSON header ``[kind, payload]`` with the arrays sent after it as raw
    little-endian float64 bytes."""
    buffers: list[np.ndarray] = []
    header = json.dumps([kind, _encode(payload, buffers)]).encode()
    stream.write(_HEADER.pack(len(header), len(buffers)))
    stream.write(b"".join(_LENGTH.pack(buffer.nbytes) for buffer in buffers))
    stream.write(header)
    for buffer in buffers:
        stream.write(memoryview(buffer).cast("B"))
    stream.flush()


def _read_into(stream: io.RawIOBase, buffer: memoryview) -> bool:
    """Fill ``buffer`` from ``stream`` (the read releases the GIL); False at end of file."""
    done = 0
    while done < len(buffer):
        count = stream.readinto(buffer[done:])
        if not count:
            return False
        done += count
    return True


def _read_exact(stream: io.RawIOBase, size: int) -> bytes | None:
    buffer = bytearray(size)
    return bytes(buffer) if _read_into(stream, memoryview(buffer)) else None


def read_frame(stream: io.RawIOBase) -> tuple[str, Any] | None:
    """The next frame of ``stream`` (an unbuffered binary pipe); None at end of file. The
    arrays are read into fresh buffers the result's arrays then use (no copy)."""
    head = _read_exact(stream, _HEADER.size)
    if head is None:
        return None
    size, count = _HEADER.unpack(head)
    lengths_raw = _read_exact(stream, _LENGTH.size * count) if count else b""
    header = _read_exact(stream, size)
    if lengths_raw is None or header is None:
        return None
    buffers = []
    for (length,) in _LENGTH.iter_unpack(lengths_raw):
        buffer = np.empty(length, dtype=np.uint8)  # not zeroed: no work under the GIL
        if not _read_into(stream, memoryview(buffer)):
            return None
        buffers.append(buffer)
    kind, payload = json.loads(header)
    return str(kind), _decode(payload, buffers)


def main(argv: list[str] | None = None) -> None:
    """The child: ``DOMAIN TOPIC NAME NAMESPACE MAX_BYTES`` (the topic fully resolved),
    or ``--file PATH MAX_BYTES``: one frame for that model file, then exit."""
    arguments = argv if argv is not None else sys.argv[1:]
    frames = os.fdopen(os.dup(1), "wb", buffering=0)
    os.dup2(2, 1)  # anything printed goes to stderr, never into the frames
    os.nice(NICENESS)  # background work: the control loop's process wins the CPU
    if arguments[0] == "--file":
        write_frame(frames, *parse_file(arguments[1], int(arguments[2])))
        return
    domain, topic, name, namespace, max_bytes = arguments[:5]
    import signal

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    from lfd_ros.nodes.qos import MODEL_QOS

    def leave(*_: Any) -> None:
        os._exit(0)

    signal.signal(signal.SIGINT, leave)
    signal.signal(signal.SIGTERM, leave)
    # The node's process holds our stdin: when it closes (stopped, died), we leave.
    threading.Thread(target=lambda: (sys.stdin.buffer.read(), leave()), daemon=True).start()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(domain),
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(name, namespace=namespace, context=context,
                             start_parameter_services=False)
    newest: list[bytes] = []
    node.create_subscription(String, topic, lambda data: newest.append(data), MODEL_QOS,
                             raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    write_frame(frames, "ready", None)
    while True:
        executor.spin_once(timeout_sec=0.5)
        if newest:
            message = newest[-1]
            newest.clear()
            try:
                write_frame(frames, *parse(message, f"topic {topic}", int(max_bytes)))
            except (BrokenPipeError, OSError):
                leave()


if __name__ == "__main__":
    main()
