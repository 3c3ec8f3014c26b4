"""teleop_mapping in assistance mode (issue 11, item 6), launch-free: the slave (an effort
sim_robot, a mass–damper) held by a scripted child gets the learned assistance; the child's
distance to the reference drops against no assistance and falls further as
``assistance_gain`` rises; gain 0 commands exactly zero; a stale slave holds; a model from
the learner's topic is taken, one of another type or size refused (logged, the last good
kept), a model file set while running read off the control thread (a mismatch refused
with the reason, the running model kept)."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from test_assistance import demonstration

from lfd_ros.control.scripted_human import ChildSettings, ReferenceTrajectory, ScriptedChild
from lfd_ros.models.assistance import AssistanceModel
from lfd_ros.models.dmp import DMP
from lfd_ros.models.serialization import model_to_json, save_model
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.nodes.sim_robot import SimRobotNode
from lfd_ros.nodes.teleop_mapping import TeleopMappingNode

P = Parameter
SLAVE = ["slave_j1", "slave_j2"]
SLAVE_TOPIC = "/slave/joint_states"
COMMAND_TOPIC = "/slave/forward_effort_controller/commands"
FORCE_TOPIC = "/slave_sim/external_force"


def fitted(names: list[str], n_demos: int = 4) -> AssistanceModel:
    times, reference, slave, force = zip(*(demonstration(seed) for seed in range(n_demos)))
    return AssistanceModel(n_components=8).fit(list(times), list(reference), list(slave),
                                               list(force), names=names)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_model(fitted(SLAVE), tmp_path_factory.mktemp("assist") / "assistance.json")


def slave_sim(ros: RosHarness) -> SimRobotNode:
    return ros.add(SimRobotNode, "slave_sim", parameter_overrides=[
        P("joint_names", value=SLAVE), P("command_interface", value="effort"),
        P("command_topic", value=COMMAND_TOPIC), P("state_topic", value=SLAVE_TOPIC),
        P("initial_positions", value=[0.0, 0.0]), P("mass", value=[2.0]),
        P("damping", value=[8.0]), P("command_timeout", value=0.5)])


def teleop(ros: RosHarness, **overrides: Any) -> TeleopMappingNode:
    values: dict[str, Any] = dict(
        rate_hz=100.0, mode="assistance", master_joints=["master_j1"], slave_joints=SLAVE,
        master_index=[0, 0], slave_state_topic=SLAVE_TOPIC, command_interface="effort",
        command_topic=COMMAND_TOPIC, kp=[0.0], max_effort=[40.0], state_timeout=0.2,
        start_enabled=True, assistance_model_topic="/learner/model")
    values.update(overrides)
    return ros.add(TeleopMappingNode, parameter_overrides=[
        P(name, value=value) for name, value in values.items()])


class Child:
    """The scripted child on the slave: pushes it at 100 Hz toward the task's reference
    (demonstration 1's), weakly and late, with tremor; records its distance to it."""

    def __init__(self, ros: RosHarness, sim: SimRobotNode) -> None:
        times, reference, _, _ = demonstration(1)
        self.reference = ReferenceTrajectory(times, reference)
        self.sim = sim
        self.node = ros.node("child")
        self.publisher = self.node.create_publisher(Float64MultiArray, FORCE_TOPIC, 10)
        self.started = math.nan
        self.distances: list[float] = []
        self.node.create_timer(0.01, self._push)

    def start(self, seed: int) -> None:
        self.child = ScriptedChild(ChildSettings(gain=20.0, delay=0.3, tremor_amplitude=1.5,
                                                 noise_std=0.5, seed=seed), 2)
        self.distances = []
        self.started = time.monotonic()

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.started

    @property
    def finished(self) -> bool:
        return self.elapsed > self.reference.duration

    def _push(self) -> None:
        if math.isnan(self.started) or self.finished:
            return
        t = self.elapsed
        target, _ = self.reference.at(t)
        x, v = np.array(self.sim.state), np.array(self.sim.velocity)
        self.distances.append(float(np.linalg.norm(x - target)))
        self.publisher.publish(Float64MultiArray(data=self.child.effort(t, target, x, v)
                                                 .tolist()))


class Commands:
    def __init__(self, ros: RosHarness) -> None:
        self.values: list[np.ndarray] = []
        ros.node("command_listener").create_subscription(
            Float64MultiArray, COMMAND_TOPIC, lambda m: self.values.append(np.array(m.data)),
            50)


def run_child(ros: RosHarness, teleop_node: TeleopMappingNode, sim: SimRobotNode,
              child: Child, gain: float, seed: int) -> float:
    """One assisted run from rest at the start: the child's mean distance, m."""
    helper = ros.node(f"runner_{seed}_{int(gain * 100)}")
    result, = teleop_node.set_parameters([P("assistance_gain", value=gain)])
    assert result.successful, result.reason
    assert ros.call(helper, Trigger, "/slave_sim/reset").success
    assert ros.spin_until(lambda: not np.any(sim.state), 30)
    assert ros.call(helper, Trigger, "/teleop_mapping/assistance/start").success
    child.start(seed)
    assert ros.spin_until(lambda: child.finished, 60)
    assert len(child.distances) > 100
    return float(np.mean(child.distances))


def test_assistance_brings_the_child_closer_the_higher_the_gain(
        ros: RosHarness, model_file: Path) -> None:
    sim = slave_sim(ros)
    node = teleop(ros, assistance_model_file=str(model_file))
    child = Child(ros, sim)
    commands = Commands(ros)
    assert ros.spin_until(lambda: node.status == "tracking", 60)
    errors = {gain: run_child(ros, node, sim, child, gain, seed=5) for gain in (0.0, 0.5, 1.0)}
    assert errors[0.5] < 0.8 * errors[0.0], errors
    assert errors[1.0] < 0.95 * errors[0.5], errors
    assert all(np.isfinite(c).all() and np.abs(c).max() <= 40.0 + 1e-9
               for c in commands.values)
    # gain 0: exactly zero effort while still "assisting" along the reference
    node.set_parameters([P("assistance_gain", value=0.0)])
    count = len(commands.values)
    assert ros.spin_until(lambda: len(commands.values) > count + 5, 30)
    assert not np.any(commands.values[-1])
    assert node.status == "tracking"


def test_a_stale_slave_holds_with_zero_effort(ros: RosHarness, model_file: Path) -> None:
    sim = slave_sim(ros)
    node = teleop(ros, assistance_model_file=str(model_file))
    commands = Commands(ros)
    assert ros.spin_until(lambda: node.status == "tracking", 60)
    assert ros.spin_until(lambda: commands.values and np.any(commands.values[-1]), 30)
    ros.executor.remove_node(sim)  # the slave's state stops
    assert ros.spin_until(lambda: node.status == "holding", 30)
    assert "slave state" in node.hold_reason
    count = len(commands.values)
    assert ros.spin_until(lambda: len(commands.values) > count + 3, 30)
    assert not np.any(commands.values[-1])


def test_models_from_the_topic_are_checked_and_the_last_good_one_kept(
        ros: RosHarness) -> None:
    slave_sim(ros)
    node = teleop(ros)
    assert ros.spin_until(lambda: "no assistance model" in node.hold_reason, 60)
    assert node.status == "holding"
    helper = ros.node("client")
    refused = ros.call(helper, Trigger, "/teleop_mapping/assistance/start")
    assert not refused.success and "no assistance model" in refused.message
    publisher = ros.node("learner_stub").create_publisher(String, "/learner/model", MODEL_QOS)
    good = fitted(SLAVE, n_demos=2)
    publisher.publish(String(data=model_to_json(good)))
    assert ros.spin_until(lambda: node.assistance_model is not None, 30)
    assert ros.spin_until(lambda: node.status == "tracking", 30)
    taken = node.assistance_model
    times = np.linspace(0.0, 1.0, 30)
    for wrong in (DMP(n_weights=5).fit(times, times[:, None] * np.ones(2)),
                  fitted(["a", "b"], n_demos=2)):
        publisher.publish(String(data=model_to_json(wrong)))
    publisher.publish(String(data="{not json"))
    ros.spin_for(1.0)
    assert node.assistance_model is taken and node.status == "tracking"


def test_a_model_file_set_while_running_is_read_off_the_loop_and_a_mismatch_refused(
        ros: RosHarness, model_file: Path, tmp_path: Path) -> None:
    unnamed = save_model(fitted(["q0", "q1"], n_demos=2),
                       tmp_path / "unnamed.json")
    node = teleop(ros, assistance_model_file=str(unnamed))  # unnamed axes: accepted by count
    first = node.assistance_model
    assert first is not None
    mismatched = tmp_path / "other.json"
    save_model(fitted(["elbow", "wrist"], n_demos=2), mismatched)
    # Accepted at once: the file is read and checked in a child process, off the control
    # thread; the mismatch is then refused with the reason and the running model stays.
    result, = node.set_parameters([P("assistance_model_file", value=str(mismatched))])
    assert result.successful
    assert ros.spin_until(lambda: "not the slave's joints" in node.assistance_refusal, 60)
    assert str(mismatched) in node.assistance_refusal
    assert node.assistance_model is first
    # What needs no parsing is refused at set time: a file that cannot be read.
    missing, = node.set_parameters([P("assistance_model_file",
                                      value=str(tmp_path / "none.json"))])
    assert not missing.successful and "cannot read the model file" in missing.reason
    assert node.get_parameter("assistance_model_file").value == str(mismatched)
    # A good file is installed by the tick.
    good, = node.set_parameters([P("assistance_model_file", value=str(model_file))])
    assert good.successful
    assert ros.spin_until(lambda: node.assistance_model is not first, 60)
    assert node.assistance_model is not None and list(node.assistance_model.names_) == SLAVE
    # At start the file is read before the loop runs, and a mismatch stops the node.
    with pytest.raises(Exception, match="not the slave's joints"):
        teleop(ros, assistance_model_file=str(mismatched))
    pose, = node.set_parameters([P("assistance_gain", value=1.5)])
    assert not pose.successful and "assistance_gain" in pose.reason
