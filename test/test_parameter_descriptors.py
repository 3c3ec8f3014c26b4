"""The parameters as ROS tools show them agree with ``config/*.yaml``.

Each node is built with its YAML file as parameter overrides (as ``--params-file`` does)
and asked the ROS way (``list_parameters`` and ``describe_parameters`` services, what
``ros2 param list`` / ``ros2 param describe`` call):

* every parameter of the YAML is declared, and every declared one is in the YAML
  (:data:`LEFT_OUT`: the ones a file only mentions in a comment);
* each has a description; read-only flag, type and constraints text are the Spec's; a
  number with an :func:`~lfd_ros.nodes.parameters.in_range` check has its range (the closed
  hull of an open interval), no other parameter has one;
* the YAML value has the declared type (``0`` is not ``0.0``) and equals the Spec default,
  but for :data:`EXAMPLE_VALUES` (a file's example robot: joint names, limits …);
* what a YAML comment or a description states about the value agrees with the check: an
  interval ``[0, 10]`` / ``(0, 60]``, ``up to N``, ``>= N`` / ``> N`` are the range's
  bounds, and a choice parameter's comment names every choice.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import pytest
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.srv import DescribeParameters, ListParameters
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file

from lfd_ros.nodes import (
    generator_parameters,
    learner,
    recorder,
    scripted_human,
    sim_robot,
    teleop_parameters,
)
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.learner import LearnerNode
from lfd_ros.nodes.managed_generator import ManagedGeneratorNode
from lfd_ros.nodes.parameters import (
    OneOf,
    Range,
    Spec,
    SubsetOf,
    descriptor_of,
    each_at_least,
    in_range,
)
from lfd_ros.nodes.recorder import RecorderNode
from lfd_ros.nodes.scripted_human import ScriptedHumanNode
from lfd_ros.nodes.sim_robot import SimRobotNode
from lfd_ros.nodes.teleop_mapping import TeleopMappingNode

CONFIG = Path(__file__).resolve().parent.parent / "config"

#: node name (the YAML's top key and file name) -> (node class, its Spec table).
NODES: dict[str, tuple[Any, tuple[Spec, ...]]] = {
    "generator": (GeneratorNode, generator_parameters.SPECS),
    "learner": (LearnerNode, learner.SPECS),
    "sim_robot": (SimRobotNode, sim_robot.SPECS),
    "teleop_mapping": (TeleopMappingNode, teleop_parameters.SPECS),
    "scripted_human": (ScriptedHumanNode, scripted_human.SPECS),
    "managed_generator": (ManagedGeneratorNode, generator_parameters.SPECS),
    "recorder": (RecorderNode, recorder.SPECS),
}

#: A table entry whose node is named (and configured) as another: the managed generator
#: is the node ``generator`` and reads config/generator.yaml.
NODE_NAME = {"managed_generator": "generator"}

#: Parameters rclpy declares on every node.
BUILTIN = {"use_sim_time", "start_type_description_service"}

#: Declared parameters a file leaves out on purpose (it mentions them in a comment).
LEFT_OUT = {
    "teleop_mapping": {"contact_effort_matrix", "workspace_lower", "workspace_upper"},
}

#: Parameters whose YAML value is the file's example setup, not the node's default.
EXAMPLE_VALUES = {
    # the Panda's joint limits, a task-space box in front of it
    "generator": {"workspace_lower", "workspace_upper", "task_workspace_lower",
                  "task_workspace_upper"},
    "sim_robot": {"joint_names", "initial_positions", "position_lower", "position_upper",
                  "velocity_limits"},
    "teleop_mapping": {"master_joints", "slave_joints", "master_index", "sign", "offset",
                       "slave_lower", "slave_upper", "ki", "coupling_damping", "max_force"},
    "scripted_human": {"joint_names", "reference_times", "reference_positions",
                       "slave_joints", "slave_sign", "slave_offset"},
    "recorder": {"topics"},  # a robot's joint states
}

NUMBER = r"-?(?:\d+(?:\.\d*)?(?:e-?\d+)?|inf)"
INTERVAL = re.compile(rf"([\[(])\s*({NUMBER})\s*,\s*({NUMBER})\s*([\])])")
UP_TO = re.compile(rf"\bup to ({NUMBER})\b")
AT_LEAST = re.compile(rf"(>=?)\s*({NUMBER})\b")


def yaml_comments(path: Path) -> dict[str, str]:
    """The trailing comment of each parameter line (with the comment-only lines indented
    under it that continue it)."""
    comments: dict[str, str] = {}
    last = None
    for line in path.read_text().splitlines():
        key = re.match(r"^ {4}([A-Za-z_0-9]+):[^#]*(?:#\s*(.*))?$", line)
        continued = re.match(r"^ {5,}#\s*(.*)$", line)
        if key:
            last = key[1]
            comments[last] = key[2] or ""
        elif continued and last is not None:
            comments[last] = f"{comments[last]} {continued[1]}".strip()
        else:
            last = None
    return comments


def yaml_values(path: Path) -> dict[str, Parameter]:
    """The parameters of a params file, typed as ROS types them."""
    return {name: Parameter.from_parameter_msg(msg)
            for name, msg in parameter_dict_from_yaml_file(str(path)).items()}


def describe(ros: RosHarness, node: str) -> dict[str, ParameterDescriptor]:
    """Every declared parameter's descriptor, from the node's parameter services."""
    helper = ros.node(f"describe_{node}")
    listed = ros.call(helper, ListParameters, f"/{node}/list_parameters")
    assert listed is not None, f"/{node}/list_parameters did not answer"
    names = sorted(set(listed.result.names) - BUILTIN)
    described = ros.call(helper, DescribeParameters, f"/{node}/describe_parameters",
                         DescribeParameters.Request(names=names))
    assert described is not None, f"/{node}/describe_parameters did not answer"
    assert [d.name for d in described.descriptors] == names
    return {d.name: d for d in described.descriptors}


def stated_problems(text: str, check: Range) -> list[str]:
    """What ``text`` states about a value's bounds that ``check`` does not enforce."""
    problems = []
    for opening, low, high, _ in INTERVAL.findall(text):
        if (float(low), float(high), opening == "(") != (check.low, check.high,
                                                           check.low_open):
            problems.append(f"states {opening}{low}, {high}] but checks {check.constraints}")
    for high in UP_TO.findall(text):
        if float(high) != check.high:
            problems.append(f"states up to {high} but checks {check.constraints}")
    for sign, low in AT_LEAST.findall(text):
        if (float(low), sign == ">") != (check.low, check.low_open):
            problems.append(f"states {sign} {low} but checks {check.constraints}")
    return problems


def same_value(yaml: Parameter, spec: Spec) -> bool:
    value = yaml.value
    if spec.list_type is not None:
        value = list(value)
        if spec.list_type == Parameter.Type.STRING_ARRAY and value == [""]:
            value = []  # YAML cannot write an empty string array
    return value == spec.default


@pytest.mark.parametrize("node", sorted(NODES))
def test_descriptors_show_what_the_yaml_documents(ros: RosHarness, node: str) -> None:
    factory, specs = NODES[node]
    node = NODE_NAME.get(node, node)
    path = CONFIG / f"{node}.yaml"
    values = yaml_values(path)
    comments = yaml_comments(path)
    ros.add(factory, parameter_overrides=list(values.values()))
    descriptors = describe(ros, node)
    by_name = {spec.name: spec for spec in specs}

    assert set(descriptors) == set(by_name), "declared parameters are the Spec table"
    left_out = LEFT_OUT.get(node, set())
    assert set(values) - set(by_name) == set(), f"{path.name}: parameters nobody declares"
    assert set(by_name) - set(values) == left_out, f"{path.name}: declared, not in the file"
    text = path.read_text()
    for name in left_out:
        assert re.search(rf"#.*\b{name}\b", text), f"{path.name} does not mention {name}"

    problems = []
    for name, spec in by_name.items():
        descriptor = descriptors[name]
        shown = descriptor_of(spec)
        if not descriptor.description.strip():
            problems.append(f"{name}: no description")
        if descriptor.description != spec.description:
            problems.append(f"{name}: description {descriptor.description!r}")
        if descriptor.read_only != spec.read_only:
            problems.append(f"{name}: read_only {descriptor.read_only}, Spec {spec.read_only}")
        if descriptor.additional_constraints != shown.additional_constraints:
            problems.append(f"{name}: constraints {descriptor.additional_constraints!r}")
        declared_type = (spec.list_type or Parameter.Type.from_parameter_value(spec.default))
        if descriptor.type != declared_type.value:
            problems.append(f"{name}: type {descriptor.type}, Spec {declared_type}")
        problems += [f"{name}: {p}" for p in range_problems(spec, descriptor)]
        if isinstance(spec.check, Range):
            for where, said in (("description", spec.description),
                                ("comment", comments.get(name, ""))):
                problems += [f"{name} {where}: {p}" for p in stated_problems(said, spec.check)]
        if isinstance(spec.check, OneOf | SubsetOf):
            said = comments.get(name, "")
            missing = [c for c in spec.check.choices if not re.search(rf"\b{c}\b", said)]
            if missing:
                problems.append(f"{name} comment {said!r} does not name {', '.join(missing)}")
        if name in values:
            yaml = values[name]
            if yaml.type_.value != descriptor.type:
                problems.append(f"{name}: {path.name} gives a {yaml.type_.name}, declared "
                                f"{Parameter.Type(descriptor.type).name}")
            elif name not in EXAMPLE_VALUES.get(node, set()) and not same_value(yaml, spec):
                problems.append(f"{name}: {path.name} {yaml.value!r}, default {spec.default!r}")
            elif name in EXAMPLE_VALUES.get(node, set()) and same_value(yaml, spec):
                problems.append(f"{name}: listed as an example value but is the default")
    assert not problems, f"{path.name}:\n" + "\n".join(problems)


def range_problems(spec: Spec, descriptor: ParameterDescriptor) -> list[str]:
    """How the descriptor's range differs from the closed hull of the Spec's check."""
    check = spec.check
    numeric = isinstance(spec.default, int | float) and not isinstance(spec.default, bool)
    if not (isinstance(check, Range) and numeric):
        if descriptor.floating_point_range or descriptor.integer_range:
            return ["a range, but no in_range check"]
        return []
    ranges = (descriptor.integer_range if isinstance(spec.default, int)
              else descriptor.floating_point_range)
    if len(ranges) != 1:
        return [f"no range for {check.constraints}"]
    (shown,) = ranges
    if isinstance(spec.default, int):
        return [] if (shown.from_value, shown.to_value) == (check.low, check.high) else [
            f"range [{shown.from_value}, {shown.to_value}], check {check.constraints}"]
    if (shown.from_value, shown.to_value, shown.step) != (check.low, check.high, 0.0):
        return [f"range [{shown.from_value}, {shown.to_value}] step {shown.step}, check "
                f"{check.constraints}"]
    return []


def test_an_open_interval_shows_its_closed_hull_and_keeps_its_check() -> None:
    spec = Spec("rate_hz", 100.0, "rate, Hz", check=in_range(0.0, 1000.0, low_open=True))
    descriptor = descriptor_of(spec)
    (shown,) = descriptor.floating_point_range
    assert (shown.from_value, shown.to_value) == (0.0, 1000.0)
    assert descriptor.additional_constraints == "in (0.0, 1000.0]"
    assert spec.check is not None
    assert spec.check(0.0) == "must be in (0.0, 1000.0], got 0.0"
    assert spec.check(1000.0) is None and spec.check(math.nan) is not None
    unbounded = descriptor_of(Spec("max_force", 0.0, "N m", check=in_range(0.0, math.inf)))
    assert unbounded.floating_point_range[0].to_value == math.inf
    counted = descriptor_of(Spec("seed", 0, "seed", check=in_range(0, 2**62)))
    assert (counted.integer_range[0].from_value, counted.integer_range[0].to_value) == (0, 2**62)
    assert not counted.floating_point_range


def test_out_of_range_values_get_our_reason_not_rclpys(ros: RosHarness) -> None:
    """The ranges are shown, not enforced by rclpy: the refusal is the check's (naming the
    parameter), at set time and for an override at start."""
    sim = ros.add(SimRobotNode)
    result = sim.set_parameters([Parameter("latency", value=11.0)])[0]
    assert not result.successful and result.reason == "latency must be in [0.0, 10.0], got 11.0"
    assert sim.describe_parameter("latency").floating_point_range[0].to_value == 10.0
    assert not sim._descriptors["latency"].floating_point_range
    with pytest.raises(ValueError, match=re.escape("parameter latency must be in [0.0, 10.0]")):
        ros.add(SimRobotNode, "sim_robot_late", parameter_overrides=[
            Parameter("latency", value=11.0)])


@pytest.mark.parametrize("low_open", [True, False])
def test_each_at_least_says_what_sim_robots_own_check_says(low_open: bool) -> None:
    """A list's per-entry bound shows as constraints text (no range: ROS has none for
    arrays); :func:`each_at_least` refuses exactly as ``sim_robot``'s ``_each`` does."""
    ours, theirs = each_at_least(0.0, low_open=low_open), sim_robot._each(0.0, low_open=low_open)
    for value in ([1.0], [0.0], [-1.0, 2.0], [math.inf], [math.nan], []):
        assert ours(value) == theirs(value), value
    descriptor = descriptor_of(Spec("mass", [1.0], "kg", check=ours,
                                    list_type=Parameter.Type.DOUBLE_ARRAY))
    assert descriptor.additional_constraints == (
        f"each entry finite and {'>' if low_open else '>='} 0.0")
    assert not descriptor.floating_point_range and not descriptor.integer_range
