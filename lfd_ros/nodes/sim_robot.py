"""Simulated robot: a kinematic stand-in, so everything runs without hardware.

It behaves like real hardware where that matters for testing a controller's safety: it
stops by itself when commands stop coming, it moves by the time that really passed (a
starved process shows up as late state, not as a slower robot), and both the commands and
the state can be delayed.

Interfaces (shapes, units)
--------------------------
``mode: joint``, ``command_interface: velocity``
    ``std_msgs/Float64MultiArray`` in: J joint velocities (rad/s or m/s), in the order of
    ``joint_names``, like a ros2_control forward velocity controller. ``sensor_msgs/JointState``
    out: positions (J,) and the velocities (J,) the joints have when measured (clipped to
    ``velocity_limits``, 0 at a position limit they push against, 0 after a timeout).
``mode: joint``, ``command_interface: position``
    Float64MultiArray positions (J,) in, like a forward position controller; the joints move
    towards them within ``velocity_limits``; JointState velocities are the mean over a step.
``mode: pose``, ``command_interface: velocity``
    ``geometry_msgs/TwistStamped`` in (linear m/s, angular rad/s, base frame, like MoveIt
    Servo's output), ``geometry_msgs/PoseStamped`` out (x y z m, unit quaternion qx qy qz qw):
    ``p ← p + v t``, ``q ← exp(ω t / 2) ⊗ q`` (exact for a twist held for ``t`` s).
``mode: pose``, ``command_interface: position``
    PoseStamped targets in (like a Cartesian pose controller); the pose jumps to the target.

Timing
------
Each step (every ``1 / rate_hz`` s, on the node's timer) integrates the time that really
elapsed since the previous step on a monotonic clock (``time.monotonic``), so the distance
travelled does not depend on the step rate or on a starved process. A gap longer than
:data:`MAX_STEP_S` (1 s: a suspended or debugged process) is integrated for its last 1 s
only (the robot counts as frozen before; logged). A command that takes effect inside the
interval applies from its effect time: the previous command is integrated up to it, the new
one from it (piecewise constant). Header stamps are the node clock (ROS time) at the step.

Parameters that model the hardware
----------------------------------
``latency`` (s, command / actuation latency)
    A command takes effect this long after it arrived (in arrival order).
``command_timeout`` (s, like ``cmd_vel_timeout`` of ros2_controllers' diff_drive_controller)
    Velocity interface: when no valid command (malformed ones are ignored and do not count)
    took effect for longer than this, the velocity becomes zero until the next one takes
    effect (logged once on entering and once on leaving that state); it counts from the
    command's effect time, so it also cuts in within one step. ``0.0`` holds the last
    command forever, like a plain forward velocity controller. The position interface
    holds its position anyway, so the timeout does not apply to it.
``state_latency`` (s, measurement / network latency)
    Each state is stamped with the time it was measured and published this long later
    (a slow network or driver between the robot and the controller).
``noise_std`` (units of the state)
    White noise on the published state, never on the true state.
``position_lower``, ``position_upper``, ``velocity_limits`` (joint mode)
    Joint limits the robot never exceeds, whatever it is commanded.

``latency``, ``command_timeout``, ``state_latency`` and ``noise_std`` can be changed at run
time (``ros2 param set``); out-of-range values are refused with a reason.

Reset
-----
``~/reset`` (``std_srvs/Trigger``) puts the robot back at ``initial_positions`` with zero
velocity and no command in effect, and drops the commands not yet in effect and the states
not yet published (so nothing measured before the reset arrives after it); it responds with
success. Repeated runs (a benchmark) need no restart.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from lfd_ros.data import conversions as conv
from lfd_ros.data import quaternion
from lfd_ros.nodes.parameters import Spec, declare, in_range, one_of
from lfd_ros.nodes.qos import COMMAND_QOS

STRINGS = Parameter.Type.STRING_ARRAY
DOUBLES = Parameter.Type.DOUBLE_ARRAY

#: Longest interval one step integrates, s; the rest of a longer gap is dropped.
MAX_STEP_S = 1.0

SPECS = (
    Spec("mode", "joint", "joint (Float64MultiArray in, JointState out) | pose (TwistStamped "
         "in, PoseStamped out)", read_only=True, check=one_of("joint", "pose")),
    Spec("command_interface", "velocity", "velocity | position", read_only=True,
         check=one_of("velocity", "position")),
    Spec("joint_names", ["joint1"], "joint mode: joints, in command order", read_only=True,
         list_type=STRINGS),
    Spec("initial_positions", [], "start positions (joint: one per joint; pose: x y z qx qy "
         "qz qw); [] = zeros / identity", read_only=True, list_type=DOUBLES),
    Spec("position_lower", [], "joint mode: lower position limits ([] = none)",
         read_only=True, list_type=DOUBLES),
    Spec("position_upper", [], "joint mode: upper position limits ([] = none)",
         read_only=True, list_type=DOUBLES),
    Spec("velocity_limits", [], "joint mode: |velocity| limits ([] = none)", read_only=True,
         list_type=DOUBLES),
    Spec("command_topic", "/forward_velocity_controller/commands",
         "velocity command topic (Float64MultiArray or TwistStamped)", read_only=True),
    Spec("state_topic", "/joint_states", "state topic (JointState or PoseStamped)",
         read_only=True),
    Spec("frame_id", "base_link", "pose mode: frame of the published pose", read_only=True),
    Spec("rate_hz", 200.0, "integration and publishing rate, Hz", read_only=True,
         check=in_range(0.0, 5000.0, low_open=True)),
    Spec("noise_std", 0.0, "white noise on the published state (units of the state)",
         check=in_range(0.0, 1e3)),
    Spec("latency", 0.0, "command (actuation) latency: seconds from a command's arrival to "
         "its effect", check=in_range(0.0, 10.0)),
    Spec("command_timeout", 0.5, "velocity interface: seconds without a new command (from "
         "its effect) after which the velocity is zero; 0 = hold the last command forever",
         check=in_range(0.0, 60.0)),
    Spec("state_latency", 0.0, "state latency: seconds from measuring a state (its stamp) "
         "to publishing it", check=in_range(0.0, 10.0)),
)


class SimRobotNode(Node):
    """Kinematic robot; see the module docstring."""

    def __init__(self, node_name: str = "sim_robot", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = declare(self, SPECS, _validate)
        self._values = values
        self.mode = values["mode"]
        self.interface = values["command_interface"]
        self.joint_names = tuple(values["joint_names"])
        size = len(self.joint_names) if self.mode == "joint" else 7
        initial = np.asarray(values["initial_positions"], dtype=np.float64)
        if initial.size == 0:
            initial = np.zeros(size) if self.mode == "joint" else np.array([0, 0, 0, 0, 0, 0, 1.0])
        self._initial = initial.copy()
        #: Current true state: joint positions (J,) or pose (7,).
        self.state = initial.copy()
        #: Velocity the robot has now: joint velocities (J,) or twist (6,).
        self.velocity = np.zeros(len(self.joint_names) if self.mode == "joint" else 6)
        #: The command in effect (velocity or position target), None before the first.
        self.command: np.ndarray | None = None
        #: Velocity interface: True while the command has timed out (velocity zero).
        self.command_timed_out = False
        self.commands_received = 0
        self._effect_time = -np.inf  # monotonic s at which ``command`` took effect
        self._pending: deque[tuple[float, np.ndarray]] = deque()  # (effect time, command)
        self._outbox: deque[tuple[float, Any]] = deque()  # (measured at, message)
        self._rng = np.random.default_rng()
        self._dt = 1.0 / float(values["rate_hz"])
        self._lower = _bounds(values["position_lower"], size, -np.inf)
        self._upper = _bounds(values["position_upper"], size, np.inf)
        self._vmax = _bounds(values["velocity_limits"], size, np.inf)
        self._publisher = self.create_publisher(
            JointState if self.mode == "joint" else PoseStamped, values["state_topic"], 10)
        self._subscribe(values["command_topic"])
        self._last_step = time.monotonic()
        self.create_timer(self._dt, self._step)
        self.create_service(Trigger, "~/reset", self._on_reset)

    @property
    def target(self) -> np.ndarray | None:
        """Position interface: the target in effect (None before the first)."""
        return self.command if self.interface == "position" else None

    def _subscribe(self, topic: str) -> None:
        """The command subscription of this mode and interface."""
        if self.mode == "joint":
            self.create_subscription(Float64MultiArray, topic, self._on_joint_command,
                                     COMMAND_QOS)
        elif self.interface == "position":
            self.create_subscription(PoseStamped, topic, self._on_pose_target, COMMAND_QOS)
        else:
            self.create_subscription(TwistStamped, topic, self._on_twist, COMMAND_QOS)

    def reset(self) -> None:
        """Back to ``initial_positions``, velocity zero, no command in effect; pending
        commands and queued (unpublished) states dropped."""
        self.state = self._initial.copy()
        self.velocity = np.zeros_like(self.velocity)
        self.command = None
        self.command_timed_out = False
        self._effect_time = -np.inf
        self._pending.clear()
        self._outbox.clear()
        self._last_step = time.monotonic()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.reset()
        self.get_logger().info("reset to initial_positions")
        response.success, response.message = True, "reset to initial_positions"
        return response

    # Commands in ------------------------------------------------------------------------

    def _queue(self, command: np.ndarray) -> None:
        """Queue a valid command to take effect ``latency`` s from now (in arrival order)."""
        self.commands_received += 1
        effect = time.monotonic() + self.get_parameter("latency").value
        if self._pending:  # a latency lowered at run time does not reorder commands
            effect = max(effect, self._pending[-1][0])
        self._pending.append((effect, command))

    def _on_joint_command(self, msg: Float64MultiArray) -> None:
        command = np.asarray(msg.data, dtype=np.float64)
        if command.shape != (len(self.joint_names),) or not np.isfinite(command).all():
            self.get_logger().error(
                f"command ignored: needs {len(self.joint_names)} finite values "
                f"({', '.join(self.joint_names)}), got {command.tolist()}",
                throttle_duration_sec=1.0,
            )
            return
        self._queue(command)

    def _on_pose_target(self, msg: PoseStamped) -> None:
        target = conv.pose_to_array(msg.pose)
        if not np.isfinite(target).all() or not np.linalg.norm(target[3:]) > 0:
            self.get_logger().error("pose target ignored: NaN/inf or zero quaternion",
                                    throttle_duration_sec=1.0)
            return
        target[3:] = quaternion.normalize(target[3:])
        self._queue(target)

    def _on_twist(self, msg: TwistStamped) -> None:
        velocity = np.concatenate([conv.point_to_array(msg.twist.linear),
                                   conv.point_to_array(msg.twist.angular)])
        if not np.isfinite(velocity).all():
            self.get_logger().error("twist ignored: NaN/inf", throttle_duration_sec=1.0)
            return
        self._queue(velocity)

    # One step ---------------------------------------------------------------------------

    def _step(self) -> None:
        """Integrate the elapsed time, then measure the state and publish what is due."""
        now = time.monotonic()
        stamp = self.get_clock().now()
        start = self._interval_start(now)
        before = self.state.copy()
        self._integrate(start, now)
        self._last_step = now
        self._update_timeout(now)
        self.velocity = self._reported_velocity(before, now - start)
        self._measure(now, stamp)
        self._publish_due(now)

    def _interval_start(self, now: float) -> float:
        """Start of the interval this step integrates: the previous step, or at most
        :data:`MAX_STEP_S` before ``now``."""
        elapsed = now - self._last_step
        if elapsed <= MAX_STEP_S:
            return self._last_step
        self.get_logger().warning(
            f"{elapsed:.2f} s since the previous step: integrating the last {MAX_STEP_S} s "
            "only", throttle_duration_sec=1.0)
        return now - MAX_STEP_S

    def _integrate(self, start: float, end: float) -> None:
        """Move from ``start`` to ``end`` (monotonic s), switching commands at the effect
        time of each one that takes effect in between (earlier ones apply at ``start``)."""
        t = start
        while self._pending and self._pending[0][0] <= end:
            effect, command = self._pending.popleft()
            switch = max(effect, t)
            self._advance(t, switch)
            self.command, self._effect_time, t = command, effect, switch
        self._advance(t, end)

    def _advance(self, start: float, end: float) -> None:
        """Apply the command in effect from ``start`` to ``end`` (monotonic s)."""
        if self.command is None or end <= start:
            return
        if self.interface == "position":
            self._track(end - start)
        else:
            self._move(self._active_time(start, end))

    def _active_time(self, start: float, end: float) -> float:
        """Seconds of ``[start, end]`` before the velocity command times out."""
        timeout = self.get_parameter("command_timeout").value
        if timeout <= 0:
            return end - start
        return max(0.0, min(end, self._effect_time + timeout) - start)

    def _move(self, duration: float) -> None:
        """Velocity interface: hold the velocity command for ``duration`` s."""
        if duration <= 0 or self.command is None:
            return
        if self.mode == "joint":
            velocity = np.clip(self.command, -self._vmax, self._vmax)
            self.state = np.clip(self.state + velocity * duration, self._lower, self._upper)
        else:
            self.state[:3] += self.command[:3] * duration
            turn = quaternion.exp(0.5 * self.command[3:] * duration)
            self.state[3:] = quaternion.normalize(quaternion.multiply(turn, self.state[3:]))

    def _track(self, duration: float) -> None:
        """Position interface: move towards the target for ``duration`` s (joints within
        their velocity limits; a pose jumps to it)."""
        if self.command is None:
            return
        if self.mode == "joint":
            reach = self._vmax * duration
            step = np.clip(self.command - self.state, -reach, reach)
            self.state = np.clip(self.state + step, self._lower, self._upper)
        else:
            self.state = self.command.copy()

    def _update_timeout(self, now: float) -> None:
        """Velocity interface: enter or leave the timed-out state, logging each change."""
        timeout = self.get_parameter("command_timeout").value
        timed_out = (self.interface == "velocity" and self.command is not None
                     and timeout > 0 and now >= self._effect_time + timeout)
        if timed_out and not self.command_timed_out:
            self.get_logger().warning(
                f"no command for {timeout} s (command_timeout): velocity zero")
        elif self.command_timed_out and not timed_out:
            self.get_logger().info("commands again: velocity command in effect")
        self.command_timed_out = timed_out

    def _reported_velocity(self, before: np.ndarray, elapsed: float) -> np.ndarray:
        """The velocity the robot has now: the (limited) velocity command, or zero after a
        timeout; the position interface reports the mean over the step (joint mode)."""
        if self.interface == "position":
            if self.mode == "pose" or elapsed <= 0:
                return self.velocity
            return (self.state - before) / elapsed
        if self.command is None or self.command_timed_out:
            return np.zeros_like(self.velocity)
        if self.mode == "pose":
            return self.command.copy()
        velocity = np.clip(self.command, -self._vmax, self._vmax)
        blocked = ((self.state >= self._upper) & (velocity > 0)) | (
            (self.state <= self._lower) & (velocity < 0))
        return np.where(blocked, 0.0, velocity)

    # State out --------------------------------------------------------------------------

    def _measure(self, now: float, stamp: Time) -> None:
        """Measure the state (plus noise), stamp it and queue it for publishing."""
        noise_std = self.get_parameter("noise_std").value
        measured = self.state + (self._rng.normal(0.0, noise_std, self.state.shape)
                                 if noise_std > 0 else 0.0)
        if self.mode == "joint":
            msg = JointState(name=list(self.joint_names))
            msg.header.stamp = stamp.to_msg()
            msg.position = conv.float64_sequence(measured)
            msg.velocity = conv.float64_sequence(self.velocity)
        else:
            msg = PoseStamped()
            msg.header.stamp, msg.header.frame_id = stamp.to_msg(), self._values["frame_id"]
            measured[3:] = quaternion.normalize(measured[3:])
            conv.fill_pose(msg.pose, measured)
        self._outbox.append((now, msg))

    def _publish_due(self, now: float) -> None:
        """Publish every queued state measured at least ``state_latency`` s ago."""
        latency = self.get_parameter("state_latency").value
        while self._outbox and self._outbox[0][0] + latency <= now:
            self._publisher.publish(self._outbox.popleft()[1])


def _bounds(values: list[float], size: int, default: float) -> np.ndarray:
    return np.full(size, default) if not values else np.asarray(values, dtype=np.float64)


def _validate(values: dict[str, Any]) -> None:
    joints = len(values["joint_names"])
    if values["mode"] == "joint" and joints == 0:
        raise ValueError("joint_names: joint mode needs at least one joint")
    size = joints if values["mode"] == "joint" else 7
    for name in ("initial_positions", "position_lower", "position_upper", "velocity_limits"):
        if values[name] and len(values[name]) != size:
            raise ValueError(f"{name} needs {size} values, got {len(values[name])}")


def main(args: list[str] | None = None) -> None:
    """Executable ``sim_robot``."""
    from lfd_ros.nodes.runner import run

    run(SimRobotNode, args)
