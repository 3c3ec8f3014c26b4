"""Simulated robot: a kinematic (or, with effort commands, dynamic) stand-in, so
everything runs without hardware.

It behaves like real hardware where that matters for testing a controller's safety: it
stops by itself when commands stop coming, it moves by the time that really passed (a
starved process shows up as late state, not as a slower robot), and both the commands and
the state can be delayed. With ``command_interface: effort`` it is a mass–damper per joint
(or Cartesian axis) that an external force can push too: the master or the slave of the
tele-cooperative setup, with a (scripted) human's hand on it.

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
``mode: joint``, ``command_interface: effort``
    Float64MultiArray efforts (J,) in (N m or N, like a ros2_control forward effort
    controller), and on ``external_force_topic`` (default ``~/external_force``) a
    Float64MultiArray (J,) of external joint efforts (a human pushing the arm). Each joint is
    a :class:`~lfd_ros.control.mass_damper.MassDamper`, ``mass`` q̈ = u + f_ext − ``damping``
    q̇, within ``position_lower`` / ``position_upper`` (an inelastic end stop) and with its
    velocity clipped to ``velocity_limits``. JointState out: positions, velocities and, as
    ``effort``, the effort the actuators apply (the command in effect, 0 before the first
    and after a timeout; the external force is not in it).
``mode: pose``, ``command_interface: effort``
    ``geometry_msgs/WrenchStamped`` in, both as command and on ``external_force_topic``
    (base frame; the force x y z in N drives a mass–damper per axis, the torque is ignored
    and the orientation held). PoseStamped out.

Timing
------
Each step (every ``1 / rate_hz`` s, on the node's timer) integrates the time that really
elapsed since the previous step on a monotonic clock (``time.monotonic``), so the distance
travelled does not depend on the step rate or on a starved process. A gap longer than
:data:`MAX_STEP_S` (1 s: a suspended or debugged process) is integrated for its last 1 s
only (the robot counts as frozen before; logged). A command that takes effect inside the
interval applies from its effect time: the previous command is integrated up to it, the new
one from it (piecewise constant). External forces likewise, from their arrival (no
``latency``: the hand acts on the arm directly). The mass–damper steps are exact for
piecewise-constant inputs, so the motion does not depend on the step rate either. Header
stamps are the node clock (ROS time) at the step.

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
    holds its position anyway, so the timeout does not apply to it. Effort interface: the
    same for the effort (it becomes zero and the damping brings the robot to rest), and a
    stale external force counts as zero too (from its arrival; logged once each way).
``mass`` (kg, or kg m² for a joint), ``damping`` (N s/m, or N m s/rad): effort interface
    One value for every joint (axis) or one per joint (x y z in pose mode); ``mass`` > 0,
    ``damping`` ≥ 0 (0: nothing but ``velocity_limits`` and the end stops slow it down).
    The terminal velocity of an effort ``u`` is ``u / damping``.
``state_latency`` (s, measurement / network latency)
    Each state is stamped with the time it was measured and published this long later
    (a slow network or driver between the robot and the controller).
``noise_std`` (units of the state)
    White noise on the published state, never on the true state.
``position_lower``, ``position_upper``, ``velocity_limits`` (joint mode)
    Joint limits the robot never exceeds, whatever it is commanded.

``latency``, ``command_timeout``, ``state_latency``, ``noise_std``, ``mass`` and ``damping``
can be changed at run time (``ros2 param set``; a new mass or damping applies from the next
step, at the current position and velocity); out-of-range values are refused with a reason.

Reset
-----
``~/reset`` (``std_srvs/Trigger``) puts the robot back at ``initial_positions`` with zero
velocity, no command and no external force in effect, and drops the commands and forces not
yet in effect and the states not yet published (so nothing measured before the reset
arrives after it); it responds with success. Repeated runs (a benchmark) need no restart.
"""

from __future__ import annotations

import itertools
import math
import time
from collections import deque
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from lfd_ros.control.mass_damper import MassDamper, MassDamperSettings
from lfd_ros.data import conversions as conv
from lfd_ros.data import quaternion
from lfd_ros.errors import LfdError
from lfd_ros.inbound import check_multi_array, check_pose, check_twist, check_wrench
from lfd_ros.inbound.geometry import pose_vector
from lfd_ros.nodes.condition_logger import ConditionLogger
from lfd_ros.nodes.construction import destroyed_on_failure
from lfd_ros.nodes.parameters import Check, Spec, declare, in_range, one_of
from lfd_ros.nodes.qos import COMMAND_QOS

STRINGS = Parameter.Type.STRING_ARRAY
DOUBLES = Parameter.Type.DOUBLE_ARRAY

#: Longest interval one step integrates, s; the rest of a longer gap is dropped.
MAX_STEP_S = 1.0


def _each(low: float, *, low_open: bool) -> Check:
    """Check that every entry of a list is a finite number ≥ ``low`` (> with ``low_open``)."""
    sign = ">" if low_open else ">="

    def check(value: Any) -> str | None:
        ok = all(math.isfinite(v) and (v > low if low_open else v >= low) for v in value)
        return None if ok else f"must be finite and {sign} {low}, got {list(value)}"

    return check


SPECS = (
    Spec("mode", "joint", "joint (Float64MultiArray in, JointState out) | pose (TwistStamped, "
         "PoseStamped or WrenchStamped in, PoseStamped out)", read_only=True,
         check=one_of("joint", "pose")),
    Spec("command_interface", "velocity", "velocity | position | effort (a mass-damper per "
         "joint or Cartesian axis)", read_only=True, check=one_of("velocity", "position",
                                                                 "effort")),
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
         "command topic (Float64MultiArray, TwistStamped, PoseStamped or WrenchStamped)",
         read_only=True),
    Spec("external_force_topic", "~/external_force", "effort interface: external force in "
         "(joint: Float64MultiArray, one per joint; pose: WrenchStamped, force x y z)",
         read_only=True),
    Spec("state_topic", "/joint_states", "state topic (JointState or PoseStamped)",
         read_only=True),
    Spec("frame_id", "base_link", "pose mode: frame of the published pose", read_only=True),
    Spec("rate_hz", 200.0, "integration and publishing rate, Hz", read_only=True,
         check=in_range(0.0, 5000.0, low_open=True)),
    Spec("noise_std", 0.0, "white noise on the published state (units of the state)",
         check=in_range(0.0, 1e3)),
    Spec("latency", 0.0, "command (actuation) latency: seconds from a command's arrival to "
         "its effect", check=in_range(0.0, 10.0)),
    Spec("command_timeout", 0.5, "velocity (effort) interface: seconds without a new "
         "command (from its effect) after which the velocity (effort) is zero, and an external "
         "force counts as zero; 0 = hold the last command forever", check=in_range(0.0, 60.0)),
    Spec("mass", [1.0], "effort interface: mass, kg (kg m^2 for a joint), > 0: one value or "
         "one per joint (pose mode: per axis x y z)", list_type=DOUBLES,
         check=_each(0.0, low_open=True)),
    Spec("damping", [10.0], "effort interface: viscous damping, N s/m (N m s/rad), >= 0: one "
         "value or one per joint (pose mode: per axis x y z)", list_type=DOUBLES,
         check=_each(0.0, low_open=False)),
    Spec("state_latency", 0.0, "state latency: seconds from measuring a state (its stamp) "
         "to publishing it", check=in_range(0.0, 10.0)),
)


class SimRobotNode(Node):
    """Kinematic robot, or a mass–damper per joint (axis) with effort commands; see the
    module docstring."""

    @destroyed_on_failure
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
        axes = len(self.joint_names) if self.mode == "joint" else 3
        #: Effort interface: the effort the actuators apply now (J,) or force x y z (3,).
        self.effort = np.zeros(axes)
        #: Effort interface: the external force in effect (None before the first).
        self.external_force: np.ndarray | None = None
        #: Effort interface: True while the external force is stale (counts as zero).
        self.external_force_stale = False
        self.external_forces_received = 0
        self._force_time = -np.inf  # monotonic s at which ``external_force`` arrived
        self._force_pending: deque[tuple[float, np.ndarray]] = deque()  # (arrival, force)
        self._plant_key: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())
        #: Effort interface: the mass–damper (None for the other interfaces).
        self.plant: MassDamper | None = (self._make_plant(self._plant_start(), None)
                                         if self.interface == "effort" else None)
        self._publisher = self.create_publisher(
            JointState if self.mode == "joint" else PoseStamped, values["state_topic"], 10)
        self._log = ConditionLogger(self)
        self._subscribe(values["command_topic"])
        self._last_step = time.monotonic()
        self.create_timer(self._dt, self._step)
        self.create_service(Trigger, "~/reset", self._on_reset)

    @property
    def target(self) -> np.ndarray | None:
        """Position interface: the target in effect (None before the first)."""
        return self.command if self.interface == "position" else None

    def _subscribe(self, topic: str) -> None:
        """The command subscription of this mode and interface (and the external force's)."""
        force_topic = self._values["external_force_topic"]
        self._command_topic = self.resolve_topic_name(topic)
        self._force_topic = self.resolve_topic_name(force_topic)
        if self.mode == "joint":
            self.create_subscription(Float64MultiArray, topic, self._on_joint_command,
                                     COMMAND_QOS)
            if self.interface == "effort":
                self.create_subscription(Float64MultiArray, force_topic, self._on_joint_force,
                                         COMMAND_QOS)
        elif self.interface == "position":
            self.create_subscription(PoseStamped, topic, self._on_pose_target, COMMAND_QOS)
        elif self.interface == "effort":
            self.create_subscription(WrenchStamped, topic, self._on_wrench_command, COMMAND_QOS)
            self.create_subscription(WrenchStamped, force_topic, self._on_wrench_force,
                                     COMMAND_QOS)
        else:
            self.create_subscription(TwistStamped, topic, self._on_twist, COMMAND_QOS)

    # The mass–damper (effort interface) ------------------------------------------------

    def _plant_start(self) -> np.ndarray:
        """The plant's initial position: the joints, or x y z of the pose."""
        return self._initial.copy() if self.mode == "joint" else self._initial[:3].copy()

    def _plant_parameters(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``mass`` and ``damping`` as they are set now."""
        return (tuple(self.get_parameter("mass").value),
                tuple(self.get_parameter("damping").value))

    def _make_plant(self, position: np.ndarray, velocity: np.ndarray | None) -> MassDamper:
        """A mass–damper with the current ``mass`` and ``damping`` at ``position``."""
        self._plant_key = self._plant_parameters()
        mass, damping = self._plant_key
        joint = self.mode == "joint"
        settings = MassDamperSettings(
            mass=np.asarray(mass), damping=np.asarray(damping),
            lower=self._lower if joint else -math.inf, upper=self._upper if joint else math.inf)
        return MassDamper(settings, position, velocity)

    def _current_plant(self) -> MassDamper:
        """The plant, rebuilt at its position and velocity if mass or damping changed."""
        assert self.plant is not None
        if self._plant_parameters() != self._plant_key:
            self.plant = self._make_plant(self.plant.position, self.plant.velocity)
        return self.plant

    def reset(self) -> None:
        """Back to ``initial_positions``, velocity zero, no command and no external force in
        effect; pending commands and forces and queued (unpublished) states dropped."""
        self.state = self._initial.copy()
        self.velocity = np.zeros_like(self.velocity)
        self.command = None
        self.command_timed_out = False
        self._effect_time = -np.inf
        self._pending.clear()
        self.effort = np.zeros_like(self.effort)
        self.external_force = None
        self.external_force_stale = False
        self._force_time = -np.inf
        self._force_pending.clear()
        if self.plant is not None:
            self.plant = self._make_plant(self._plant_start(), None)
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

    def _refused(self, topic: str, err: LfdError) -> None:
        """A command or force message refused by the inbound checks: logged (at its
        start, once a second, at its end), the previous command stands until its
        ``command_timeout``."""
        self._log.refused(topic, err)

    def _on_joint_command(self, msg: Float64MultiArray) -> None:
        topic = self._command_topic
        try:
            command = check_multi_array(msg, topic, self.joint_names)
        except LfdError as err:
            self._refused(topic, err)
            return
        self._log.accepted(topic)
        self._queue(command)

    def _queue_force(self, force: np.ndarray) -> None:
        """Queue a valid external force to apply from now (its arrival)."""
        self.external_forces_received += 1
        self._force_pending.append((time.monotonic(), force))

    def _on_joint_force(self, msg: Float64MultiArray) -> None:
        topic = self._force_topic
        try:
            force = check_multi_array(msg, topic, self.joint_names)
        except LfdError as err:
            self._refused(topic, err)
            return
        self._log.accepted(topic)
        self._queue_force(force)

    def _on_wrench_command(self, msg: WrenchStamped) -> None:
        topic = self._command_topic
        try:
            force = check_wrench(msg.wrench, topic)[:3]
        except LfdError as err:
            self._refused(topic, err)
            return
        self._log.accepted(topic)
        self._queue(force)

    def _on_wrench_force(self, msg: WrenchStamped) -> None:
        topic = self._force_topic
        try:
            force = check_wrench(msg.wrench, topic)[:3]
        except LfdError as err:
            self._refused(topic, err)
            return
        self._log.accepted(topic)
        self._queue_force(force)

    def _on_pose_target(self, msg: PoseStamped) -> None:
        topic = self._command_topic
        try:
            target = check_pose(pose_vector(msg.pose), topic)
        except LfdError as err:
            self._refused(topic, err)
            return
        self._log.accepted(topic)
        self._queue(target)

    def _on_twist(self, msg: TwistStamped) -> None:
        topic = self._command_topic
        try:
            velocity = check_twist(msg.twist, topic)
        except LfdError as err:
            self._refused(topic, err)
            return
        self._log.accepted(topic)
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
        """Move from ``start`` to ``end`` (monotonic s), switching commands (and external
        forces) at the effect time of each one that takes effect in between (earlier ones
        apply at ``start``)."""
        t = start
        while (queue := self._next_due(end)) is not None:
            effect, value = queue.popleft()
            switch = max(effect, t)
            self._advance(t, switch)
            if queue is self._pending:
                self.command, self._effect_time = value, effect
            else:
                self.external_force, self._force_time = value, effect
            t = switch
        self._advance(t, end)

    def _next_due(self, end: float) -> deque[tuple[float, np.ndarray]] | None:
        """The queue (commands or external forces) whose next entry takes effect first, at
        or before ``end`` (commands first on a tie); None when neither has one."""
        due = [queue for queue in (self._pending, self._force_pending)
               if queue and queue[0][0] <= end]
        return min(due, key=lambda queue: queue[0][0]) if due else None

    def _advance(self, start: float, end: float) -> None:
        """Apply the command in effect from ``start`` to ``end`` (monotonic s)."""
        if end <= start:
            return
        if self.interface == "effort":
            self._push(start, end)
            return
        if self.command is None:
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
            position = self.state[:3] + self.command[:3] * duration
            turn = quaternion.exp(0.5 * self.command[3:] * duration)
            orientation = quaternion.normalize(quaternion.multiply(turn, self.state[3:]))
            finite = bool(np.isfinite(position).all() and np.isfinite(orientation).all())
            self._log.update("overflow", None if finite else (
                "twist ignored: it carries the pose beyond finite values"), "error")
            if finite:  # a twist of 1e308 m/s would leave a NaN pose: the state stays
                self.state[:3], self.state[3:] = position, orientation

    def _push(self, start: float, end: float) -> None:
        """Effort interface: step the mass–damper from ``start`` to ``end`` (monotonic s)
        with the effort and external force in effect, each zero from its timeout on (the
        interval is split there)."""
        timeout = self.get_parameter("command_timeout").value
        cuts = {start, end}
        if timeout > 0:
            cuts.update(cut for cut in (self._effect_time + timeout, self._force_time + timeout)
                        if start < cut < end)
        bounds = sorted(cuts)
        for begin, finish in itertools.pairwise(bounds):
            self._plant_step(_fresh(self.command, self._effect_time, begin, timeout),
                             _fresh(self.external_force, self._force_time, begin, timeout),
                             finish - begin)

    def _plant_step(self, effort: np.ndarray | None, force: np.ndarray | None,
                    duration: float) -> None:
        """One exact mass–damper step of ``duration`` s, then the velocity limits: the
        velocity clipped to them and the displacement to ``velocity_limits × duration``."""
        plant = self._current_plant()
        before = plant.position
        try:
            after = plant.step(effort, force, duration)
        except ValueError as err:  # overflow: the state is left as it was
            self.get_logger().error(f"mass-damper step skipped: {err}",
                                    throttle_duration_sec=1.0)
            return
        if self.mode == "joint":
            velocity = np.clip(after.velocity, -self._vmax, self._vmax)
            moved = after.position - before
            allowed = np.clip(moved, -self._vmax * duration, self._vmax * duration)
            position = np.where(allowed != moved, before + allowed, after.position)
            if (velocity != after.velocity).any() or (position != after.position).any():
                self.plant = MassDamper(plant.settings, position, velocity)
            self.state = position
        else:
            self.state[:3] = after.position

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
        """Velocity and effort interfaces: enter or leave the timed-out state (and, for
        effort, the stale external force), logging each change."""
        timeout = self.get_parameter("command_timeout").value
        timed_out = (self.interface in ("velocity", "effort") and self.command is not None
                     and timeout > 0 and now >= self._effect_time + timeout)
        what = self.interface
        if timed_out and not self.command_timed_out:
            self.get_logger().warning(
                f"no command for {timeout} s (command_timeout): {what} zero")
        elif self.command_timed_out and not timed_out:
            self.get_logger().info(f"commands again: {what} command in effect")
        self.command_timed_out = timed_out
        if self.interface != "effort":
            return
        applied = _fresh(self.command, self._effect_time, now, timeout)
        self.effort = np.zeros_like(self.effort) if applied is None else applied.copy()
        stale = (self.external_force is not None and timeout > 0
                 and now >= self._force_time + timeout)
        if stale and not self.external_force_stale:
            self.get_logger().info(
                f"no external force for {timeout} s (command_timeout): external force zero")
        elif self.external_force_stale and not stale:
            self.get_logger().info("external force again")
        self.external_force_stale = stale

    def _reported_velocity(self, before: np.ndarray, elapsed: float) -> np.ndarray:
        """The velocity the robot has now: the (limited) velocity command, or zero after a
        timeout; the position interface reports the mean over the step (joint mode), the
        effort interface the mass–damper's velocity (pose mode: angular zero)."""
        if self.plant is not None:
            velocity = self.plant.velocity
            return velocity if self.mode == "joint" else np.concatenate([velocity, np.zeros(3)])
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
            if self.interface == "effort":
                msg.effort = conv.float64_sequence(self.effort)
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


def _fresh(value: np.ndarray | None, since: float, at: float,
           timeout: float) -> np.ndarray | None:
    """``value`` (in effect since ``since``) if it has not timed out at ``at``, else None."""
    if value is None or (timeout > 0 and at >= since + timeout):
        return None
    return value


def _validate(values: dict[str, Any]) -> None:
    joints = len(values["joint_names"])
    if values["mode"] == "joint" and joints == 0:
        raise ValueError("joint_names: joint mode needs at least one joint")
    size = joints if values["mode"] == "joint" else 7
    for name in ("initial_positions", "position_lower", "position_upper", "velocity_limits"):
        if values[name] and len(values[name]) != size:
            raise ValueError(f"{name} needs {size} values, got {len(values[name])}")
    axes, per = (joints, "per joint") if values["mode"] == "joint" else (3, "per axis x y z")
    for name in ("mass", "damping"):
        if len(values[name]) not in (1, axes):
            raise ValueError(f"{name} needs one value or one {per} ({axes}), got "
                             f"{len(values[name])}")
    if values["command_interface"] == "effort" and values["mode"] == "joint":
        _check_start_within_limits(values, joints)


def _check_start_within_limits(values: dict[str, Any], joints: int) -> None:
    """Effort interface: ``position_lower`` ≤ ``position_upper``, and the start between."""
    lower = _bounds(values["position_lower"], joints, -np.inf)
    upper = _bounds(values["position_upper"], joints, np.inf)
    start = _bounds(values["initial_positions"], joints, 0.0)
    for i in range(joints):
        if lower[i] > upper[i]:
            raise ValueError(f"position_lower[{i}] = {lower[i]} > position_upper[{i}] = "
                             f"{upper[i]}")
        if not lower[i] <= start[i] <= upper[i]:
            raise ValueError(f"initial_positions[{i}] = {start[i]} is outside position_lower / "
                             f"position_upper [{lower[i]}, {upper[i]}] (effort interface)")


def main(args: list[str] | None = None) -> None:
    """Executable ``sim_robot``."""
    from lfd_ros.nodes.runner import run

    run(SimRobotNode, args)
