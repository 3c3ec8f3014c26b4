"""Declaring a node's ROS 2 parameters from one table, and rejecting bad values at set time.

Each node lists its parameters as :class:`Spec` rows; :func:`declare` declares them (with
descriptions, types and read-only flags) and installs one on-set callback that runs each
row's check and then a whole-configuration check, so an invalid value is refused with a
reason (``ros2 param set`` prints it) and the node keeps its previous values.

The checks :func:`in_range`, :func:`one_of`, :func:`subset_of` and :func:`each_at_least`
are small objects that say what they accept (any check with a ``constraints`` text does;
a plain function shows nothing beyond the description), so the parameter descriptors show
it: ``ros2 param describe /generator speed_scaling`` prints the description, the read-only
flag, the ``Additional constraints`` text (e.g. ``in (0.0, 1000.0]``, ``one of:
joint_state, pose, tf``) and, for a number with an :func:`in_range` check, the range
(``Min value`` / ``Max value``, a double or an integer range by the parameter's type; list
parameters have no range, only the text). ROS ranges are closed, so an open lower bound
shows its closed hull ``[low, high]``; the constraints text and our check keep the
openness. An infinite bound shows as ``inf``.

The ranges are documentation: our checks enforce them. rclpy would enforce a range it
stores in the descriptor itself, before any on-set callback, with its own message
(``Parameter x out of range Min: …``) and, for a parameter override at declaration, an
``InvalidParameterValueException`` instead of our ``ValueError``; so the stored descriptors
carry no range, and the node's ``describe_parameter`` (which the ``describe_parameters``
service answers with) adds it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

Check = Callable[[Any], str | None]

_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1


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


@dataclass(frozen=True)
class Range:
    """Check that a number lies in ``[low, high]`` (or ``(low, high]`` with ``low_open``);
    the descriptor shows ``[low, high]`` as its range."""

    low: float
    high: float
    low_open: bool = False

    def __call__(self, value: Any) -> str | None:
        low, high = self.low, self.high
        ok = (low < value if self.low_open else low <= value) and value <= high
        return None if ok else f"must be {self.constraints}, got {value}"

    @property
    def constraints(self) -> str:
        """The interval as text, e.g. ``in (0.0, 1000.0]``."""
        return f"in {'(' if self.low_open else '['}{self.low}, {self.high}]"


@dataclass(frozen=True)
class OneOf:
    """Check that a string is one of ``choices``."""

    choices: tuple[str, ...]

    def __call__(self, value: Any) -> str | None:
        if value in self.choices:
            return None
        return f"must be one of {', '.join(self.choices)}, got {value!r}"

    @property
    def constraints(self) -> str:
        return f"one of: {', '.join(self.choices)}"


@dataclass(frozen=True)
class SubsetOf:
    """Check that every string of a list is one of ``choices``."""

    choices: tuple[str, ...]

    def __call__(self, value: Any) -> str | None:
        bad = [v for v in value if v not in self.choices]
        return None if not bad else f"{', '.join(bad)} not in {', '.join(self.choices)}"

    @property
    def constraints(self) -> str:
        return f"each one of: {', '.join(self.choices)}"


@dataclass(frozen=True)
class EachAtLeast:
    """Check that every entry of a list is a finite number >= ``low`` (> with
    ``low_open``); list parameters have no descriptor range, so only the constraints text
    shows it."""

    low: float
    low_open: bool = False

    def __call__(self, value: Any) -> str | None:
        low, sign = self.low, ">" if self.low_open else ">="
        ok = all(math.isfinite(v) and (v > low if self.low_open else v >= low) for v in value)
        return None if ok else f"must be finite and {sign} {low}, got {list(value)}"

    @property
    def constraints(self) -> str:
        return f"each entry finite and {'>' if self.low_open else '>='} {self.low}"


def in_range(low: float, high: float, *, low_open: bool = False) -> Range:
    """Check that a number lies in ``[low, high]`` (or ``(low, high]``)."""
    return Range(low, high, low_open)


def one_of(*choices: str) -> OneOf:
    """Check that a string is one of ``choices``."""
    return OneOf(choices)


def subset_of(*choices: str) -> SubsetOf:
    """Check that every string of a list is one of ``choices``."""
    return SubsetOf(choices)


def each_at_least(low: float, *, low_open: bool = False) -> EachAtLeast:
    """Check that every entry of a list is a finite number >= ``low`` (or > ``low``)."""
    return EachAtLeast(low, low_open)


def descriptor_of(spec: Spec) -> ParameterDescriptor:
    """The descriptor ``describe_parameters`` shows for ``spec``: description, read-only
    flag, the constraints text of its check and (for a :class:`Range` on a number) the
    range. Its type is set by the declaration."""
    descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                                     additional_constraints=getattr(spec.check, "constraints", ""))
    check = spec.check
    if isinstance(check, Range) and not isinstance(spec.default, bool):
        if isinstance(spec.default, int):
            descriptor.integer_range = [IntegerRange(
                from_value=_int_bound(check.low), to_value=_int_bound(check.high), step=1)]
        elif isinstance(spec.default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(check.low), to_value=float(check.high), step=0.0)]
    return descriptor


def _int_bound(bound: float) -> int:
    if math.isinf(bound):
        return _INT64_MAX if bound > 0 else _INT64_MIN
    return max(_INT64_MIN, min(_INT64_MAX, int(bound)))


def _documented(stored: ParameterDescriptor, shown: ParameterDescriptor) -> ParameterDescriptor:
    """``stored`` (as rclpy keeps it) with the ranges of ``shown`` (a range rclpy itself
    enforces, set with ``set_descriptor``, wins)."""
    double = stored.type == ParameterType.PARAMETER_DOUBLE
    integer = stored.type == ParameterType.PARAMETER_INTEGER
    return ParameterDescriptor(
        name=stored.name, type=stored.type, description=stored.description,
        additional_constraints=stored.additional_constraints, read_only=stored.read_only,
        dynamic_typing=stored.dynamic_typing,
        floating_point_range=stored.floating_point_range
        or (shown.floating_point_range if double else []),
        integer_range=stored.integer_range or (shown.integer_range if integer else []))


def _show_ranges(node: Node, shown: dict[str, ParameterDescriptor]) -> None:
    """Make ``node.describe_parameter`` (the ``describe_parameters`` service) add the
    ranges of ``shown``, which the stored descriptors leave out (see the module
    docstring)."""
    described = node.describe_parameter

    def describe_parameter(name: str) -> ParameterDescriptor:
        descriptor = described(name)
        return _documented(descriptor, shown[name]) if name in shown else descriptor

    node.describe_parameter = describe_parameter  # type: ignore[method-assign]


def check_values(specs: Sequence[Spec], values: dict[str, Any],
                 validate: Callable[[dict[str, Any]], None] | None = None) -> None:
    """Run each spec's check on ``values`` and then ``validate(values)``.

    Raises
    ------
    ValueError
        The first value refused, ``parameter <name> <reason>``, or ``validate``'s reason.
    """
    for spec in specs:
        reason = spec.check(values[spec.name]) if spec.check else None
        if reason:
            raise ValueError(f"parameter {spec.name} {reason}")
    if validate is not None:
        validate(values)


def declare(
    node: Node,
    specs: Sequence[Spec],
    validate: Callable[[dict[str, Any]], None] | None = None,
    check: bool = True,
) -> dict[str, Any]:
    """Declare ``specs`` on ``node``; return their values (overrides applied).

    ``validate(values)`` gets the whole would-be configuration on every set request and
    raises ``ValueError`` to refuse it. The descriptors carry each spec's description,
    read-only flag and its check's constraints and range (:func:`descriptor_of`).
    ``check``: also check the declared values now (:func:`check_values`, raising
    ``ValueError``); a lifecycle node passes False and checks them when it is configured.
    """
    by_name = {spec.name: spec for spec in specs}
    ranged: dict[str, ParameterDescriptor] = {}
    for spec in specs:
        shown = descriptor_of(spec)
        if shown.floating_point_range or shown.integer_range:
            ranged[spec.name] = shown
        descriptor = ParameterDescriptor(description=shown.description,
                                         read_only=shown.read_only,
                                         additional_constraints=shown.additional_constraints)
        if spec.list_type is not None and not spec.default:
            node.declare_parameter(spec.name, spec.list_type, descriptor)
        else:
            node.declare_parameter(spec.name, spec.default, descriptor)
    _show_ranges(node, ranged)
    values = current_values(node, specs)
    if check:
        check_values(specs, values, validate)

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
