"""The generator's ``trajectory`` output (trajectory_msgs/JointTrajectory for
joint_trajectory_controller): the horizon is the model's own open-loop rollout from the
measured state (:func:`lfd_ros.evaluation.rollout.reproduce`, the same dt), in the
controller's joint order, and a holding point replaces it when the generator holds."""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from test_nodes import ARM, ARM_START, arm_model_json, model_publisher, planar_model_json
from trajectory_msgs.msg import JointTrajectory

from lfd_ros.control.horizon import continuation, hold, rollout_horizon
from lfd_ros.evaluation.rollout import reproduce
from lfd_ros.models.base import MotionModel
from lfd_ros.models.serialization import model_from_json, model_to_json
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.qos import COMMAND_QOS
from lfd_ros.nodes.sim_robot import SimRobotNode
from lfd_ros.pipeline import FitConfig, fit

P = Parameter
TOPIC = "/joint_trajectory_controller/joint_trajectory"
HORIZON, POINTS = 0.5, 10
DT = HORIZON / POINTS
SEDS_JOINTS = (ARM[0], ARM[3])


@cache
def joint_seds_json() -> str:
    """SEDS on two joints of the arm motions (a dynamical system in joint space)."""
    result = fit(FitConfig(bags=("bags/arm_7dof",), joints=SEDS_JOINTS, model="seds",
                           n_components=2))
    return model_to_json(result.model)


def own_rollout(model: MotionModel, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (``reproduce``, the same dt) and the velocities a runner commands on the
    same rollout, for the first POINTS ticks."""
    _, positions, _ = reproduce(model, state, DT, max_duration=HORIZON)
    runner = model.runner()
    runner.start(state)
    velocities, position = [], state.copy()
    for _ in range(POINTS):
        result = runner.step(position, DT)
        position = result.position
        velocities.append(result.velocity)
    return positions[1:POINTS + 1], np.array(velocities)


class Trajectories:
    def __init__(self, ros: RosHarness) -> None:
        self.messages: list[JointTrajectory] = []
        ros.node("trajectory_listener").create_subscription(
            JointTrajectory, TOPIC, self.messages.append, COMMAND_QOS)

    def horizons(self) -> list[JointTrajectory]:
        return [m for m in self.messages if len(m.points) > 1]


def as_arrays(message: JointTrajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    times = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
                      for p in message.points])
    positions = np.array([list(p.positions) for p in message.points])
    velocities = np.array([list(p.velocities) for p in message.points])
    return times, positions, velocities


def trajectory_generator(ros: RosHarness, joint_names: list[str],
                         *parameters: Parameter) -> GeneratorNode:
    return ros.add(GeneratorNode, parameter_overrides=[
        P("rate_hz", value=100.0), P("outputs", value=["trajectory"]),
        P("trajectory_horizon", value=HORIZON), P("trajectory_points", value=POINTS),
        P("trajectory_rate_hz", value=20.0), P("trajectory_joint_names", value=joint_names),
        *parameters])


def test_horizon_is_the_rollout_of_reproduce_and_hold_is_one_still_point() -> None:
    model = model_from_json(arm_model_json())
    state = np.array(ARM_START)
    horizon = rollout_horizon(model, state, DT, POINTS)
    positions, velocities = own_rollout(model, state)
    np.testing.assert_allclose(horizon.positions, positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(horizon.velocities, velocities, rtol=0, atol=1e-12)
    np.testing.assert_allclose(horizon.times, DT * np.arange(1, POINTS + 1))
    still = hold(state, DT)
    assert still.positions.shape == (1, 7) and not still.velocities.any()
    with pytest.raises(ValueError, match="NaN"):
        hold([0.0, np.nan], DT)


def test_a_dmp_replayed_through_re_sent_horizons_reaches_its_goal_by_continuing() -> None:
    """A trajectory controller follows each horizon until the next (every 50 ms), while
    the control step's run steps on from the measured state: the DMP's horizons continue
    its phase (fresh runs would restart it and drift away)."""
    model = model_from_json(arm_model_json())
    state = np.array(ARM_START)
    running = model.runner()
    running.start(state)
    distance = np.linalg.norm(state - model.goal)
    fresh = state.copy()
    for _ in range(100):  # 5 s, twice the open-loop motion
        phase = running.phase
        horizon = rollout_horizon(model, state, DT, POINTS, runner=continuation(running))
        assert running.phase == phase  # the copy was stepped, not the running run
        for tick in range(1, 11):
            running.step(state + (horizon.positions[0] - state) * tick / 10, DT / 10)
        state = horizon.positions[0]
        fresh = rollout_horizon(model, fresh, DT, POINTS).positions[0]
    assert np.linalg.norm(state - model.goal) < 0.01 * distance
    assert np.linalg.norm(fresh - model.goal) > 0.5 * distance
    assert continuation(model_from_json(joint_seds_json()).runner()) is None


def check_horizon(message: JointTrajectory, model: MotionModel, state: np.ndarray,
                  joint_names: list[str], held: dict[str, float]) -> None:
    assert list(message.joint_names) == joint_names
    assert message.header.stamp.sec > 0 or message.header.stamp.nanosec > 0
    times, positions, velocities = as_arrays(message)
    np.testing.assert_allclose(times, DT * np.arange(1, POINTS + 1), atol=1e-9)
    assert times[0] > 0 and (np.diff(times) > 0).all()
    expected_positions, expected_velocities = own_rollout(model, state)
    names = list(model.names_)
    for column, joint in enumerate(joint_names):
        if joint in held:
            np.testing.assert_allclose(positions[:, column], held[joint], atol=1e-12)
            assert not velocities[:, column].any()
        else:
            index = names.index(joint)
            np.testing.assert_allclose(positions[:, column], expected_positions[:, index],
                                       rtol=0, atol=1e-9)
            np.testing.assert_allclose(velocities[:, column], expected_velocities[:, index],
                                       rtol=0, atol=1e-9)


def stamp_of(message: JointTrajectory) -> int:
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec


def test_dmp_horizon_in_the_controller_order_then_a_hold_on_a_stale_state(
        ros: RosHarness) -> None:
    trajectories = Trajectories(ros)
    robot = ros.node("fake_robot").create_publisher(JointState, "/joint_states", 10)
    state = JointState(name=ARM, position=list(ARM_START))
    order = ARM[::-1]
    generator = trajectory_generator(ros, order, P("autostart", value=False))
    model_publisher(ros).publish(String(data=arm_model_json()))

    def publishing(condition: Any) -> Any:
        def step() -> bool:
            robot.publish(state)
            return condition()
        return step

    assert ros.spin_until(publishing(lambda: generator.model is not None
                                     and generator._begin()[0]), 60)
    # Started, no control tick yet: the horizon is reproduce from the measured state.
    generator._trajectory_tick()
    assert ros.spin_until(publishing(lambda: trajectories.horizons()), 30)
    model = model_from_json(arm_model_json())
    check_horizon(trajectories.horizons()[0], model, np.array(ARM_START), order, {})
    assert generator.trajectory_state == "moving" and generator.trajectory_costs
    assert generator.scene is None  # a joint-space model: no markers
    # Ticks later, the DMP's horizon continues the running phase (a copy of the run).
    assert ros.spin_until(publishing(lambda: len(trajectories.horizons()) > 5), 30)
    assert generator._control is not None
    expected = rollout_horizon(model, np.array(ARM_START), DT, POINTS,
                               runner=continuation(generator._control.runner))
    sent = generator.get_clock().now().nanoseconds
    generator._trajectory_tick()
    assert ros.spin_until(publishing(lambda: any(
        stamp_of(m) >= sent for m in trajectories.horizons())), 30)
    ours = next(m for m in trajectories.horizons() if stamp_of(m) >= sent)
    _, positions, velocities = as_arrays(ours)
    reorder = [ARM.index(joint) for joint in order]
    np.testing.assert_allclose(positions, expected.positions[:, reorder], rtol=0, atol=1e-9)
    np.testing.assert_allclose(velocities, expected.velocities[:, reorder], rtol=0, atol=1e-9)
    # The robot state stops coming: one point holding the measured position, zero velocity.
    count = len(trajectories.messages)
    assert ros.spin_until(lambda: len(trajectories.messages) > count
                          and len(trajectories.messages[-1].points) == 1, 30)
    assert generator.watchdog_active and generator.trajectory_state == "held"
    still = trajectories.messages[-1]
    assert list(still.joint_names) == order
    _, positions, velocities = as_arrays(still)
    np.testing.assert_allclose(positions[0], ARM_START[::-1], atol=1e-12)
    assert not velocities.any() and np.isfinite(positions).all()
    # Moving again on a fresh state: horizons again.
    count = len(trajectories.messages)
    assert ros.spin_until(publishing(lambda: len(trajectories.messages) > count
                                     and len(trajectories.messages[-1].points) > 1), 30)


def test_seds_horizon_on_sim_robot_with_a_controller_joint_the_model_lacks(
        ros: RosHarness) -> None:
    trajectories = Trajectories(ros)
    # Only the trajectory output: nothing moves sim_robot, so its state is its start.
    ros.add(SimRobotNode, parameter_overrides=[
        P("joint_names", value=ARM), P("initial_positions", value=ARM_START)])
    order = [ARM[3], ARM[1], ARM[0]]  # permuted, and panda_joint2 is not in the model
    generator = trajectory_generator(ros, order)
    assert ros.spin_until(lambda: generator._state.names() is not None, 30)
    model_publisher(ros).publish(String(data=joint_seds_json()))
    assert ros.spin_until(lambda: trajectories.horizons(), 60)
    model = model_from_json(joint_seds_json())
    start = np.array([ARM_START[ARM.index(j)] for j in SEDS_JOINTS])
    check_horizon(trajectories.horizons()[-1], model, start, order, {ARM[1]: ARM_START[1]})
    # ~/stop: a holding point at once.
    generator.stop()
    assert ros.spin_until(lambda: len(trajectories.messages[-1].points) == 1, 30)
    _, positions, velocities = as_arrays(trajectories.messages[-1])
    np.testing.assert_allclose(positions[0], [ARM_START[3], ARM_START[1], ARM_START[0]])
    assert not velocities.any()


def test_a_pose_model_is_refused_for_the_trajectory_output(ros: RosHarness) -> None:
    generator = ros.add(GeneratorNode, parameter_overrides=[
        P("outputs", value=["trajectory"]), P("state_source", value="pose"),
        P("state_topic", value="/end_effector/pose")])
    assert not generator._accept_model(model_from_json(planar_model_json("seds")), "test")
    assert "output trajectory is for joint-space models" in generator._last_refusal
    assert generator.model is None


@pytest.mark.parametrize(("joint_names", "reason"), [
    ([ARM[1], ARM[0]], "lack the model joints ['panda_joint4']"),
    ([ARM[3], "gripper", ARM[0]],
     "trajectory_joint_names ['gripper'] are neither model joints nor in the robot state"),
])
def test_joint_names_the_trajectory_cannot_carry_are_refused_with_a_reason(
        ros: RosHarness, joint_names: list[str], reason: str) -> None:
    ros.add(SimRobotNode, parameter_overrides=[
        P("joint_names", value=ARM), P("initial_positions", value=ARM_START)])
    generator = trajectory_generator(ros, joint_names)
    assert ros.spin_until(lambda: generator._state.names() is not None, 30)
    assert not generator._accept_model(model_from_json(joint_seds_json()), "test")
    assert reason in generator._last_refusal
    assert generator.model is None
