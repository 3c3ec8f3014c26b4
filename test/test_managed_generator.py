"""The managed (lifecycle) generator driven through its transitions as a lifecycle manager
does (``~/change_state``), launch-free: nothing is commanded before ``activate``, zero on
``deactivate``, a new start from the current state on a second ``activate``, everything
released on ``cleanup``, a failed ``configure`` that says why and leaves nothing behind,
and a SIGTERM on the ``managed_generator`` process that runs the shutdown (zero first)."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from node_processes import fit_arm_model, start, stop
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from test_nodes import ARM, ARM_GOAL, ARM_START, VELOCITY_TOPIC, Recorder, arm_model_json
from trajectory_msgs.msg import JointTrajectory

from lfd_ros.nodes.harness import RosHarness, unique_domain_id
from lfd_ros.nodes.managed_generator import ManagedGeneratorNode
from lfd_ros.nodes.sim_robot import SimRobotNode

P = Parameter
TRAJECTORY_TOPIC = "/joint_trajectory_controller/joint_trajectory"


@pytest.fixture(scope="module")
def model_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("managed") / "arm.json"
    path.write_text(arm_model_json())
    return path


def managed_arm(ros: RosHarness, *parameters: Parameter) -> tuple[SimRobotNode,
                                                                  ManagedGeneratorNode]:
    # No command timeout on the robot: it stops only because zero is commanded.
    sim = ros.add(SimRobotNode, parameter_overrides=[
        P("joint_names", value=ARM), P("initial_positions", value=ARM_START),
        P("command_timeout", value=60.0)])
    generator = ros.add(ManagedGeneratorNode, parameter_overrides=[
        P("rate_hz", value=100.0), *parameters])
    return sim, generator


def publisher_count(ros: RosHarness, topic: str) -> int:
    """Publishers of ``topic`` in the ROS graph (seen from one helper node per harness)."""
    graph = next((n for n in ros.nodes if n.get_name() == "graph"), None) or ros.node("graph")
    return graph.count_publishers(topic)


def test_transitions_command_nothing_before_activate_and_zero_on_deactivate(
    ros: RosHarness, model_path: Path
) -> None:
    commands = Recorder(ros, Float64MultiArray, VELOCITY_TOPIC)
    trajectories: list[JointTrajectory] = []
    ros.node("trajectory_recorder").create_subscription(
        JointTrajectory, TRAJECTORY_TOPIC, trajectories.append, 10)
    sim, generator = managed_arm(
        ros, P("model_file", value=str(model_path)),
        P("outputs", value=["velocity_commands", "trajectory"]))
    assert generator.lifecycle_state == "unconfigured" and generator.model is None
    ros.spin_for(0.5)
    assert publisher_count(ros, VELOCITY_TOPIC) == 0  # configure creates the publishers

    assert ros.change_state("/generator", "configure") is True
    assert generator.lifecycle_state == "inactive" and generator.mode == "inactive"
    assert generator.model is not None and list(generator.model.names_) == ARM
    assert ros.spin_until(lambda: publisher_count(ros, VELOCITY_TOPIC) == 1, 30)
    # Inactive: the state flows and the model is loaded, yet nothing is commanded, and
    # ~/start is refused.
    assert ros.spin_until(lambda: generator._sample() is not None, 30)
    ros.spin_for(1.0)
    start_response = ros.call(ros.node("operator"), Trigger, "/generator/start")
    assert start_response is not None and not start_response.success
    assert "not active" in start_response.message
    stop_response = ros.call(ros.node("operator2"), Trigger, "/generator/stop")
    assert stop_response is not None and "nothing is commanded" in stop_response.message
    ros.spin_for(0.3)
    assert commands.messages == [] and trajectories == []
    assert np.allclose(sim.state, ARM_START)

    # Activate: the motion starts from the robot's current state.
    assert ros.change_state("/generator", "activate") is True
    assert generator.lifecycle_state == "active"
    assert ros.spin_until(lambda: np.abs(sim.state - ARM_START).max() > 0.05, 60)
    assert generator.mode == "running" and commands.values()[-1].any()
    assert any(len(t.points) > 1 for t in trajectories)  # horizons, not holding points

    # Deactivate: zero goes out, then nothing; the robot stands still.
    assert ros.change_state("/generator", "deactivate") is True
    assert generator.lifecycle_state == "inactive" and generator.mode == "inactive"
    assert ros.spin_until(lambda: len(commands.messages) > 0
                          and not commands.values()[-1].any(), 10)
    assert ros.spin_until(lambda: len(trajectories[-1].points) == 1, 10)  # a holding point
    assert not any(trajectories[-1].points[0].velocities)
    ros.spin_for(0.3)  # the robot's own callback takes the zero too
    counts, stopped_at = (len(commands.messages), len(trajectories)), sim.state.copy()
    ros.spin_for(1.0)
    assert (len(commands.messages), len(trajectories)) == counts
    assert np.abs(sim.state - stopped_at).max() < 1e-9
    assert np.abs(stopped_at - ARM_GOAL).max() > 0.05  # stopped on the way, not at the goal

    # A second activate starts again from where the robot now is and reaches the goal.
    assert ros.change_state("/generator", "activate") is True
    assert ros.spin_until(lambda: generator.mode == "done", 60)
    assert np.abs(sim.state - ARM_GOAL).max() < 5e-3
    assert ros.spin_until(lambda: not commands.values()[-1].any(), 10)  # zero once done
    assert np.isfinite(commands.values()).all()

    # Deactivate and cleanup: everything configure made is gone.
    assert ros.change_state("/generator", "deactivate") is True
    assert ros.change_state("/generator", "cleanup") is True
    assert generator.lifecycle_state == "unconfigured" and generator.model is None
    assert ros.spin_until(lambda: publisher_count(ros, VELOCITY_TOPIC) == 0
                          and publisher_count(ros, TRAJECTORY_TOPIC) == 0, 30)
    graph = ros.node("graph_services")
    assert ros.spin_until(lambda: "/generator/start" not in dict(
        graph.get_service_names_and_types()), 30)
    assert generator._created.entities == []
    # Configurable again, and shut down from inactive.
    assert ros.change_state("/generator", "configure") is True
    assert generator.model is not None
    assert ros.change_state("/generator", "shutdown") is True
    assert generator.lifecycle_state == "finalized"


def test_configure_refuses_bad_parameters_and_a_bad_model_file_and_leaves_nothing(
    ros: RosHarness, model_path: Path, tmp_path: Path
) -> None:
    _, generator = managed_arm(ros, P("state_timeout", value=-1.0),
                               P("model_file", value=str(model_path)))
    assert ros.change_state("/generator", "configure") is False
    assert generator.lifecycle_state == "unconfigured" and generator.model is None
    ros.spin_for(0.5)
    assert publisher_count(ros, VELOCITY_TOPIC) == 0
    # The value can be corrected while unconfigured; configure then succeeds.
    assert generator.set_parameters([P("state_timeout", value=0.1)])[0].successful
    assert ros.change_state("/generator", "configure") is True
    assert generator.model is not None

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"type": "DMP", "version": 1, "names": ARM}))
    other = ros.add(ManagedGeneratorNode, "generator_bad", parameter_overrides=[
        P("model_file", value=str(bad)), P("command_topic", value="/bad/commands")])
    assert ros.change_state("/generator_bad", "configure") is False
    assert other.lifecycle_state == "unconfigured" and other.model is None
    assert other._created.entities == []
    ros.spin_for(0.5)
    assert publisher_count(ros, "/bad/commands") == 0


def test_rate_hz_is_checked_when_the_node_is_made(ros: RosHarness) -> None:
    with pytest.raises(ValueError, match=r"parameter rate_hz must be in \(0.0, 1000.0\]"):
        ros.add(ManagedGeneratorNode, parameter_overrides=[P("rate_hz", value=0.0)])


def test_sigterm_on_the_active_process_commands_zero_and_exits_cleanly(
    tmp_path: Path,
) -> None:
    model = fit_arm_model(tmp_path / "arm.json")
    with unique_domain_id() as domain_id:
        harness = RosHarness(domain_id=domain_id)
        arrivals: list[list[float]] = []
        harness.node("observer").create_subscription(
            Float64MultiArray, VELOCITY_TOPIC, lambda msg: arrivals.append(list(msg.data)), 10)
        processes = [
            start("sim_robot", "--params-file", "config/sim_robot.yaml",
                  "-p", "command_timeout:=60.0", domain_id=domain_id),
            start("managed_generator", "--params-file", "config/generator.yaml",
                  "-p", f"model_file:={model}", domain_id=domain_id),
        ]
        try:
            assert harness.change_state("/generator", "configure", timeout=120) is True
            harness.spin_for(1.0)
            assert arrivals == []  # inactive: nothing
            assert harness.change_state("/generator", "activate") is True
            assert harness.spin_until(lambda: len(arrivals) >= 20, 60), len(arrivals)
            assert any(arrivals[-1])  # moving
            generator = processes[1]
            generator.send_signal(signal.SIGTERM)
            assert generator.wait(timeout=30) == 0
            assert harness.spin_until(lambda: not any(arrivals[-1]), 30)
            count = len(arrivals)
            time.sleep(0.2)
            harness.spin_for(0.3)
            assert len(arrivals) == count
        finally:
            harness.shutdown()
            outputs = stop(processes)
        assert "Traceback" not in "".join(outputs), outputs
        assert "configured: inactive" in outputs[1], outputs[1]

