"""Process-level fuzzing (issue 19, item 2): each executable started as users start it
(``python -m lfd_ros.nodes.launch NODE --ros-args -p …``, :class:`~lfd_ros.nodes.launch.
NodeProcess`), a separate publisher process (``test/fuzz_publisher.py``) sending generated
garbage on each of its inputs; nodes with a model topic first get a hostile model JSON
latched on it (100 000 nested arrays, transient local) and are restarted to get it again;
then valid input from this process.

Properties: the node process stays alive through all of it (and stops with status 0 on
SIGINT); everything it publishes is finite and within its configured limits; afterwards
valid input is used (commands flow again / the robot obeys / the learner fits); its
services answer.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import message_strategies as ms
import numpy as np
import pytest
import yaml
from fuzz_rig import Outputs, answers, check_bounded
from node_processes import ROOT
from rcl_interfaces.srv import ListParameters
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from test_nodes import ARM, ARM_START, VELOCITY_TOPIC, arm_model_json
from test_teleop_mapping import EFFORT_TOPIC, MASTER, MASTER_POSE, SLAVE

from lfd_ros.models.serialization import model_from_json
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.launch import NodeProcess, stop_all
from lfd_ros.nodes.qos import MODEL_QOS

PUBLISHER = Path(__file__).with_name("fuzz_publisher.py")
MODEL_TOPIC = "/learner/model"
LOWER = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
UPPER = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
TELEOP_COMMAND = "/slave/forward_velocity_controller/commands"
SIM_JOINTS = ["j1", "j2", "j3"]
EXAMPLES = 30
#: config/scripted_human.yaml's parameters (the therapist on the Panda-like master).
HUMAN_CONFIG = yaml.safe_load((ROOT / "config" / "scripted_human.yaml").read_text())[
    "scripted_human"]["ros__parameters"]


@dataclass
class Output:
    """An output topic and its limit (``±limit``, or ``[lower, upper]``)."""

    kind: Any
    topic: str
    values: Callable[[Any], Any]
    limit: float = 0.0
    lower: list[float] | None = None
    upper: list[float] | None = None


@dataclass
class Case:
    """One executable: its parameters, the garbage per input, whether it has a model topic
    (latched garbage), its outputs, the valid input (set up on a harness node) and when
    it works (given the outputs and the time the valid input began)."""

    executable: str
    node_name: str
    parameters: dict[str, Any]
    garbage: list[dict[str, Any]]
    outputs: list[Output]
    valid: Callable[[Node], None]
    works: Callable[[list[Outputs], float], bool]
    model_topic: bool = False
    lifecycle: bool = False
    extra: dict[str, Any] = field(default_factory=dict)


def _stream(node: Node, kind: Any, topic: str, make: Callable[[], Any]) -> None:
    publisher = node.create_publisher(kind, topic, 10)
    node.create_timer(0.01, lambda: publisher.publish(make()))


def _commands_nonzero(outputs: list[Outputs], since: float) -> bool:
    values = outputs[0].since(since)
    return bool(values.size and np.abs(values[-1]).max() > 0)


def _generator_valid(node: Node) -> None:
    node.create_publisher(String, MODEL_TOPIC, MODEL_QOS).publish(String(data=arm_model_json()))
    _stream(node, JointState, "/joint_states", lambda: ms.joint_state(ARM, ARM_START))


def _teleop_valid(node: Node) -> None:
    _stream(node, JointState, "/master/joint_states", lambda: ms.joint_state(MASTER,
                                                                             MASTER_POSE))
    _stream(node, JointState, "/slave/joint_states",
            lambda: ms.joint_state(SLAVE, [0.0, 0.3, 0.0, 0.2, 0.0, 0.0]))


def _sim_valid(node: Node) -> None:
    _stream(node, Float64MultiArray, "/fuzz/commands",
            lambda: Float64MultiArray(data=[0.3, 0.0, 0.0]))


def _sim_moves(outputs: list[Outputs], since: float) -> bool:
    values = outputs[0].since(since)
    return bool(len(values) > 1 and np.abs(values[-1][:3] - values[0][:3]).max() > 1e-3)


def _human_valid(node: Node) -> None:
    _stream(node, JointState, "/master/joint_states",
            lambda: ms.joint_state(ARM, [0.3, -0.5, 0.1, -2.1, 0.1, 1.8, 0.7], [0.0] * 7))


def _model_garbage() -> dict[str, Any]:
    """Model texts on the model topic (fewer: a node dry-runs every model that parses)."""
    return {"topic": MODEL_TOPIC, "type": "model", "examples": 15,
            "valid": [model_from_json(arm_model_json()).to_dict()]}


GENERATOR_PARAMETERS = {"rate_hz": 100.0, "max_velocity": [0.5], "state_timeout": 0.1,
                        "workspace_lower": LOWER, "workspace_upper": UPPER}
GENERATOR_OUTPUTS = [Output(Float64MultiArray, VELOCITY_TOPIC, lambda m: m.data, 0.5)]
GENERATOR_GARBAGE = [{"topic": "/joint_states", "type": "joint_state", "joints": ARM},
                     {"topic": "/generator/goal", "type": "float64_array", "size": 7}]

CASES = {
    "generator": Case("generator", "generator", GENERATOR_PARAMETERS, GENERATOR_GARBAGE,
                      GENERATOR_OUTPUTS, _generator_valid, _commands_nonzero,
                      model_topic=True),
    "managed_generator": Case("managed_generator", "generator", GENERATOR_PARAMETERS,
                              GENERATOR_GARBAGE, GENERATOR_OUTPUTS, _generator_valid,
                              _commands_nonzero, model_topic=True, lifecycle=True),
    "teleop_mapping": Case(
        "teleop_mapping", "teleop_mapping",
        {"rate_hz": 100.0, "master_joints": MASTER, "slave_joints": SLAVE,
         "master_index": [0, 1, 2, 3, 5, 6], "slave_lower": [-1.0] * 6,
         "slave_upper": [1.0] * 6, "command_topic": TELEOP_COMMAND,
         "master_effort_topic": EFFORT_TOPIC, "max_velocity": [1.5],
         "max_master_effort": [1.0], "state_timeout": 0.1, "start_enabled": True},
        [{"topic": "/master/joint_states", "type": "joint_state", "joints": MASTER},
         {"topic": "/slave/joint_states", "type": "joint_state", "joints": SLAVE}],
        [Output(Float64MultiArray, TELEOP_COMMAND, lambda m: m.data, 1.5),
         Output(Float64MultiArray, EFFORT_TOPIC, lambda m: m.data, 1.0)],
        _teleop_valid, _commands_nonzero, model_topic=True),
    "sim_robot": Case(
        "sim_robot", "sim_robot",
        {"joint_names": SIM_JOINTS, "initial_positions": [0.0] * 3,
         "position_lower": [-1.0] * 3, "position_upper": [1.0] * 3,
         "velocity_limits": [1.0] * 3, "command_topic": "/fuzz/commands",
         "state_topic": "/fuzz/state", "rate_hz": 100.0},
        [{"topic": "/fuzz/commands", "type": "float64_array", "size": 3}],
        [Output(JointState, "/fuzz/state", lambda m: [*m.position, *m.velocity],
                lower=[-1.0] * 3 + [-1.0] * 3, upper=[1.0] * 3 + [1.0] * 3)],
        _sim_valid, _sim_moves),
    "scripted_human": Case(
        "scripted_human", "scripted_human",
        {**HUMAN_CONFIG, "rate_hz": 100.0, "state_timeout": 0.1, "start_on_launch": True,
         "max_effort": 50.0, "slave_joints": [""]},
        [{"topic": "/master/joint_states", "type": "joint_state", "joints": ARM}],
        [Output(Float64MultiArray, "/master/sim_robot/external_force", lambda m: m.data,
                50.0)],
        _human_valid, _commands_nonzero),
}


def _publish_garbage(env: dict[str, str], spec: dict[str, Any], ros: RosHarness) -> None:
    """Run the garbage publisher with ``spec`` to its end, spinning meanwhile."""
    spec = {"mode": "garbage", "examples": EXAMPLES, **spec}
    child = subprocess.Popen([sys.executable, str(PUBLISHER), json.dumps(spec)], cwd=ROOT,
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 180
    while child.poll() is None and time.monotonic() < deadline:
        ros.spin_for(0.1)
    if child.poll() is None:
        child.kill()
    output = child.communicate()[0].decode(errors="replace")
    assert child.returncode == 0, f"the garbage publisher failed:\n{output[-3000:]}"


def _start(case: Case, ros: RosHarness, env: dict[str, str], log: Path) -> NodeProcess:
    """Start the executable and wait until its parameter services are up (or it died);
    with a model topic, until its subscription is matched and 2 s more, so the latched
    sample has reached it."""
    node = NodeProcess(case.executable, case.parameters, log, env)
    try:
        _wait_until_ready(case, ros, node)
    except BaseException:
        stop_all([node])  # never left running: it would answer in later tests' domains
        raise
    return node


def _wait_until_ready(case: Case, ros: RosHarness, node: NodeProcess) -> None:
    probe = next((n for n in ros.nodes if n.get_name() == "start_probe"), None) \
        or ros.node("start_probe")
    client = probe.create_client(ListParameters, f"/{case.node_name}/list_parameters")
    try:
        ros.spin_until(lambda: node.returncode is not None or client.service_is_ready(), 60)
    finally:
        probe.destroy_client(client)
    assert node.returncode is None and answers(ros, f"/{case.node_name}", 30), \
        node.describe_exit()
    if case.lifecycle:
        assert ros.change_state(f"/{case.node_name}", "configure") is True, node.describe_exit()
        assert ros.change_state(f"/{case.node_name}", "activate") is True, node.describe_exit()
    if case.model_topic:
        assert ros.spin_until(lambda: node.returncode is not None
                              or probe.count_subscribers(MODEL_TOPIC) > 0, 30)
        ros.spin_for(2.0)


def _alive(node: NodeProcess, ros: RosHarness, after: str) -> None:
    ros.spin_for(0.5)
    assert node.returncode is None, f"after {after}: {node.describe_exit()}"


@pytest.mark.parametrize("name", list(CASES))
def test_the_executable_survives_generated_garbage_and_then_works(
        ros: RosHarness, tmp_path: Path, name: str) -> None:
    case = CASES[name]
    env = {**os.environ, "ROS_DOMAIN_ID": str(ros.domain_id)}
    outputs = [Outputs(ros, o.kind, o.topic, o.values) for o in case.outputs]
    begin = time.monotonic()
    latched = None
    if case.model_topic:
        latched = subprocess.Popen(
            [sys.executable, str(PUBLISHER), json.dumps({"mode": "latched",
                                                         "topic": MODEL_TOPIC, "hostile": 0})],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        graph = ros.node("latched_probe")
        assert ros.spin_until(lambda: graph.count_publishers(MODEL_TOPIC) > 0, 60), \
            "the latched garbage publisher did not come up"
    node = _start(case, ros, env, tmp_path / "first.log")
    try:
        if latched is not None:
            _alive(node, ros, "a hostile model JSON latched on the model topic")
            stop_all([node])
            node = _start(case, ros, env, tmp_path / "restarted.log")
            _alive(node, ros, "a restart with the hostile model JSON still latched")
        for spec in case.garbage + ([_model_garbage()] if case.model_topic else []):
            _publish_garbage(env, spec, ros)
            _alive(node, ros, f"generated garbage on {spec['topic']}")
            if spec["type"] == "model":  # the texts reached it (the QoS matched): more
                # refusals than the one of the latched text
                assert ros.spin_until(lambda: node.log_path.read_text(errors="replace")
                                      .count("rejected a model: topic") > 1, 30), \
                    node.describe_exit()
        since = time.monotonic()
        case.valid(ros.node("valid_source"))
        assert ros.spin_until(lambda: case.works(outputs, since), 60), (
            f"valid input after the garbage was not used; {node.describe_exit()}")
        for spec, recorded in zip(case.outputs, outputs):
            check_bounded(recorded, begin, spec.limit, f"{name} {spec.topic}", spec.lower,
                          spec.upper)
        assert answers(ros, f"/{case.node_name}")
    finally:
        notes = stop_all([node])
        if latched is not None:
            latched.terminate()
            latched.wait(timeout=30)
    assert not notes and node.returncode == 0, f"{notes}; {node.describe_exit()}"


def test_the_learner_executable_answers_every_fit_on_a_broken_bag_and_then_fits(
        ros: RosHarness, tmp_path: Path) -> None:
    bag = tmp_path / "broken"
    bag.mkdir()
    data = (ROOT / "bags" / "arm_7dof" / "arm_7dof.mcap").read_bytes()
    # 63 bytes of the summary section replaced by one 0xff: an index record's size field
    # then reads as petabytes (rosbags' reader raises MemoryError), as hypothesis found.
    at = len(data) - 3000
    (bag / "arm_7dof.mcap").write_bytes(data[:at] + b"\xff" + data[at + 64:])
    (bag / "metadata.yaml").write_text((ROOT / "bags" / "arm_7dof" / "metadata.yaml")
                                       .read_text())
    env = {**os.environ, "ROS_DOMAIN_ID": str(ros.domain_id)}
    models: list[String] = []
    ros.node("model_listener").create_subscription(String, MODEL_TOPIC, models.append,
                                                   MODEL_QOS)
    parameters = {"bag_paths": [str(bag)], "joints": ARM, "n_weights": 10, "fit_on_start": False}
    node = NodeProcess("learner", parameters, tmp_path / "learner.log", env)
    try:
        assert answers(ros, "/learner", 60), node.describe_exit()
        client = ros.node("fit_client")
        for attempt in range(3):
            response = ros.call(client, Trigger, "/learner/fit", timeout=30)
            assert response is not None, f"~/fit {attempt} on a broken bag: no answer"
            if response.success:  # its chunks are whole: read up to them, said in the log
                log = (tmp_path / "learner.log").read_text()
                assert "TruncatedBagWarning" in log and str(bag) in log, log[-2000:]
            else:
                assert str(bag) in response.message, response.message
        _alive(node, ros, "fits of a broken bag")
    finally:
        assert not stop_all([node])
    good = NodeProcess("learner", {**parameters, "fit_on_start": True,
                                   "bag_paths": [str(ROOT / "bags" / "arm_7dof")]},
                       tmp_path / "learner_good.log", env)
    try:
        assert ros.spin_until(lambda: models, 60), good.describe_exit()
        model_from_json(models[-1].data)
    finally:
        assert not stop_all([good])
