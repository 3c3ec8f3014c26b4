"""Declaring a node's ROS 2 parameters from one table, and rejecting bad values at set time.

Each node lists its parameters as :class:`Spec` rows; :func:`declare` declares them (with
descriptions, types and read-only flags) and installs one on-set callback that runs each
row's check and then a whole-configuration check, so an invalid value is refused with a
reason (``ros2 param set`` prints it) and the node keeps its previous values.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

Check = Callable[[Any], str | None]


@dataclass(frozen=True)
class Spec:
    """One parameter: name, default (its type is the parameter's type), description,
    whether it can change at run time, and a check returning a reason when a value is
    invalid."""

    name: str
    default: Any
    description: str
    read_only: bool = False
    check: Check | None = None
    #: Type of an empty-list default (``Parameter.Type.STRING_ARRAY`` …).
    list_type: Parameter.Type | None = None


def in_range(low: float, high: float, *, low_open: bool = False) -> Check:
    """Check that a number lies in ``[low, high]`` (or ``(low, high]``)."""

    def check(value: Any) -> str | None:
        ok = (low < value if low_open else low <= value) and value <= high
        bracket = "(" if low_open else "["
        return None if ok else f"must be in {bracket}{low}, {high}], got {value}"

    return check


def one_of(*choices: str) -> Check:
    """Check that a string is one of ``choices``."""

    def check(value: Any) -> str | None:
        return None if value in choices else f"must be one of {', '.join(choices)}, got {value!r}"

    return check


def subset_of(*choices: str) -> Check:
    """Check that every string of a list is one of ``choices``."""

    def check(value: Any) -> str | None:
        bad = [v for v in value if v not in choices]
        return None if not bad else f"{', '.join(bad)} not in {', '.join(choices)}"

    return check


def declare(
    node: Node,
    specs: Sequence[Spec],
    validate: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Declare ``specs`` on ``node``; return their values (overrides applied).

    ``validate(values)`` gets the whole would-be configuration on every set request and
    raises ``ValueError`` to refuse it.
    """
    by_name = {spec.name: spec for spec in specs}
    for spec in specs:
        descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
        if spec.list_type is not None and not spec.default:
            node.declare_parameter(spec.name, spec.list_type, descriptor)
        else:
            node.declare_parameter(spec.name, spec.default, descriptor)
    values = current_values(node, specs)
    for name, value in values.items():
        reason = by_name[name].check(value) if by_name[name].check else None
        if reason:
            raise ValueError(f"parameter {name} {reason}")
    if validate is not None:
        validate(values)

    def on_set(parameters: list[Parameter]) -> SetParametersResult:
        proposed = current_values(node, specs)
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            if spec is None:
                continue
            value = _plain(parameter.value, spec)
            reason = spec.check(value) if spec.check else None
            if reason:
                return SetParametersResult(successful=False, reason=f"{spec.name} {reason}")
            proposed[spec.name] = value
        if validate is not None:
            try:
                validate(proposed)
            except ValueError as err:
                return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def _plain(value: Any, spec: Spec) -> Any:
    """Lists as lists; ``""`` entries of string lists dropped (YAML cannot write an empty
    string array, so ``[""]`` stands for ``[]``)."""
    if value is None:
        return [] if spec.list_type is not None else value
    if isinstance(value, list | tuple) or hasattr(value, "tolist"):
        return [v for v in value if v != ""]
    return value


def current_values(node: Node, specs: Sequence[Spec]) -> dict[str, Any]:
    """The current value of every parameter in ``specs`` (empty lists for unset lists)."""
    values = {}
    for spec in specs:
        try:
            values[spec.name] = _plain(node.get_parameter(spec.name).value, spec)
        except ParameterUninitializedException:
            values[spec.name] = []
    return values
