"""Fuzzing sim_robot's command inputs in-process (issue 19, item 2), one test per mode and
command interface: joint velocity / position / effort (plus its external force), pose
velocity (TwistStamped), position (PoseStamped) and effort (WrenchStamped, plus its
external force); one node per test function.

Properties (the inbound contract): the node survives every command; the state it publishes
stays finite (joint mode: within ``position_lower`` / ``position_upper``, velocities within
``velocity_limits``; pose mode: a unit quaternion); a refused command is not taken (its
counter does not move), is logged naming the topic (each example follows valid commands,
so each starts a refusal) and not once per message; a valid command afterwards is obeyed
(the robot moves); its services answer.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import message_strategies as ms
import numpy as np
import pytest
from fuzz_rig import Outputs, RefusalLog, Rosout, answers, check_bounded, pump
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.sim_robot import SimRobotNode

P = Parameter
JOINTS = ["j1", "j2", "j3"]
LOWER, UPPER, VELOCITY_LIMIT = [-1.0] * 3, [1.0] * 3, 1.0
COMMAND_TOPIC, FORCE_TOPIC, STATE_TOPIC = "/fuzz/commands", "/sim_robot/external_force", \
    "/fuzz/state"
GARBAGE_SECONDS, VALID_SECONDS, LINES_PER_BURST = 0.1, 0.1, 3


@dataclass(frozen=True)
class Interface:
    """One command input of sim_robot: its mode and interface, the topic, the message
    type, the garbage strategy, the contract's verdict, a valid command that moves the
    robot, and which counter counts the commands taken."""

    mode: str
    interface: str
    topic: str
    kind: Any
    garbage: st.SearchStrategy[Any]
    problem: Callable[[Any], str | None]
    valid: Callable[[], Any]
    counter: str = "commands_received"


def _array(values: Sequence[float]) -> Float64MultiArray:
    return Float64MultiArray(data=[float(v) for v in values])


def _twist() -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp = ms.stamp_now()
    msg.twist.linear.x = 0.2
    return msg


def _pose() -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = ms.stamp_now()
    msg.pose.position.x, msg.pose.orientation.w = 0.3, 1.0
    return msg


def _wrench() -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = ms.stamp_now()
    msg.wrench.force.x = 5.0
    return msg


def _force_problem(msg: WrenchStamped) -> str | None:
    return ms.vector_problem(ms.wrench_values(msg)[:3])  # sim_robot applies the force only


INTERFACES = {
    "joint_velocity": Interface("joint", "velocity", COMMAND_TOPIC, Float64MultiArray,
                                ms.float64_arrays(3), lambda m: ms.array_problem(m, 3),
                                lambda: _array([0.3, 0.0, 0.0])),
    "joint_position": Interface("joint", "position", COMMAND_TOPIC, Float64MultiArray,
                                ms.float64_arrays(3), lambda m: ms.array_problem(m, 3),
                                lambda: _array([0.5, 0.0, 0.0])),
    "joint_effort": Interface("joint", "effort", COMMAND_TOPIC, Float64MultiArray,
                              ms.float64_arrays(3), lambda m: ms.array_problem(m, 3),
                              lambda: _array([5.0, 0.0, 0.0])),
    "joint_external_force": Interface("joint", "effort", FORCE_TOPIC, Float64MultiArray,
                                      ms.float64_arrays(3), lambda m: ms.array_problem(m, 3),
                                      lambda: _array([5.0, 0.0, 0.0]),
                                      "external_forces_received"),
    "pose_twist": Interface("pose", "velocity", COMMAND_TOPIC, TwistStamped,
                            ms.twist_stampeds(), lambda m: ms.vector_problem(
                                ms.twist_values(m)), _twist),
    "pose_target": Interface("pose", "position", COMMAND_TOPIC, PoseStamped,
                             ms.pose_stampeds(), ms.pose_problem, _pose),
    "pose_effort": Interface("pose", "effort", COMMAND_TOPIC, WrenchStamped,
                             ms.wrench_stampeds(), _force_problem, _wrench),
    "pose_external_force": Interface("pose", "effort", FORCE_TOPIC, WrenchStamped,
                                     ms.wrench_stampeds(), _force_problem, _wrench,
                                     "external_forces_received"),
}


def _state_values(msg: Any) -> list[float]:
    if isinstance(msg, JointState):
        return [*msg.position, *msg.velocity]
    p, o = msg.pose.position, msg.pose.orientation
    return [p.x, p.y, p.z, o.x, o.y, o.z, o.w]


@pytest.mark.parametrize("name", list(INTERFACES))
def test_any_command_is_survived_and_a_refused_one_not_taken(ros: RosHarness,
                                                            name: str) -> None:
    spec = INTERFACES[name]
    joint = spec.mode == "joint"
    parameters = [P("mode", value=spec.mode), P("command_interface", value=spec.interface),
                  P("command_topic", value=COMMAND_TOPIC), P("state_topic", value=STATE_TOPIC),
                  P("rate_hz", value=100.0), P("command_timeout", value=0.2)]
    if joint:
        parameters += [P("joint_names", value=JOINTS), P("position_lower", value=LOWER),
                       P("position_upper", value=UPPER),
                       P("velocity_limits", value=[VELOCITY_LIMIT] * 3)]
    rosout = Rosout(ros, "sim_robot")
    state = Outputs(ros, JointState if joint else PoseStamped, STATE_TOPIC, _state_values)
    publisher = ros.node("fuzz_source").create_publisher(spec.kind, spec.topic, 10)
    sim = ros.add(SimRobotNode, parameter_overrides=parameters)
    assert ros.spin_until(lambda: state.messages, 30)

    def check_state(since: float) -> None:
        values = state.since(since)
        assert np.isfinite(values).all(), f"sim_robot published a non-finite state: {values}"
        if joint:
            check_bounded(state, since, 0.0, "joint state",
                          [*LOWER, *[-VELOCITY_LIMIT] * 3], [*UPPER, *[VELOCITY_LIMIT] * 3])
        elif values.size:
            norms = np.linalg.norm(values[:, 3:], axis=1)
            assert np.allclose(norms, 1.0, atol=1e-6), f"non-unit quaternions: {norms}"

    log = RefusalLog(ros, rosout)

    @settings(max_examples=15)
    @given(msg=spec.garbage)
    def feed(msg: Any) -> None:
        # Each example from valid commands: a refusal run starts with it (and must be logged).
        pump(ros, lambda: publisher.publish(spec.valid()), VALID_SECONDS)
        started = time.monotonic()
        taken = getattr(sim, spec.counter)
        pump(ros, lambda: publisher.publish(msg), GARBAGE_SECONDS)
        ros.spin_for(0.05)
        check_state(started)
        problem = spec.problem(msg)
        if problem is None:
            return
        assert getattr(sim, spec.counter) == taken, f"{spec.topic}: a command with " \
                                                    f"{problem} was taken"
        log.check([spec.topic], started, problem, msg, LINES_PER_BURST)

    feed()
    assert np.isfinite(sim.state).all(), f"sim_robot's state after the garbage: {sim.state}"
    assert ros.call(ros.node("operator"), Trigger, "/sim_robot/reset").success
    before = np.array(sim.state, dtype=float)
    since = time.monotonic()
    assert ros.spin_until(lambda: (publisher.publish(spec.valid()) or True) and np.abs(
        np.asarray(sim.state) - before).max() > 1e-3, 10), \
        f"a valid command after the garbage was not obeyed (state {sim.state})"
    check_state(since)
    assert answers(ros, "/sim_robot")
    log.assert_clean()
