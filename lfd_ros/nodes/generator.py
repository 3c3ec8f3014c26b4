"""Generator node: runs a motion model at a fixed rate from the robot's measured state and
publishes commands that ros2_control, MoveIt Servo or Cartesian controllers accept.

Each tick (``rate_hz``, default 100, up to 1000): take the newest state, and hand it to
the ROS-free control step (:class:`lfd_ros.control.ControlStep`: the state's age, its
prediction over the delay from the commands already sent, the delay-bounded tracking
gain and slow-down, the model step — SEDS/GMR ``ẋ = f(x − x*)``; DMP phase-driven with
phase stopping, its reference velocity plus ``tracking_gain`` times the tracking error —
and the safety layer, :mod:`lfd_ros.control.safety`); publish. Within the goal tolerance it
publishes zero once, sets ``~/motion_done`` and stops. Every tick is guarded: whatever
fails (a malformed message, a model error), zero is published, the cause is logged and
the node keeps running.

Inputs: the model (``model_topic``, a ``std_msgs/String`` with the model JSON, latched;
or ``model_file``), the state (``state_source``: ``joint_state`` — ``sensor_msgs/JointState``
by joint name; ``pose`` — ``geometry_msgs/PoseStamped``; ``tf`` — ``base_frame`` →
``tip_frame``), a goal override ``~/goal`` (``std_msgs/Float64MultiArray``, one value per
model dimension), and ``~/start`` / ``~/stop`` (``std_srvs/Trigger``).

Outputs (``outputs``, one or more):

======================  ==========================================  ==========================
name                    message, topic parameter                    for
======================  ==========================================  ==========================
``velocity_commands``   Float64MultiArray, ``command_topic``        ros2_control velocity
                        (values in ``controller_joints`` order,     controllers
                        0 for joints the model lacks)
``position_commands``   Float64MultiArray, ``position_command_``    ros2_control position
                        ``topic``                                   controllers
``twist``               TwistStamped, ``twist_topic``               MoveIt Servo
``pose``                PoseStamped, ``pose_topic``                 cartesian_controllers
``joint_state``         JointState, ``joint_state_topic``           a desired-state monitor
======================  ==========================================  ==========================

Safety: no NaN or inf is ever published (zero instead, logged); a watchdog commands zero
while the state is older than ``state_timeout`` or the loop itself stalled longer; zero
on stop and on shutdown (never depending on the state); a model is refused, with the
reason, and the previous one kept, when its dimension names do not match the state, its
goal is outside the workspace bounds, or its dry run (start and a few ticks on a copy)
fails or produces NaN/inf; a goal on ``~/goal`` outside the bounds is refused; a new
model takes over from the current state and command (hot swap) within the acceleration
limit. Cartesian velocities (x, y, z) are limited as a speed (norm), not per axis.
Also published: ``~/path`` (``nav_msgs/Path`` preview of the planned
motion, for models with x/y/z dimensions) and ``/diagnostics`` (achieved rate and tick
time statistics, once a second).
"""

from __future__ import annotations

import functools
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Path
from numpy.typing import NDArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, String
from std_srvs.srv import Trigger

from lfd_ros.control.model_check import ModelCheckError, check_goal, dry_run, model_starts
from lfd_ros.control.prediction import measurement_time
from lfd_ros.control.safety import SafetyFilter, SafetyLimits
from lfd_ros.control.step import ControlOutput, ControlSettings, ControlStep, StateSample
from lfd_ros.data import conversions as conv
from lfd_ros.data import quaternion
from lfd_ros.errors import LfdError
from lfd_ros.evaluation.rollout import reproduce
from lfd_ros.models.base import MotionModel
from lfd_ros.models.serialization import load_model, model_from_json
from lfd_ros.nodes.parameters import Spec, current_values, declare, in_range, one_of, subset_of
from lfd_ros.nodes.qos import COMMAND_QOS, MODEL_QOS, STATE_QOS
from lfd_ros.nodes.tf_listener import TransformListener

FloatArray = NDArray[np.float64]
OUTPUTS = ("velocity_commands", "position_commands", "twist", "pose", "joint_state")
STATE_SOURCES = ("joint_state", "pose", "tf")
STRINGS = Parameter.Type.STRING_ARRAY
DOUBLES = Parameter.Type.DOUBLE_ARRAY
#: A header stamp more than this far behind its arrival (s) is taken as another clock's.
STAMP_MAX_LAG = 1.0

SPECS = (
    Spec("rate_hz", 100.0, "control rate, Hz", read_only=True,
         check=in_range(0.0, 1000.0, low_open=True)),
    Spec("model_topic", "/learner/model", "std_msgs/String topic carrying the model JSON",
         read_only=True),
    Spec("model_file", "", "model JSON file to load at start ('' = wait for model_topic)",
         read_only=True),
    Spec("state_source", "joint_state", "joint_state | pose | tf", read_only=True,
         check=one_of(*STATE_SOURCES)),
    Spec("state_topic", "/joint_states", "JointState or PoseStamped topic of the robot state",
         read_only=True),
    Spec("base_frame", "base_link", "state_source tf: frame the pose is expressed in",
         read_only=True),
    Spec("tip_frame", "tool0", "state_source tf: frame whose pose is the state",
         read_only=True),
    Spec("outputs", ["velocity_commands"], "one or more of " + ", ".join(OUTPUTS),
         read_only=True, check=subset_of(*OUTPUTS), list_type=STRINGS),
    Spec("command_topic", "/forward_velocity_controller/commands",
         "velocity_commands: Float64MultiArray topic", read_only=True),
    Spec("position_command_topic", "/forward_position_controller/commands",
         "position_commands: Float64MultiArray topic", read_only=True),
    Spec("controller_joints", [], "joint order of the controller ([] = the model's order)",
         read_only=True, list_type=STRINGS),
    Spec("twist_topic", "/servo_node/delta_twist_cmds", "twist: TwistStamped topic",
         read_only=True),
    Spec("twist_frame", "base_link", "twist: frame_id of the twist", read_only=True),
    Spec("pose_topic", "~/target_pose", "pose: PoseStamped topic of the reference pose",
         read_only=True),
    Spec("pose_frame", "base_link", "pose: frame_id of the reference pose", read_only=True),
    Spec("joint_state_topic", "~/desired_joint_states", "joint_state: desired-state topic",
         read_only=True),
    Spec("autostart", True, "start moving as soon as a model and a state are there"),
    Spec("state_timeout", 0.1, "watchdog: command zero when the state is older, s",
         check=in_range(0.0, 60.0, low_open=True)),
    Spec("max_velocity", [0.5], "speed limit, units/s (one value for all dimensions or one "
         "per dimension; x, y, z limited as a norm; [] = none)", list_type=DOUBLES),
    Spec("max_acceleration", [2.0], "command change limit, units/s² (one value or one per "
         "dimension; [] = none)", list_type=DOUBLES),
    Spec("workspace_lower", [], "lower workspace bound per dimension ([] = none)",
         list_type=DOUBLES),
    Spec("workspace_upper", [], "upper workspace bound per dimension ([] = none)",
         list_type=DOUBLES),
    Spec("speed_scaling", 1.0, "speed override in [0, 1]", check=in_range(0.0, 1.0)),
    Spec("tracking_gain", 5.0, "trajectory models (DMP): v = v_ref + gain (y_ref - y), 1/s",
         check=in_range(0.0, 1e4)),
    Spec("actuation_delay", 0.0, "known delay from a command to the robot moving with it, "
         "s (added to the measured state age)", check=in_range(0.0, 10.0)),
    Spec("delay_compensation", True, "predict the state over its delay, bound the gain by "
         "the delay and slow down as it grows (false: the plain law on the newest state)"),
)


def _limits(values: dict[str, Any],
            norm_groups: tuple[tuple[int, ...], ...] = ()) -> SafetyLimits:
    def vector(name: str) -> list[float] | None:
        return list(values[name]) or None

    return SafetyLimits(
        max_velocity=vector("max_velocity"),
        max_acceleration=vector("max_acceleration"),
        workspace_lower=vector("workspace_lower"),
        workspace_upper=vector("workspace_upper"),
        speed_scale=float(values["speed_scaling"]),
        norm_groups=norm_groups,
    )


def _norm_groups(names: tuple[str, ...]) -> tuple[tuple[int, ...], ...]:
    """Index groups limited as a norm: the Cartesian position x, y, z (two or more of
    them) and the quaternion rates of a pose model."""
    groups = []
    for members in (("x", "y", "z"), conv.QUATERNION_NAMES):
        group = tuple(names.index(n) for n in members if n in names)
        if len(group) > 1:
            groups.append(group)
    return tuple(groups)


def _validate(values: dict[str, Any]) -> None:
    """Refuse limits that cannot hold for any model (non-positive, crossed bounds)."""
    sizes = [len(values[name]) for name in
             ("max_velocity", "max_acceleration", "workspace_lower", "workspace_upper")]
    SafetyFilter(_limits(values), max([1, *sizes]))
    lower, upper = values["workspace_lower"], values["workspace_upper"]
    if lower and upper and len(lower) != len(upper):
        raise ValueError("workspace_lower and workspace_upper need the same length")


def _guarded(callback: Callable[..., None]) -> Callable[..., None]:
    """An input callback that logs any failure and keeps the node on its last good state
    (a message that breaks a callback must not end the node)."""

    @functools.wraps(callback)
    def guarded(self: GeneratorNode, *args: Any) -> None:
        try:
            callback(self, *args)
        except Exception as err:
            self.get_logger().error(f"{callback.__name__.lstrip('_')}: {type(err).__name__}: "
                                    f"{err}; keeping the last good state")

    return guarded


class TickStatistics:
    """Tick start times and compute durations over the last ``window`` ticks."""

    def __init__(self, window: int) -> None:
        self.starts: deque[float] = deque(maxlen=window)
        #: Compute time: state → model → safety → command vector, s.
        self.durations: deque[float] = deque(maxlen=window)
        #: Whole tick, with building and publishing the messages, s.
        self.totals: deque[float] = deque(maxlen=window)
        #: Age of the state when its command was published: arrival → publish, s.
        self.latencies: deque[float] = deque(maxlen=window)
        #: Feedback delay the control step measured (state age + actuation delay), s.
        self.delays: deque[float] = deque(maxlen=window)
        #: Speed factor the control step ran at, in (0, 1].
        self.speeds: deque[float] = deque(maxlen=window)

    def add(self, start: float, compute: float, total: float, latency: float,
            delay: float = 0.0, speed: float = 1.0) -> None:
        """Record a tick that started at ``start`` (s, monotonic), computed its command in
        ``compute`` s, finished publishing after ``total`` s, ``latency`` s after its state
        arrived, with feedback delay ``delay`` s and speed factor ``speed``."""
        self.starts.append(start)
        self.durations.append(compute)
        self.totals.append(total)
        self.latencies.append(latency)
        self.delays.append(delay)
        self.speeds.append(speed)

    def achieved_rate(self) -> float:
        """Ticks per second over the window (0 before two ticks)."""
        if len(self.starts) < 2:
            return 0.0
        return (len(self.starts) - 1) / (self.starts[-1] - self.starts[0])

    def percentiles(self, which: str = "durations") -> tuple[float, float, float]:
        """p50, p99 and max of the tick compute time (or ``"totals"``, ``"latencies"``,
        ``"delays"``, ``"speeds"``), s."""
        samples = getattr(self, which)
        if not samples:
            return 0.0, 0.0, 0.0
        values = np.fromiter(samples, dtype=np.float64)
        p50, p99 = np.percentile(values, [50, 99])
        return float(p50), float(p99), float(values.max())


class GeneratorNode(Node):
    """Runs a :class:`~lfd_ros.models.base.MotionModel`; see the module docstring."""

    def __init__(self, node_name: str = "generator", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = declare(self, SPECS, _validate)
        self._values = values
        self._cache_tick_parameters()
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.rate_hz = float(values["rate_hz"])
        self.period = 1.0 / self.rate_hz
        self.model: MotionModel | None = None
        self._control: ControlStep | None = None
        self._state_message: Any = None
        self._state_received_at = -np.inf  # monotonic arrival of the newest state, s
        self._state_measured_at = -np.inf  # monotonic time it was measured, s
        self._extract: Any = None  # message -> state vector (D,) for the current model
        self._pose_slots: list[int] = []  # where each model dimension goes in a (7,) pose
        self._pose_slots_for: tuple[str, ...] = ()
        #: "idle" (autostart may begin), "running", "done" (goal reached) or "stopped"
        #: (by ~/stop: only ~/start moves again).
        self.mode = "idle"
        #: Why the last tick commanded zero while running ("" while moving).
        self.hold_reason = ""
        self.watchdog_active = False
        self.nonfinite_count = 0
        #: Ticks that failed and were turned into a zero command (any exception).
        self.failed_ticks = 0
        self._last_refusal = ""
        self._hold_status = ""
        self._state_problem = ""  # why the newest state message was refused ("" if not)
        self._statistics = TickStatistics(window=max(10, int(5 * self.rate_hz)))
        self._outputs = tuple(values["outputs"])
        self._controller_joints = tuple(values["controller_joints"])
        self._create_io(values)
        self._timer: Any = self.create_timer(self.period, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        if values["model_file"]:
            model = load_model(values["model_file"])  # a bad file stops the node at start
            if not self._accept_model(model, f"file {values['model_file']}"):
                raise LfdError(f"model_file {values['model_file']}: {self._last_refusal}")

    # ------------------------------------------------------------------ set-up

    def _create_io(self, values: dict[str, Any]) -> None:
        source = values["state_source"]
        self._tf: TransformListener | None = None
        self._state_reader: Node | None = None
        if source in ("joint_state", "pose"):
            # The state is *taken* at tick time from a subscription of a helper node that no
            # executor spins: no callback per state message competes with the control timer
            # (at 1 kHz state that halves the period jitter), and every tick uses the newest
            # sample (depth 1).
            self._state_reader = rclpy.create_node(
                f"{self.get_name()}_state_reader", namespace=self.get_namespace(),
                context=self.context, start_parameter_services=False)
            kind = JointState if source == "joint_state" else PoseStamped
            self._state_subscription = self._state_reader.create_subscription(
                kind, values["state_topic"], self._on_state, STATE_QOS)
        else:
            self._tf = TransformListener(self)
        self.create_subscription(String, values["model_topic"], self._on_model, MODEL_QOS)
        self.create_subscription(Float64MultiArray, "~/goal", self._on_goal, 10)
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/stop", self._on_stop)
        self._outputs_publishers: dict[str, Any] = {}
        topics = {
            "velocity_commands": (Float64MultiArray, values["command_topic"]),
            "position_commands": (Float64MultiArray, values["position_command_topic"]),
            "twist": (TwistStamped, values["twist_topic"]),
            "pose": (PoseStamped, values["pose_topic"]),
            "joint_state": (JointState, values["joint_state_topic"]),
        }
        for output in self._outputs:
            kind, topic = topics[output]
            self._outputs_publishers[output] = self.create_publisher(kind, topic, COMMAND_QOS)
        self._velocity_message = Float64MultiArray()
        self._twist_message = TwistStamped()
        self._twist_message.header.frame_id = values["twist_frame"]
        self._stamped = bool({"twist", "pose", "joint_state"} & set(self._outputs))
        self._pose_frame = values["pose_frame"]
        self._done_publisher = self.create_publisher(Bool, "~/motion_done", MODEL_QOS)
        self._path_publisher = self.create_publisher(Path, "~/path", MODEL_QOS)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def _cache_tick_parameters(self) -> None:
        """Plain attributes for what the tick reads (no dict look-ups in the hot path)."""
        self._state_timeout = float(self._values["state_timeout"])
        self._from_tf = self._values["state_source"] == "tf"

    def _control_settings(self) -> ControlSettings:
        values = self._values
        return ControlSettings(
            period=self.period, state_timeout=float(values["state_timeout"]),
            tracking_gain=float(values["tracking_gain"]),
            actuation_delay=float(values["actuation_delay"]),
            delay_compensation=bool(values["delay_compensation"]))

    def _safety_for(self, names: tuple[str, ...]) -> SafetyFilter:
        return SafetyFilter(_limits(self._values, _norm_groups(names)), len(names))

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        self._values = current_values(self, SPECS)
        self._cache_tick_parameters()
        control = self._control
        if control is not None:
            safety = self._safety_for(tuple(control.model.names_))
            safety.reset(control.safety.last_command)
            control.swap(control.model, safety)
            control.configure(self._control_settings())

    # ------------------------------------------------------------------ inputs

    def _on_state(self, msg: Any, received_at: float | None = None,
                  stamp_lag: float | None = None) -> None:
        """A new state sample (``received_at``: time.monotonic() of its arrival;
        ``stamp_lag``: arrival wall time minus its header stamp, s, if it has one)."""
        self._state_message = msg
        self._state_received_at = time.monotonic() if received_at is None else received_at
        self._state_measured_at = measurement_time(self._state_received_at, stamp_lag,
                                                   STAMP_MAX_LAG)

    def _poll_state(self) -> None:
        """Take the newest state message waiting in the state subscription, if any."""
        if self._state_reader is None:
            return
        subscription = self._state_subscription
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if taken is not None:
            msg, info = taken
            received_wall = info["received_timestamp"] * 1e-9
            age = max(time.time() - received_wall, 0.0)
            stamp = msg.header.stamp
            stamp_lag = (received_wall - (stamp.sec + stamp.nanosec * 1e-9)
                         if stamp.sec or stamp.nanosec else None)
            self._on_state(msg, time.monotonic() - age, stamp_lag)

    def destroy_node(self) -> None:
        """Destroy the node and its state reader."""
        if self._state_reader is not None:
            self._state_reader.destroy_node()
            self._state_reader = None
        super().destroy_node()

    def _state_names(self) -> tuple[str, ...] | None:
        """Dimension names the state input offers, when known."""
        self._poll_state()
        if self._values["state_source"] == "joint_state":
            return None if self._state_message is None else tuple(self._state_message.name)
        return conv.POSE_NAMES

    def _extractor(self, names: tuple[str, ...]) -> Any:
        source = self._values["state_source"]
        if source == "joint_state":
            select = conv.JointStateSelector(names, self._values["state_topic"])
            return lambda msg: select(msg)[0]
        index: Any = conv.pose_index(names, f"state_source {source}")
        if index == list(range(index[0], index[-1] + 1)):
            index = slice(index[0], index[-1] + 1)  # a view, e.g. x, y → [0:2]
        if source == "pose":
            return lambda msg: conv.pose_to_array(msg.pose)[index]  # (D,) of the 7 pose values
        assert self._tf is not None
        tf, base, tip = self._tf, self._values["base_frame"], self._values["tip_frame"]
        return lambda _msg: tf.lookup(base, tip)[index]

    def _check_outputs(self, names: tuple[str, ...]) -> None:
        if "position_commands" in self._outputs and self._controller_joints:
            missing = [j for j in self._controller_joints if j not in names]
            if missing:
                raise LfdError(f"controller joints {missing} are not dimensions of the model")
        if {"twist", "pose"} & set(self._outputs):
            conv.pose_index(names, "outputs twist/pose")

    def _accept_model(self, model: MotionModel, origin: str) -> bool:
        names = tuple(model.names_)
        try:
            available = self._state_names()
            if available is not None and not set(names) <= set(available):
                missing = sorted(set(names) - set(available))
                raise LfdError(
                    f"model dimensions {missing} are not in the state ({', '.join(available)})"
                )
            self._check_outputs(names)
            extract = self._extractor(names)
            safety = self._safety_for(names)
            check_goal(model.goal, names, safety.lower, safety.upper, what="model goal")
            state = self._read_state(extract)
            dry_run(model, model_starts(model, state), self.period)
        except (LfdError, ValueError) as err:
            self._last_refusal = str(err)
            self.get_logger().error(f"rejected the model from {origin}: {err}; keeping the "
                                    f"{'previous one' if self.model else 'no model'}")
            return False
        previous = self._control
        if previous is not None and previous.model.names_ == model.names_:
            safety.reset(previous.safety.last_command)  # hot swap: continue from the last command
            previous.swap(model, safety)
            control = previous
        else:
            if previous is not None:
                self._publish_zero()  # other dimensions: stop the old ones first
            control = ControlStep(model, safety, self._control_settings())
        quaternion_index = (
            [names.index(q) for q in conv.QUATERNION_NAMES]
            if set(conv.QUATERNION_NAMES) <= set(names) else None
        )
        control.quaternion = quaternion_index
        self.model, self._extract, self._control = model, extract, control
        if set(names) <= set(conv.POSE_NAMES):
            self._pose_slots, self._pose_slots_for = conv.pose_index(names), names
        self.get_logger().info(f"model {type(model).__name__} {list(names)} from {origin}")
        if self.mode == "running":
            sample = self._sample()
            if sample is not None:
                control.begin(sample, time.monotonic())
                self._publish_preview(sample.position)
        elif self.mode == "done":
            self.mode = "idle"
        return True

    @_guarded
    def _on_model(self, msg: String) -> None:
        try:
            model = model_from_json(msg.data, f"topic {self._values['model_topic']}")
        except (LfdError, ValueError) as err:
            self.get_logger().error(f"rejected a model: {err}")
            return
        self._accept_model(model, f"topic {self._values['model_topic']}")

    @_guarded
    def _on_goal(self, msg: Float64MultiArray) -> None:
        if self.model is None or self._control is None:
            self.get_logger().error("goal ignored: no model yet")
            return
        names, safety = tuple(self.model.names_), self._control.safety
        try:
            check_goal(msg.data, names, safety.lower, safety.upper, what="~/goal")
        except ModelCheckError as err:
            self.get_logger().error(f"goal refused: {err}")
            return
        self.model.set_goal(np.asarray(msg.data, dtype=np.float64))
        if self.mode == "done":
            self.mode = "idle"
        sample = self._sample()
        if sample is not None and self.mode == "running":
            self._publish_preview(sample.position)

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            response.success, response.message = self._begin()
        except Exception as err:  # e.g. a model that cannot start from this state
            self.get_logger().error(f"~/start failed: {type(err).__name__}: {err}")
            self._publish_zero()
            response.success, response.message = False, f"{type(err).__name__}: {err}"
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.stop()
        response.success, response.message = True, "stopped; zero commanded"
        return response

    # ------------------------------------------------------------------ running

    def _read_state(self, extract: Any = None) -> FloatArray | None:
        """The newest state vector for the current model (or for ``extract``), fresh or
        not; None if there is none or it is malformed (logged, throttled)."""
        extract = self._extract if extract is None else extract
        if extract is None:
            return None
        self._poll_state()
        if self._from_tf:
            assert self._tf is not None
            self._state_received_at = self._state_measured_at = self._tf.received_at
        elif self._state_message is None:
            return None
        try:
            position = np.asarray(extract(self._state_message), dtype=np.float64)
        except LfdError as err:
            self._state_problem = f"robot state refused: {err}"
            self.get_logger().error(self._state_problem, throttle_duration_sec=1.0)
            return None
        self._state_problem = ""
        return position

    def _sample(self) -> StateSample | None:
        """The newest state as a :class:`StateSample` (any age), or None."""
        position = self._read_state()
        return None if position is None else StateSample(position, self._state_measured_at)

    def _begin(self) -> tuple[bool, str]:
        if self.model is None or self._control is None:
            return False, "no model yet"
        sample = self._sample()
        now = time.monotonic()
        if (sample is None or now - sample.time > self._state_timeout
                or not np.isfinite(sample.position).all()):
            return False, "no fresh, finite robot state yet"
        self._control.begin(sample, now)
        self.mode = "running"
        self._done_publisher.publish(Bool(data=False))
        self._publish_preview(sample.position)
        return True, "started"

    def stop(self) -> None:
        """Stop the motion and command zero; only ``~/start`` moves again."""
        self.mode = "stopped"
        self._publish_zero()

    def detach_control_timer(self) -> Callable[[], None]:
        """Remove the node's control timer and return the tick callback, for a
        :class:`~lfd_ros.nodes.deadline.DeadlineLoop` to call every ``self.period`` s (what
        the ``generator`` executable does: its ticks then keep to absolute deadlines)."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        return self._tick

    def on_shutdown(self) -> None:
        """Command zero before the node goes away (called by the executable)."""
        self._publish_zero()

    def _tick(self) -> None:
        """One guarded control tick: whatever fails, zero is published and the cause
        logged; the node keeps running."""
        try:
            self._control_tick()
        except Exception as err:  # the loop must survive anything
            self.failed_ticks += 1
            self.get_logger().error(f"control tick failed ({type(err).__name__}: {err}): "
                                    f"commanding zero", throttle_duration_sec=1.0)
            self._publish_zero()

    def _control_tick(self) -> None:
        started = time.perf_counter()
        now = time.monotonic()
        if self.model is None or self._control is None:
            return
        if self.mode != "running":
            if not (self.mode == "idle" and self._values["autostart"] and self._begin()[0]):
                return
        output = self._control.tick(self._sample(), now)
        self._report(output)
        computed = time.perf_counter()
        if output.status != "moving":  # the control step has commanded zero already
            self._publish_hold(output.command)
            if output.status == "done":
                self.mode = "done"
                self._done_publisher.publish(Bool(data=True))
                self.get_logger().info("motion done: goal reached")
        else:
            assert output.state is not None and output.reference is not None
            self._publish(output.state, output.reference, output.command)
        finished = time.perf_counter()
        self._statistics.add(now, computed - started, finished - started,
                             now + (finished - started) - self._state_received_at,
                             output.delay, output.speed)

    def _report(self, output: ControlOutput) -> None:
        """Log each change between moving and holding zero (with the reason), count NaN/inf."""
        status = output.status
        if status in ("moving", "done"):
            if self.watchdog_active:
                self.get_logger().info("moving again")
            self.watchdog_active, self.hold_reason = False, ""
            return
        if "NaN/inf" in output.reason:
            self.nonfinite_count += 1
        reason = output.reason
        if status == "stale" and self._state_problem:
            reason = self._state_problem  # a malformed message, not a timing problem
        if not self.watchdog_active or status != self._hold_status:
            self.get_logger().warning(f"{reason}: commanding zero")
        elif "NaN/inf" in reason or status == "error":
            self.get_logger().error(f"{reason}: commanding zero", throttle_duration_sec=1.0)
        self.watchdog_active, self.hold_reason, self._hold_status = True, reason, status

    # ------------------------------------------------------------------ outputs

    def _publish_zero(self) -> None:
        """Zero velocity on every velocity-type output; position-type outputs hold the last
        good state. Never reads the state, never raises."""
        if self.model is None:
            return
        try:
            zero = (self._control.stop(time.monotonic()) if self._control is not None
                    else np.zeros(self.model.n_dims))
        except Exception:  # a zero must go out whatever the control step's state
            zero = np.zeros(self.model.n_dims)
        self._publish_hold(zero)

    def _publish_hold(self, zero: FloatArray) -> None:
        """Publish the zero ``zero`` (D,): position-type outputs hold the last good state
        (silent before there is one). Never raises."""
        assert self.model is not None
        hold = self._control.last_state if self._control is not None else None
        try:
            self._publish(hold, hold, zero, velocity_only=hold is None)
        except Exception as err:  # a zero that cannot be sent must not end the node
            self.get_logger().error(f"could not publish zero: {type(err).__name__}: {err}",
                                    throttle_duration_sec=1.0)

    def _publish(
        self,
        state: FloatArray | None,
        reference: FloatArray | None,
        command: FloatArray,
        velocity_only: bool = False,
    ) -> None:
        assert self.model is not None
        names = self.model.names_
        stamp = self.get_clock().now().to_msg() if self._stamped else None
        for output, publisher in self._outputs_publishers.items():
            if output == "velocity_commands":
                message = self._velocity_message  # reused: publish() serialises at once
                message.data = conv.float64_sequence(self._in_controller_order(names, command))
                publisher.publish(message)
            elif output == "twist":
                publisher.publish(self._twist(names, reference, command, stamp))
            elif velocity_only or reference is None:
                continue  # no valid reference to hold: position-type outputs stay silent
            elif output == "position_commands":
                publisher.publish(Float64MultiArray(data=conv.float64_sequence(
                    self._in_controller_order(names, reference))))
            elif output == "pose":
                msg = PoseStamped()
                msg.header.stamp, msg.header.frame_id = stamp, self._pose_frame
                conv.fill_pose(msg.pose, self._pose_vector(names, reference))
                publisher.publish(msg)
            else:
                msg = JointState(name=list(names))
                msg.header.stamp = stamp
                msg.position = conv.float64_sequence(reference)
                msg.velocity = conv.float64_sequence(command)
                publisher.publish(msg)

    def _in_controller_order(self, names: tuple[str, ...], values: FloatArray) -> FloatArray:
        if not self._controller_joints or self._controller_joints == names:
            return values
        lookup = dict(zip(names, values))
        return np.array([lookup.get(joint, 0.0) for joint in self._controller_joints])

    def _pose_vector(self, names: tuple[str, ...], values: FloatArray) -> FloatArray:
        """The model's values placed in a (7,) pose (0 position, identity orientation
        for dimensions the model lacks)."""
        slots = self._pose_slots if names == self._pose_slots_for else conv.pose_index(names)
        pose = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
        pose[slots] = values
        return pose

    def _twist(
        self, names: tuple[str, ...], reference: FloatArray | None, command: FloatArray,
        stamp: Any,
    ) -> TwistStamped:
        """Linear part from x, y, z; angular ``ω = 2 q̇ ⊗ q̄`` at the reference orientation.
        One message, refilled every tick (``publish`` serialises it at once)."""
        msg = self._twist_message
        msg.header.stamp = stamp
        rates = np.zeros(7)
        rates[self._pose_slots] = command
        conv.fill_vector3(msg.twist.linear, rates[:3])
        if reference is not None and self._control is not None \
                and self._control.quaternion is not None:
            q = self._pose_vector(names, reference)[3:]
            omega = 2.0 * quaternion.multiply(rates[3:], quaternion.conjugate(q))[:3]
            conv.fill_vector3(msg.twist.angular, omega)  # ω = 2 q̇ ⊗ q̄ (base frame)
        return msg

    def _publish_preview(self, state: FloatArray) -> None:
        if self.model is None or not {"x", "y"} <= set(self.model.names_):
            return
        _, path, _ = reproduce(self.model, state, max(self.period, 0.02), max_duration=30.0)
        msg = Path()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self._pose_frame
        for position in path[:: max(1, len(path) // 500)]:
            pose = PoseStamped()
            pose.header.frame_id = self._pose_frame
            conv.fill_pose(pose.pose, self._pose_vector(self.model.names_, position))
            msg.poses.append(pose)
        self._path_publisher.publish(msg)

    def statistics(self) -> dict[str, float]:
        """Over the last 5 s: achieved rate (Hz), tick compute time p50/p99/max (state →
        command vector, s), whole tick with publishing p50/p99 (s)."""
        p50, p99, worst = self._statistics.percentiles()
        total_p50, total_p99, _ = self._statistics.percentiles("totals")
        delay_p50, delay_p99, _ = self._statistics.percentiles("delays")
        speeds = self._statistics.speeds
        return {"achieved_rate_hz": self._statistics.achieved_rate(), "tick_p50_s": p50,
                "tick_p99_s": p99, "tick_max_s": worst, "tick_total_p50_s": total_p50,
                "tick_total_p99_s": total_p99, "delay_p50_s": delay_p50,
                "delay_p99_s": delay_p99, "speed_factor": speeds[-1] if speeds else 1.0}

    def _publish_diagnostics(self) -> None:
        stats = self.statistics()
        status = DiagnosticStatus(name=f"lfd_ros: {self.get_fully_qualified_name()}",
                                  hardware_id="lfd_ros")
        if self.nonfinite_count:
            status.level, status.message = DiagnosticStatus.ERROR, "NaN/inf rejected"
        elif self.watchdog_active:
            status.level, status.message = DiagnosticStatus.WARN, self.hold_reason
        else:
            status.level, status.message = DiagnosticStatus.OK, self.mode
        status.values = [
            KeyValue(key="achieved_rate_hz", value=f"{stats['achieved_rate_hz']:.1f}"),
            KeyValue(key="target_rate_hz", value=f"{self.rate_hz:.1f}"),
            KeyValue(key="tick_p50_us", value=f"{stats['tick_p50_s'] * 1e6:.1f}"),
            KeyValue(key="tick_p99_us", value=f"{stats['tick_p99_s'] * 1e6:.1f}"),
            KeyValue(key="tick_max_us", value=f"{stats['tick_max_s'] * 1e6:.1f}"),
            KeyValue(key="tick_with_publish_p99_us",
                     value=f"{stats['tick_total_p99_s'] * 1e6:.1f}"),
            KeyValue(key="delay_p50_ms", value=f"{stats['delay_p50_s'] * 1e3:.1f}"),
            KeyValue(key="delay_p99_ms", value=f"{stats['delay_p99_s'] * 1e3:.1f}"),
            KeyValue(key="speed_factor", value=f"{stats['speed_factor']:.2f}"),
            KeyValue(key="failed_ticks", value=str(self.failed_ticks)),
            KeyValue(key="model", value=type(self.model).__name__ if self.model else "none"),
            KeyValue(key="nonfinite_rejected", value=str(self.nonfinite_count)),
        ]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)


def main(args: list[str] | None = None) -> None:
    """Executable ``generator``."""
    from lfd_ros.nodes.runner import run

    run(GeneratorNode, args, deadline_tick=True)
