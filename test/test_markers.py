"""The generator's RViz markers (``~/markers``, visualization_msgs/MarkerArray) for a SEDS
model on planar data: the namespaces, types, frame and sizes, arrows along the field, and
latching (a subscriber that comes late still gets them)."""

from __future__ import annotations

import threading
from collections import Counter

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.parameter import Parameter
from std_msgs.msg import String
from test_nodes import Recorder, model_publisher, planar_model_json
from visualization_msgs.msg import Marker, MarkerArray

from lfd_ros.evaluation.visualization import MarkerScene, field_arrows, has_field, to_points
from lfd_ros.models.serialization import model_from_json
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.nodes.sim_robot import SimRobotNode
from lfd_ros.pipeline import FitConfig, read

P = Parameter
BAG, TOPIC = "bags/planar_c_shape", "/stylus/point"
START = [-0.13, 0.11, 0.0, 0.0, 0.0, 0.0, 1.0]  # the demo's planar start
ARROWS_PER_AXIS = 6


@pytest.mark.parametrize("kind", ["seds", "lpvds"])
def test_field_arrows_point_along_the_field_and_skip_the_goal(kind: str) -> None:
    model = model_from_json(planar_model_json(kind))
    assert has_field(model) and not has_field(model_from_json(planar_model_json("dmp")))
    starts, ends = field_arrows(model, [model.goal, np.array(START[:2])], per_axis=7)
    assert starts.shape == ends.shape and 0 < len(starts) <= 49
    assert not starts[:, 2].any() and not ends[:, 2].any()  # a planar model: z = 0
    velocities = model.velocity_field(starts[:, :2])
    assert (np.einsum("ij,ij->i", ends[:, :2] - starts[:, :2], velocities) > 0).all()
    np.testing.assert_allclose(to_points([1.0, 2.0], ("y", "x")), [2.0, 1.0, 0.0])


def test_markers_of_a_planar_seds_model(ros: RosHarness) -> None:
    ros.add(SimRobotNode, parameter_overrides=[
        P("mode", value="pose"), P("command_topic", value="/servo_node/delta_twist_cmds"),
        P("state_topic", value="/end_effector/pose"), P("initial_positions", value=START)])
    generator = ros.add(GeneratorNode, parameter_overrides=[
        P("state_source", value="pose"), P("state_topic", value="/end_effector/pose"),
        P("outputs", value=["twist"]), P("marker_frame", value="world"),
        P("demonstration_bags", value=[BAG]), P("demonstration_topic", value=TOPIC),
        P("marker_arrows_per_axis", value=ARROWS_PER_AXIS)])
    model_publisher(ros).publish(String(data=planar_model_json("seds")))
    assert ros.spin_until(lambda: generator.mode in ("running", "done")
                          and generator.scene is not None
                          and generator.scene.path is not None
                          and len(generator.scene.demonstrations) > 0, 60)
    # Subscribed only now: the latched markers still arrive, path included.
    late = Recorder(ros, MarkerArray, "/generator/markers", MODEL_QOS)
    assert ros.spin_until(lambda: late.messages and any(
        m.ns == "planned_path" for m in late.messages[-1].markers), 30)
    markers = late.messages[-1].markers
    assert markers[0].action == Marker.DELETEALL
    drawn = [m for m in markers if m.action == Marker.ADD]
    assert {m.header.frame_id for m in markers} == {"world"}
    kinds = {ns: {m.type for m in drawn if m.ns == ns} for ns in {m.ns for m in drawn}}
    assert kinds == {"demonstrations": {Marker.LINE_STRIP}, "planned_path": {Marker.LINE_STRIP},
                     "goal": {Marker.SPHERE}, "velocity_field": {Marker.ARROW}}
    counts = Counter(m.ns for m in drawn)
    model = model_from_json(planar_model_json("seds"))
    demos = read(FitConfig(bags=(BAG,), topic=TOPIC, dims=("x", "y"), model="seds"))
    assert counts["demonstrations"] == len(demos) and counts["goal"] == counts[
        "planned_path"] == 1
    assert 0 < counts["velocity_field"] <= ARROWS_PER_AXIS ** 2
    lines = sorted((m for m in drawn if m.ns == "demonstrations"), key=lambda m: m.id)
    for line, demo in zip(lines, demos):
        points = np.array([[p.x, p.y, p.z] for p in line.points])
        assert len(points) == demo.n_samples
        np.testing.assert_allclose(points[:, :2], demo.positions, atol=1e-12)
        assert not points[:, 2].any()
    goal = next(m for m in drawn if m.ns == "goal").pose.position
    np.testing.assert_allclose([goal.x, goal.y, goal.z], [*model.goal, 0.0], atol=1e-12)
    path = next(m for m in drawn if m.ns == "planned_path")
    first, last = path.points[0], path.points[-1]
    assert abs(first.x - START[0]) < 0.02 and abs(first.y - START[1]) < 0.02
    assert np.hypot(last.x - model.goal[0], last.y - model.goal[1]) < 0.01
    arrows = [m for m in drawn if m.ns == "velocity_field"]
    assert all(len(a.points) == 2 for a in arrows)
    tails = np.array([[a.points[0].x, a.points[0].y] for a in arrows])
    heads = np.array([[a.points[1].x, a.points[1].y] for a in arrows])
    along = np.einsum("ij,ij->i", heads - tails, model.velocity_field(tails))
    assert (along > 0).all()


def test_reading_the_bags_does_not_hold_the_control_tick(
    ros: RosHarness, monkeypatch: pytest.MonkeyPatch
) -> None:
    import lfd_ros.pipeline

    reading, release = threading.Event(), threading.Event()
    real_read = lfd_ros.pipeline.read

    def slow_read(*args: object, **kwargs: object) -> object:  # a bag that takes long
        reading.set()
        release.wait(timeout=120)
        return real_read(*args, **kwargs)

    monkeypatch.setattr(lfd_ros.pipeline, "read", slow_read)
    twists = Recorder(ros, TwistStamped, "/servo_node/delta_twist_cmds")
    ros.add(SimRobotNode, parameter_overrides=[
        P("mode", value="pose"), P("command_topic", value="/servo_node/delta_twist_cmds"),
        P("state_topic", value="/end_effector/pose"), P("initial_positions", value=START)])
    generator = ros.add(GeneratorNode, parameter_overrides=[
        P("state_source", value="pose"), P("state_topic", value="/end_effector/pose"),
        P("outputs", value=["twist"]), P("demonstration_bags", value=[BAG]),
        P("demonstration_topic", value=TOPIC)])
    model_publisher(ros).publish(String(data=planar_model_json("seds")))
    try:
        assert ros.spin_until(reading.is_set, 60)
        # While the read is under way the generator runs and commands; the scene is
        # drawn without the demonstrations.
        count = len(twists.messages)
        assert ros.spin_until(lambda: len(twists.messages) > count + 20, 60)
        assert generator.mode == "running" and not generator.watchdog_active
        assert generator.scene is not None and generator.scene.demonstrations == []
    finally:
        release.set()
    demos = real_read(FitConfig(bags=(BAG,), topic=TOPIC, dims=("x", "y"), model="seds"))
    assert ros.spin_until(lambda: generator.scene is not None
                          and len(generator.scene.demonstrations) == len(demos), 60)


def test_the_scene_of_a_trajectory_model_has_no_arrows() -> None:
    model = model_from_json(planar_model_json("dmp"))  # a trajectory model: no arrows
    scene = MarkerScene.static(model, [np.zeros((3, 2))])
    assert len(scene.demonstrations) == 1 and scene.demonstrations[0].shape == (3, 3)
    assert len(scene.arrow_starts) == 0
    moved = scene.with_path(np.ones((4, 2)), ("x", "y"))
    assert moved.path is not None and moved.path.shape == (4, 3)
    assert moved.goal is not None and scene.path is None
