"""Model files: every model as a versioned, JSON-safe dict (never pickle).

:func:`model_to_dict` gives ``{"type": …, "version": …, <hyperparameters>, <fitted arrays as
lists>, "names": […], …}``: the model's own ``to_dict()`` with ``type`` set to its
registered name (:mod:`lfd_ros.models.registry`: ``dmp``, ``cartesian_dmp``, ``seds``,
``gmr``). :func:`model_from_dict` picks the class from ``type``, also from the older
spellings a type registers as aliases (``DMP``, ``CartesianDMP``), and hands the class the
dict with the ``type`` its own ``from_dict`` checks. The learner node publishes exactly this
JSON on ``~/model``; ``lfd fit -o`` writes it.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from lfd_ros.errors import LfdError
from lfd_ros.models import registry
from lfd_ros.models.base import MotionModel


class ModelFormatError(LfdError, ValueError):
    """A model file or message is not a valid model: names the source and the field."""


def model_type(type_name: str, source: str = "model") -> registry.ModelType:
    """The registered model type a model dict's ``type`` names (its name or an alias);
    :class:`ModelFormatError` naming ``source`` and the known types otherwise."""
    found = registry.for_type_field(type_name)
    if found is None:
        known = ", ".join(registry.model_names())
        raise ModelFormatError(f"{source}: unknown model type {type_name!r}; known types: "
                               f"{known}")
    return found


def model_class(type_name: str) -> type[MotionModel]:
    """The class for a model dict's ``type`` (its registered name or an alias)."""
    return model_type(type_name).model_class()


def class_type_field(cls: type[MotionModel]) -> str | None:
    """The ``type`` a model class writes and checks itself: its ``TYPE`` attribute, else
    its module's ``TYPE`` constant; None when it declares neither."""
    own = getattr(cls, "TYPE", None)
    if own is None:
        own = getattr(sys.modules.get(cls.__module__), "TYPE", None)
    return own if isinstance(own, str) else None


def model_to_dict(model: MotionModel) -> dict[str, Any]:
    """``model.to_dict()`` with ``type`` set to the model's registered name."""
    found = registry.for_class(type(model))
    if found is None:
        raise ModelFormatError(
            f"{type(model).__name__} is not a registered model type "
            f"(lfd_ros.models.registry knows {', '.join(registry.model_names())})")
    return {**model.to_dict(), "type": found.name}


def _check_finite(value: Any, where: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ModelFormatError(f"{where} is {value}: model values must be finite")
    if isinstance(value, dict):
        for key, item in value.items():
            _check_finite(item, f"{where}.{key}")
    elif isinstance(value, list):
        for index, item in enumerate(value):
            _check_finite(item, f"{where}[{index}]")


def model_from_dict(data: Any, source: str = "model") -> MotionModel:
    """Rebuild a model from its dict; :class:`ModelFormatError` names ``source`` and the
    bad field."""
    if not isinstance(data, dict):
        raise ModelFormatError(f"{source}: a model is a JSON object, got {type(data).__name__}")
    if "type" not in data:
        raise ModelFormatError(f"{source}: field 'type' is missing")
    _check_finite({k: v for k, v in data.items() if k != "certificate"}, source)
    cls = model_type(str(data["type"]), source).model_class()
    try:
        return cls.from_dict({**data, "type": class_type_field(cls) or data["type"]})
    except (KeyError, TypeError, ValueError) as err:
        raise ModelFormatError(f"{source}: {err}") from err


def model_to_json(model: MotionModel) -> str:
    """The model as a JSON string of :func:`model_to_dict` (``allow_nan=False``: a model
    with NaN is refused)."""
    data = model_to_dict(model)
    try:
        return json.dumps(data, allow_nan=False, separators=(",", ":"))
    except ValueError as err:
        raise ModelFormatError(f"model has a non-finite value: {err}") from err


def model_from_json(text: str, source: str = "model") -> MotionModel:
    """Parse a model from JSON text (e.g. a ``std_msgs/String`` on ``~/model``)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ModelFormatError(f"{source}: not valid JSON ({err})") from err
    return model_from_dict(data, source)


def save_model(model: MotionModel, path: str | Path) -> Path:
    """Write the model as JSON to ``path`` (parents created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(model_to_json(model) + "\n")
    return path


def load_model(path: str | Path) -> MotionModel:
    """Read a model JSON file; :class:`ModelFormatError` names the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ModelFormatError(f"{path}: cannot read the model file ({err.strerror})") from err
    return model_from_json(text, str(path))
