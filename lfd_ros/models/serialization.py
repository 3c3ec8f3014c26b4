"""Model files: every model as a versioned, JSON-safe dict (never pickle).

``model.to_dict()`` gives ``{"type": …, "version": …, <hyperparameters>, <fitted arrays as
lists>, "names": […], …}``; :func:`model_from_dict` picks the class from ``"type"``.
The learner node publishes exactly this JSON on ``~/model``; ``lfd fit -o`` writes it.
"""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path
from typing import Any

from lfd_ros.errors import LfdError
from lfd_ros.models.base import MotionModel

#: ``type`` field → ``module:class`` of the model, imported when first needed.
MODEL_CLASSES: dict[str, str] = {
    "DMP": "lfd_ros.models.dmp:DMP",
    "CartesianDMP": "lfd_ros.models.cartesian_dmp:CartesianDMP",
    "seds": "lfd_ros.models.seds:SEDS",
    "gmr": "lfd_ros.models.gmr:GMRDynamics",
}


class ModelFormatError(LfdError, ValueError):
    """A model file or message is not a valid model: names the source and the field."""


def model_class(type_name: str) -> type[MotionModel]:
    """The class for a model dict's ``type``."""
    target = MODEL_CLASSES.get(type_name)
    if target is None:
        known = ", ".join(MODEL_CLASSES)
        raise ModelFormatError(f"unknown model type {type_name!r}; known types: {known}")
    module, _, name = target.partition(":")
    cls: type[MotionModel] = getattr(importlib.import_module(module), name)
    return cls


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
    cls = model_class(str(data["type"]))
    try:
        return cls.from_dict(data)
    except (KeyError, TypeError, ValueError) as err:
        raise ModelFormatError(f"{source}: {err}") from None


def model_to_json(model: MotionModel) -> str:
    """The model as a JSON string (``allow_nan=False``: a model with NaN is refused)."""
    try:
        return json.dumps(model.to_dict(), allow_nan=False, separators=(",", ":"))
    except ValueError as err:
        raise ModelFormatError(f"model has a non-finite value: {err}") from None


def model_from_json(text: str, source: str = "model") -> MotionModel:
    """Parse a model from JSON text (e.g. a ``std_msgs/String`` on ``~/model``)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ModelFormatError(f"{source}: not valid JSON ({err})") from None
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
        raise ModelFormatError(f"{path}: cannot read the model file ({err.strerror})") from None
    return model_from_json(text, str(path))
