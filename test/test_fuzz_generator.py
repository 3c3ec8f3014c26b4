"""Fuzzing the generator's inputs in-process (issue 19, item 2): the plain generator and the
managed one (after configure + activate) get generated JointStates (repeated, missing,
unicode names, NaN/inf/huge values, stamps anywhere), model JSON (hostile, random,
mutated real models, truncated) and ``~/goal`` arrays; one node per test function, one
hypothesis example after the other.

Properties (the inbound contract, ``lfd_ros/inbound``): the node survives every input;
every command it publishes is finite, within ``max_velocity`` (velocity) and within the
workspace bounds (position); a refused state makes it hold zero once the last good state is
older than ``state_timeout``; a refusal is logged (WARN/ERROR on /rosout) naming the topic,
and not once per message; a refused model leaves the last good model in place; a valid
input afterwards is used (it commands again, takes the model or the goal); its services
answer. A state whose stamp keeps the generator from starting must say so in the log.
"""

from __future__ import annotations

import math
import time
from typing import Any

import message_strategies as ms
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from fuzz_rig import (
    Outputs,
    RefusalLog,
    Rosout,
    all_zero,
    answers,
    check_bounded,
    pump,
    steady_stamp_publisher,
)
from hypothesis import example, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from test_nodes import ARM, ARM_GOAL, ARM_START, VELOCITY_TOPIC, arm_model_json

from lfd_ros.models.serialization import model_from_json
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.managed_generator import ManagedGeneratorNode
from lfd_ros.nodes.qos import MODEL_QOS

P = Parameter
STATE_TOPIC, MODEL_TOPIC = "/joint_states", "/learner/model"
GOAL_TOPICS = ("/generator/goal", "~/goal")
POSITION_TOPIC = "/forward_position_controller/commands"
MAX_VELOCITY = 0.5
STATE_TIMEOUT = 0.1
#: config/generator.yaml's workspace bounds (the Panda's joint limits).
LOWER = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
UPPER = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
#: s one garbage state is repeated: beyond state_timeout, so a refusal must have zeroed.
GARBAGE_SECONDS = 0.2
#: s of valid states before each example: it starts from a moving generator, no refusal.
VALID_SECONDS = 0.15
#: WARN/ERROR lines naming a topic allowed while one garbage message is repeated
#: ~25 times within GARBAGE_SECONDS (once when the refusal starts, plus a hold notice).
LINES_PER_BURST = 3
FACTORIES = {"generator": GeneratorNode, "managed_generator": ManagedGeneratorNode}


class GeneratorRig:
    """A generator (plain or managed, configured and activated) fed by this test: its
    state, model and goal publishers, its commands and its /rosout lines."""

    def __init__(self, ros: RosHarness, kind: str) -> None:
        self.ros = ros
        self.velocity = Outputs(ros, Float64MultiArray, VELOCITY_TOPIC, lambda m: m.data)
        self.position = Outputs(ros, Float64MultiArray, POSITION_TOPIC, lambda m: m.data)
        self.rosout = Rosout(ros, "generator")
        source = ros.node("fuzz_source")
        self.state = source.create_publisher(JointState, STATE_TOPIC, 10)
        self.model = source.create_publisher(String, MODEL_TOPIC, MODEL_QOS)
        self.goal = source.create_publisher(Float64MultiArray, "/generator/goal", 10)
        self.node = ros.add(FACTORIES[kind], parameter_overrides=[
            P("rate_hz", value=100.0), P("max_velocity", value=[MAX_VELOCITY]),
            P("state_timeout", value=STATE_TIMEOUT), P("workspace_lower", value=LOWER),
            P("workspace_upper", value=UPPER),
            P("outputs", value=["velocity_commands", "position_commands"])])
        if kind == "managed_generator":
            assert ros.change_state("/generator", "configure") is True
            assert ros.change_state("/generator", "activate") is True
        self.model.publish(String(data=arm_model_json()))
        assert ros.spin_until(lambda: self.node.model is not None, 60), "no model taken"
        assert self.moves(), "the generator never moved on a valid state"

    def publish_valid_state(self) -> None:
        self.state.publish(ms.joint_state(ARM, ARM_START))

    def moves(self, timeout: float = 30.0) -> bool:
        """Whether a non-zero command comes while valid states stream (``~/start`` first
        when the generator is not running)."""
        since = time.monotonic()
        pump(self.ros, self.publish_valid_state, 0.3)
        if self.node.mode != "running":
            self.ros.call(self.ros.node(f"starter_{int(since * 1e3)}"), Trigger,
                          "/generator/start")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            pump(self.ros, self.publish_valid_state, 0.1)
            values = self.velocity.since(since)
            if values.size and np.abs(values[-1]).max() > 0:
                return True
        return False

    def check_commands(self, since: float) -> None:
        check_bounded(self.velocity, since, MAX_VELOCITY, "velocity commands")
        check_bounded(self.position, since, 0.0, "position commands", LOWER, UPPER)


@pytest.mark.parametrize("kind", list(FACTORIES))
def test_any_joint_state_is_survived_refused_as_the_contract_says_and_logged_once(
        ros: RosHarness, kind: str) -> None:
    rig = GeneratorRig(ros, kind)
    duplicate = ms.joint_state(ARM[:1] + ARM, [-2.8, *ARM_START])  # the report
    missing = ms.joint_state(ARM[1:], ARM_START[1:])
    log = RefusalLog(ros, rig.rosout)

    @settings(max_examples=25)
    @given(msg=ms.joint_states(ARM, valid_position=lambda n: list(ARM_START[:n])))
    @example(msg=duplicate)
    @example(msg=missing)
    def feed(msg: JointState) -> None:
        pump(ros, rig.publish_valid_state, VALID_SECONDS)  # each example from a good state
        started = time.monotonic()
        problem = ms.joint_state_problem(msg, ARM)
        pump(ros, steady_stamp_publisher(rig.state.publish, msg), GARBAGE_SECONDS)
        rig.check_commands(started)
        if problem is None:
            return
        last = rig.velocity.last()
        assert all_zero(last), (f"a JointState with {problem} was used: after "
                                f"{GARBAGE_SECONDS} s of it the generator commands {last}")
        log.check([STATE_TOPIC], started, problem, msg, LINES_PER_BURST)

    feed()
    assert rig.moves(), "after the garbage, a valid state did not move the generator again"
    assert answers(ros, "/generator")
    log.assert_clean()


def stamp_offset_state(offset: float | None, absolute: Time | None) -> JointState:
    """A valid state whose stamp is ``offset`` s from now, or ``absolute``."""
    msg = ms.joint_state(ARM, ARM_START)
    if absolute is not None:
        msg.header.stamp = absolute
    else:
        now = time.time() + float(offset or 0.0)
        msg.header.stamp = Time(sec=int(now), nanosec=int((now % 1.0) * 1e9))
    return msg


def test_a_state_stamped_anywhere_starts_the_generator_or_it_says_why(ros: RosHarness) -> None:
    rig = GeneratorRig(ros, "generator")
    operator = ros.node("operator")

    @settings(max_examples=8)
    @given(offset=st.one_of(st.sampled_from([-0.5, -0.2, -0.95, -1.5, -30.0, 0.5, 30.0]),
                            st.floats(-3.0, 3.0)),
           absolute=st.one_of(st.none(), st.sampled_from(
               [Time(sec=0, nanosec=1), Time(sec=ms.INT32_MAX, nanosec=999_999_999)])))
    @example(offset=-0.5, absolute=None)  # the case
    def start_with(offset: float, absolute: Time | None) -> None:
        assert ros.call(operator, Trigger, "/generator/stop") is not None
        started = time.monotonic()
        pump(ros, lambda: rig.state.publish(stamp_offset_state(offset, absolute)), 0.3)
        assert ros.call(operator, Trigger, "/generator/start") is not None
        pump(ros, lambda: rig.state.publish(stamp_offset_state(offset, absolute)), 0.7)
        rig.check_commands(started)
        values = rig.velocity.since(started)
        moved = values.size > 0 and bool(np.abs(values).max() > 0)
        said = rig.rosout.naming([STATE_TOPIC], started)
        assert moved or said, (
            f"states stamped {absolute or f'{offset:+.3g} s from now'}: the generator "
            f"neither moved nor logged why (mode {rig.node.mode}, hold "
            f"{rig.node.hold_reason!r})")

    start_with()
    assert answers(ros, "/generator")


@pytest.fixture(scope="module")
def valid_model_dicts() -> list[dict[str, Any]]:
    return [model_from_json(arm_model_json()).to_dict()]


def refused_by_parser(text: str) -> str | None:
    """Why the model parser/builder refuses ``text`` (None: it builds a model)."""
    try:
        model_from_json(text)
    except Exception as err:  # any exception type must become a refusal
        return f"{type(err).__name__}: {str(err)[:80]}"
    return None


def test_any_model_text_is_survived_and_a_refused_one_keeps_the_last_good_model(
        ros: RosHarness, valid_model_dicts: list[dict[str, Any]]) -> None:
    rig = GeneratorRig(ros, "generator")
    log = RefusalLog(ros, rig.rosout)

    @settings(max_examples=25)
    @given(text=ms.model_texts(valid_model_dicts))
    @example(text=ms.HOSTILE_JSON[0])  # 100 000 nested arrays
    @example(text=ms.with_huge_integer(valid_model_dicts[0]))  # a 401-digit integer
    def feed(text: str) -> None:
        before = rig.node.model
        started = time.monotonic()
        reason = refused_by_parser(text)
        rig.model.publish(String(data=text))
        pump(ros, rig.publish_valid_state, 0.3)
        rig.check_commands(started)
        assert rig.node.model is not None, "the generator lost its model"
        if reason is None:
            return
        assert rig.node.model is before, f"a model refused by the parser ({reason}) replaced " \
                                         "the last good one"
        log.check([MODEL_TOPIC], started, reason, text[:200])

    feed()
    rig.model.publish(String(data=arm_model_json()))
    assert ros.spin_until(lambda: rig.node.model is not None
                          and list(rig.node.model.names_) == ARM, 30)
    assert rig.moves(), "after the garbage, a valid model did not drive the generator"
    assert answers(ros, "/generator")
    log.assert_clean()


def test_any_goal_is_survived_and_a_malformed_one_refused_and_logged(ros: RosHarness) -> None:
    rig = GeneratorRig(ros, "generator")
    log = RefusalLog(ros, rig.rosout)

    @settings(max_examples=25)
    @given(msg=ms.float64_arrays(len(ARM)))
    @example(msg=Float64MultiArray(data=[math.nan] * len(ARM)))
    def feed(msg: Float64MultiArray) -> None:
        started = time.monotonic()
        problem = ms.array_problem(msg, len(ARM))
        rig.goal.publish(msg)
        pump(ros, rig.publish_valid_state, 0.2)
        rig.check_commands(started)
        if problem is not None:
            log.check(GOAL_TOPICS, started, problem, msg, LINES_PER_BURST)

    feed()
    rig.goal.publish(Float64MultiArray(data=list(ARM_GOAL)))
    assert ros.spin_until(lambda: rig.node._control is not None and np.allclose(
        rig.node._control.goal, ARM_GOAL), 30), "a valid goal after the garbage was not used"
    assert rig.moves()
    assert answers(ros, "/generator")
    log.assert_clean()
