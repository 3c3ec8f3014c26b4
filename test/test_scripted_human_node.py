"""The scripted_human node (issue 11, item 8): a scripted therapist pushes an effort-mode
sim_robot (the master) along the reference to its goal and corrects a lagging slave through
the inverse joint map (and stops correcting when the slave goes quiet); a scripted child
follows its target weakly and late, far behind a therapist-driven twin; stale, missing and
NaN states, a failing tick and ``~/stop`` give zero force and never a NaN; bad parameters are
refused with a reason at start and at set time; the executable pushes a sim_robot process
and publishes zero on SIGTERM.

Behaviour is asserted by conditions on states and published messages (generous timeouts),
never by timing.
"""

from __future__ import annotations

import math
import re
import signal
from typing import Any

import numpy as np
import pytest
import yaml
from node_processes import ROOT, start, stop
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from lfd_ros.nodes.harness import RosHarness, unique_domain_id
from lfd_ros.nodes.qos import STATE_QOS
from lfd_ros.nodes.scripted_human import SPECS, ScriptedHumanNode, build
from lfd_ros.nodes.sim_robot import SimRobotNode

P = Parameter


def effort_sim(ros: RosHarness, name: str, joints: list[str]) -> SimRobotNode:
    """An effort-mode sim (mass 1, damping 10 per joint) at zero: state on
    ``/<name>/joint_states``, pushed on ``/<name>/external_force``."""
    return ros.add(SimRobotNode, name, parameter_overrides=[
        P("joint_names", value=joints), P("command_interface", value="effort"),
        P("state_topic", value=f"/{name}/joint_states"),
        P("command_topic", value=f"/{name}/unused_commands"),
        P("mass", value=[1.0]), P("damping", value=[10.0])])


def human(ros: RosHarness, name: str, role: str, joints: list[str], arm: str,
          **overrides: Any) -> ScriptedHumanNode:
    """A scripted human named ``name`` on the arm ``arm`` (topics as :func:`effort_sim`)."""
    values: dict[str, Any] = dict(
        role=role, joint_names=joints, state_topic=f"/{arm}/joint_states",
        force_topic=f"/{arm}/external_force", rate_hz=100.0, state_timeout=0.25)
    values.update(overrides)
    node = ros.add(ScriptedHumanNode, name, parameter_overrides=[
        P(key, value=value) for key, value in values.items()])
    assert ros.wait_for_subscribers(node._force, timeout=60)
    return node


class Forces:
    """The forces published on ``topic``."""

    def __init__(self, ros: RosHarness, topic: str) -> None:
        self.node = ros.node(f"forces_{abs(hash(topic)) % 10**8}")
        self.messages: list[np.ndarray] = []
        self.node.create_subscription(Float64MultiArray, topic,
                                      lambda msg: self.messages.append(np.array(msg.data)), 50)

    @property
    def last(self) -> np.ndarray | None:
        return self.messages[-1] if self.messages else None

    def last_is_zero(self) -> bool:
        return self.last is not None and not self.last.any()

    def last_is_pushing(self) -> bool:
        return self.last is not None and bool(self.last.any())


class ArmPublisher:
    """A fake arm: publishes a JointState of ``joints`` at 100 Hz while ``active``
    (``velocity`` None: no velocity field)."""

    def __init__(self, ros: RosHarness, topic: str, joints: list[str],
                 position: list[float], velocity: list[float] | None = None) -> None:
        self.node = ros.node(f"arm_{abs(hash(topic)) % 10**8}")
        self.position, self.velocity, self.active = position, velocity, True
        publisher = self.node.create_publisher(JointState, topic, STATE_QOS)

        def publish() -> None:
            if self.active:
                publisher.publish(JointState(name=joints, position=self.position,
                                             velocity=self.velocity or []))

        self.node.create_timer(0.01, publish)


def start_script(ros: RosHarness, node: ScriptedHumanNode) -> None:
    client = ros.node(f"client_{node.get_name()}")
    response = ros.call(client, Trigger, f"/{node.get_name()}/start", timeout=60)
    assert response is not None and response.success


# --------------------------------------------------------------------------- therapist

def test_the_therapist_moves_the_master_along_the_reference_to_the_goal(
        ros: RosHarness) -> None:
    master = effort_sim(ros, "master_sim", ["a", "b"])
    goal = np.array([0.4, -0.3])
    therapist = human(ros, "therapist", "therapist", ["a", "b"], "master_sim",
                      reference_times=[0.0, 1.5], reference_positions=[0.0, 0.0, *goal])
    errors: list[float] = []
    watcher = ros.node("target_watcher")
    watcher.create_subscription(
        JointState, "/therapist/target",
        lambda msg: errors.append(float(np.abs(np.array(msg.position) - master.state).max())),
        50)
    assert ros.spin_until(lambda: therapist.last_effort is not None
                          and therapist.reason == "not started", timeout=60)
    np.testing.assert_array_equal(master.state, [0.0, 0.0])  # nothing pushes before start
    start_script(ros, therapist)
    assert ros.spin_until(lambda: (therapist.script_time or 0.0) > 2.0
                          and np.abs(master.state - goal).max() < 0.01, timeout=60), (
        master.state, therapist.reason)
    assert len(errors) > 20
    assert max(errors) < 0.15, max(errors)  # along the motion, not straight to the goal
    assert therapist.failed_ticks == 0 and therapist.reason == ""
    # No slave joints: nothing to correct.
    assert therapist.human.slave is None


def test_the_therapist_corrects_a_lagging_slave_and_stops_correcting_when_it_is_stale(
        ros: RosHarness) -> None:
    master = effort_sim(ros, "master_sim", ["a"])
    # The slave map q_s = -2 q_m + 0.1: the slave at -0.3 is at 0.2 in master space, 0.1
    # behind the goal 0.3. At rest K_t (x_ref - x_m) + K_c (x_ref - x_s) = 0, so the master
    # is held at x_ref + K_c / K_t (x_ref - x_s) = 0.3 + 0.5 * 0.1.
    slave = ArmPublisher(ros, "/slave/joint_states", ["s"], [-0.3], [0.0])
    therapist = human(ros, "therapist", "therapist", ["a"], "master_sim",
                      reference_times=[0.0, 0.5], reference_positions=[0.0, 0.3],
                      slave_state_topic="/slave/joint_states", slave_joints=["s"],
                      slave_sign=[-1.0], slave_scale=[2.0], slave_offset=[0.1],
                      tracking_stiffness=[200.0], correction_stiffness=[100.0])
    start_script(ros, therapist)
    assert ros.spin_until(lambda: (therapist.script_time or 0.0) > 0.5
                          and abs(master.state[0] - 0.35) < 0.005, timeout=60), (
        master.state, therapist.correction_reason)
    slave.active = False  # the slave goes quiet: only the tracking part is left
    assert ros.spin_until(lambda: "s old" in therapist.correction_reason
                          and abs(master.state[0] - 0.3) < 0.005, timeout=60), (
        master.state, therapist.correction_reason)
    assert therapist.reason == ""  # still pushing the master


# --------------------------------------------------------------------------- child

def test_the_child_follows_weakly_and_late_far_behind_a_therapist_driven_twin(
        ros: RosHarness) -> None:
    reference = dict(reference_times=[0.0, 1.0], reference_positions=[0.0, 0.5])
    child_arm = effort_sim(ros, "child_sim", ["c"])
    twin_arm = effort_sim(ros, "twin_sim", ["c"])
    child = human(ros, "child", "child", ["c"], "child_sim", gain=[20.0], delay=0.3,
                  tremor_amplitude=[1.0], noise_std=0.3, seed=3, **reference)
    therapist = human(ros, "therapist", "therapist", ["c"], "twin_sim", **reference)
    start_script(ros, child)
    start_script(ros, therapist)
    assert ros.spin_until(lambda: (child.script_time or 0.0) >= 1.0
                          and (therapist.script_time or 0.0) >= 1.0, timeout=60)
    child_error = abs(child_arm.state[0] - 0.5)
    twin_error = abs(twin_arm.state[0] - 0.5)
    # At the reference's end the child's arm is far from the goal (a weak pull, 0.3 s
    # late), the therapist's close to it.
    assert child_error > 0.2 and twin_error < 0.1, (child_error, twin_error)
    assert child_arm.state[0] > 0.0  # but it has started toward it
    # It gets there in the end (tremor and noise around it).
    assert ros.spin_until(lambda: abs(child_arm.state[0] - 0.5) < 0.1, timeout=60), (
        child_arm.state)
    assert child.reason == "" and child.failed_ticks == 0


# --------------------------------------------------------------------------- safety

def test_stale_missing_and_nan_states_a_failing_tick_and_stop_give_zero_never_nan(
        ros: RosHarness) -> None:
    forces = Forces(ros, "/fake_arm/external_force")
    # No velocity in the messages: the finite difference (zero for a still arm).
    arm = ArmPublisher(ros, "/fake_arm/joint_states", ["a", "b"], [1.0, -1.0])
    therapist = human(ros, "therapist", "therapist", ["a", "b"], "fake_arm",
                      reference_times=[0.0, 0.5], reference_positions=[0.0, 0.0, 0.0, 0.0])
    assert ros.spin_until(lambda: len(forces.messages) >= 5, timeout=60)
    assert all(not f.any() for f in forces.messages)  # zero before the start
    start_script(ros, therapist)
    assert ros.spin_until(forces.last_is_pushing, timeout=60)
    assert ros.spin_until(lambda: therapist.last_effort[0] < -150.0, timeout=60)  # K_t (0 - 1)
    np.testing.assert_allclose(therapist.last_effort, [-200.0, 200.0])  # at rest: no damping

    arm.active = False  # stale
    assert ros.spin_until(lambda: "s old" in therapist.reason and forces.last_is_zero(),
                          timeout=60), therapist.reason
    arm.active = True
    assert ros.spin_until(forces.last_is_pushing, timeout=60)
    arm.position = [math.nan, -1.0]  # NaN
    assert ros.spin_until(lambda: "position[0]: 'a' is nan" in therapist.reason  # refused
                          and forces.last_is_zero(), timeout=60), therapist.reason  # on entry
    arm.position = [1.0, -1.0]
    assert ros.spin_until(forces.last_is_pushing, timeout=60)

    assert therapist.human.therapist is not None
    def boom(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("boom")

    therapist.human.therapist.effort = boom  # type: ignore[method-assign]
    assert ros.spin_until(lambda: therapist.failed_ticks > 0 and forces.last_is_zero(),
                          timeout=60)
    assert "boom" in therapist.reason
    del therapist.human.therapist.effort  # the class's method again
    assert ros.spin_until(forces.last_is_pushing, timeout=60)

    client = ros.node("stopper")
    response = ros.call(client, Trigger, "/therapist/stop", timeout=60)
    assert response is not None and response.success
    assert ros.spin_until(forces.last_is_zero, timeout=60)
    stopped_at = len(forces.messages)
    ros.spin_for(0.3)
    assert all(not f.any() for f in forces.messages[stopped_at:])
    assert therapist.reason == "stopped" and not therapist.started
    assert all(np.isfinite(f).all() for f in forces.messages)


def test_a_missing_state_gives_zero_for_the_child_too(ros: RosHarness) -> None:
    forces = Forces(ros, "/nobody/external_force")
    child = human(ros, "child", "child", ["c"], "nobody", start_on_launch=True)
    assert child.started
    assert ros.spin_until(lambda: "no state yet" in child.reason and len(forces.messages) > 3,
                          timeout=60), child.reason
    assert all(not f.any() for f in forces.messages)
    targets: list[Any] = []
    ros.node("targets").create_subscription(JointState, "/child/target", targets.append, 10)
    assert ros.spin_until(lambda: len(targets) > 0, timeout=60)  # the target still goes out
    assert list(targets[-1].name) == ["c"]


# --------------------------------------------------------------------------- parameters

BASE: dict[str, Any] = dict(joint_names=["a", "b"], reference_times=[0.0, 1.0],
                            reference_positions=[0.0, 0.0, 0.1, 0.2])


@pytest.mark.parametrize(("override", "reason"), [
    (dict(role="nurse"), "role must be one of therapist, child, got 'nurse'"),
    (dict(reference_times=[0.0, 1.0, 1.0], reference_positions=[0.0] * 6),
     "reference_times must increase strictly: reference_times[2] = 1.0"),
    (dict(reference_times=[0.5, 1.0]), "reference_times[0] = 0.5: must be 0.0"),
    (dict(reference_times=[0.0]), "reference_times has 1 values; needs at least 2"),
    (dict(reference_positions=[0.0, 0.0, 0.1]), "reference_positions has 3 values; needs 4"),
    (dict(tracking_stiffness=[-1.0]), "tracking_stiffness = -1.0: must be a finite number"),
    (dict(correction_stiffness=[1.0, 2.0, 3.0]), "correction_stiffness has 3 values; needs 1"),
    (dict(role="child", gain=[1.0, -2.0]), "gain[1] = -2.0"),
    (dict(slave_sign=[2.0]), "slave_sign[0] = 2.0: must be +1 or -1"),
    (dict(slave_scale=[0.0]), "slave_scale = 0.0"),
    (dict(slave_joints=["x"]), "slave_joints has 1 entries; needs one per joint"),
    (dict(joint_names=["a", "a"]), "joint_names names a more than once"),
    (dict(delay=-1.0), "delay must be in"),
])
def test_bad_parameters_are_refused_at_start_with_a_reason(
        ros: RosHarness, override: dict[str, Any], reason: str) -> None:
    values = {**BASE, **override}
    with pytest.raises(ValueError, match=re.escape(reason)):
        ros.add(ScriptedHumanNode, parameter_overrides=[
            P(key, value=value) for key, value in values.items()])


def test_bad_parameters_are_refused_at_set_time_and_good_ones_rebuild_the_human(
        ros: RosHarness) -> None:
    node = ros.add(ScriptedHumanNode, parameter_overrides=[
        P(key, value=value) for key, value in BASE.items()])
    for name, value, reason in [
            ("tracking_stiffness", [-5.0], "tracking_stiffness = -5.0"),
            ("reference_times", [0.0, 2.0, 1.0], "reference_times must increase strictly"),
            ("reference_positions", [0.0, 1.0], "reference_positions has 2 values"),
            ("gain", [1.0, 2.0, 3.0], "gain has 3 values"),
            ("max_effort", -1.0, "max_effort must be in"),
            ("role", "child", "read-only")]:
        result, = node.set_parameters([P(name, value=value)])
        assert not result.successful and reason in result.reason, (name, result.reason)
    assert node.human.reference.duration == 1.0
    result, = node.set_parameters([P("reference_times", value=[0.0, 3.0])])
    assert result.successful
    assert node.human.reference.duration == 3.0
    assert node.human.therapist is not None


def test_the_config_file_sets_every_parameter_with_a_comment_and_builds() -> None:
    text = (ROOT / "config" / "scripted_human.yaml").read_text()
    values = yaml.safe_load(text)["scripted_human"]["ros__parameters"]
    assert list(values) == [spec.name for spec in SPECS]
    for spec in SPECS:  # typed like the defaults (doubles written as doubles)
        assert type(values[spec.name]) is type(spec.default) or (
            isinstance(values[spec.name], list) and isinstance(spec.default, list)), spec.name
    commented = {m[1] for m in re.finditer(r"^\s+(\w+):[^#\n]*#\s*\S", text, re.MULTILINE)}
    assert commented == set(values)
    configured = build(values)
    assert configured.therapist is not None and configured.slave is not None
    assert configured.slave.names == ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                  "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
    assert not configured.slave.used[2]  # panda_joint3 has no slave joint
    np.testing.assert_allclose(configured.reference.at(10.0)[0], values["reference_positions"][-7:])


# --------------------------------------------------------------------------- executable

def test_the_executable_pushes_a_sim_robot_process_and_publishes_zero_on_sigterm() -> None:
    # config/scripted_human.yaml: a therapist on the 7-joint master, from config/sim_robot's
    # start to the last waypoint at 3.5 s.
    start_pose = [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]
    goal = np.array([0.6, -0.6, 0.0, -1.8, 0.0, 2.0, 0.8])
    joints = [f"panda_joint{i}" for i in range(1, 8)]
    with unique_domain_id() as domain_id:
        harness = RosHarness(domain_id=domain_id)
        observer = harness.node("observer")
        states: list[np.ndarray] = []
        forces: list[np.ndarray] = []
        observer.create_subscription(JointState, "/master/joint_states",
                                     lambda msg: states.append(np.array(msg.position)),
                                     STATE_QOS)
        observer.create_subscription(Float64MultiArray, "/master/sim_robot/external_force",
                                     lambda msg: forces.append(np.array(msg.data)), 10)
        processes = [
            start("sim_robot", "-r", "__ns:=/master",
                  "-p", "command_interface:=effort",
                  "-p", f"joint_names:=[{','.join(joints)}]",
                  "-p", f"initial_positions:=[{','.join(map(str, start_pose))}]",
                  "-p", "state_topic:=/master/joint_states",
                  "-p", "command_topic:=/master/unused_commands", domain_id=domain_id),
            start("scripted_human", "--params-file", "config/scripted_human.yaml",
                  domain_id=domain_id),
        ]
        status = None
        try:
            assert harness.spin_until(lambda: bool(states) and bool(forces), timeout=120)
            assert not forces[-1].any()  # zero before the start
            response = harness.call(observer, Trigger, "/scripted_human/start", timeout=60)
            assert response is not None and response.success
            assert harness.spin_until(lambda: np.abs(states[-1] - goal).max() < 0.02,
                                      timeout=120), states[-1]
            assert any(f.any() for f in forces)
            scripted = processes[1]
            scripted.send_signal(signal.SIGTERM)
            status = scripted.wait(timeout=30)
            assert harness.spin_until(lambda: not forces[-1].any(), timeout=30), forces[-3:]
        finally:
            harness.shutdown()
            outputs = stop(processes)
        assert status == 0, outputs[1]
        assert "Traceback" not in "".join(outputs), outputs
