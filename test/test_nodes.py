"""Launch-free tests of the learner, generator and sim_robot nodes, spun in one executor
per test (own context and domain id). Waits are on conditions with generous timeouts."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    LivelinessPolicy,
    QoSCompatibility,
    QoSProfile,
    ReliabilityPolicy,
    qos_check_compatible,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, String
from std_srvs.srv import Trigger

from lfd_ros.data import conversions as conv
from lfd_ros.data import synthetic
from lfd_ros.data.preprocessing import Preprocessing
from lfd_ros.errors import LfdError
from lfd_ros.models.serialization import model_from_json, model_to_json
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.learner import LearnerNode
from lfd_ros.nodes.qos import COMMAND_QOS, MODEL_QOS, STATE_QOS
from lfd_ros.nodes.sim_robot import SimRobotNode
from lfd_ros.pipeline import FitConfig, fit

ARM = list(synthetic.PANDA_ARM_JOINTS)
ARM_START = [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]  # not a demonstrated start
ARM_GOAL = np.array(synthetic.PANDA_GOAL_CONFIGURATION)
VELOCITY_TOPIC = "/forward_velocity_controller/commands"
P = Parameter


@cache
def arm_model_json(n_weights: int = 30) -> str:
    result = fit(FitConfig(bags=("bags/arm_7dof",), joints=tuple(ARM), model="dmp",
                           n_weights=n_weights))
    return model_to_json(result.model)


#: The planar SEDS, GMR and LPV-DS of the generator tests, fitted once (test/fixtures/README.md):
#: a fresh fit differs from CPU to CPU, and with it how long the field takes to the goal
#: (the tests run it in real time; the planned path covers 30 s).
PLANAR_FIXTURES = Path(__file__).parent / "fixtures"


@cache
def planar_model_json(model: str = "dmp") -> str:
    if model in ("seds", "gmr", "lpvds"):
        return (PLANAR_FIXTURES / f"planar_c_shape_{model}_k4.json").read_text()
    result = fit(FitConfig(bags=("bags/planar_c_shape",), topic="/stylus/point",
                           dims=("x", "y"), model=model, n_weights=30, n_components=4,
                           preprocessing=Preprocessing(resample_hz=100.0)))
    return model_to_json(result.model)


@cache
def reach_model_json() -> str:
    result = fit(FitConfig(bags=("bags/reach_3d",), topic="/end_effector/pose",
                           model="cartesian_dmp", n_weights=30))
    return model_to_json(result.model)


class Recorder:
    """Collects the messages of one topic."""

    def __init__(self, ros: RosHarness, kind: Any, topic: str, qos: Any = 10) -> None:
        self.messages: list[Any] = []
        node = ros.node(f"recorder_{abs(hash(topic)) % 10**8}")
        self.subscription = node.create_subscription(kind, topic, self.messages.append, qos)

    def values(self) -> np.ndarray:
        return np.array([list(m.data) for m in self.messages])


def model_publisher(ros: RosHarness) -> Any:
    return ros.node("model_source").create_publisher(String, "/learner/model", MODEL_QOS)


def arm_setup(ros: RosHarness, *generator_parameters: Parameter,
              sim_parameters: tuple[Parameter, ...] = ()) -> tuple[SimRobotNode, GeneratorNode]:
    sim = ros.add(SimRobotNode, parameter_overrides=[
        P("joint_names", value=ARM), P("initial_positions", value=ARM_START), *sim_parameters])
    generator = ros.add(GeneratorNode, parameter_overrides=[
        P("rate_hz", value=100.0), *generator_parameters])
    return sim, generator


def test_qos_of_model_state_and_commands_is_compatible_with_common_peers() -> None:
    # What rclcpp peers resolve to on Fast DDS: SystemDefaultsQoS (reliable, volatile)
    # for joint_state_broadcaster and forward_command_controller, SensorDataQoS for drivers.
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE,
                          liveliness=LivelinessPolicy.AUTOMATIC)
    sensor = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE,
                        liveliness=LivelinessPolicy.AUTOMATIC)
    late_joiner = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             liveliness=LivelinessPolicy.AUTOMATIC)
    assert qos_check_compatible(MODEL_QOS, late_joiner)[0] == QoSCompatibility.OK
    assert qos_check_compatible(reliable, STATE_QOS)[0] == QoSCompatibility.OK
    assert qos_check_compatible(sensor, STATE_QOS)[0] == QoSCompatibility.OK
    assert qos_check_compatible(COMMAND_QOS, reliable)[0] == QoSCompatibility.OK
    # The check is real: a best-effort publisher would not reach a reliable subscriber.
    assert qos_check_compatible(sensor, reliable)[0] == QoSCompatibility.ERROR


def test_learner_fits_a_bundled_bag_and_a_late_subscriber_gets_the_model(ros: RosHarness) -> None:
    learner = ros.add(LearnerNode, parameter_overrides=[
        P("bag_paths", value=["bags/arm_7dof"]), P("joints", value=ARM), P("n_weights", value=20)])
    assert ros.spin_until(lambda: learner.last_result is not None and not learner.busy, 60)
    late = Recorder(ros, String, "/learner/model", MODEL_QOS)  # subscribes after publishing
    assert ros.spin_until(lambda: late.messages, 30)
    model = model_from_json(late.messages[0].data)
    assert list(model.names_) == ARM
    assert model.to_dict()["type"] == "dmp"


def test_fit_service_success_and_failure_paths(ros: RosHarness) -> None:
    learner = ros.add(LearnerNode)  # no bags: waits for a request
    client_node = ros.node("client")
    response = ros.call(client_node, Trigger, "/learner/fit")
    assert response is not None and not response.success
    assert "bags: at least one bag path" in response.message

    learner.set_parameters([P("bag_paths", value=["bags/no_such_bag"])])
    response = ros.call(client_node, Trigger, "/learner/fit")
    assert not response.success and "bags/no_such_bag: no such file or folder" in response.message

    learner.set_parameters([P("bag_paths", value=["bags/arm_7dof"]), P("topic", value="/pose")])
    response = ros.call(client_node, Trigger, "/learner/fit")
    assert not response.success and "topic '/pose' is not in the bag" in response.message

    learner.set_parameters([P("topic", value=""), P("joints", value=ARM)])
    response = ros.call(client_node, Trigger, "/learner/fit")
    assert response.success
    assert json.loads(response.message)["demonstrations"] == 5


def test_invalid_parameters_are_rejected_with_a_reason(ros: RosHarness) -> None:
    learner = ros.add(LearnerNode)
    result = learner.set_parameters([P("model_type", value="neural_net")])[0]
    assert not result.successful and "model_type must be one of dmp" in result.reason
    assert learner.get_parameter("model_type").value == "dmp"
    result = learner.set_parameters([P("split", value="marker")])[0]  # needs marker_topic
    assert not result.successful and "marker_topic" in result.reason
    generator = ros.add(GeneratorNode)
    result = generator.set_parameters([P("speed_scaling", value=1.5)])[0]
    assert not result.successful and "speed_scaling must be in [0.0, 1.0]" in result.reason
    result = generator.set_parameters([P("max_velocity", value=[1.0, -2.0])])[0]
    assert not result.successful and "max_velocity must be > 0" in result.reason


def test_generator_drives_the_arm_to_the_goal_with_velocity_commands(ros: RosHarness) -> None:
    commands = Recorder(ros, Float64MultiArray, VELOCITY_TOPIC)
    done = Recorder(ros, Bool, "/generator/motion_done", MODEL_QOS)
    sim, generator = arm_setup(ros, P("max_velocity", value=[1.5]))
    model_publisher(ros).publish(String(data=arm_model_json()))
    assert ros.spin_until(lambda: generator.mode == "done", 60)
    assert np.abs(sim.state - ARM_GOAL).max() < 5e-3
    assert ros.spin_until(lambda: not commands.values()[-1].any(), 10)  # zero once done
    values = commands.values()
    assert len(values) > 50 and np.isfinite(values).all()
    assert np.abs(values).max() <= 1.5 + 1e-9
    assert ros.spin_until(lambda: any(m.data for m in done.messages), 10)


def test_position_and_joint_state_outputs(ros: RosHarness) -> None:
    desired = Recorder(ros, JointState, "/generator/desired_joint_states")
    sim, generator = arm_setup(
        ros,
        P("outputs", value=["position_commands", "joint_state"]),
        sim_parameters=(P("command_interface", value="position"),
                        P("command_topic", value="/forward_position_controller/commands")),
    )
    model_publisher(ros).publish(String(data=arm_model_json()))
    assert ros.spin_until(lambda: generator.mode == "done", 60)
    assert np.abs(sim.state - ARM_GOAL).max() < 5e-3
    assert desired.messages and list(desired.messages[-1].name) == ARM
    np.testing.assert_allclose(desired.messages[-1].position, ARM_GOAL, atol=5e-3)


def planar_setup(ros: RosHarness, interface: str, *outputs: str) -> tuple[SimRobotNode,
                                                                          GeneratorNode]:
    topic = "/servo_node/delta_twist_cmds" if interface == "velocity" else "/target_pose"
    sim = ros.add(SimRobotNode, parameter_overrides=[
        P("mode", value="pose"), P("command_interface", value=interface),
        P("command_topic", value=topic), P("state_topic", value="/end_effector/pose"),
        P("initial_positions", value=[-0.02, 0.09, 0.0, 0.0, 0.0, 0.0, 1.0])])
    generator = ros.add(GeneratorNode, parameter_overrides=[
        P("state_source", value="pose"), P("state_topic", value="/end_effector/pose"),
        P("outputs", value=list(outputs)), P("pose_topic", value="/target_pose")])
    return sim, generator


@pytest.mark.parametrize(
    ("model", "interface", "output"),
    [("dmp", "velocity", "twist"), ("dmp", "position", "pose"), ("seds", "velocity", "twist"),
     ("seds", "position", "pose"), ("gmr", "velocity", "twist"),
     ("lpvds", "velocity", "twist")],
)
def test_planar_models_drive_a_pose_robot(
    ros: RosHarness, model: str, interface: str, output: str
) -> None:
    sim, generator = planar_setup(ros, interface, output)
    model_publisher(ros).publish(String(data=planar_model_json(model)))
    assert ros.spin_until(lambda: generator.mode == "done", 90)
    target = np.asarray(generator.model.goal)  # type: ignore[union-attr]
    assert np.linalg.norm(sim.state[:2] - target) < 5e-3
    assert np.abs(target).max() < 2e-3  # the C strokes end at the table origin
    assert sim.state[2] == pytest.approx(0.0)


@pytest.mark.parametrize(("interface", "output"), [("velocity", "twist"), ("position", "pose")])
def test_cartesian_dmp_drives_position_and_orientation(
    ros: RosHarness, interface: str, output: str
) -> None:
    topic = "/servo_node/delta_twist_cmds" if interface == "velocity" else "/target_pose"
    start = [0.30, 0.30, 0.25, 0.0, 0.0, np.sin(0.3), np.cos(0.3)]  # not a demonstrated start
    sim = ros.add(SimRobotNode, parameter_overrides=[
        P("mode", value="pose"), P("command_interface", value=interface),
        P("command_topic", value=topic), P("state_topic", value="/end_effector/pose"),
        P("initial_positions", value=start)])
    generator = ros.add(GeneratorNode, parameter_overrides=[
        P("state_source", value="pose"), P("state_topic", value="/end_effector/pose"),
        P("outputs", value=[output]), P("pose_topic", value="/target_pose")])
    model_publisher(ros).publish(String(data=reach_model_json()))
    assert ros.spin_until(lambda: generator.mode == "done", 90)
    goal = np.asarray(generator.model.goal)  # type: ignore[union-attr]
    assert np.linalg.norm(sim.state[:3] - goal[:3]) < 5e-3
    alignment = abs(float(sim.state[3:].dot(goal[3:])))  # |cos(angle / 2)|
    assert alignment > np.cos(np.radians(1.0) / 2)  # within 1 degree
    assert np.linalg.norm(sim.state[3:]) == pytest.approx(1.0)


def test_watchdog_commands_zero_when_the_state_goes_stale(ros: RosHarness) -> None:
    commands = Recorder(ros, Float64MultiArray, VELOCITY_TOPIC)
    sim, generator = arm_setup(ros)
    model_publisher(ros).publish(String(data=arm_model_json()))
    assert ros.spin_until(lambda: len(commands.messages) > 20, 60)
    assert np.abs(commands.values()[-1]).max() > 0  # moving
    ros.executor.remove_node(sim)  # the robot stops publishing its state
    assert ros.spin_until(lambda: generator.watchdog_active, 30)
    count = len(commands.messages)
    assert ros.spin_until(lambda: len(commands.messages) > count + 3, 30)
    np.testing.assert_array_equal(commands.values()[-1], np.zeros(7))


def test_nan_state_is_never_passed_on(ros: RosHarness) -> None:
    commands = Recorder(ros, Float64MultiArray, VELOCITY_TOPIC)
    generator = ros.add(GeneratorNode)
    state = ros.node("bad_robot").create_publisher(JointState, "/joint_states", 10)
    model_publisher(ros).publish(String(data=arm_model_json()))
    position = list(ARM_START)

    def publish_until(condition: Any) -> Any:
        def step() -> bool:
            state.publish(JointState(name=ARM, position=position))
            return condition()
        return step

    assert ros.spin_until(publish_until(lambda: len(commands.messages) > 5), 30)
    assert commands.values()[-1].any()
    position[3] = float("nan")  # refused where it comes in, naming the topic and joint
    assert ros.spin_until(publish_until(lambda: generator.watchdog_active and (
        "/joint_states: position[3]: 'panda_joint4' is nan" in generator.hold_reason)), 30)
    assert ros.spin_until(lambda: not commands.values()[-1].any(), 10)
    assert np.isfinite(commands.values()).all()


def test_models_with_nan_or_wrong_joints_are_rejected_and_the_previous_kept(
    ros: RosHarness,
) -> None:
    _, generator = arm_setup(ros, P("autostart", value=False))
    publisher = model_publisher(ros)
    good = arm_model_json()
    publisher.publish(String(data=good))
    assert ros.spin_until(lambda: generator.model is not None, 30)
    first = generator.model

    data = json.loads(good)
    data["goal"] = [float("nan")] * 7
    publisher.publish(String(data=json.dumps(data)))  # json.dumps writes NaN tokens
    data = json.loads(good)
    data["names"] = [f"other_joint{i}" for i in range(7)]
    publisher.publish(String(data=json.dumps(data)))
    publisher.publish(String(data="{not json"))
    ros.spin_for(1.0)
    assert generator.model is first

    publisher.publish(String(data=arm_model_json(20)))  # a valid one is taken
    assert ros.spin_until(lambda: generator.model is not first, 30)


def test_goal_change_mid_motion_reaches_the_new_goal(ros: RosHarness) -> None:
    sim, generator = arm_setup(ros)
    goal = ros.node("goal_source").create_publisher(Float64MultiArray, "/generator/goal", 10)
    model_publisher(ros).publish(String(data=arm_model_json()))
    assert ros.spin_until(lambda: generator.mode == "running", 30)
    ros.spin_for(0.8)
    new_goal = ARM_GOAL + np.array([0.2, -0.1, 0.1, 0.1, 0.0, -0.2, 0.1])
    goal.publish(Float64MultiArray(data=list(new_goal)))
    assert ros.spin_until(lambda: generator.mode == "done", 60)
    assert np.abs(sim.state - new_goal).max() < 5e-3


def test_stop_and_shutdown_publish_zero(ros: RosHarness) -> None:
    commands = Recorder(ros, Float64MultiArray, VELOCITY_TOPIC)
    _, generator = arm_setup(ros)
    model_publisher(ros).publish(String(data=arm_model_json()))
    assert ros.spin_until(lambda: len(commands.messages) > 20, 60)
    response = ros.call(ros.node("operator"), Trigger, "/generator/stop")
    assert response.success and generator.mode == "stopped"
    assert ros.spin_until(lambda: not commands.values()[-1].any(), 10)
    count = len(commands.messages)
    ros.spin_for(0.5)
    assert len(commands.messages) == count  # stopped: nothing more is sent
    assert ros.call(ros.node("operator2"), Trigger, "/generator/start").success
    assert ros.spin_until(lambda: commands.values()[-1].any(), 10)
    generator.on_exit()
    assert ros.spin_until(lambda: not commands.values()[-1].any(), 10)


def test_hot_swap_restarts_the_command_from_zero_within_the_acceleration_limit(
        ros: RosHarness) -> None:
    commands = Recorder(ros, Float64MultiArray, VELOCITY_TOPIC)
    rate, max_acceleration = 100.0, 4.0
    limit = max_acceleration * 3.0 / rate + 1e-9  # the generator's dt: at most 3 periods
    # A generous state timeout: a watchdog stop (immediate zero) is not what this tests.
    sim, generator = arm_setup(ros, P("max_acceleration", value=[max_acceleration]),
                               P("state_timeout", value=5.0))
    publisher = model_publisher(ros)
    publisher.publish(String(data=arm_model_json()))
    # Swap while moving well above one acceleration step.
    assert ros.spin_until(lambda: len(commands.messages) > 5
                          and np.abs(commands.values()[-1]).max() > 3 * limit, 60)
    first = generator.model
    publisher.publish(String(data=arm_model_json(20)))
    assert ros.spin_until(lambda: generator.model is not first, 30)
    assert ros.spin_until(lambda: generator.mode == "done", 60)
    values = commands.values()
    steps = np.abs(np.diff(values, axis=0)).max(axis=1)[:-1]  # the last: the stop at the goal
    jumps = np.flatnonzero(steps > limit)
    # One change beyond the ramp: the swap, down to within one acceleration step of zero
    # (not on from the last command); everything else ramps within the limit.
    assert len(jumps) == 1, jumps
    assert np.abs(values[jumps[0]]).max() > limit  # moving: the last command of the old run
    assert np.abs(values[jumps[0] + 1]).max() <= limit
    assert np.abs(sim.state - ARM_GOAL).max() < 5e-3


def test_path_preview_and_diagnostics(ros: RosHarness) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Path

    preview = Recorder(ros, Path, "/generator/path", MODEL_QOS)
    diagnostics = Recorder(ros, DiagnosticArray, "/diagnostics")
    planar_setup(ros, "velocity", "twist")
    model_publisher(ros).publish(String(data=planar_model_json("seds")))

    def model_in_diagnostics() -> bool:
        last = diagnostics.messages[-1].status[0] if diagnostics.messages else None
        return last is not None and any(v.key == "model" and v.value == "SEDS"
                                        for v in last.values)

    # The model arrives through the intake's receiver process: wait for it by name.
    assert ros.spin_until(lambda: bool(preview.messages) and model_in_diagnostics(), 60)
    poses = preview.messages[-1].poses
    assert len(poses) > 10
    first, last = poses[0].pose.position, poses[-1].pose.position
    assert (first.x, first.y) == pytest.approx((-0.02, 0.09), abs=1e-6)  # from the robot
    assert np.hypot(last.x, last.y) < 5e-3  # to the target
    status = diagnostics.messages[-1].status[0]
    values = {item.key: item.value for item in status.values}
    assert status.name == "lfd_ros: /generator" and values["model"] == "SEDS"
    # A goal on ~/goal: the preview plans towards it, not towards the model's own target.
    goals = ros.node("goal_sender").create_publisher(Float64MultiArray, "/generator/goal", 10)
    assert ros.wait_for_subscribers(goals)
    count = len(preview.messages)
    goals.publish(Float64MultiArray(data=[0.03, 0.02]))

    def ends_at_the_new_goal() -> bool:
        if len(preview.messages) <= count:
            return False
        end = preview.messages[-1].poses[-1].pose.position
        return bool(np.hypot(end.x - 0.03, end.y - 0.02) < 5e-3)

    assert ros.spin_until(ends_at_the_new_goal, 60)
    assert float(values["achieved_rate_hz"]) > 50  # a 100 Hz generator, on a busy machine
    assert float(values["tick_p99_us"]) > 0


def test_sim_robot_noise_and_latency(ros: RosHarness) -> None:
    states = Recorder(ros, JointState, "/joint_states")
    sim = ros.add(SimRobotNode, parameter_overrides=[
        P("joint_names", value=["a", "b"]), P("noise_std", value=0.01),
        P("latency", value=0.5), P("rate_hz", value=100.0)])
    commands = ros.node("commander").create_publisher(Float64MultiArray, VELOCITY_TOPIC, 10)
    assert ros.wait_for_subscribers(commands)
    assert ros.spin_until(lambda: len(states.messages) > 50, 30)
    measured = np.array([m.position for m in states.messages])
    assert 0.005 < measured.std() < 0.02  # noise on the published state, not on the truth
    np.testing.assert_array_equal(sim.state, [0.0, 0.0])
    sent = sim.get_clock().now().nanoseconds * 1e-9  # before publishing: arrival is later
    commands.publish(Float64MultiArray(data=[1.0, -1.0]))
    assert ros.spin_until(lambda: sim.commands_received == 1, 30)
    assert ros.spin_until(lambda: sim.state[0] > 0.0, 30)
    # The command took effect no earlier than its latency after it was sent.
    assert sim.get_clock().now().nanoseconds * 1e-9 - sent >= 0.5 - 1e-3
    assert sim.state[1] < 0.0


def test_tf_state_source_composes_the_newest_transforms_or_says_what_is_missing(
    ros: RosHarness,
) -> None:
    from rosbags.typesys import Stores, get_typestore

    from lfd_ros.nodes.tf_listener import LatestTransforms

    types = get_typestore(Stores.ROS2_JAZZY).types  # TFMessage-like objects
    transforms = LatestTransforms()
    quarter = [0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]
    static = conv.make_transform_stamped(types, 0.0, "world", "base_link", [1, 0, 0, *quarter])
    transforms.add(conv.make_tf_message(types, [static]), static=True)
    for x in (0.1, 0.2):  # the newer sample wins
        moving = conv.make_transform_stamped(types, x, "base_link", "tool0", [x, 0, 0, 0, 0, 0, 1])
        transforms.add(conv.make_tf_message(types, [moving]), static=False)
    np.testing.assert_allclose(transforms.lookup("world", "tool0"),
                               [1.0, 0.2, 0.0, *quarter], atol=1e-12)
    try:
        import tf2_msgs  # noqa: F401
    except ImportError:  # the PyPI wheels: the generator says what is missing
        with pytest.raises(LfdError, match="state_source tf needs the tf2_msgs package"):
            ros.add(GeneratorNode, parameter_overrides=[P("state_source", value="tf")])


def test_generator_loads_its_model_from_a_file_and_names_a_bad_one(
    ros: RosHarness, tmp_path: Any
) -> None:
    from lfd_ros.models.serialization import ModelFormatError

    good = tmp_path / "arm.json"
    good.write_text(arm_model_json())
    sim, generator = arm_setup(ros, P("model_file", value=str(good)))
    assert generator.model is not None and list(generator.model.names_) == ARM
    assert ros.spin_until(lambda: generator.mode == "done", 60)
    assert np.abs(sim.state - ARM_GOAL).max() < 5e-3
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"type": "DMP", "version": 1, "names": ARM}))
    with pytest.raises(ModelFormatError, match=r"bad\.json"):
        ros.add(GeneratorNode, "generator2", parameter_overrides=[P("model_file", value=str(bad))])
