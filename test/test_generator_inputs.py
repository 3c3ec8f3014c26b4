"""The generator under bad input (launch-free, one executor per test): malformed state
messages, broken models, goals outside the bounds. The node must survive each, command
zero while it lasts, say why, and keep its last good state. Waits are on conditions."""

from __future__ import annotations

import json
import signal
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from test_nodes import (
    ARM,
    ARM_START,
    VELOCITY_TOPIC,
    Recorder,
    arm_model_json,
    model_publisher,
)

from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness

P = Parameter
PANDA_LOWER = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
PANDA_UPPER = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]


class FakeRobot:
    """Publishes whatever JointState the test sets, each time the harness spins."""

    def __init__(self, ros: RosHarness) -> None:
        self.publisher = ros.node("fake_robot").create_publisher(JointState, "/joint_states", 10)
        self.message = JointState(name=ARM, position=list(ARM_START))

    def publishing(self, condition: Callable[[], bool]) -> Callable[[], bool]:
        def step() -> bool:
            self.publisher.publish(self.message)
            return condition()
        return step


def moving_generator(ros: RosHarness, *parameters: Parameter) -> tuple[GeneratorNode, FakeRobot,
                                                                        Recorder]:
    commands = Recorder(ros, Float64MultiArray, VELOCITY_TOPIC)
    robot = FakeRobot(ros)
    generator = ros.add(GeneratorNode, parameter_overrides=[P("rate_hz", value=100.0),
                                                            *parameters])
    model_publisher(ros).publish(String(data=arm_model_json()))
    assert ros.spin_until(robot.publishing(
        lambda: len(commands.messages) > 10 and commands.values()[-1].any()), 60)
    return generator, robot, commands


@pytest.mark.parametrize("positions", [list(ARM_START[:5]), []])
def test_short_or_empty_joint_state_is_refused_with_zero_and_the_node_lives_on(
    ros: RosHarness, positions: list[float],
) -> None:
    generator, robot, commands = moving_generator(ros)
    robot.message = JointState(name=ARM, position=positions)
    assert ros.spin_until(robot.publishing(lambda: not commands.values()[-1].any()), 30)
    assert "robot state refused" in generator.hold_reason
    assert f"/joint_states: position: {len(positions)} values for 7 names" in generator.hold_reason
    count = len(commands.messages)  # the node still ticks: zero keeps coming
    assert ros.spin_until(robot.publishing(lambda: len(commands.messages) > count + 5), 30)
    assert not commands.values()[-5:].any()
    generator.on_exit()  # the zero on shutdown does not read the bad message
    assert ros.spin_until(lambda: len(commands.messages) > count + 6, 30)
    robot.message = JointState(name=ARM, position=list(ARM_START))  # a good one again
    assert ros.spin_until(robot.publishing(lambda: commands.values()[-1].any()), 30)
    assert generator.mode == "running" and generator.failed_ticks == 0


def test_wrong_joint_names_are_reported_as_such_not_as_a_stale_state(ros: RosHarness) -> None:
    generator, robot, commands = moving_generator(ros)
    robot.message = JointState(name=[f"j{i}" for i in range(7)], position=list(ARM_START))
    assert ros.spin_until(robot.publishing(lambda: not commands.values()[-1].any()), 30)
    assert ros.spin_until(robot.publishing(lambda: generator.watchdog_active), 30)
    assert "no joint named panda_joint1" in generator.hold_reason
    assert "older than" not in generator.hold_reason


def _modified(change: Callable[[dict[str, Any]], None]) -> str:
    data = json.loads(arm_model_json())
    change(data)
    return json.dumps(data)


@pytest.mark.parametrize(("change", "expected"), [
    (lambda d: d.update(tau=1e-300), "tau must be in"),
    (lambda d: d.update(weights=(np.array(d["weights"]) * 0 + 1e300).tolist()), "dry run"),
    (lambda d: d.update(goal=[10.0] * 7), "outside the workspace bounds"),
])
def test_broken_models_are_refused_and_the_previous_one_kept(
    ros: RosHarness, change: Callable[[dict[str, Any]], None], expected: str,
) -> None:
    generator, robot, commands = moving_generator(
        ros, P("workspace_lower", value=PANDA_LOWER), P("workspace_upper", value=PANDA_UPPER))
    first = generator.model
    refused: list[str] = []
    original = generator.get_logger().error

    def record(message: str, **kwargs: Any) -> Any:
        refused.append(message)
        return original(message, **kwargs)

    generator.get_logger().error = record  # type: ignore[method-assign]
    model_publisher(ros).publish(String(data=_modified(change)))
    assert ros.spin_until(robot.publishing(lambda: bool(refused)), 30)
    assert "rejected" in refused[0] and expected in refused[0], refused
    assert generator.model is first
    count = len(commands.messages)
    assert ros.spin_until(robot.publishing(lambda: len(commands.messages) > count + 10), 30)
    assert commands.values()[-1].any()  # still moving on the good model
    assert generator.failed_ticks == 0


def test_goal_outside_the_joint_limits_is_refused(ros: RosHarness) -> None:
    generator, robot, _ = moving_generator(
        ros, P("workspace_lower", value=PANDA_LOWER), P("workspace_upper", value=PANDA_UPPER))
    assert generator.model is not None
    goal = generator.model.goal
    publisher = ros.node("goal_source").create_publisher(Float64MultiArray, "/generator/goal", 10)
    assert ros.wait_for_subscribers(publisher)
    publisher.publish(Float64MultiArray(data=[10.0] * 7))
    ros.spin_until(robot.publishing(lambda: False), 1.0)
    assert generator._control is not None
    np.testing.assert_array_equal(generator._control.goal, goal)  # the run's goal
    inside = list(goal + 0.05)
    publisher.publish(Float64MultiArray(data=inside))
    assert ros.spin_until(robot.publishing(
        lambda: np.allclose(generator._control.goal, inside)), 30)  # type: ignore[union-attr]
    np.testing.assert_array_equal(generator.model.goal, goal)  # the fitted model is not changed


def test_a_model_that_raises_mid_motion_gives_zero_and_the_node_lives_on(
    ros: RosHarness,
) -> None:
    generator, robot, commands = moving_generator(ros)
    assert generator.model is not None

    def broken(state: Any, dt: float) -> Any:
        raise ZeroDivisionError("float division by zero")

    class BrokenRunner:  # the run the control step ticks
        step = staticmethod(broken)

    assert generator._control is not None
    generator._control.runner = BrokenRunner()  # type: ignore[assignment]
    assert ros.spin_until(robot.publishing(lambda: not commands.values()[-1].any()), 30)
    assert "ZeroDivisionError" in generator.hold_reason
    count = len(commands.messages)
    assert ros.spin_until(robot.publishing(lambda: len(commands.messages) > count + 5), 30)
    assert not commands.values()[-5:].any()


def test_the_tick_guard_lets_a_stop_request_through(ros: RosHarness) -> None:
    # Ctrl-C in a user's own process raises KeyboardInterrupt in the main thread; a guard
    # that swallowed it would keep the node running after Ctrl-C.
    generator, _robot, _ = moving_generator(ros)

    def interrupted() -> None:
        raise KeyboardInterrupt

    generator._control_tick = interrupted  # type: ignore[method-assign]
    with pytest.raises(KeyboardInterrupt):
        generator._tick()
    # The runner's own stop request raises nothing into the loop: a flag the loop reads.
    from lfd_ros.nodes.runner import StopRequest

    stop = StopRequest()
    assert not stop.requested
    previous = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        stop.handle(signal.SIGTERM, None)  # returns: nothing raised where the signal landed
        assert stop.requested and stop.signum == signal.SIGTERM
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN  # a second one is ignored
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
