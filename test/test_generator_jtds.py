"""The generator running a JT-DS model (a joint-space motion to a task-space target) on a
7-joint kinematic sim_robot: it reaches the model's target within the model's task-space
tolerance, then a target given on ``~/goal`` (x, y, z) and one on ``~/goal_point``
(PointStamped in the chain's base frame); a bad target — wrong length, NaN, another frame,
beyond the arm's reach, outside ``task_workspace_*`` — is refused with a reason and the
arm stays where it was. Conditions on the published state, generous timeouts."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from test_jtds import PANDA, READY, demonstrations

from lfd_ros.models.jtds import JTDS
from lfd_ros.models.serialization import model_to_json
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.nodes.sim_robot import SimRobotNode

P = Parameter
COMMAND_TOPIC = "/forward_velocity_controller/commands"
START = READY + np.array([0.25, 0.15, -0.2, 0.2, 0.1, -0.15, 0.1])  # in no demonstration


@pytest.fixture(scope="module")
def model() -> JTDS:
    return JTDS(2, embedding="none", tolerance=0.002).fit(demonstrations(count=3), PANDA)


def arm(ros: RosHarness) -> SimRobotNode:
    return ros.add(SimRobotNode, "panda_sim", parameter_overrides=[
        P("joint_names", value=list(PANDA.names)), P("command_topic", value=COMMAND_TOPIC),
        P("state_topic", value="/joint_states"), P("initial_positions", value=list(START)),
        P("position_lower", value=PANDA.lower.tolist()),
        P("position_upper", value=PANDA.upper.tolist()),
        P("velocity_limits", value=[2.0] * 7), P("command_timeout", value=0.5)])


def tool(sim: SimRobotNode) -> np.ndarray:
    return PANDA.position(np.array(sim.state, dtype=float))


def running(ros: RosHarness, model: JTDS, **overrides: object) -> tuple[GeneratorNode,
                                                                         SimRobotNode]:
    sim = arm(ros)
    parameters = {"rate_hz": 100.0, "max_velocity": [1.0], "max_acceleration": [4.0],
                  "state_timeout": 0.5, **overrides}
    generator = ros.add(GeneratorNode, parameter_overrides=[
        P(name, value=value) for name, value in parameters.items()])
    publisher = ros.node("model_source").create_publisher(String, "/learner/model", MODEL_QOS)
    publisher.publish(String(data=model_to_json(model)))
    assert ros.spin_until(lambda: generator.model is not None, 60), generator._last_refusal
    return generator, sim


def reached(generator: GeneratorNode, sim: SimRobotNode, goal: np.ndarray,
            tolerance: float) -> Callable[[], bool]:
    return lambda: (generator.mode == "done"
                    and float(np.linalg.norm(tool(sim) - goal)) <= tolerance + 1e-4)


def test_the_generator_drives_the_arm_to_the_model_target_then_to_given_ones(
        ros: RosHarness, model: JTDS) -> None:
    generator, sim = running(ros, model)
    assert ros.spin_until(reached(generator, sim, model.target_, model.tolerance), 120), (
        generator.mode, tool(sim), model.target_)
    goals = ros.node("goal_source")
    # ~/goal: x, y, z in the base frame
    first = model.target_ + np.array([0.06, -0.05, 0.04])
    goals.create_publisher(Float64MultiArray, "/generator/goal", 10).publish(
        Float64MultiArray(data=first.tolist()))
    assert ros.spin_until(reached(generator, sim, first, model.tolerance), 120), (
        generator.mode, tool(sim), first)
    # ~/goal_point: a PointStamped in the chain's base frame
    second = model.target_ + np.array([-0.04, 0.07, -0.03])
    point = PointStamped()
    point.header.frame_id = PANDA.base_link
    point.point.x, point.point.y, point.point.z = second.tolist()
    goals.create_publisher(PointStamped, "/generator/goal_point", 10).publish(point)
    assert ros.spin_until(reached(generator, sim, second, model.tolerance), 120), (
        generator.mode, tool(sim), second)


@pytest.mark.parametrize(("topic", "data", "frame", "reason"), [
    ("goal", [0.4, 0.1, 0.3, 0.0, 0.0, 0.0, 0.0], "", "7 values; needs 3 (x, y, z)"),
    ("goal", [0.4, float("nan"), 0.3], "", "y is nan"),
    ("goal", [0.95, 0.95, 0.5], "", "beyond the arm's reach"),
    ("goal", [0.3, 0.1, 0.9], "", "z = 0.9 not in [0, 0.8]"),
    ("goal_point", [0.4, 0.1, 0.3], "world", "header.frame_id: is 'world'"),
])
def test_a_bad_target_is_refused_with_a_reason_and_the_arm_stays(
        ros: RosHarness, model: JTDS, topic: str, data: list[float], frame: str,
        reason: str) -> None:
    generator, sim = running(ros, model, task_workspace_lower=[-1.0, -1.0, 0.0],
                             task_workspace_upper=[1.0, 1.0, 0.8])
    assert ros.spin_until(reached(generator, sim, model.target_, model.tolerance), 120)
    resting = tool(sim)
    source = ros.node("goal_source")
    key = f"/generator/{topic}"
    if topic == "goal":
        source.create_publisher(Float64MultiArray, key, 10).publish(
            Float64MultiArray(data=data))
    else:
        point = PointStamped()
        point.header.frame_id = frame
        point.point.x, point.point.y, point.point.z = data
        source.create_publisher(PointStamped, key, 10).publish(point)
    assert ros.spin_until(lambda: generator._log.active(key) is not None, 60)
    assert reason in str(generator._log.active(key)), generator._log.active(key)
    ros.spin_for(0.5)
    assert generator.mode == "done"
    np.testing.assert_allclose(tool(sim), resting, atol=1e-4)
    np.testing.assert_allclose(generator._control.goal, model.target_)


# --------------------------------------------------------------------------- the learner


def test_the_learner_fits_jtds_on_the_robot_description_it_receives(
        ros: RosHarness, monkeypatch: pytest.MonkeyPatch) -> None:
    """``robot: robot_description``: the URDF comes from ``/robot_description`` (latched,
    as robot_state_publisher publishes it). Without one, ``~/fit`` fails saying so; a
    document that is not XML is refused; with the Panda's, the model's chain is the
    Panda's."""
    from lfd_ros.kinematics import bundled_urdf
    from lfd_ros.models.serialization import model_from_json
    from lfd_ros.nodes import learner as learner_module
    from lfd_ros.nodes.learner import LearnerNode

    monkeypatch.setattr(learner_module, "DESCRIPTION_WAIT", 1.0)
    learner = ros.add(LearnerNode, parameter_overrides=[
        P("bag_paths", value=["bags/arm_7dof"]), P("joints", value=list(PANDA.names)),
        P("model_type", value="jtds"), P("robot", value="robot_description"),
        P("base_link", value="panda_link0"), P("tip_link", value="panda_link8"),
        P("n_components", value=2), P("fit_on_start", value=False)])
    client = ros.node("client")
    response = ros.call(client, Trigger, "/learner/fit")
    assert response is not None and not response.success
    assert "no robot description received on /robot_description" in response.message
    description = ros.node("robot_state_publisher").create_publisher(
        String, "/robot_description", MODEL_QOS)
    description.publish(String(data="not a urdf"))
    models = []
    ros.node("model_reader").create_subscription(
        String, "/learner/model", lambda msg: models.append(msg.data), MODEL_QOS)
    description.publish(String(data=bundled_urdf("panda")))
    assert ros.spin_until(lambda: learner._description is not None, 30)
    response = ros.call(client, Trigger, "/learner/fit")
    assert response is not None and response.success, response.message
    assert ros.spin_until(lambda: models, 30)
    model = model_from_json(models[-1])
    assert isinstance(model, JTDS) and model.chain_.to_dict() == PANDA.to_dict()
    assert model.to_dict()["robot"] == "robot_description"  # not the whole URDF
    assert "<robot" not in response.message


def test_the_markers_show_the_target_and_the_tool_points_planned_path(
        ros: RosHarness, model: JTDS) -> None:
    """A joint-space model with a task space is drawn in it: the goal sphere at the
    target, the planned path as the tool point's, from where the flange is to the
    target."""
    from visualization_msgs.msg import Marker, MarkerArray

    generator, _ = running(ros, model, marker_frame=PANDA.base_link)
    assert ros.spin_until(lambda: generator.scene is not None
                          and generator.scene.path is not None, 60)
    markers: list[MarkerArray] = []  # latched: subscribed now, the path still arrives
    ros.node("marker_reader").create_subscription(
        MarkerArray, "/generator/markers", markers.append, MODEL_QOS)

    def drawn() -> list[Marker]:
        return [m for m in markers[-1].markers if m.action == Marker.ADD] if markers else []

    assert ros.spin_until(lambda: any(m.ns == "planned_path" for m in drawn()), 60)
    goal = next(m for m in drawn() if m.ns == "goal")
    np.testing.assert_allclose([goal.pose.position.x, goal.pose.position.y,
                                goal.pose.position.z], model.target_, atol=1e-9)
    path = next(m for m in drawn() if m.ns == "planned_path")
    assert path.header.frame_id == PANDA.base_link
    points = np.array([[p.x, p.y, p.z] for p in path.points])
    np.testing.assert_allclose(points[0], PANDA.position(START), atol=0.05)  # moving
    assert np.linalg.norm(points[-1] - model.target_) <= 2 * model.tolerance
