"""Fuzzing scripted_human's inputs in-process (issue 19, item 2): the therapist of
``config/scripted_human.yaml`` (started) gets generated JointStates on its own arm's
``state_topic`` and on ``slave_state_topic``; one node per test function.

Properties (the inbound contract): the node survives every input; the force it publishes
stays finite and within ``max_effort`` (norm); a refused state of its own arm makes the
force zero once the last good state is older than ``state_timeout``; a refusal is logged
naming the topic, not once per message; valid states afterwards are used (it pushes
again); its services answer.
"""

from __future__ import annotations

import time
from typing import Any

import message_strategies as ms
import numpy as np
import pytest
import yaml
from fuzz_rig import Outputs, RefusalLog, Rosout, all_zero, answers, pump, steady_stamp_publisher
from hypothesis import example, given, settings
from node_processes import ROOT
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.scripted_human import ScriptedHumanNode

P = Parameter
CONFIG = yaml.safe_load((ROOT / "config" / "scripted_human.yaml").read_text())[
    "scripted_human"]["ros__parameters"]
ARM = list(CONFIG["joint_names"])
SLAVE = [j for j in CONFIG["slave_joints"] if j]
ARM_TOPIC, SLAVE_TOPIC = CONFIG["state_topic"], CONFIG["slave_state_topic"]
ARM_AT = [0.3, -0.5, 0.1, -2.1, 0.1, 1.8, 0.7]  # off the reference: the therapist pushes
MAX_EFFORT, STATE_TIMEOUT = 50.0, 0.1
GARBAGE_SECONDS, VALID_SECONDS, LINES_PER_BURST = 0.2, 0.15, 3


class HumanRig:
    """The therapist with valid arm and slave streams (100 Hz; the fuzzed one paused)."""

    def __init__(self, ros: RosHarness) -> None:
        self.ros = ros
        self.rosout = Rosout(ros, "scripted_human")
        self.log = RefusalLog(ros, self.rosout)
        self.force = Outputs(ros, Float64MultiArray, CONFIG["force_topic"], lambda m: m.data)
        source = ros.node("fuzz_source")
        self.publishers = {topic: source.create_publisher(JointState, topic, 10)
                           for topic in (ARM_TOPIC, SLAVE_TOPIC)}
        self.paused: set[str] = set()
        values: dict[str, Any] = {**CONFIG, "rate_hz": 100.0, "state_timeout": STATE_TIMEOUT,
                                  "start_on_launch": True, "max_effort": MAX_EFFORT}
        self.node = ros.add(ScriptedHumanNode, parameter_overrides=[
            P(key, value=value) for key, value in values.items()])
        source.create_timer(0.01, self._publish_valid)
        assert self.pushes(), f"the therapist never pushed: {self.node.reason}"

    def _publish_valid(self) -> None:
        if ARM_TOPIC not in self.paused:
            self.publishers[ARM_TOPIC].publish(ms.joint_state(ARM, ARM_AT, [0.0] * len(ARM)))
        if SLAVE_TOPIC not in self.paused:
            self.publishers[SLAVE_TOPIC].publish(ms.joint_state(SLAVE, [0.0] * len(SLAVE)))

    def pushes(self, timeout: float = 30.0) -> bool:
        """Whether a non-zero force comes with valid states."""
        self.paused.clear()
        since = time.monotonic()
        return self.ros.spin_until(lambda: (values := self.force.since(since)).size > 0
                                   and bool(np.abs(values[-1]).max() > 0), timeout)

    def check_force(self, since: float) -> None:
        values = self.force.since(since)
        if values.size == 0:
            return
        assert np.isfinite(values).all(), f"a non-finite force was published: {values}"
        norms = np.linalg.norm(values, axis=1)
        assert (norms <= MAX_EFFORT * (1 + 1e-9)).all(), \
            f"a force beyond max_effort {MAX_EFFORT}: norms {norms.max()}"

    def fuzz(self, topic: str, msg: JointState, problem: str | None, zero: bool) -> None:
        self.paused.clear()
        self.ros.spin_for(VALID_SECONDS)
        started = time.monotonic()
        self.paused.add(topic)
        pump(self.ros, steady_stamp_publisher(self.publishers[topic].publish, msg),
             GARBAGE_SECONDS)
        self.check_force(started)
        if problem is None:
            return
        if zero:
            last = self.force.last()
            assert all_zero(last), (f"{topic}: a JointState with {problem} was used: after "
                                    f"{GARBAGE_SECONDS} s of it the force is {last}")
        self.paused.clear()  # valid inputs again while the log line is waited for
        self.log.check([topic], started, problem, msg, LINES_PER_BURST)


CASES = {"arm": (ARM_TOPIC, ARM, ARM_AT, True), "slave": (SLAVE_TOPIC, SLAVE,
                                                          [0.0] * len(SLAVE), False)}


@pytest.mark.parametrize("which", list(CASES))
def test_any_joint_state_is_survived_and_refused_as_the_contract_says(
        ros: RosHarness, which: str) -> None:
    topic, joints, at, zero = CASES[which]
    rig = HumanRig(ros)

    @settings(max_examples=20)
    @given(msg=ms.joint_states(joints, valid_position=lambda n: list(at[:n])))
    @example(msg=ms.joint_state(joints[:1] + joints, [2.5, *at]))
    def feed(msg: JointState) -> None:
        rig.fuzz(topic, msg, ms.joint_state_problem(msg, joints), zero)

    feed()
    assert rig.pushes(), f"valid states after the garbage: no push ({rig.node.reason})"
    assert answers(ros, "/scripted_human")
    rig.log.assert_clean()
