"""sim_robot behaves like hardware where safety tests need it: it stops by itself when
commands stop (command_timeout), moves by the time that really elapsed (a starved process
shows up as late state), publishes its state late (state_latency), and refuses bad values.
With effort commands it is a mass-damper that an external force pushes too (section g).

Timing is only asserted within generous bounds (CI shares 2 cores); distances that follow
from the piecewise integration exactly are asserted to 1 %.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.sim_robot import SimRobotNode

P = Parameter
VELOCITY_TOPIC = "/forward_velocity_controller/commands"
TWIST_TOPIC = "/servo_node/delta_twist_cmds"
TARGET_TOPIC = "/target_pose"
POSE_TOPIC = "/end_effector/pose"


class Arrivals:
    """The messages of one topic, with their arrival time (s, ROS time) and, optionally,
    a value of the true state read at arrival."""

    def __init__(self, ros: RosHarness, kind: Any, topic: str,
                 truth: Callable[[], float] | None = None) -> None:
        self.node = ros.node(f"arrivals_{abs(hash(topic)) % 10**8}")
        self.messages: list[Any] = []
        self.times: list[float] = []
        self.truths: list[float] = []
        self._truth = truth
        self.node.create_subscription(kind, topic, self._on_message, 50)

    def _on_message(self, msg: Any) -> None:
        self.times.append(self.node.get_clock().now().nanoseconds * 1e-9)
        self.truths.append(self._truth() if self._truth else np.nan)
        self.messages.append(msg)

    def stamps(self) -> np.ndarray:
        """Header stamps, s."""
        return np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                         for m in self.messages])


def joint_sim(ros: RosHarness, *parameters: Parameter) -> SimRobotNode:
    """A one-joint sim robot (joint ``a``, velocity interface unless overridden)."""
    return ros.add(SimRobotNode, parameter_overrides=[P("joint_names", value=["a"]),
                                                      *parameters])


def pose_sim(ros: RosHarness, *parameters: Parameter) -> SimRobotNode:
    """A pose sim robot taking TwistStamped commands (unless overridden)."""
    return ros.add(SimRobotNode, parameter_overrides=[
        P("mode", value="pose"), P("command_topic", value=TWIST_TOPIC),
        P("state_topic", value=POSE_TOPIC), *parameters])


def commander(ros: RosHarness, kind: Any, topic: str) -> Any:
    """A command publisher, matched with the sim's subscription."""
    publisher = ros.node(f"commander_{abs(hash(topic)) % 10**8}").create_publisher(
        kind, topic, 10)
    assert ros.wait_for_subscribers(publisher)
    return publisher


def twist(linear_x: float, angular_z: float = 0.0) -> TwistStamped:
    msg = TwistStamped()
    msg.twist.linear.x, msg.twist.angular.z = linear_x, angular_z
    return msg


# (a) command timeout --------------------------------------------------------------------


def test_a_single_command_stops_by_itself_after_the_command_timeout(ros: RosHarness) -> None:
    sim = joint_sim(ros, P("command_timeout", value=0.4))
    states = Arrivals(ros, JointState, "/joint_states")
    commands = commander(ros, Float64MultiArray, VELOCITY_TOPIC)
    commands.publish(Float64MultiArray(data=[0.2]))
    assert ros.spin_until(lambda: sim.state[0] > 0.0, 30)
    assert ros.spin_until(lambda: sim.command_timed_out, 30)
    stopped = sim.state.copy()
    assert stopped[0] == pytest.approx(0.2 * 0.4, rel=0.01)  # v × timeout, from its effect
    count = len(states.messages)
    ros.spin_for(0.5)
    np.testing.assert_array_equal(sim.state, stopped)  # the state stops changing
    assert len(states.messages) > count  # while the robot keeps publishing it
    assert any(m.velocity[0] == pytest.approx(0.2) for m in states.messages[:count])
    assert states.messages[-1].velocity[0] == 0.0
    np.testing.assert_allclose(states.messages[-1].position, stopped)

    commands.publish(Float64MultiArray(data=[-0.2]))  # a new command: moving again
    assert ros.spin_until(lambda: sim.state[0] < stopped[0], 30)
    assert ros.spin_until(lambda: sim.command_timed_out, 30)
    assert sim.state[0] == pytest.approx(0.0, abs=0.01 * 0.08)


def test_a_command_timeout_zero_holds_the_last_command(ros: RosHarness) -> None:
    sim = joint_sim(ros, P("command_timeout", value=0.0))
    states = Arrivals(ros, JointState, "/joint_states")
    commander(ros, Float64MultiArray, VELOCITY_TOPIC).publish(Float64MultiArray(data=[0.2]))
    assert ros.spin_until(lambda: sim.state[0] > 0.0, 30)
    ros.spin_for(1.0)  # well past the default timeout of 0.5 s
    moved = sim.state[0]
    assert moved >= 0.2 * 1.0 - 1e-9 and not sim.command_timed_out
    assert ros.spin_until(lambda: sim.state[0] > moved, 30)  # still moving
    assert states.messages[-1].velocity[0] == pytest.approx(0.2)


def test_a_command_timeout_changed_at_run_time_takes_effect(ros: RosHarness) -> None:
    sim = joint_sim(ros, P("command_timeout", value=0.0))
    commander(ros, Float64MultiArray, VELOCITY_TOPIC).publish(Float64MultiArray(data=[0.2]))
    assert ros.spin_until(lambda: sim.state[0] > 0.0, 30)
    ros.spin_for(0.5)
    assert sim.set_parameters([P("command_timeout", value=0.2)])[0].successful
    assert ros.spin_until(lambda: sim.command_timed_out, 30)  # the command is older
    stopped = sim.state.copy()
    ros.spin_for(0.3)
    np.testing.assert_array_equal(sim.state, stopped)


def test_a_malformed_commands_are_ignored_and_do_not_refresh_the_timeout(
    ros: RosHarness,
) -> None:
    sim = joint_sim(ros, P("command_timeout", value=0.4))
    commands = commander(ros, Float64MultiArray, VELOCITY_TOPIC)
    commands.publish(Float64MultiArray(data=[0.2]))
    assert ros.spin_until(lambda: sim.commands_received == 1, 30)

    def keep_sending_bad_ones() -> bool:
        commands.publish(Float64MultiArray(data=[float("nan")]))
        commands.publish(Float64MultiArray(data=[0.1, 0.1]))  # wrong length
        return sim.command_timed_out

    assert ros.spin_until(keep_sending_bad_ones, 30)
    assert sim.commands_received == 1
    assert sim.state[0] == pytest.approx(0.2 * 0.4, rel=0.01)


# (b) integration over the elapsed time --------------------------------------------------


def test_b_a_starved_process_shows_the_elapsed_motion_at_once(ros: RosHarness) -> None:
    sim = joint_sim(ros, P("command_timeout", value=0.0))
    commander(ros, Float64MultiArray, VELOCITY_TOPIC).publish(Float64MultiArray(data=[0.1]))
    assert ros.spin_until(lambda: sim.state[0] > 0.0, 30)
    ros.spin_for(0.1)
    before, frozen_at = sim.state[0], time.monotonic()
    time.sleep(0.5)  # the executor does not spin: no step runs
    assert ros.spin_until(lambda: sim.state[0] != before, 30)
    elapsed = time.monotonic() - frozen_at
    jump = sim.state[0] - before
    # The first step after the freeze integrates all of it (v·0.5 s), not one v·dt (v·5 ms).
    assert 0.1 * 0.5 - 1e-9 <= jump <= 0.1 * (elapsed + 0.2)


def test_b_the_timeout_cuts_in_within_a_long_step(ros: RosHarness) -> None:
    sim = joint_sim(ros, P("command_timeout", value=0.2))
    commander(ros, Float64MultiArray, VELOCITY_TOPIC).publish(Float64MultiArray(data=[0.1]))
    assert ros.spin_until(lambda: sim.state[0] > 0.0, 30)
    time.sleep(0.6)  # one step spans the timeout (and stays under the 1 s cap)
    assert ros.spin_until(lambda: sim.command_timed_out, 30)
    assert sim.state[0] == pytest.approx(0.1 * 0.2, rel=0.01)


def test_b_the_distance_follows_the_stamps_between_published_states(ros: RosHarness) -> None:
    sim = joint_sim(ros, P("command_timeout", value=0.0), P("rate_hz", value=50.0))
    states = Arrivals(ros, JointState, "/joint_states")
    assert ros.spin_until(lambda: states.messages, 30)  # the recorder is receiving
    commander(ros, Float64MultiArray, VELOCITY_TOPIC).publish(Float64MultiArray(data=[0.1]))
    assert ros.spin_until(lambda: sim.state[0] > 0.0, 30)
    ros.spin_for(0.2)
    time.sleep(0.3)  # one late step among normal ones
    count = len(states.messages)
    assert ros.spin_until(lambda: len(states.messages) > count + 10, 30)
    positions = np.array([m.position[0] for m in states.messages])
    moving = moving_after_the_first(positions)
    stamps = states.stamps()[moving]
    assert np.diff(stamps).max() > 0.25  # the late step is in the data
    speed = np.diff(positions[moving]) / np.diff(stamps)
    np.testing.assert_allclose(speed, 0.1, rtol=0.05)


def moving_after_the_first(positions: np.ndarray) -> np.ndarray:
    """Mask of the samples with a positive position but the first (which may have started
    moving within its step)."""
    moving = positions > 0.0
    moving[np.argmax(moving)] = False
    return moving


# (c) state latency ----------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["joint", "pose"])
def test_c_states_are_published_state_latency_after_their_stamp(
    ros: RosHarness, mode: str
) -> None:
    latency, speed = 0.3, 0.5
    settings = (P("command_timeout", value=0.0), P("state_latency", value=latency))
    if mode == "joint":
        sim = joint_sim(ros, *settings)
        states = Arrivals(ros, JointState, "/joint_states", truth=lambda: sim.state[0])
        commander(ros, Float64MultiArray, VELOCITY_TOPIC).publish(
            Float64MultiArray(data=[speed]))
    else:
        sim = pose_sim(ros, *settings)
        states = Arrivals(ros, PoseStamped, POSE_TOPIC, truth=lambda: sim.state[0])
        commander(ros, TwistStamped, TWIST_TOPIC).publish(twist(speed))
    assert ros.spin_until(lambda: len(states.messages) > 10 and position(
        states.messages[-1]) > 0.0, 30)
    ros.spin_for(0.5)
    lag = np.array(states.times) - states.stamps()
    assert lag.min() >= 0.8 * latency and np.median(lag) < latency + 1.0
    positions = np.array([position(m) for m in states.messages])
    moving = moving_after_the_first(positions)
    # The published values are those measured at the stamp: speed × stamp difference...
    rate = np.diff(positions[moving]) / np.diff(states.stamps()[moving])
    np.testing.assert_allclose(rate, speed, rtol=0.05)
    # ...and the robot was already further when they arrived.
    behind = np.array(states.truths)[moving] - positions[moving]
    assert behind.min() >= 0.8 * speed * latency


def position(msg: Any) -> float:
    """Joint ``a`` of a JointState, x of a PoseStamped."""
    return msg.position[0] if isinstance(msg, JointState) else msg.pose.position.x


# (d) pose mode --------------------------------------------------------------------------


def test_d_pose_robot_stops_after_the_command_timeout(ros: RosHarness) -> None:
    sim = pose_sim(ros, P("command_timeout", value=0.3))
    states = Arrivals(ros, PoseStamped, POSE_TOPIC)
    commander(ros, TwistStamped, TWIST_TOPIC).publish(twist(0.2, angular_z=0.5))
    assert ros.spin_until(lambda: sim.state[0] > 0.0, 30)
    assert ros.spin_until(lambda: sim.command_timed_out, 30)
    stopped = sim.state.copy()
    angle = 0.5 * 0.3  # rad about z
    np.testing.assert_allclose(stopped, [0.2 * 0.3, 0, 0, 0, 0, np.sin(angle / 2),
                                         np.cos(angle / 2)], rtol=0.01, atol=1e-9)
    np.testing.assert_array_equal(sim.velocity, np.zeros(6))
    count = len(states.messages)
    ros.spin_for(0.5)
    np.testing.assert_array_equal(sim.state, stopped)
    assert len(states.messages) > count
    assert states.messages[-1].pose.position.x == pytest.approx(stopped[0])


def test_d_a_position_interface_holds_its_target_without_commands(ros: RosHarness) -> None:
    sim = pose_sim(ros, P("command_interface", value="position"),
                   P("command_topic", value=TARGET_TOPIC), P("command_timeout", value=0.2))
    target = PoseStamped()
    target.pose.position.x, target.pose.orientation.w = 0.3, 1.0
    commander(ros, PoseStamped, TARGET_TOPIC).publish(target)
    assert ros.spin_until(lambda: sim.state[0] == pytest.approx(0.3), 30)
    ros.spin_for(0.5)
    np.testing.assert_allclose(sim.state, [0.3, 0, 0, 0, 0, 0, 1.0])
    assert not sim.command_timed_out


# (e) validation -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [("command_timeout", -0.1, "command_timeout must be in [0.0, 60.0]"),
     ("command_timeout", 61.0, "command_timeout must be in [0.0, 60.0]"),
     ("state_latency", -0.5, "state_latency must be in [0.0, 10.0]"),
     ("state_latency", 11.0, "state_latency must be in [0.0, 10.0]"),
     ("latency", -1.0, "latency must be in [0.0, 10.0]")],
)
def test_e_invalid_values_are_refused_with_a_reason(
    ros: RosHarness, name: str, value: float, reason: str
) -> None:
    sim = joint_sim(ros)
    previous = sim.get_parameter(name).value
    result = sim.set_parameters([P(name, value=value)])[0]
    assert not result.successful and reason in result.reason
    assert sim.get_parameter(name).value == previous
    assert sim.set_parameters([P(name, value=0.25)])[0].successful  # a valid one is taken
    with pytest.raises(ValueError, match=re.escape(f"parameter {reason}, got {value}")):
        ros.add(SimRobotNode, "sim_robot_refused", parameter_overrides=[P(name, value=value)])


# (f) reset ------------------------------------------------------------------------------


def test_f_reset_goes_back_to_the_start_and_drops_pending_commands_and_states(
    ros: RosHarness,
) -> None:
    from std_srvs.srv import Trigger

    sim = joint_sim(ros, P("initial_positions", value=[0.5]), P("command_timeout", value=0.0),
                    P("latency", value=0.2), P("state_latency", value=0.2))
    states = Arrivals(ros, JointState, "/joint_states")
    commands = commander(ros, Float64MultiArray, VELOCITY_TOPIC)
    commands.publish(Float64MultiArray(data=[0.5]))
    assert ros.spin_until(lambda: sim.state[0] > 0.55, 30)
    commands.publish(Float64MultiArray(data=[1.0]))  # still pending (latency) at the reset
    assert ros.spin_until(lambda: len(sim._pending) == 1, 30)
    response = ros.call(ros.node("resetter"), Trigger, "/sim_robot/reset")
    assert response is not None and response.success
    reset_at = sim.get_clock().now().nanoseconds * 1e-9
    ros.spin_for(0.6)  # longer than both latencies: nothing from before the reset arrives
    np.testing.assert_array_equal(sim.state, [0.5])  # the dropped command never takes effect
    assert sim.command is None and not sim.command_timed_out
    # States queued before the reset would arrive up to state_latency after it; those in
    # flight at the reset itself arrive within milliseconds.
    after = [m for m, t in zip(states.messages, states.times) if t > reset_at + 0.05]
    assert len(after) > 10
    assert all(m.position[0] == 0.5 and m.velocity[0] == 0.0 for m in after)


# (g) effort interface: a mass-damper per joint (axis) ------------------------------------

EFFORT_TOPIC = "/forward_effort_controller/commands"
FORCE_TOPIC = "/sim_robot/external_force"


def effort_sim(ros: RosHarness, *parameters: Parameter) -> SimRobotNode:
    """A one-joint effort sim robot: mass 1, damping 2 (time constant 0.5 s), commands held
    (no timeout) unless overridden."""
    return joint_sim(ros, P("command_interface", value="effort"),
                     P("command_topic", value=EFFORT_TOPIC), P("mass", value=[1.0]),
                     P("damping", value=[2.0]), P("command_timeout", value=0.0), *parameters)


def efforts(*values: float) -> Float64MultiArray:
    return Float64MultiArray(data=list(values))


@pytest.mark.parametrize("effort", [1.0, -1.0])
def test_g_a_constant_effort_accelerates_towards_the_terminal_velocity(
    ros: RosHarness, effort: float
) -> None:
    sim = effort_sim(ros)
    states = Arrivals(ros, JointState, "/joint_states")
    assert ros.spin_until(lambda: states.messages, 30)
    commander(ros, Float64MultiArray, EFFORT_TOPIC).publish(efforts(effort))
    terminal, rate = effort / 2.0, 2.0 / 1.0  # u / b, b / m
    assert ros.spin_until(lambda: sim.velocity[0] * np.sign(effort) > 0.99 * abs(terminal), 30)
    assert sim.state[0] * np.sign(effort) > 0.0  # moved in the commanded direction
    assert ros.spin_until(lambda: abs(states.messages[-1].velocity[0]) > 0.9 * abs(terminal),
                          30)
    velocities = np.array([m.velocity[0] for m in states.messages])
    positions = np.array([m.position[0] for m in states.messages])
    assert np.all(np.abs(velocities) <= abs(terminal) * (1 + 1e-9))  # never beyond u / b
    assert np.all(np.diff(np.abs(velocities)) >= -1e-12)  # accelerating all the way
    assert np.all(np.diff(positions) * np.sign(effort) >= 0.0)
    # The exact solution from rest, v = v∞ (1 − e^{−λt}), x = v∞ t − v / λ, at each state:
    # it holds whatever the steps were (no time in it but the one v implies).
    on_the_way = (np.abs(velocities) > 0.05 * abs(terminal)) & (
        np.abs(velocities) < 0.95 * abs(terminal))
    assert on_the_way.any()
    elapsed = -np.log1p(-velocities[on_the_way] / terminal) / rate
    np.testing.assert_allclose(positions[on_the_way],
                               terminal * elapsed - velocities[on_the_way] / rate, rtol=1e-6)
    assert all(m.effort[0] == effort for m in states.messages[-5:])  # the applied effort


def test_g_an_external_force_alone_moves_it_and_times_out(ros: RosHarness) -> None:
    sim = effort_sim(ros, P("command_timeout", value=0.3))
    assert sim.get_parameter("external_force_topic").value == "~/external_force"
    commander(ros, Float64MultiArray, FORCE_TOPIC).publish(efforts(0.5))
    assert ros.spin_until(lambda: sim.velocity[0] > 0.0, 30)
    assert sim.state[0] > 0.0 and sim.command is None
    np.testing.assert_array_equal(sim.effort, [0.0])  # no actuator effort: the hand pushes
    assert ros.spin_until(lambda: sim.external_force_stale, 30)  # stale: counts as zero
    assert ros.spin_until(lambda: abs(sim.velocity[0]) < 1e-6, 30)
    rest = sim.state[0]
    ros.spin_for(0.3)
    assert sim.state[0] == pytest.approx(rest, abs=1e-6)


def test_g_an_external_force_adds_to_the_effort(ros: RosHarness) -> None:
    sim = effort_sim(ros)
    commander(ros, Float64MultiArray, EFFORT_TOPIC).publish(efforts(1.0))
    commander(ros, Float64MultiArray, FORCE_TOPIC).publish(efforts(-3.0))  # pushes back
    assert ros.spin_until(lambda: sim.external_forces_received == 1 and sim.velocity[0]
                          < 0.99 * (1.0 - 3.0) / 2.0, 30)  # towards (u + f) / b = -1
    assert sim.state[0] < 0.0


def test_g_when_the_effort_stops_it_comes_to_rest_after_the_timeout(
    ros: RosHarness,
) -> None:
    sim = effort_sim(ros, P("command_timeout", value=0.4), P("mass", value=[0.2]))
    states = Arrivals(ros, JointState, "/joint_states")
    commander(ros, Float64MultiArray, EFFORT_TOPIC).publish(efforts(1.0))
    assert ros.spin_until(lambda: sim.velocity[0] > 0.0, 30)
    assert ros.spin_until(lambda: sim.command_timed_out, 30)
    np.testing.assert_array_equal(sim.effort, [0.0])
    assert sim.velocity[0] > 0.0  # the damper, not the timeout, stops it
    assert ros.spin_until(lambda: abs(sim.velocity[0]) < 1e-6, 30)
    rest = sim.state[0]
    assert rest > 0.0
    ros.spin_for(0.3)
    assert sim.state[0] == pytest.approx(rest, abs=1e-6)
    assert ros.spin_until(lambda: abs(states.messages[-1].velocity[0]) < 1e-6, 30)
    assert states.messages[-1].effort[0] == 0.0


def test_g_position_and_velocity_limits_hold(ros: RosHarness) -> None:
    sim = effort_sim(ros, P("position_lower", value=[-0.1]), P("position_upper", value=[0.1]),
                     P("velocity_limits", value=[0.3]), P("damping", value=[0.5]))
    states = Arrivals(ros, JointState, "/joint_states")
    commander(ros, Float64MultiArray, EFFORT_TOPIC).publish(efforts(5.0))  # u / b = 10
    assert ros.spin_until(lambda: sim.state[0] == 0.1, 30)  # at the end stop
    ros.spin_for(0.3)
    assert sim.state[0] == 0.1 and sim.velocity[0] == 0.0  # held there, still pushing
    velocities = np.array([m.velocity[0] for m in states.messages])
    positions = np.array([m.position[0] for m in states.messages])
    assert velocities.max() <= 0.3 and positions.max() <= 0.1
    assert states.messages[-1].velocity[0] == 0.0


def test_g_nan_and_malformed_efforts_and_forces_are_ignored(ros: RosHarness) -> None:
    sim = effort_sim(ros)
    states = Arrivals(ros, JointState, "/joint_states")
    commands = commander(ros, Float64MultiArray, EFFORT_TOPIC)
    forces = commander(ros, Float64MultiArray, FORCE_TOPIC)
    for bad in (efforts(float("nan")), efforts(float("inf")), efforts(1.0, 1.0), efforts()):
        commands.publish(bad)
        forces.publish(bad)
    assert ros.spin_until(lambda: len(states.messages) > 20, 30)
    assert sim.commands_received == 0 and sim.external_forces_received == 0
    np.testing.assert_array_equal(sim.state, [0.0])
    commands.publish(efforts(1.0))
    assert ros.spin_until(lambda: sim.velocity[0] > 0.0, 30)
    commands.publish(efforts(float("nan")))  # does not replace the command in effect
    ros.spin_for(0.2)
    assert sim.commands_received == 1 and sim.effort[0] == 1.0
    assert all(np.isfinite(m.position).all() and np.isfinite(m.velocity).all()
               and np.isfinite(m.effort).all() for m in states.messages)


def test_g_reset_stops_the_dynamic_state_too(ros: RosHarness) -> None:
    from std_srvs.srv import Trigger

    sim = effort_sim(ros, P("initial_positions", value=[0.5]))
    commander(ros, Float64MultiArray, EFFORT_TOPIC).publish(efforts(1.0))
    commander(ros, Float64MultiArray, FORCE_TOPIC).publish(efforts(1.0))
    assert ros.spin_until(lambda: sim.velocity[0] > 0.5, 30)
    response = ros.call(ros.node("resetter"), Trigger, "/sim_robot/reset")
    assert response is not None and response.success
    ros.spin_for(0.3)
    assert sim.plant is not None
    np.testing.assert_array_equal(sim.state, [0.5])
    np.testing.assert_array_equal(sim.plant.velocity, [0.0])
    np.testing.assert_array_equal(sim.velocity, [0.0])
    assert sim.command is None and sim.external_force is None


def test_g_pose_mode_takes_a_cartesian_force_and_holds_the_orientation(
    ros: RosHarness,
) -> None:
    turned = [0.0, 0.0, 0.0, 0.0, 0.0, float(np.sin(0.2)), float(np.cos(0.2))]  # about z
    sim = pose_sim(ros, P("command_interface", value="effort"),
                   P("command_topic", value="/cartesian_force"), P("damping", value=[2.0]),
                   P("command_timeout", value=0.0), P("initial_positions", value=turned))
    command, push = WrenchStamped(), WrenchStamped()
    command.wrench.force.x, command.wrench.torque.z = 1.0, 5.0  # the torque is ignored
    push.wrench.force.z = -1.0
    commander(ros, WrenchStamped, "/cartesian_force").publish(command)
    commander(ros, WrenchStamped, FORCE_TOPIC).publish(push)
    assert ros.spin_until(lambda: sim.velocity[0] > 0.99 * 0.5 and sim.velocity[2] < -0.99
                          * 0.5, 30)
    assert sim.state[0] > 0.0 and sim.state[1] == 0.0 and sim.state[2] < 0.0
    np.testing.assert_array_equal(sim.state[3:], turned[3:])
    np.testing.assert_array_equal(sim.velocity[3:], np.zeros(3))


@pytest.mark.parametrize(
    ("overrides", "reason"),
    [({"mass": [0.0]}, "mass must be finite and > 0.0"),
     ({"mass": [-1.0]}, "mass must be finite and > 0.0"),
     ({"mass": [float("nan")]}, "mass must be finite and > 0.0"),
     ({"damping": [-0.5]}, "damping must be finite and >= 0.0"),
     ({"damping": [1.0, 2.0]}, "damping needs one value or one per joint (1), got 2")],
)
def test_g_bad_mass_or_damping_is_refused_with_a_reason(
    ros: RosHarness, overrides: dict[str, list[float]], reason: str
) -> None:
    sim = effort_sim(ros)
    (name, value), = overrides.items()
    previous = list(sim.get_parameter(name).value)
    result = sim.set_parameters([P(name, value=value)])[0]
    assert not result.successful and reason in result.reason
    assert list(sim.get_parameter(name).value) == previous
    with pytest.raises(ValueError, match=re.escape(reason)):
        effort_sim(ros, P(name, value=value))


def test_g_mass_and_damping_change_at_run_time(ros: RosHarness) -> None:
    sim = effort_sim(ros)
    commander(ros, Float64MultiArray, EFFORT_TOPIC).publish(efforts(1.0))
    assert ros.spin_until(lambda: sim.velocity[0] > 0.99 * 0.5, 30)
    assert sim.set_parameters([P("damping", value=[4.0])])[0].successful
    assert ros.spin_until(lambda: sim.velocity[0] < 1.01 * 0.25, 30)  # the new u / b


def test_g_an_effort_start_outside_the_limits_is_refused(ros: RosHarness) -> None:
    with pytest.raises(ValueError, match=re.escape("initial_positions[0] = 0.5 is outside")):
        effort_sim(ros, P("initial_positions", value=[0.5]), P("position_upper", value=[0.2]))
