"""Fuzzing the generator's PoseStamped state input and its point and pose goals in-process:
``state_source pose`` with the Cartesian DMP of the bundled reach (x y z and the
quaternion), commanding a TwistStamped; generated poses (NaN/inf/huge positions, unit,
close-to-unit, near-zero, zero and non-finite quaternions, stamps anywhere).

Properties (the inbound contract): the node survives every pose; every twist it publishes
is finite with a linear speed within ``max_velocity``; a pose the contract refuses
(non-finite, or a quaternion near zero) makes it hold zero once the last good state is
older than ``state_timeout``, and is logged naming the topic, not once per message; a
valid pose afterwards moves it again; its services answer.
"""

from __future__ import annotations

import time
from typing import Any

import message_strategies as ms
import numpy as np
from fuzz_rig import Outputs, RefusalLog, Rosout, all_zero, answers, pump, steady_stamp_publisher
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped
from hypothesis import example, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from std_msgs.msg import String
from test_nodes import reach_model_json

from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.qos import MODEL_QOS

P = Parameter
STATE_TOPIC, TWIST_TOPIC = "/end_effector/pose", "/servo_node/delta_twist_cmds"
START = [0.30, 0.30, 0.25, 0.0, 0.0, float(np.sin(0.3)), float(np.cos(0.3))]
MAX_SPEED = 0.5
GARBAGE_SECONDS, VALID_SECONDS, LINES_PER_BURST = 0.2, 0.15, 3


def pose(values: list[float]) -> PoseStamped:
    """A PoseStamped of x y z qx qy qz qw, stamped now."""
    msg = PoseStamped()
    msg.header.stamp = ms.stamp_now()
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = values
    return msg


def twist_values(msg: TwistStamped) -> list[float]:
    return ms.twist_values(msg)


class PoseRig:
    """A generator with the Cartesian DMP of the bundled reach on a PoseStamped state,
    commanding a TwistStamped; the fuzz source's state publisher, its twists and its
    /rosout refusals."""

    def __init__(self, ros: RosHarness, state_timeout: float) -> None:
        self.twists = Outputs(ros, TwistStamped, TWIST_TOPIC, twist_values)
        self.log = RefusalLog(ros, Rosout(ros, "generator"))
        self.source = ros.node("fuzz_source")
        self.state = self.source.create_publisher(PoseStamped, STATE_TOPIC, 10)
        self.source.create_publisher(String, "/learner/model", MODEL_QOS).publish(
            String(data=reach_model_json()))
        self.generator = ros.add(GeneratorNode, parameter_overrides=[
            P("rate_hz", value=100.0), P("state_source", value="pose"),
            P("state_topic", value=STATE_TOPIC), P("outputs", value=["twist"]),
            P("max_velocity", value=[MAX_SPEED]), P("state_timeout", value=state_timeout)])

    def check_twists(self, since: float) -> None:
        """Every twist since ``since`` finite, its linear speed within the limit."""
        values = self.twists.since(since)
        if values.size:
            assert np.isfinite(values).all(), f"a non-finite twist: {values}"
            speeds = np.linalg.norm(values[:, :3], axis=1)
            assert (speeds <= MAX_SPEED * (1 + 1e-9)).all(), f"speed {speeds.max()} m/s"


def test_any_pose_state_is_survived_and_refused_as_the_contract_says(ros: RosHarness) -> None:
    rig = PoseRig(ros, state_timeout=0.1)
    twists, log, state, generator = rig.twists, rig.log, rig.state, rig.generator

    def moves() -> bool:
        since = time.monotonic()
        deadline = since + 30.0
        while time.monotonic() < deadline:
            pump(ros, lambda: state.publish(pose(START)), 0.1)
            values = twists.since(since)
            if values.size and np.abs(values[-1]).max() > 0:
                return True
        return False

    assert ros.spin_until(lambda: generator.model is not None, 90)
    assert moves(), "the generator never moved on a valid pose"

    @settings(max_examples=20)
    @given(msg=ms.pose_stampeds(near=START[:3]))
    @example(msg=pose([*START[:3], 1e-300, 0.0, 0.0, 1e-300]))  # a quaternion near zero
    def feed(msg: PoseStamped) -> None:
        pump(ros, lambda: state.publish(pose(START)), VALID_SECONDS)
        started = time.monotonic()
        pump(ros, steady_stamp_publisher(state.publish, msg), GARBAGE_SECONDS)
        rig.check_twists(started)
        problem = ms.pose_problem(msg)
        if problem is None:
            return
        last = twists.last()
        assert all_zero(last), (f"a pose with {problem} was used: after {GARBAGE_SECONDS} s "
                                f"of it the generator commands {last}")
        log.check([STATE_TOPIC], started, problem, msg, LINES_PER_BURST)

    feed()
    assert moves(), "after the garbage, a valid pose did not move the generator again"
    assert answers(ros, "/generator")
    log.assert_clean()


@st.composite
def point_stampeds(draw: st.DrawFn) -> PointStamped:
    """A PointStamped goal: near START or anywhere (NaN, inf, huge), a frame of three."""
    msg = PointStamped()
    msg.header.stamp = draw(ms.stamps())
    msg.header.frame_id = draw(st.sampled_from(["", "base_link", "other"]))
    if draw(st.booleans()):
        x, y, z = (v + draw(st.floats(-0.05, 0.05)) for v in START[:3])
    else:
        x, y, z = draw(st.lists(ms.any_float, min_size=3, max_size=3))
    msg.point.x, msg.point.y, msg.point.z = x, y, z
    return msg


def test_any_goal_point_or_pose_is_survived_and_a_bad_one_refused_and_logged(
        ros: RosHarness) -> None:
    """``~/goal_pose`` and ``~/goal_point`` with generated messages, for a pose model
    (x y z and the quaternion; goals in ``pose_frame`` base_link): a pose goal is used when
    the contract allows it (finite position, a unit quaternion, frame empty or base_link),
    else refused and logged; a point is always refused (it has no orientation) and logged;
    every twist stays finite and within the speed limit; a valid goal afterwards is used."""
    rig = PoseRig(ros, state_timeout=0.5)
    log, state, generator, check_twists = rig.log, rig.state, rig.generator, rig.check_twists
    goal_pose = rig.source.create_publisher(PoseStamped, "/generator/goal_pose", 10)
    goal_point = rig.source.create_publisher(PointStamped, "/generator/goal_point", 10)
    assert ros.spin_until(lambda: generator._control is not None, 90)

    def send(publisher: Any, msg: Any) -> tuple[float, np.ndarray]:
        """Publish one goal among valid states; when it went out, and the goal before."""
        started, before = time.monotonic(), np.array(generator._control.goal)
        publisher.publish(msg)
        pump(ros, lambda: state.publish(pose(START)), 0.2)
        check_twists(started)
        return started, before

    @settings(max_examples=15)
    @given(msg=ms.pose_stampeds(near=START[:3]))
    def feed_pose(msg: PoseStamped) -> None:
        started, before = send(goal_pose, msg)
        problem = ms.pose_problem(msg) or (
            "another frame" if msg.header.frame_id == "other" else None)
        if problem is not None:
            np.testing.assert_array_equal(generator._control.goal, before)
            log.check(["/generator/goal_pose"], started, problem, msg, LINES_PER_BURST)

    @settings(max_examples=10)
    @given(msg=point_stampeds())
    def feed_point(msg: PointStamped) -> None:
        started, before = send(goal_point, msg)
        np.testing.assert_array_equal(generator._control.goal, before)
        log.check(["/generator/goal_point"], started, "a point for a pose goal", msg,
                  LINES_PER_BURST)

    feed_pose()
    feed_point()
    valid = pose([START[0] + 0.02, START[1], START[2], *START[3:]])
    valid.header.frame_id = "base_link"
    goal_pose.publish(valid)
    assert ros.spin_until(lambda: np.allclose(generator._control.goal[:3],
                                              [START[0] + 0.02, *START[1:3]]), 30), \
        "a valid goal pose after the garbage was not used"
    assert answers(ros, "/generator")
    log.assert_clean()
