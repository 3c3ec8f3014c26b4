"""Fuzzing teleop_mapping's inputs in-process (issue 19, item 2): joint mode (master and
slave JointStates, the contact WrenchStamped, and the assistance model topic every
teleop_mapping subscribes to by default) and assistance mode (the slave's JointState, the
model JSON on ``assistance_model_topic``); one node per test function.

Properties (the inbound contract): the node survives every input (a callback that raises
fails the test as it would end the node); the slave command stays finite and within
``max_velocity`` / ``max_effort``, the master's force finite and within
``max_master_effort``; a refused state makes the slave hold zero and the force zero once the
last good state is older than ``state_timeout``; a refusal is logged naming the topic, not
once per message; a refused model keeps the last good one; a valid input afterwards is
used (the node tracks again / takes the model); its services answer.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from functools import cache
from typing import Any

import message_strategies as ms
import pytest
import test_teleop_assistance
from fuzz_rig import (
    INFO,
    Outputs,
    RefusalLog,
    Rosout,
    all_zero,
    answers,
    check_bounded,
    pump,
    steady_stamp_publisher,
)
from geometry_msgs.msg import WrenchStamped
from hypothesis import example, given, settings
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from test_teleop_mapping import EFFORT_TOPIC, MASTER, MASTER_POSE, SLAVE, teleop_parameters

from lfd_ros.models.assistance import AssistanceModel
from lfd_ros.models.serialization import model_from_json, model_to_json
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.nodes.teleop_mapping import TeleopMappingNode

P = Parameter
MASTER_TOPIC, SLAVE_TOPIC = "/master/joint_states", "/slave/joint_states"
WRENCH_TOPIC, MODEL_TOPIC = "/slave/contact_wrench", "/learner/model"
COMMAND_TOPIC = "/slave/forward_velocity_controller/commands"
MAX_VELOCITY, MAX_MASTER_EFFORT, MAX_EFFORT = 1.5, 1.0, 40.0
STATE_TIMEOUT = 0.1
SLAVE_AT = [0.0, 0.3, 0.0, 0.2, 0.0, 0.0]  # away from the mapped master: tracking commands
GARBAGE_SECONDS, VALID_SECONDS, LINES_PER_BURST = 0.2, 0.15, 3
#: Assistance mode (test/test_teleop_assistance.py's two-joint slave, effort interface).
ASSIST_SLAVE = ["slave_j1", "slave_j2"]
ASSIST_COMMAND_TOPIC = "/slave/forward_effort_controller/commands"


@cache
def assistance_model() -> AssistanceModel:
    """test/test_teleop_assistance.py's fitted assistance model of the two-joint slave."""
    return test_teleop_assistance.fitted(ASSIST_SLAVE)


class TeleopRig:
    """teleop_mapping with valid master and slave streams (100 Hz, each paused while its
    topic is fuzzed), its slave command, master force and /rosout lines."""

    def __init__(self, ros: RosHarness, assistance: bool = False) -> None:
        self.ros = ros
        self.assistance = assistance
        self.rosout = Rosout(ros, "teleop_mapping")
        self.info = Rosout(ros, "teleop_mapping", level=INFO)
        self.log = RefusalLog(ros, self.rosout)
        self.command_limit = MAX_EFFORT if assistance else MAX_VELOCITY
        self.command = Outputs(ros, Float64MultiArray,
                               ASSIST_COMMAND_TOPIC if assistance else COMMAND_TOPIC,
                               lambda m: m.data)
        self.force = Outputs(ros, Float64MultiArray, EFFORT_TOPIC, lambda m: m.data)
        source = ros.node("fuzz_source")
        self.publishers = {
            MASTER_TOPIC: source.create_publisher(JointState, MASTER_TOPIC, 10),
            SLAVE_TOPIC: source.create_publisher(JointState, SLAVE_TOPIC, 10),
            WRENCH_TOPIC: source.create_publisher(WrenchStamped, WRENCH_TOPIC, 10),
            MODEL_TOPIC: source.create_publisher(String, MODEL_TOPIC, MODEL_QOS)}
        self.paused: set[str] = set()
        self.slave_joints = ASSIST_SLAVE if assistance else SLAVE
        if assistance:
            self.good_model = model_to_json(assistance_model())
            self.publishers[MODEL_TOPIC].publish(String(data=self.good_model))
            parameters = [P(name, value=value) for name, value in dict(
                rate_hz=100.0, mode="assistance", master_joints=["master_j1"],
                slave_joints=ASSIST_SLAVE, master_index=[0, 0], slave_state_topic=SLAVE_TOPIC,
                master_state_topic=MASTER_TOPIC, command_interface="effort",
                command_topic=ASSIST_COMMAND_TOPIC, master_effort_topic=EFFORT_TOPIC,
                kp=[0.0], max_effort=[MAX_EFFORT], state_timeout=STATE_TIMEOUT,
                start_enabled=True, assistance_model_topic=MODEL_TOPIC).items()]
        else:
            parameters = teleop_parameters(
                state_timeout=STATE_TIMEOUT, max_velocity=[MAX_VELOCITY],
                max_master_effort=[MAX_MASTER_EFFORT], contact_wrench_topic=WRENCH_TOPIC,
                contact_effort_matrix=[0.01] * 36, assistance_model_topic=MODEL_TOPIC)
        self.node = ros.add(TeleopMappingNode, parameter_overrides=parameters)
        source.create_timer(0.01, self._publish_valid)
        # The model topic is received in a child process: fuzz it once that is subscribed
        # (a depth-1 topic's newest message supersedes the ones before it).
        assert ros.spin_until(lambda: self.info.naming([f"models from topic {MODEL_TOPIC}"]),
                              60)
        # … and matched with this publisher: one published before is superseded by the
        # next and never seen (a CI run lost the 100 000-nested example so).
        assert ros.spin_until(
            lambda: self.publishers[MODEL_TOPIC].get_subscription_count() > 0, 60)
        if assistance:
            assert ros.spin_until(lambda: self.node.assistance_model is not None, 60)
            assert ros.call(ros.node("assist_starter"), Trigger,
                            "/teleop_mapping/assistance/start").success
        assert self.tracks(), f"teleop_mapping never tracked: {self.node.hold_reason}"

    def _publish_valid(self) -> None:
        if MASTER_TOPIC not in self.paused:
            self.publishers[MASTER_TOPIC].publish(ms.joint_state(
                ["master_j1"] if self.assistance else MASTER,
                [0.0] if self.assistance else MASTER_POSE))
        if SLAVE_TOPIC not in self.paused:
            self.publishers[SLAVE_TOPIC].publish(ms.joint_state(
                self.slave_joints, [0.0, 0.0] if self.assistance else SLAVE_AT,
                [0.0] * len(self.slave_joints)))
        if WRENCH_TOPIC not in self.paused:
            msg = WrenchStamped()
            msg.header.stamp = ms.stamp_now()
            self.publishers[WRENCH_TOPIC].publish(msg)

    def tracks(self, timeout: float = 30.0) -> bool:
        """Whether the node tracks (``status`` tracking) with valid inputs."""
        self.paused.clear()
        return self.ros.spin_until(lambda: self.node.status == "tracking", timeout)

    def check_outputs(self, since: float) -> None:
        check_bounded(self.command, since, self.command_limit, "slave commands")
        check_bounded(self.force, since, MAX_MASTER_EFFORT, "master efforts")

    def fuzz(self, topic: str, msg: Any, problem: str | None) -> None:
        """``msg`` on ``topic`` (its valid stream paused) for GARBAGE_SECONDS after
        VALID_SECONDS of valid inputs; the properties above."""
        self.paused.clear()
        self.ros.spin_for(VALID_SECONDS)
        started = time.monotonic()
        self.paused.add(topic)
        publish = self.publishers[topic].publish
        pump(self.ros, steady_stamp_publisher(publish, msg), GARBAGE_SECONDS)
        self.check_outputs(started)
        if problem is None:
            return
        last, force = self.command.last(), self.force.last()
        assert all_zero(last) and all_zero(force), (
            f"{topic}: a message with {problem} was used: after {GARBAGE_SECONDS} s of it "
            f"the slave is commanded {last}, the master {force}")
        self.paused.clear()  # valid inputs again while the log line is waited for
        self.log.check([topic], started, problem, msg, LINES_PER_BURST)


STATE_CASES: dict[str, tuple[str, list[str], Callable[[int], list[float]]]] = {
    "master": (MASTER_TOPIC, MASTER, lambda n: list(MASTER_POSE[:n])),
    "slave": (SLAVE_TOPIC, SLAVE, lambda n: SLAVE_AT[:n]),
}


@pytest.mark.parametrize("arm", list(STATE_CASES))
def test_joint_mode_survives_any_joint_state_and_refuses_as_the_contract_says(
        ros: RosHarness, arm: str) -> None:
    topic, joints, plausible = STATE_CASES[arm]
    rig = TeleopRig(ros)
    duplicate = ms.joint_state(joints[:1] + joints, [2.0, *plausible(len(joints))])

    @settings(max_examples=20)
    @given(msg=ms.joint_states(joints, valid_position=plausible))
    @example(msg=duplicate)
    def feed(msg: JointState) -> None:
        rig.fuzz(topic, msg, ms.joint_state_problem(msg, joints))

    feed()
    assert rig.tracks(), f"after the garbage, valid states: not tracking ({rig.node.hold_reason})"
    assert answers(ros, "/teleop_mapping")
    rig.log.assert_clean()


def test_joint_mode_survives_any_contact_wrench(ros: RosHarness) -> None:
    rig = TeleopRig(ros)

    @settings(max_examples=20)
    @given(msg=ms.wrench_stampeds())
    def feed(msg: WrenchStamped) -> None:
        rig.fuzz(WRENCH_TOPIC, msg, ms.vector_problem(ms.wrench_values(msg)))

    feed()
    assert rig.tracks()
    assert answers(ros, "/teleop_mapping")
    rig.log.assert_clean()


def refused_by_parser(text: str) -> str | None:
    """Why the model parser/builder refuses ``text`` (None: it builds a model)."""
    try:
        model_from_json(text)
    except Exception as err:  # any exception type must become a refusal
        return f"{type(err).__name__}: {str(err)[:80]}"
    return None


@pytest.mark.parametrize("mode", ["teleoperation", "assistance"])
def test_any_model_text_is_survived_and_a_refused_one_keeps_the_last_good_model(
        ros: RosHarness, mode: str) -> None:
    rig = TeleopRig(ros, assistance=mode == "assistance")
    dicts = [assistance_model().to_dict()]

    @settings(max_examples=20)
    @given(text=ms.model_texts(dicts))
    @example(text=ms.HOSTILE_JSON[0])  # 100 000 nested arrays: RecursionError
    @example(text=ms.with_huge_integer(dicts[0]))  # a 401-digit integer: OverflowError
    def feed(text: str) -> None:
        before = rig.node.assistance_model
        started = time.monotonic()
        reason = refused_by_parser(text)
        rig.publishers[MODEL_TOPIC].publish(String(data=text))
        rig.ros.spin_for(0.3)
        rig.check_outputs(started)
        if reason is None:
            return
        assert rig.node.assistance_model is before, \
            f"a model refused by the parser ({reason}) replaced the last good one"
        rig.log.check([MODEL_TOPIC], started, reason, text[:200])

    feed()
    if rig.assistance:
        rig.publishers[MODEL_TOPIC].publish(String(data=rig.good_model))
        assert ros.spin_until(lambda: rig.node.assistance_model is not None and list(
            rig.node.assistance_model.names_) == ASSIST_SLAVE, 30)
    assert rig.tracks()
    assert answers(ros, "/teleop_mapping")
    rig.log.assert_clean()


def test_assistance_mode_survives_any_slave_state(ros: RosHarness) -> None:
    rig = TeleopRig(ros, assistance=True)

    @settings(max_examples=20)
    @given(msg=ms.joint_states(ASSIST_SLAVE))
    @example(msg=ms.joint_state(ASSIST_SLAVE[:1] + ASSIST_SLAVE, [math.pi, 0.0, 0.0]))
    def feed(msg: JointState) -> None:
        rig.fuzz(SLAVE_TOPIC, msg, ms.joint_state_problem(msg, ASSIST_SLAVE))

    feed()
    assert rig.tracks()
    assert answers(ros, "/teleop_mapping")
    rig.log.assert_clean()

