"""Model JSON in: from a topic (``std_msgs/String``) or a file, refused above a size limit
and for anything the parser or the model builder rejects.

Whatever goes wrong while a text becomes a model — not JSON, nesting deep enough to
exhaust the parser's recursion (``RecursionError``), a 401-digit integer where a float is
needed (``OverflowError``), a list where a number belongs (``TypeError``), a missing key,
running out of memory — is one :class:`~lfd_ros.models.serialization.ModelFormatError`
naming the source, so a node can log it and keep its last good model. A transient-local
model topic hands a restarted node the same text again: it must be refused again, not end
the node again.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from lfd_ros.models.base import MotionModel
from lfd_ros.models.serialization import ModelFormatError, model_from_dict

__all__ = ["MAX_MODEL_BYTES", "build_model", "check_model_file", "parse_model_data",
           "parse_model_json", "read_model_data",
           "read_model_file"]

#: Default size limit of a model text, bytes (64 MiB: a DMP of ~400 000 weights; the
#: bundled models are a few kB).
MAX_MODEL_BYTES = 64 * 1024 * 1024


def _too_large(size: int, source: str, max_bytes: int) -> ModelFormatError:
    return ModelFormatError(f"{source}: the model is {size} bytes, over the limit of "
                            f"{max_bytes} bytes (max_model_bytes)")


def parse_model_data(text: str | bytes, source: str, max_bytes: int = MAX_MODEL_BYTES
                     ) -> Any:
    """The parsed JSON of a model text (not yet a model): its size checked before it is
    parsed, any parser failure one :class:`ModelFormatError`.

    Parameters
    ----------
    text : str or bytes
        The model JSON (``bytes`` are decoded as UTF-8).
    source : str
        Where it came from (``topic /learner/model``, a file name), for the error.
    max_bytes : int, optional
        Largest text accepted, bytes.

    Raises
    ------
    ModelFormatError
        Too large, not UTF-8, not JSON, nested too deeply, out of memory.
    """
    if len(text) > max_bytes:  # a str's length is at most its UTF-8 size
        raise _too_large(len(text), source, max_bytes)
    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        return json.loads(text)
    except RecursionError as err:
        raise ModelFormatError(f"{source}: the JSON nests too deeply to be a model") from err
    except MemoryError as err:
        raise ModelFormatError(f"{source}: not enough memory to read the model") from err
    except ValueError as err:  # JSONDecodeError, UnicodeDecodeError, digit limits
        raise ModelFormatError(f"{source}: not valid JSON ({err})") from err


def build_model(data: Any, source: str) -> MotionModel:
    """The model of parsed model JSON ``data``; whatever the builder raises is one
    :class:`ModelFormatError`.

    Raises
    ------
    ModelFormatError
        Naming ``source``: an unknown type, a missing or mistyped field, a value out of
        range, a number too large for a float, nesting that exhausts the recursion.
    """
    try:
        return model_from_dict(data, source)
    except ModelFormatError:
        raise
    except RecursionError as err:
        raise ModelFormatError(f"{source}: the JSON nests too deeply to be a model") from err
    except MemoryError as err:
        raise ModelFormatError(f"{source}: not enough memory to read the model") from err
    except Exception as err:  # any other builder failure is a bad model, not a crash
        raise ModelFormatError(f"{source}: not a valid model ({type(err).__name__}: "
                               f"{err})") from err


def parse_model_json(text: str | bytes, source: str, max_bytes: int = MAX_MODEL_BYTES
                     ) -> MotionModel:
    """The model in ``text`` (JSON; ``bytes`` are decoded as UTF-8):
    :func:`parse_model_data` then :func:`build_model`.

    Raises
    ------
    ModelFormatError
        Too large, or refused by the parser or the model builder, whatever the cause.
    """
    return build_model(parse_model_data(text, source, max_bytes), source)


def check_model_file(path: str | Path, max_bytes: int = MAX_MODEL_BYTES) -> int:
    """The size of the model file ``path``, bytes, after checking that it can be read and
    is not over ``max_bytes`` (a ``stat`` and an open: cheap, nothing parsed).

    Raises
    ------
    ModelFormatError
        Naming the file: missing, unreadable, a folder, or too large.
    """
    path = Path(path)
    try:
        size = os.stat(path).st_size
        if size > max_bytes:
            raise _too_large(size, str(path), max_bytes)
        with open(path, "rb"):
            pass
    except OSError as err:
        raise ModelFormatError(f"{path}: cannot read the model file "
                               f"({err.strerror or err})") from err
    return size


def read_model_data(path: str | Path, max_bytes: int = MAX_MODEL_BYTES) -> Any:
    """The parsed JSON of the model file ``path`` (:func:`check_model_file`, then
    :func:`parse_model_data`), not yet built.

    Raises
    ------
    ModelFormatError
        Naming the file: cannot be read, too large, or not valid JSON.
    """
    check_model_file(path, max_bytes)
    try:
        text = Path(path).read_bytes()
    except OSError as err:
        raise ModelFormatError(f"{path}: cannot read the model file "
                               f"({err.strerror or err})") from err
    return parse_model_data(text, str(path), max_bytes)


def read_model_file(path: str | Path, max_bytes: int = MAX_MODEL_BYTES) -> MotionModel:
    """The model in the JSON file ``path`` (its size checked before it is read).

    Raises
    ------
    ModelFormatError
        Naming the file: cannot be read, too large, or what :func:`parse_model_json`
        refuses.
    """
    return build_model(read_model_data(path, max_bytes), str(path))
