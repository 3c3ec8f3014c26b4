"""The generator behind the inbound layer (lfd_ros.inbound): inputs an outside user sent
that no per-node check had listed — a joint named twice, a state stamped behind the clock,
the shipped limits with a model of other dimensions — and what the node says about them
(a condition at its start, at most once a second, at its end; never per tick)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from test_generator_inputs import FakeRobot, moving_generator
from test_nodes import (
    ARM,
    ARM_START,
    VELOCITY_TOPIC,
    Recorder,
    arm_model_json,
    model_publisher,
    planar_model_json,
)

from lfd_ros.errors import LfdError
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness

P = Parameter
CONFIG = Path(__file__).resolve().parents[1] / "config" / "generator.yaml"


class Rosout:
    """The log lines of one node, from /rosout."""

    def __init__(self, ros: RosHarness, node_name: str) -> None:
        self.lines: list[tuple[float, str]] = []
        # /rosout is latched (transient local, depth 1000): a reader matched late, on a busy
        # machine, still gets the lines logged before.
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

        def take(msg: Log) -> None:
            if msg.name == node_name:
                self.lines.append((time.monotonic(), msg.msg))

        ros.node(f"rosout_{node_name}").create_subscription(Log, "/rosout", take, qos)

    def matching(self, text: str, since: float = -np.inf) -> list[str]:
        return [line for at, line in self.lines if text in line and at >= since]


def test_a_joint_named_twice_is_refused_and_never_drives_the_arm(ros: RosHarness) -> None:
    log = Rosout(ros, "generator")
    generator, robot, commands = moving_generator(ros)
    bogus = JointState(name=[ARM[3], *ARM], position=[-3.0, *ARM_START])  # bogus value first
    robot.message = bogus
    assert ros.spin_until(robot.publishing(lambda: generator.watchdog_active), 30)
    assert "'panda_joint4' is named twice (also at 0)" in generator.hold_reason
    count = len(commands.messages)
    assert ros.spin_until(robot.publishing(lambda: len(commands.messages) > count + 20), 30)
    assert not commands.values()[count:].any()  # zero while the message is ambiguous
    assert ros.spin_until(lambda: log.matching("named twice"), 10)
    robot.message = JointState(name=ARM, position=list(ARM_START))
    assert ros.spin_until(robot.publishing(lambda: commands.values()[-1].any()), 30)
    assert ros.spin_until(lambda: log.matching("named twice", -np.inf)
                          and any("over after" in line for line in log.matching("named twice")),
                          10)


def test_a_state_stamped_behind_the_clock_is_waited_for_out_loud(ros: RosHarness) -> None:
    log = Rosout(ros, "generator")
    publisher = ros.node("late_robot").create_publisher(JointState, "/joint_states", 10)
    generator = ros.add(GeneratorNode, parameter_overrides=[P("rate_hz", value=200.0)])
    model_publisher(ros).publish(String(data=arm_model_json()))
    clock = ros.node("late_robot").get_clock()

    def publish_late() -> bool:
        msg = JointState(name=ARM, position=list(ARM_START))
        now = clock.now().nanoseconds - 500_000_000  # stamped 0.5 s ago
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        publisher.publish(msg)
        return bool(log.matching("waiting to start: robot state too old"))

    assert ros.spin_until(publish_late, 30)
    started = time.monotonic()
    ros.spin_until(lambda: publish_late() and time.monotonic() - started > 3.0, 10)
    waiting = log.matching("waiting to start: robot state too old")
    assert "stamps 0.5" in waiting[0] and "timed by their stamps" in waiting[0]
    assert len(waiting) <= 6  # about once a second for ~3 s, not once per tick (600)
    assert log.matching("stamps 0.5")  # the stamp decision itself, once
    assert generator.mode == "idle"


def test_the_shipped_limits_with_a_planar_model_file_say_which_parameter_does_not_fit(
    ros: RosHarness, tmp_path: Path,
) -> None:
    limits = yaml.safe_load(CONFIG.read_text())["generator"]["ros__parameters"]
    model = tmp_path / "planar.json"
    model.write_text(planar_model_json())
    with pytest.raises(LfdError) as refused:
        ros.add(GeneratorNode, parameter_overrides=[
            P("model_file", value=str(model)), P("state_source", value="pose"),
            P("state_topic", value="/pose"), P("outputs", value=["twist"]),
            *(P(name, value=limits[name]) for name in ("max_velocity", "max_acceleration",
                                                       "workspace_lower", "workspace_upper"))])
    assert ("parameter workspace_lower: length: has 7 values; the model has 2 dimensions "
            "(x, y)") in str(refused.value)


def test_a_hold_is_logged_at_its_start_and_its_end_not_per_tick(ros: RosHarness) -> None:
    log = Rosout(ros, "generator")
    generator, robot, _ = moving_generator(ros, P("state_timeout", value=0.05))
    before = time.monotonic()
    ros.spin_for(2.0)  # no state for 2 s at 100 Hz: ~200 stale ticks
    assert generator.watchdog_active
    assert ros.spin_until(robot.publishing(lambda: not generator.watchdog_active), 30)
    assert ros.spin_until(lambda: any("over after" in line
                                      for line in log.matching("commanding zero", before)), 10)
    holds = log.matching("commanding zero", before)
    assert 2 <= len(holds) <= 6, holds  # start, ~1 reminder a second, end


def test_a_model_arriving_while_the_newest_state_is_a_grippers_is_taken(
        ros: RosHarness) -> None:
    """A shared /joint_states also carries another driver's JointState (a gripper's
    fingers). A model that arrives while that is the newest message is taken, not refused
    for joints the message lacks (a latched model was then lost for good); the generator
    holds, saying which joints the state lacks, and drives the arm once the arm's state
    comes."""
    commands = Recorder(ros, Float64MultiArray, VELOCITY_TOPIC)
    robot = FakeRobot(ros)
    gripper = JointState(name=["finger_left", "finger_right"], position=[0.04, 0.04])
    robot.message = gripper
    generator = ros.add(GeneratorNode, parameter_overrides=[P("rate_hz", value=100.0)])
    ros.spin_until(robot.publishing(lambda: False), 1.0)  # the gripper's is the newest
    model_publisher(ros).publish(String(data=arm_model_json()))
    assert ros.spin_until(robot.publishing(lambda: generator.model is not None), 60)
    assert ros.spin_until(robot.publishing(lambda: "no joint named" in generator.hold_reason
                                           or "no joint named" in generator._state.problem),
                          30), (generator.hold_reason, generator._state.problem)
    assert not commands.messages or not commands.values().any()  # nothing to drive yet
    robot.message = JointState(name=ARM, position=list(ARM_START))
    assert ros.spin_until(robot.publishing(
        lambda: len(commands.messages) > 10 and commands.values()[-1].any()), 60)
