"""The teleop_mapping node (issue 11, items 1–4 and 7): a 7-joint master drives a 6-joint
slave of other limits (the kinematic sim_robot) through the joint mapping and a PID; the
master feels the slave (and the reflected contact wrench); stale, disabled and NaN inputs
give zero; bad parameters are refused with a reason; a recording round-trips through
read_demonstrations and lfd fit; the task-space mapping drives a pose robot and feeds a
WrenchStamped back; the executable runs next to two sim_robot processes and stops on
SIGTERM; the ROS-free tick holds from the first tick beyond the timeout.

Behaviour is asserted by conditions on the published messages (generous timeouts), never
by timing.
"""

from __future__ import annotations

import math
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, WrenchStamped
from node_processes import BIN, ROOT, start, stop
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from test_recorder import record_start

from lfd_ros.control.coupling import CouplingSettings
from lfd_ros.control.mapping import JointMapping
from lfd_ros.control.pid import PIDGains
from lfd_ros.control.teleoperation import JointTeleoperation, TeleopInputs, TeleopSettings
from lfd_ros.data.bags import bag_info, read_demonstrations
from lfd_ros.models.assistance import AssistanceModel
from lfd_ros.models.serialization import load_model
from lfd_ros.nodes.harness import RosHarness, unique_domain_id
from lfd_ros.nodes.qos import STATE_QOS
from lfd_ros.nodes.sim_robot import SimRobotNode
from lfd_ros.nodes.teleop_mapping import TeleopMappingNode

P = Parameter
MASTER = [f"master_j{i}" for i in range(1, 8)]
SLAVE = [f"slave_j{i}" for i in range(1, 7)]
MASTER_TOPIC, SLAVE_TOPIC = "/master/joint_states", "/slave/joint_states"
COMMAND_TOPIC = "/slave/forward_velocity_controller/commands"
EFFORT_TOPIC = "/master/forward_effort_controller/commands"
# Slave joint i follows master joint INDEX[i]; master joint 4 drives nothing.
INDEX = [0, 1, 2, 3, 5, 6]
SIGN = [1.0, -1.0, 1.0, 1.0, -1.0, 1.0]
SCALE = [1.0, 0.5, 1.0, 2.0, 1.0, 1.0]
OFFSET = [0.0, 0.1, 0.0, 0.0, 0.0, -0.2]
SLAVE_LOWER = [-1.0, -1.0, -0.5, -1.0, -1.0, -1.0]
SLAVE_UPPER = [1.0, 1.0, 0.5, 1.0, 1.0, 1.0]
MASTER_POSE = np.array([0.3, 0.4, 0.9, -0.2, 0.7, -0.3, 0.5])  # joint 2 maps beyond 0.5
RATE_HZ = 100.0


def expected_reference(master: np.ndarray) -> np.ndarray:
    """The slave reference of the module's mapping, computed by hand."""
    mapped = np.array(SIGN) * np.array(SCALE) * master[INDEX] + np.array(OFFSET)
    return np.clip(mapped, SLAVE_LOWER, SLAVE_UPPER)


def teleop_parameters(**overrides: Any) -> list[Parameter]:
    values: dict[str, Any] = dict(
        rate_hz=RATE_HZ, master_joints=MASTER, slave_joints=SLAVE, master_index=INDEX,
        sign=SIGN, scale=SCALE, offset=OFFSET, slave_lower=SLAVE_LOWER,
        slave_upper=SLAVE_UPPER, master_state_topic=MASTER_TOPIC,
        slave_state_topic=SLAVE_TOPIC, command_topic=COMMAND_TOPIC,
        master_effort_topic=EFFORT_TOPIC, kp=[4.0], ki=[0.5], kd=[0.0],
        max_velocity=[1.5], coupling_stiffness=[3.0], coupling_damping=[0.0],
        max_master_effort=[1.0], state_timeout=0.2, start_enabled=True)
    values.update(overrides)
    return [P(name, value=value) for name, value in values.items()]


class ScriptedMaster:
    """A master arm publishing its JointState at 100 Hz: ``positions`` (a function of the
    time since start, or fixed), paused while ``publishing`` is False."""

    def __init__(self, ros: RosHarness, positions: Any = MASTER_POSE) -> None:
        self.node = ros.node("scripted_master")
        self.positions = positions
        self.publishing = True
        self.started = time.monotonic()
        self.last_sent = -math.inf
        self._previous: tuple[float, np.ndarray] | None = None
        self.publisher = self.node.create_publisher(JointState, MASTER_TOPIC, 10)
        self.node.create_timer(0.01, self._publish)

    def _publish(self) -> None:
        if not self.publishing:
            return
        elapsed = time.monotonic() - self.started
        q = np.asarray(self.positions(elapsed) if callable(self.positions)
                       else self.positions, dtype=float)
        velocity = np.zeros(q.size)
        if self._previous is not None and np.isfinite(q).all():
            velocity = (q - self._previous[1]) / max(elapsed - self._previous[0], 1e-3)
        self._previous = (elapsed, q)
        msg = JointState(name=MASTER, position=q.tolist(), velocity=velocity.tolist())
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(msg)
        self.last_sent = time.monotonic()


class FixedSlave:
    """A slave held still by the child (never moves): publishes ``positions``."""

    def __init__(self, ros: RosHarness, positions: np.ndarray) -> None:
        self.node = ros.node("held_slave")
        self.positions = positions
        self.publisher = self.node.create_publisher(JointState, SLAVE_TOPIC, 10)
        self.node.create_timer(0.01, lambda: self.publisher.publish(
            JointState(name=SLAVE, position=self.positions.tolist())))


class Arrivals:
    """Float64MultiArray messages of one topic, in arrival order."""

    def __init__(self, ros: RosHarness, topic: str) -> None:
        self.node = ros.node(f"arrivals_{abs(hash(topic)) % 10**8}")
        self.values: list[np.ndarray] = []
        self.node.create_subscription(Float64MultiArray, topic,
                                      lambda msg: self.values.append(np.array(msg.data)), 50)

    @property
    def last(self) -> np.ndarray | None:
        return self.values[-1] if self.values else None

    def last_is_zero(self) -> bool:
        return self.last is not None and not self.last.any()

    def count(self) -> int:
        return len(self.values)


def sim_slave(ros: RosHarness) -> SimRobotNode:
    return ros.add(SimRobotNode, "slave_sim", parameter_overrides=[
        P("joint_names", value=SLAVE), P("command_topic", value=COMMAND_TOPIC),
        P("state_topic", value=SLAVE_TOPIC), P("velocity_limits", value=[2.0] * 6),
        P("position_lower", value=[-1.2] * 6), P("position_upper", value=[1.2] * 6),
        P("command_timeout", value=0.5)])


def slave_position(sim: SimRobotNode) -> np.ndarray:
    return np.array(sim.state, dtype=float)


def test_slave_tracks_the_mapped_master_of_another_joint_count(ros: RosHarness) -> None:
    ScriptedMaster(ros)
    sim = sim_slave(ros)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters())
    target = expected_reference(MASTER_POSE)
    assert target[2] == 0.5  # the reference is clipped to the slave's own limit
    assert ros.spin_until(lambda: np.abs(slave_position(sim) - target).max() < 0.01,
                          timeout=60), (slave_position(sim), target)
    assert teleop.status == "tracking"
    output = teleop.last_output
    assert output is not None and output.reference is not None
    np.testing.assert_allclose(output.reference, target, atol=1e-12)


def test_force_feedback_pulls_the_master_towards_a_held_slave_and_saturates(
        ros: RosHarness) -> None:
    small = np.array([0.1, 0.1, 0.1, 0.05, 0.3, 0.1, 0.1])
    master = ScriptedMaster(ros, small)
    held_at = expected_reference(np.zeros(7))  # where the slave would be for a master at 0
    FixedSlave(ros, held_at)
    efforts = Arrivals(ros, EFFORT_TOPIC)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters(
        max_master_effort=[1.0]))
    assert ros.spin_until(lambda: efforts.last is not None and efforts.last.any(), timeout=60)
    effort = efforts.last
    assert effort is not None and effort.shape == (7,)
    followed = np.array(INDEX)
    # Each followed master joint is pushed back towards 0, where the held slave is.
    assert (np.sign(effort[followed]) == -np.sign(small[followed])).all(), effort
    assert effort[4] == 0.0  # master joint 4 drives no slave joint: no feedback
    expected = np.array(SIGN) * np.array(SCALE) * 3.0 * (held_at - expected_reference(small))
    np.testing.assert_allclose(effort[followed], expected, rtol=1e-6)
    assert np.abs(effort).max() < 1.0  # below the limit: not saturated
    # Far away: saturated to max_master_effort, direction kept (one common factor).
    master.positions = 10 * small
    assert ros.spin_until(lambda: efforts.last is not None
                          and np.isclose(np.abs(efforts.last).max(), 1.0), timeout=60)
    assert teleop.last_output is not None and teleop.last_output.saturated
    assert np.abs(np.concatenate(efforts.values)).max() <= 1.0 + 1e-9
    assert (np.sign(efforts.last[followed]) == -np.sign(small[followed])).all()


def test_a_stale_master_makes_the_slave_hold_and_the_force_zero(ros: RosHarness) -> None:
    master = ScriptedMaster(ros, lambda t: MASTER_POSE * min(1.0, t / 20.0))  # still moving
    sim = sim_slave(ros)
    commands, efforts = Arrivals(ros, COMMAND_TOPIC), Arrivals(ros, EFFORT_TOPIC)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters())
    assert ros.spin_until(lambda: commands.last is not None and commands.last.any()
                          and efforts.last is not None and efforts.last.any(), timeout=60)
    master.publishing = False
    assert ros.spin_until(lambda: commands.last_is_zero() and efforts.last_is_zero(),
                          timeout=30)
    assert "master state" in teleop.hold_reason and "state_timeout" in teleop.hold_reason
    seen = commands.count(), efforts.count()
    ros.spin_for(0.5)
    assert commands.count() > seen[0] and efforts.count() > seen[1]  # zero keeps coming
    assert not np.concatenate(commands.values[seen[0]:]).any()
    assert not np.concatenate(efforts.values[seen[1]:]).any()
    held = slave_position(sim)
    ros.spin_for(0.3)
    np.testing.assert_allclose(slave_position(sim), held, atol=1e-9)
    master.publishing = True  # a fresh master: tracking resumes
    assert ros.spin_until(lambda: teleop.status == "tracking", timeout=30)


def test_disabled_commands_zero_and_enable_resumes(ros: RosHarness) -> None:
    ScriptedMaster(ros)
    sim_slave(ros)
    commands, efforts = Arrivals(ros, COMMAND_TOPIC), Arrivals(ros, EFFORT_TOPIC)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters(
        start_enabled=False))
    helper = ros.node("client")
    assert ros.spin_until(lambda: commands.count() > 20, timeout=60)
    assert not np.concatenate(commands.values).any()  # disabled from the start
    assert not np.concatenate(efforts.values).any()
    assert teleop.hold_reason == "disabled"
    assert ros.call(helper, Trigger, "/teleop_mapping/enable").success
    assert ros.spin_until(lambda: commands.last is not None and commands.last.any(),
                          timeout=30)
    assert ros.call(helper, Trigger, "/teleop_mapping/disable").success
    assert ros.spin_until(lambda: commands.last_is_zero() and efforts.last_is_zero(),
                          timeout=30)
    seen = commands.count()
    ros.spin_for(0.3)
    assert not np.concatenate(commands.values[seen:]).any()
    response = ros.call(helper, Trigger, "/teleop_mapping/stop")
    assert response.success and commands.last_is_zero() and not teleop.enabled


def test_nan_master_gives_zero_and_never_a_nan_command(ros: RosHarness) -> None:
    master = ScriptedMaster(ros)
    sim_slave(ros)
    commands, efforts = Arrivals(ros, COMMAND_TOPIC), Arrivals(ros, EFFORT_TOPIC)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters())
    assert ros.spin_until(lambda: commands.last is not None and commands.last.any(), timeout=60)
    bad = MASTER_POSE.copy()
    bad[3] = math.nan
    master.positions = bad
    assert ros.spin_until(lambda: teleop.status == "holding" and commands.last_is_zero()
                          and efforts.last_is_zero(), timeout=30)
    # refused where it comes in, naming the topic, the field, the index and the joint
    assert "/master/joint_states: position[3]: 'master_j4' is nan" in teleop.hold_reason
    assert teleop.failed_ticks == 0
    master.positions = MASTER_POSE
    assert ros.spin_until(lambda: teleop.status == "tracking", timeout=30)
    assert all(np.isfinite(v).all() for v in commands.values + efforts.values)


def test_the_contact_wrench_is_reflected_and_watched(ros: RosHarness) -> None:
    ScriptedMaster(ros, np.zeros(7))
    FixedSlave(ros, expected_reference(np.zeros(7)))  # no deviation: only the contact
    wrench = WrenchStamped()
    wrench.wrench.force.x = 0.4
    node = ros.node("force_sensor")
    publisher = node.create_publisher(WrenchStamped, "/slave/wrench", 10)
    sensing = [True]
    node.create_timer(0.01, lambda: publisher.publish(wrench) if sensing[0] else None)
    efforts = Arrivals(ros, EFFORT_TOPIC)
    matrix = np.zeros((6, 6))
    matrix[0, 0] = 1.0  # slave joint 0 feels fx (1 N m per N)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters(
        contact_wrench_topic="/slave/wrench", contact_effort_matrix=matrix.ravel().tolist(),
        contact_force_scale=0.5))
    assert ros.spin_until(lambda: efforts.last is not None and efforts.last.any(), timeout=60)
    expected = np.zeros(7)
    expected[0] = 0.5 * 0.4
    np.testing.assert_allclose(efforts.last, expected, atol=1e-9)
    sensing[0] = False  # the sensor goes quiet: hold, force zero
    assert ros.spin_until(lambda: efforts.last_is_zero(), timeout=30)
    assert "contact wrench" in teleop.hold_reason


@pytest.mark.parametrize(("override", "reason"), [
    (dict(sign=[1.0, -1.0, 1.0]), "sign has 3 values"),
    (dict(kp=[-1.0]), "kp"),
    (dict(master_index=[0, 1, 2, 3, 5, 9]), "master_index[5] = 9"),
    (dict(master_index=[0, 1, 2]), "master_index has 3 entries"),
    (dict(slave_joints=["a", "b", "a", "c", "d", "e"]), "slave_joints names a"),
    (dict(slave_lower=[2.0] * 6), "lower[0] = 2.0 > upper[0]"),
    (dict(max_velocity=[0.0]), "max_velocity"),
    (dict(contact_effort_matrix=[1.0] * 36), "contact_wrench_topic"),
])
def test_bad_parameters_are_refused_at_start_with_a_reason(
        ros: RosHarness, override: dict[str, Any], reason: str) -> None:
    with pytest.raises(ValueError, match=re.escape(reason)):
        ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters(**override))


def test_bad_parameters_are_refused_at_set_time_and_the_old_ones_kept(
        ros: RosHarness) -> None:
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters())
    for override, reason in [(dict(kp=[-2.0]), "kp"),
                             (dict(sign=[1.0, 1.0]), "sign has 2 values"),
                             (dict(master_index=[0, 1, 2, 3, 5, 7]), "master_index[5] = 7"),
                             (dict(coupling_stiffness=[-1.0]), "stiffness"),
                             (dict(scale=[0.0]), "scale")]:
        (name, value), = override.items()
        result, = teleop.set_parameters([P(name, value=value)])
        assert not result.successful and reason in result.reason, (override, result.reason)
    assert list(teleop.get_parameter("kp").value) == [4.0]
    result, = teleop.set_parameters([P("kp", value=[2.0])])
    assert result.successful
    assert teleop.teleoperation.pid.gains.kp == 2.0


def test_a_recording_does_not_start_before_both_arms_have_been_heard(
        ros: RosHarness, tmp_path: Path) -> None:
    """The master's publisher is not running (or not discovered yet: its first messages
    would reach nobody): ``~/record/start`` is refused, naming the topic, until the
    recorder has had a message from it; then it starts. (It used to start at once, and a
    CI run lost the first 0.22 s of both arms.)"""
    sim_slave(ros)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters(
        record_directory=str(tmp_path / "demos")))
    helper = ros.node("client")
    assert ros.spin_until(lambda: SLAVE_TOPIC in teleop.recorder._heard, timeout=60)
    refused = ros.call(helper, Trigger, "/teleop_mapping/record/start")
    assert refused is not None and not refused.success
    assert refused.message.startswith("not ready") and MASTER_TOPIC in refused.message
    assert SLAVE_TOPIC not in refused.message
    assert not teleop.recorder.recording and not (tmp_path / "demos").exists()
    ScriptedMaster(ros, np.zeros(7))
    _, started = record_start(ros, helper)
    assert started.success and teleop.recorder.recording
    stopped = ros.call(helper, Trigger, "/teleop_mapping/record/stop")
    assert stopped is not None and stopped.success
    assert teleop.recorder.wait(timeout=60) and not teleop.recorder.error


def test_a_recording_round_trips_through_read_demonstrations_and_lfd_fit(
        ros: RosHarness, tmp_path: Path) -> None:
    start_pose, end_pose = np.zeros(7), MASTER_POSE * 0.8
    motion_s = 1.5

    def reach(t: float) -> np.ndarray:
        s = min(1.0, t / motion_s)
        return start_pose + (end_pose - start_pose) * (3 * s**2 - 2 * s**3)

    master = ScriptedMaster(ros, start_pose)
    sim_slave(ros)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters(
        record_directory=str(tmp_path / "demos")))
    helper = ros.node("client")
    assert ros.spin_until(lambda: teleop.status == "tracking", timeout=60)
    _, response = record_start(ros, helper)  # once the recorder hears both arms
    again = ros.call(helper, Trigger, "/teleop_mapping/record/start")
    assert not again.success and "already recording" in again.message  # one at a time
    master.started, master.positions = time.monotonic(), reach
    ros.spin_for(motion_s + 0.3)
    stopped = ros.call(helper, Trigger, "/teleop_mapping/record/stop")
    assert stopped.success and stopped.message == response.message
    path = Path(stopped.message)
    assert teleop.recorder.wait(timeout=60) and not teleop.recorder.error
    assert (path / "metadata.yaml").exists()
    topics = {topic.name for topic in bag_info(path).topics}
    assert {MASTER_TOPIC, SLAVE_TOPIC, EFFORT_TOPIC, "/demonstration_active"} <= topics
    demos = read_demonstrations(path, MASTER_TOPIC, joints=MASTER, split="marker",
                                marker_topic="/demonstration_active")
    assert len(demos) == 1
    demo = demos[0]
    assert list(demo.names) == MASTER and demo.positions.shape[0] > 50
    np.testing.assert_allclose(demo.positions[-1], end_pose, atol=1e-6)
    slave_demos = read_demonstrations(path, SLAVE_TOPIC, joints=SLAVE, split="marker",
                                      marker_topic="/demonstration_active")
    assert len(slave_demos) == 1
    model = tmp_path / "model.json"
    fitted = subprocess.run(
        [str(BIN / "lfd"), "fit", str(path), "--topic", MASTER_TOPIC, "--joints", *MASTER,
         "--split", "marker", "--marker-topic", "/demonstration_active", "--model", "dmp",
         "-o", str(model)], cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert fitted.returncode == 0, fitted.stdout + fitted.stderr
    assert model.exists()
    # The same bag holds the assistance's channels: the reference and the force on the
    # slave (here the virtual coupling K (q_ref - q_s), K = 3 N m/rad, no damping).
    topics_of_node = {"/teleop_mapping/reference", "/teleop_mapping/slave_force"}
    assert topics_of_node <= topics
    assistance = tmp_path / "assistance.json"
    fitted = subprocess.run(
        [str(BIN / "lfd"), "fit", str(path), "--topic", SLAVE_TOPIC, "--joints", *SLAVE,
         "--split", "marker", "--marker-topic", "/demonstration_active", "--model",
         "assistance", "--n-components", "3", "-o", str(assistance)],
        cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert fitted.returncode == 0, fitted.stdout + fitted.stderr
    learned = load_model(assistance)
    assert isinstance(learned, AssistanceModel) and list(learned.names_) == SLAVE
    moving = learned.assistance_batch(np.linspace(0.2, 0.6, 9))
    identified = ~learned.unidentified_stiffness_
    assert identified.sum() >= 3
    np.testing.assert_allclose(np.median(moving.stiffness[:, identified], axis=0), 3.0,
                               rtol=0.2)


def test_the_executable_runs_next_to_two_sim_robots_and_stops_on_sigterm() -> None:
    master_joints = [f"panda_joint{i}" for i in range(1, 8)]
    master_start = [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]
    slave_joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                    "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    # config/teleop_mapping.yaml: master_index [0, 1, 3, 4, 5, 6], sign of joint 3 -1,
    # offsets [0, -0.8, -0.8, -1.57, 0, 0].
    target = np.array([0.1, -1.5, 1.5, -1.57, 1.6, 0.8])
    with unique_domain_id() as domain_id:
        harness = RosHarness(domain_id=domain_id)
        observer = harness.node("observer")
        slave_state: list[np.ndarray] = []
        commands: list[np.ndarray] = []
        observer.create_subscription(
            JointState, "/slave/joint_states",
            lambda msg: slave_state.append(np.array(msg.position)), STATE_QOS)
        observer.create_subscription(
            Float64MultiArray, "/slave/forward_velocity_controller/commands",
            lambda msg: commands.append(np.array(msg.data)), 10)
        processes = [
            start("sim_robot", "-r", "__node:=master_sim",
                  "-p", f"joint_names:=[{','.join(master_joints)}]",
                  "-p", f"initial_positions:=[{','.join(map(str, master_start))}]",
                  "-p", "state_topic:=/master/joint_states",
                  "-p", "command_topic:=/master/unused_commands", domain_id=domain_id),
            start("sim_robot", "-r", "__node:=slave_sim",
                  "-p", f"joint_names:=[{','.join(slave_joints)}]",
                  "-p", "state_topic:=/slave/joint_states",
                  "-p", "command_topic:=/slave/forward_velocity_controller/commands",
                  domain_id=domain_id),
            start("teleop_mapping", "--params-file", "config/teleop_mapping.yaml",
                  "-p", "start_enabled:=true", domain_id=domain_id),
        ]
        try:
            assert harness.spin_until(lambda: len(slave_state) > 0, timeout=120)
            first = np.abs(slave_state[0] - target).max()
            assert harness.spin_until(
                lambda: np.abs(slave_state[-1] - target).max() < 0.25 * first, timeout=120), (
                slave_state[-1], target)
            command_topic = "/slave/forward_velocity_controller/commands"
            assert harness.spin_until(lambda: bool(commands), timeout=60), (
                f"no command reached the observer; publishers of {command_topic}: "
                f"{observer.count_publishers(command_topic)}")
            teleop = processes[2]
            teleop.send_signal(signal.SIGTERM)
            status = teleop.wait(timeout=30)
            assert harness.spin_until(lambda: bool(commands) and not commands[-1].any(),
                                      timeout=30), (len(commands), commands[-3:])
        finally:
            harness.shutdown()
            outputs = stop(processes)
        assert status == 0, outputs[2]
        assert "Traceback" not in "".join(outputs), outputs



# --------------------------------------------------------------------------- task space

MASTER_POSE_TOPIC, SLAVE_POSE_TOPIC = "/master/pose", "/slave/pose"
TWIST_TOPIC, WRENCH_TOPIC = "/slave/twist_commands", "/master/wrench_command"
QUARTER_TURN_Z = [0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)]


def pose_parameters(**overrides: Any) -> list[Parameter]:
    values: dict[str, Any] = dict(
        rate_hz=RATE_HZ, mapping_space="pose", master_state_topic=MASTER_POSE_TOPIC,
        slave_state_topic=SLAVE_POSE_TOPIC, command_topic=TWIST_TOPIC,
        master_wrench_topic=WRENCH_TOPIC, position_scale=[2.0],
        base_rotation=QUARTER_TURN_Z, base_translation=[0.5, 0.0, 0.2],
        workspace_lower=[-1.0, -1.0, 0.0], workspace_upper=[1.0, 1.0, 0.6],
        orientation="pass", kp=[4.0], ki=[0.0], max_velocity=[1.0],
        coupling_stiffness=[50.0], coupling_damping=[0.0], max_force=5.0,
        state_timeout=0.2, start_enabled=True)
    values.update(overrides)
    return [P(name, value=value) for name, value in values.items()]


class PosePublisher:
    """Publishes a fixed PoseStamped (x y z qx qy qz qw) at 100 Hz on ``topic``."""

    def __init__(self, ros: RosHarness, topic: str, pose: list[float]) -> None:
        self.node = ros.node(f"pose_{topic.strip('/').replace('/', '_')}")
        self.pose = pose
        publisher = self.node.create_publisher(PoseStamped, topic, 10)

        def publish() -> None:
            msg = PoseStamped()
            p, q = msg.pose.position, msg.pose.orientation
            p.x, p.y, p.z, q.x, q.y, q.z, q.w = (float(v) for v in self.pose)
            publisher.publish(msg)

        self.node.create_timer(0.01, publish)


def test_pose_mapping_drives_a_pose_robot_to_the_scaled_rotated_clipped_target(
        ros: RosHarness) -> None:
    # Master at (0.1, 0.2, 0.3), turned 0.4 rad about x: slave target R S p + t with R a
    # quarter turn about z, S = 2, t = (0.5, 0, 0.2) → (0.1, 0.2, 0.8), z clipped to 0.6.
    roll = [math.sin(0.2), 0.0, 0.0, math.cos(0.2)]
    PosePublisher(ros, MASTER_POSE_TOPIC, [0.1, 0.2, 0.3, *roll])
    sim = ros.add(SimRobotNode, "slave_pose_sim", parameter_overrides=[
        P("mode", value="pose"), P("command_topic", value=TWIST_TOPIC),
        P("state_topic", value=SLAVE_POSE_TOPIC)])
    teleop = ros.add(TeleopMappingNode, parameter_overrides=pose_parameters())
    target_position = np.array([0.5 - 0.4, 0.2, 0.6])
    expected_orientation = np.array([  # q_R ⊗ roll: the roll axis turned onto y
        math.sin(0.2) * math.cos(math.pi / 4), math.sin(0.2) * math.sin(math.pi / 4),
        math.cos(0.2) * math.sin(math.pi / 4), math.cos(0.2) * math.cos(math.pi / 4)])

    def reached() -> bool:
        state = np.array(sim.state, dtype=float)
        same_turn = abs(float(np.dot(state[3:], expected_orientation))) > 1 - 1e-4
        return bool(np.abs(state[:3] - target_position).max() < 0.01 and same_turn)

    assert ros.spin_until(reached, timeout=60), (sim.state, target_position)
    assert teleop.status == "tracking"


def test_pose_force_feedback_points_to_the_held_slave_in_the_master_base(
        ros: RosHarness) -> None:
    master_position = [0.1, 0.0, 0.05]
    PosePublisher(ros, MASTER_POSE_TOPIC, [*master_position, 0.0, 0.0, 0.0, 1.0])
    # The slave is held where a master at the origin would put it: (0.5, 0, 0.2).
    PosePublisher(ros, SLAVE_POSE_TOPIC, [0.5, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0])
    forces: list[np.ndarray] = []
    helper = ros.node("wrench_listener")
    helper.create_subscription(WrenchStamped, WRENCH_TOPIC, lambda msg: forces.append(
        np.array([msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z])), 50)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=pose_parameters(
        coupling_stiffness=[20.0], max_force=100.0))
    assert ros.spin_until(lambda: bool(forces) and forces[-1].any(), timeout=60)
    # K (S⁻¹ Rᵀ (p_s − t) − p_m) with p_s = t: −K p_m, towards the slave.
    np.testing.assert_allclose(forces[-1], -20.0 * np.array(master_position), atol=1e-9)
    result, = teleop.set_parameters([P("max_force", value=0.5)])
    assert result.successful
    assert ros.spin_until(lambda: np.isclose(np.linalg.norm(forces[-1]), 0.5), timeout=30)
    direction = -np.array(master_position) / np.linalg.norm(master_position)
    np.testing.assert_allclose(forces[-1] / 0.5, direction, atol=1e-9)


# --------------------------------------------------------------------------- the core tick


def core(interface: str) -> JointTeleoperation:
    return JointTeleoperation(TeleopSettings(
        mapping=JointMapping(2, [0, None, 1], offset=[0.0, 0.3, 0.0]),
        gains=PIDGains(kp=2.0, output_lower=-1.0, output_upper=1.0),
        coupling=CouplingSettings(stiffness=1.0), command_interface=interface,
        period=0.01, state_timeout=0.1, max_master_effort=0.5))


def inputs(age: float, master: Any = (0.2, -0.1)) -> TeleopInputs:
    return TeleopInputs(np.array(master, dtype=float), None, np.zeros(3), None,
                        {"master state": age, "slave state": 0.0})


@pytest.mark.parametrize("interface", ["velocity", "position", "effort"])
def test_the_core_holds_from_the_first_tick_beyond_the_timeout(interface: str) -> None:
    teleop = core(interface)
    tracking = teleop.tick(inputs(0.1))
    assert tracking.status == "tracking" and np.abs(tracking.master_effort).max() > 0
    held = teleop.tick(inputs(0.1 + 1e-9))
    assert held.status == "holding" and "master state" in held.reason
    assert not held.master_effort.any() and not held.slave_force.any()
    assert held.command is not None
    if interface == "position":
        np.testing.assert_array_equal(held.command, np.zeros(3))  # where the slave was
    else:
        assert not held.command.any()
    for bad in ([math.nan, 0.0], [0.0, math.inf]):
        output = teleop.tick(inputs(0.0, bad))
        assert output.status == "holding" and "NaN or inf" in output.reason
        assert output.command is not None and np.isfinite(output.command).all()
    assert teleop.tick(inputs(0.0), enabled=False).reason == "disabled"
