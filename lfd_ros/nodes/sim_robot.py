"""Simulated robot: a kinematic stand-in, so everything runs without hardware.

``mode: joint`` integrates ``std_msgs/Float64MultiArray`` velocity commands (one value per
joint of ``joint_names``, like a ros2_control forward velocity controller) and publishes
``sensor_msgs/JointState`` on ``state_topic``. ``mode: pose`` integrates
``geometry_msgs/TwistStamped`` commands (linear m/s and angular rad/s in the base frame,
like MoveIt Servo's output) and publishes ``geometry_msgs/PoseStamped``:
``p ← p + v dt``, ``q ← exp(ω dt / 2) ⊗ q``.

``command_interface: position`` takes position commands instead (Float64MultiArray
positions in joint mode, like a forward position controller; PoseStamped targets in pose
mode, like a Cartesian pose controller) and moves towards them within the velocity limits.
Like a real velocity controller it holds the last command until a new one arrives.
Optional: ``noise_std`` (white noise on the published state, units of the state),
``latency`` (a command takes effect this many seconds after it arrived), position and
velocity limits per joint.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from lfd_ros import conversions as conv
from lfd_ros import quaternion
from lfd_ros.nodes.parameters import Spec, declare, in_range, one_of
from lfd_ros.nodes.qos import COMMAND_QOS

STRINGS = Parameter.Type.STRING_ARRAY
DOUBLES = Parameter.Type.DOUBLE_ARRAY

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
    Spec("noise_std", 0.0, "white noise on the published state", check=in_range(0.0, 1e3)),
    Spec("latency", 0.0, "seconds before a command takes effect", check=in_range(0.0, 10.0)),
)


class SimRobotNode(Node):
    """Kinematic robot; see the module docstring."""

    def __init__(self, node_name: str = "sim_robot", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = declare(self, SPECS, _validate)
        self._values = values
        self.mode = values["mode"]
        self.joint_names = tuple(values["joint_names"])
        size = len(self.joint_names) if self.mode == "joint" else 7
        initial = np.asarray(values["initial_positions"], dtype=np.float64)
        if initial.size == 0:
            initial = np.zeros(size) if self.mode == "joint" else np.array([0, 0, 0, 0, 0, 0, 1.0])
        #: Current true state: joint positions (J,) or pose (7,).
        self.state = initial.copy()
        self.velocity = np.zeros(len(self.joint_names) if self.mode == "joint" else 6)
        self.commands_received = 0
        self._pending: deque[tuple[float, np.ndarray]] = deque()
        self.interface = values["command_interface"]
        self.target: np.ndarray | None = None
        self._rng = np.random.default_rng()
        self._dt = 1.0 / float(values["rate_hz"])
        self._lower = _bounds(values["position_lower"], size, -np.inf)
        self._upper = _bounds(values["position_upper"], size, np.inf)
        self._vmax = _bounds(values["velocity_limits"], size, np.inf)
        if self.mode == "joint":
            self.create_subscription(Float64MultiArray, values["command_topic"],
                                     self._on_joint_command, COMMAND_QOS)
            self._publisher = self.create_publisher(JointState, values["state_topic"], 10)
        elif self.interface == "position":
            self.create_subscription(PoseStamped, values["command_topic"],
                                     self._on_pose_target, COMMAND_QOS)
            self._publisher = self.create_publisher(PoseStamped, values["state_topic"], 10)
        else:
            self.create_subscription(TwistStamped, values["command_topic"],
                                     self._on_twist, COMMAND_QOS)
            self._publisher = self.create_publisher(PoseStamped, values["state_topic"], 10)
        self.create_timer(self._dt, self._step)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _queue(self, velocity: np.ndarray) -> None:
        self.commands_received += 1
        self._pending.append((self._now() + self.get_parameter("latency").value, velocity))

    def _on_joint_command(self, msg: Float64MultiArray) -> None:
        velocity = np.asarray(msg.data, dtype=np.float64)
        if velocity.shape != (len(self.joint_names),) or not np.isfinite(velocity).all():
            self.get_logger().error(
                f"command ignored: needs {len(self.joint_names)} finite values "
                f"({', '.join(self.joint_names)}), got {velocity.tolist()}",
                throttle_duration_sec=1.0,
            )
            return
        self._queue(velocity)

    def _on_pose_target(self, msg: PoseStamped) -> None:
        target = conv.pose_to_array(msg.pose)
        if not np.isfinite(target).all():
            self.get_logger().error("pose target ignored: NaN/inf", throttle_duration_sec=1.0)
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

    def _step(self) -> None:
        now = self._now()
        while self._pending and self._pending[0][0] <= now:
            if self.interface == "position":
                self.target = self._pending.popleft()[1]
            else:
                self.velocity = self._pending.popleft()[1]
        if self.interface == "position":
            if self.target is not None:
                if self.mode == "joint":  # track the target within the velocity limits
                    self.velocity = np.clip((self.target - self.state) / self._dt,
                                            -self._vmax, self._vmax)
                    self.state = np.clip(self.state + self.velocity * self._dt,
                                         self._lower, self._upper)
                else:
                    self.state = self.target.copy()
        elif self.mode == "joint":
            velocity = np.clip(self.velocity, -self._vmax, self._vmax)
            self.state = np.clip(self.state + velocity * self._dt, self._lower, self._upper)
        else:
            self.state[:3] += self.velocity[:3] * self._dt
            turn = quaternion.exp(0.5 * self.velocity[3:] * self._dt)
            self.state[3:] = quaternion.normalize(quaternion.multiply(turn, self.state[3:]))
        self._publish()

    def _publish(self) -> None:
        noise_std = self.get_parameter("noise_std").value
        measured = self.state + (self._rng.normal(0.0, noise_std, self.state.shape)
                                 if noise_std > 0 else 0.0)
        stamp = self.get_clock().now().to_msg()
        if self.mode == "joint":
            msg = JointState(name=list(self.joint_names))
            msg.header.stamp = stamp
            msg.position = conv.float64_sequence(measured)
            msg.velocity = conv.float64_sequence(self.velocity)
        else:
            msg = PoseStamped()
            msg.header.stamp, msg.header.frame_id = stamp, self._values["frame_id"]
            measured[3:] = quaternion.normalize(measured[3:])
            conv.fill_pose(msg.pose, measured)
        self._publisher.publish(msg)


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
