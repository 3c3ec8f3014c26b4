"""Generator node: runs a motion model at a fixed rate from the robot's measured state and
publishes commands that ros2_control, MoveIt Servo or Cartesian controllers accept.

Each tick (``rate_hz``, default 100, up to 1000): take the newest state
(:mod:`lfd_ros.nodes.state_input`), and hand it to the ROS-free control step
(:class:`lfd_ros.control.ControlStep`: the state's age, its prediction over the delay from
the commands already sent, the delay-bounded tracking gain and slow-down, the model step —
SEDS/GMR ``ẋ = f(x − x*)``; DMP phase-driven with phase stopping, its reference velocity
plus ``tracking_gain`` times the tracking error — and the safety layer,
:mod:`lfd_ros.control.safety`); publish. Within the goal tolerance it publishes zero once,
sets ``~/motion_done`` and stops. Every tick is guarded: whatever fails (a malformed
message, a model error), zero is published, the cause is logged and the node keeps
running.

Inputs: the model (``model_topic``, a ``std_msgs/String`` with the model JSON, latched;
or ``model_file``, read at start), the state (``state_source``: ``joint_state`` —
``sensor_msgs/JointState`` by joint name; ``pose`` — ``geometry_msgs/PoseStamped``;
``tf`` — ``base_frame`` → ``tip_frame``), a goal override ``~/goal``
(``std_msgs/Float64MultiArray``, one value per coordinate of the model's goal: per state
dimension, or x, y, z for a model whose goal is a tool point — JT-DS), ``~/goal_point``
(``geometry_msgs/PointStamped``) and ``~/goal_pose`` (``geometry_msgs/PoseStamped``) —
the same goal as a point or pose, in the model's base frame (JT-DS: its chain's base link;
others: ``pose_frame``) —, and ``~/start`` / ``~/stop`` (``std_srvs/Trigger``).

Outputs (``outputs``, one or more; :mod:`lfd_ros.nodes.command_outputs`):
``velocity_commands`` (Float64MultiArray in ``controller_joints`` order, for ros2_control
velocity controllers), ``position_commands`` (the same for position controllers),
``twist`` (TwistStamped, MoveIt Servo), ``pose`` (PoseStamped, cartesian_controllers),
``joint_state`` (JointState, a desired-state monitor), ``trajectory`` (JointTrajectory
for joint_trajectory_controller: a horizon of the model's rollout re-sent at
``trajectory_rate_hz``, a holding point whenever the generator holds;
:mod:`lfd_ros.nodes.trajectory_stream`).

Safety: no NaN or inf is ever published (zero instead, logged); a watchdog commands zero
while the state is older than ``state_timeout`` or the loop itself stalled longer; zero
on stop and on shutdown (never depending on the state); a model is refused, with the
reason, and the previous one kept, when its dimension names do not match the state, its
goal is outside the workspace bounds, or its dry run (start and a few ticks, the model
unchanged) fails or produces NaN/inf; a goal outside the bounds (a task-space goal: outside
``task_workspace_*`` or the arm's reach), of the wrong length or frame is refused; a new
model takes over from the current state (hot swap), its command ramping up from zero within
the acceleration limit (never on from the last command sent: after any gap — a stalled
loop, a stale state, a swap, a stop/start — the ramp starts from zero).

Nothing but the tick on the control thread: a model from ``model_topic`` is received and
parsed in a child process and vetted (dry run included) on a worker thread against a
snapshot of the state the tick hands over (:mod:`lfd_ros.nodes.model_intake`); the tick
installs the result between two ticks (a reference swap; newest wins). The markers and
the ``~/path`` preview are drawn on a view worker, ``/diagnostics`` is computed on a worker
of its own (:mod:`lfd_ros.nodes.latest_worker`). Cartesian velocities (x, y, z) are limited
as a speed (norm), not per axis. Also published: ``~/path`` (``nav_msgs/Path`` preview of
the planned motion, for models with x/y/z dimensions), ``~/markers``
(``visualization_msgs/MarkerArray``, latched, the same models: demonstrations, planned
path, goal, field arrows;
:mod:`lfd_ros.nodes.markers`, docs/rviz.md) and ``/diagnostics`` (achieved rate and tick
time statistics, once a second: :mod:`lfd_ros.nodes.generator_diagnostics`,
:mod:`lfd_ros.control.tick_statistics`). Parameters: :mod:`lfd_ros.nodes.generator_parameters`.

This node is configured and active from its start (executable ``generator``). The same
generator under the ROS 2 node lifecycle (configure, activate, deactivate, cleanup), for
stacks with a lifecycle manager: :mod:`lfd_ros.nodes.managed_generator` (executable
``managed_generator``), which builds and releases what :meth:`GeneratorNode._build` makes.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Path
from numpy.typing import NDArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger

from lfd_ros.control.model_check import ModelCheckError
from lfd_ros.control.step import ControlOutput, ControlStep, StateSample
from lfd_ros.control.tick_statistics import TickStatistics
from lfd_ros.errors import LfdError
from lfd_ros.evaluation.visualization import MarkerScene, draws_markers, to_view, view_names
from lfd_ros.inbound import (
    check_multi_array,
    check_per_dimension,
    point_coordinates,
    pose_coordinates,
    read_model_file,
    stamped_goal,
)
from lfd_ros.inbound.geometry import pose_vector
from lfd_ros.models.base import MotionModel
from lfd_ros.nodes.command_outputs import CommandOutputs, path_preview, planned_path
from lfd_ros.nodes.condition_logger import ConditionLogger
from lfd_ros.nodes.construction import destroyed_on_failure
from lfd_ros.nodes.delivery import ZERO_DELIVERY_TIMEOUT, wait_for_delivery
from lfd_ros.nodes.generator_diagnostics import generator_diagnostics
from lfd_ros.nodes.generator_parameters import (
    PER_DIMENSION,
    SPECS,
    control_settings,
    validate,
)
from lfd_ros.nodes.latest_worker import LatestWorker
from lfd_ros.nodes.markers import MarkerPublisher
from lfd_ros.nodes.model_acceptance import (
    StateSnapshot,
    control_for,
    reconfigure,
    vet_goal,
    vet_model,
)
from lfd_ros.nodes.model_intake import ModelIntake
from lfd_ros.nodes.parameters import check_values, current_values, declare
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.nodes.state_input import Extractor, StateInput
from lfd_ros.nodes.trajectory_stream import TrajectoryStream

FloatArray = NDArray[np.float64]
#: The parameter fixing the loop's period, checked when the parameters are declared.
RATE_SPECS = tuple(spec for spec in SPECS if spec.name == "rate_hz")


@dataclasses.dataclass(frozen=True)
class PreparedModel:
    """A vetted model and what runs it, made off the control thread and installed between
    two ticks (:meth:`GeneratorNode._install`).

    Attributes
    ----------
    model : MotionModel
    extract : callable
        State message → state vector (D,) in the model's dimensions.
    control : ControlStep
        A new control step for the model (the installing tick carries the running one's
        command history over when the dimensions match).
    origin : str
        Where the model came from, for the log line.
    values : dict
        The parameter values it was prepared with (newer ones are applied on install).
    around : StateSample or None
        The state snapshot it was vetted with (the markers' arrows are drawn around it).
    begun : bool
        The run was started (:meth:`ControlStep.begin`) on the worker, from a snapshot
        taken after the dry run: starting a DMP with 10⁶ weights per joint takes ~70 ms,
        which the control thread must not spend.
    """

    model: MotionModel
    extract: Extractor
    control: ControlStep
    origin: str
    values: dict[str, Any]
    around: StateSample | None
    begun: bool = False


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


class GeneratorNode(Node):
    """Runs a :class:`~lfd_ros.models.base.MotionModel`; see the module docstring.

    Public state: ``model`` (accepted, or None); ``mode`` (``idle``: autostart may begin,
    ``running``, ``done``: goal reached, ``stopped``: by ~/stop, only ~/start moves again; a
    managed generator outside its active state: ``unconfigured``, ``inactive``, ``finalized``);
    ``watchdog_active``, ``hold_reason`` (zero is held, and why); ``nonfinite_count``
    (NaN/inf results rejected); ``failed_ticks`` (ticks that raised, turned into zero);
    ``trajectory_state`` (``""`` before any, ``moving``: the last trajectory sent was a
    horizon, ``held``: a holding point); ``trajectory_costs`` (s to compute and send each of
    the last horizons); ``scene`` (the markers' geometry, or None).
    """

    @destroyed_on_failure
    def __init__(self, node_name: str = "generator", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        try:
            self._declare_parameters(check=True)
            self._build()
        except Exception:
            self.destroy_node()  # a half-made node must not linger in its context
            raise

    def _declare_parameters(self, check: bool) -> None:
        """Declare the parameters (``check``: refuse invalid values now, ValueError) and set
        the state every generator has before it is built."""
        values = declare(self, SPECS, validate, check=check)
        check_values(RATE_SPECS, values)  # the loop's period is needed before any build
        self.rate_hz = float(values["rate_hz"])
        self.period = 1.0 / self.rate_hz
        self.model: MotionModel | None = None
        self._control: ControlStep | None = None
        self._log = ConditionLogger(self)
        self._on_parameters_set([])
        self.add_on_set_parameters_callback(self._limits_fit_model)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._extract: Extractor | None = None  # state message -> (D,) for the model
        self.mode, self.hold_reason, self.watchdog_active = "idle", "", False
        self.nonfinite_count = self.failed_ticks = 0
        self._last_refusal = self._hold_status = ""
        self._statistics = TickStatistics(window=max(10, int(5 * self.rate_hz)))
        self._active = True  # may command (a managed generator: only while active)
        self._state: StateInput | None = None
        self._outputs: CommandOutputs | None = None
        self._trajectory: TrajectoryStream | None = None
        self._markers: MarkerPublisher | None = None
        self._intake: ModelIntake[PreparedModel] | None = None
        self._views: LatestWorker | None = None
        self._reporter: LatestWorker | None = None  # /diagnostics, off the control thread
        self._drawn_model: MotionModel | None = None  # the model the markers show
        self._timer: Any = None
        self._timer_ticks = True  # False once detach_control_timer handed the tick out

    def _build(self) -> None:
        """Create the inputs, outputs, services and timers, and load ``model_file``.

        Raises
        ------
        LfdError, ValueError
            ``model_file`` cannot be read or its model is refused (with the reason).
        """
        values = self._values
        self._state = StateInput(self, values["state_source"],
                                 self.resolve_topic_name(values["state_topic"]),
                                 values["base_frame"], values["tip_frame"])
        self._outputs = CommandOutputs(self, values)
        self._trajectory = TrajectoryStream(
            self, self._outputs.trajectory, self._state, values, self._sample,
            lambda: self.model, lambda: self._control,
            lambda: self.mode == "running" and not self.watchdog_active,
            lambda: self._state_timeout)
        self._markers = MarkerPublisher(self, values)
        self._views = LatestWorker(f"{self.get_name()}_views", self.get_logger(), "views")
        self._reporter = LatestWorker(f"{self.get_name()}_diagnostics", self.get_logger(),
                                      "diagnostics")
        self._intake = ModelIntake(self, values["model_topic"], self._prepare_from_topic,
                                   self._max_model_bytes)
        self._goal_topic = self.resolve_topic_name("~/goal")
        self.create_subscription(Float64MultiArray, self._goal_topic, self._on_goal, 10)
        self._goal_point_topic = self.resolve_topic_name("~/goal_point")
        self.create_subscription(PointStamped, self._goal_point_topic, self._on_goal_point,
                                 10)
        self._goal_pose_topic = self.resolve_topic_name("~/goal_pose")
        self.create_subscription(PoseStamped, self._goal_pose_topic, self._on_goal_pose, 10)
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/stop", self._on_stop)
        self._done_publisher = self.create_publisher(Bool, "~/motion_done", MODEL_QOS)
        self._path_publisher = self.create_publisher(Path, "~/path", MODEL_QOS)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        if self._timer_ticks:
            self._timer = self.create_timer(self.period, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        if values["model_file"]:  # a bad file stops the node at start
            model = read_model_file(values["model_file"], self._max_model_bytes)
            if not self._accept_model(model, f"file {values['model_file']}"):
                raise LfdError(f"model_file {values['model_file']}: {self._last_refusal}")
        self.get_logger().info(  # also the process's first log call (~70 ms), not in a tick
            f"ready at {self.rate_hz:g} Hz: model from "
            f"{values['model_file'] or values['model_topic']}, state from "
            f"{values['state_topic'] if values['state_source'] != 'tf' else 'tf'}")

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        """New values: plain attributes for what the tick reads (no dict look-ups in the hot
        path), and the running control step's limits and settings."""
        self._values = values = current_values(self, SPECS)
        self._state_timeout = float(values["state_timeout"])
        self._autostart = bool(values["autostart"])
        self._max_model_bytes = int(values["max_model_bytes"])
        if self._control is not None:
            reconfigure(self._control, values, self.period)

    def _limits_fit_model(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse a limit or bound list that does not fit the running model's dimensions
        (naming the parameter, its length and what it needs)."""
        model = self.model
        for parameter in parameters:
            if model is not None and parameter.name in PER_DIMENSION:
                try:
                    check_per_dimension(parameter.name, list(parameter.value or []),
                                        tuple(model.names_))
                except LfdError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def destroy_node(self) -> None:
        """Destroy the node and its state reader."""
        state = getattr(self, "_state", None)  # None also when construction failed early
        if state is not None:
            state.close()
            self._state = None
        self._close_workers()
        super().destroy_node()

    def stop_background(self) -> None:
        """Stop every thread that publishes or logs through this node (the harness calls it
        on every node before it destroys any: rcl's rosout publisher of a node being
        destroyed while another thread logs crashed the process)."""
        self._close_workers()

    def _close_workers(self) -> None:
        """Stop the model intake (its receiver process), the view worker and the markers'
        reader."""
        for name in ("_intake", "_views", "_reporter", "_markers"):
            worker = getattr(self, name, None)
            if worker is not None:
                worker.close()
        self._intake = self._views = self._reporter = None

    @property
    def trajectory_state(self) -> str:
        """``""``, ``moving`` or ``held``: :attr:`TrajectoryStream.state`."""
        return self._trajectory.state if self._trajectory is not None else ""

    @property
    def trajectory_costs(self) -> collections.deque[float]:
        """s to compute and send each of the last horizons: :attr:`TrajectoryStream.costs`."""
        return self._trajectory.costs if self._trajectory is not None else collections.deque()

    @property
    def scene(self) -> MarkerScene | None:
        """The markers' geometry, or None: :attr:`MarkerPublisher.scene`."""
        return self._markers.scene if self._markers is not None else None

    def _trajectory_tick(self) -> None:
        """One trajectory tick now (:meth:`TrajectoryStream.tick`; its timer calls it too)."""
        self._trajectory.tick()

    def _accept_model(self, model: MotionModel, origin: str) -> bool:
        """Vet ``model`` and install it now, on the calling thread (``model_file`` at
        build time, tests, benchmarks); a model from the topic goes through the intake
        instead (:mod:`lfd_ros.nodes.model_intake`). False when refused (logged)."""
        self._state.poll()
        prepared = self._prepare(model, origin, self._state.message)
        if prepared is None:
            return False
        self._install(prepared)
        return True

    def _prepare_from_topic(self, model: MotionModel, origin: str) -> PreparedModel | None:
        """(Intake worker.) Vet a model from the topic against a snapshot of the newest
        state, which the control thread hands over at its next tick."""
        assert self._intake is not None
        timeout = max(1.0, 20 * self.period)
        prepared = self._prepare(model, origin, self._intake.snapshot(timeout))
        if prepared is None or self.mode != "running":
            return prepared
        state = StateSnapshot(self._state, self._intake.snapshot(timeout))  # after the dry run
        position = state.read(prepared.extract)
        if position is None:
            return prepared  # the control thread starts it on install, if it can
        now = time.monotonic()
        prepared.control.begin(StateSample(position, now), now)
        return dataclasses.replace(prepared, begun=True)

    def _prepare(self, model: MotionModel, origin: str, message: Any) -> PreparedModel | None:
        """Vet ``model`` with the state ``message`` (outputs, bounds, dry run) and
        build its control step; None when refused (logged, ``_last_refusal``). Takes no
        state and changes nothing the control thread uses."""
        values = self._values
        snapshot = StateSnapshot(self._state, message)
        try:
            extract, safety = vet_model(model, snapshot, self._outputs, values, self.period)
            names = snapshot.names()  # none when this message is not the model's robot's
            robot = names if names is not None and set(model.names_) <= set(names) else None
            self._trajectory.check(model, robot)
        except (LfdError, ValueError) as err:
            self._last_refusal = str(err)
            kept = "keeping the previous one" if self.model else "still no model to run"
            self.get_logger().error(f"rejected the model from {origin}: {err}; {kept}")
            return None
        control = control_for(None, model, safety, control_settings(values, self.period))
        position = snapshot.read(extract)
        around = None if position is None else StateSample(position, time.monotonic())
        return PreparedModel(model, extract, control, origin, values, around)

    def _install(self, prepared: PreparedModel) -> None:
        """(Control thread, between ticks.) ``prepared`` takes over: a reference swap, the
        command history carried over for the same dimensions (zero first for others), the
        run started from the current state at zero velocity (:meth:`ControlStep.begin`);
        the markers and path go to the view worker."""
        model, control = prepared.model, prepared.control
        previous = self._control
        if self.model is not None and list(self.model.names_) != list(model.names_):
            self._publish_zero()  # other dimensions: stop the old ones first
        elif previous is not None:
            control.history = previous.history  # the commands the robot still carries out
        if prepared.values is not self._values:  # parameters changed meanwhile
            reconfigure(control, self._values, self.period)
        self._outputs.bind(tuple(model.names_))
        self._trajectory.bind()
        self.model, self._extract, self._control = model, prepared.extract, control
        self.get_logger().info(f"model {type(model).__name__} {list(model.names_)} from "
                               f"{prepared.origin}")
        sample = self._sample() if self.mode == "running" else None
        if sample is not None and prepared.begun:
            control.last_tick = time.monotonic() - self.period  # its first tick is now
        elif sample is not None:
            control.begin(sample, time.monotonic())
        elif self.mode == "done":
            self.mode = "idle"
        self._submit_views(prepared.around, None if sample is None else sample.position)

    @_guarded
    def _on_goal(self, msg: Float64MultiArray) -> None:
        self._take_goal(self._goal_topic, lambda model: check_multi_array(
            msg, self._goal_topic, model.goal_names))

    @_guarded
    def _on_goal_point(self, msg: PointStamped) -> None:
        p = msg.point
        self._take_goal(self._goal_point_topic, lambda model: stamped_goal(
            point_coordinates(p.x, p.y, p.z), msg.header.frame_id, model.goal_names,
            self._goal_frame(model), self._goal_point_topic))

    @_guarded
    def _on_goal_pose(self, msg: PoseStamped) -> None:
        self._take_goal(self._goal_pose_topic, lambda model: stamped_goal(
            pose_coordinates(pose_vector(msg.pose), self._goal_pose_topic),
            msg.header.frame_id, model.goal_names, self._goal_frame(model),
            self._goal_pose_topic))

    def _goal_frame(self, model: MotionModel) -> str:
        """The frame goal points and poses are taken in: the model's task space's (JT-DS:
        the chain's base link), else ``pose_frame``."""
        task = model.task_space
        return task.frame if task is not None else str(self._values["pose_frame"])

    def _take_goal(self, topic: str, values_of: Callable[[MotionModel], FloatArray]) -> None:
        """A goal from ``topic``: its values for the running model (``values_of``), checked
        against the bounds, then the run's goal; refused (logged once, the goal kept)
        when anything is wrong."""
        model, control = self.model, self._control
        if model is None or control is None:
            self._log.update(topic, f"{topic} ignored: no model yet")
            return
        try:
            goal = vet_goal(values_of(model), control, self._values, what=topic)
        except (LfdError, ModelCheckError) as err:
            self._log.refused(topic, err)
            return
        self._log.accepted(topic)
        control.set_goal(goal)
        if self.mode == "done":
            self.mode = "idle"
        sample = self._sample()
        if sample is not None and self.mode == "running":
            self._publish_preview(sample.position)

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            response.success, response.message = self._begin()
            if not response.success:  # a caller may not read the answer: say it here too
                self.get_logger().warning(f"~/start refused: {response.message}")
        except Exception as err:  # e.g. a model that cannot start from this state
            self.get_logger().error(f"~/start failed: {type(err).__name__}: {err}")
            self._publish_zero()
            response.success, response.message = False, f"{type(err).__name__}: {err}"
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        active = self._active
        self.stop()
        response.success = True
        response.message = ("stopped; zero commanded" if active
                            else "not active: nothing is commanded")
        return response

    def _sample(self) -> StateSample | None:
        """The newest state (any age) as a :class:`StateSample`; None when there is none or
        it is malformed (logged, throttled)."""
        position = None if self._extract is None else self._state.read(self._extract)
        self._log.update("state", self._state.problem or None)
        if position is None:
            return None
        return StateSample(position, self._state.measured_at)

    def _begin(self) -> tuple[bool, str]:
        if not self._active:
            return False, "not active (lifecycle state inactive): activate the node first"
        if self.model is None or self._control is None:
            return False, "no model yet"
        sample, now = self._sample(), time.monotonic()
        if sample is None:
            return False, self._state.problem or "no robot state yet"
        if now - sample.time > self._state_timeout:
            stamps = self._state.stamps
            timed = (f"; {stamps.describe()}" if stamps.verdict == "stamped"
                     and stamps.lag > self._state_timeout else "")
            return False, (f"robot state too old: {now - sample.time:.3f} s (state_timeout "
                           f"{self._state_timeout:g} s){timed}")
        if not np.isfinite(sample.position).all():
            return False, "robot state has NaN/inf"
        self._control.begin(sample, now)
        self.mode = "running"
        self._done_publisher.publish(Bool(data=False))
        self._publish_preview(sample.position)
        return True, "started"

    def stop(self) -> None:
        """Stop the motion and command zero; only ``~/start`` moves again (nothing to stop
        while a managed generator is not active)."""
        if not self._active:
            return
        self.mode = "stopped"
        self._publish_zero()

    def detach_control_timer(self) -> Callable[[], None]:
        """Remove the node's control timer and return the tick callback, for a
        :class:`~lfd_ros.nodes.deadline.DeadlineLoop` to call every ``self.period`` s (what
        the ``generator`` executable does: its ticks then keep to absolute deadlines)."""
        self._timer_ticks = False
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        return self._tick

    def on_exit(self) -> None:
        """Command zero before the node goes away, and see it delivered (called by the
        executable and the test harness)."""
        self._publish_zero()
        self._deliver_commands()

    def _deliver_commands(self) -> None:
        """Wait until the subscribers have acknowledged the commands sent (the last zero
        among them), up to :data:`~lfd_ros.nodes.delivery.ZERO_DELIVERY_TIMEOUT` s per topic
        (:func:`~lfd_ros.nodes.delivery.wait_for_delivery`)."""
        if self._outputs is None:
            return
        missing = wait_for_delivery(self._outputs.publishers)
        if missing:
            self.get_logger().warning(f"the last commands on {', '.join(missing)} were not "
                                      f"acknowledged within {ZERO_DELIVERY_TIMEOUT} s")

    def _tick(self) -> None:
        """One guarded control tick: whatever fails, zero is published and the cause
        logged; the node keeps running. First a model the intake has made ready is
        installed, and the intake given the state snapshot it asked for."""
        try:
            self._serve_intake()
            self._control_tick()
        except Exception as err:  # the loop must survive anything
            self.failed_ticks += 1
            self.get_logger().error(f"control tick failed ({type(err).__name__}: {err}): "
                                    f"commanding zero", throttle_duration_sec=1.0)
            self._publish_zero()

    def _serve_intake(self) -> None:
        """Install a prepared model; hand the intake the newest state if it waits for it."""
        intake = self._intake
        if intake is None:
            return
        prepared = intake.take()
        if prepared is not None:
            self._install(prepared)
        if intake.wants_state and self._state is not None:
            self._state.poll()
            intake.offer_state(self._state.message)

    def _control_tick(self) -> None:
        started = time.perf_counter()
        now = time.monotonic()
        control = self._control
        if not self._active:
            return
        if control is None:
            self._log.update("wait", f"waiting for a model on {self._values['model_topic']}",
                             "info")
            return
        if self.mode != "running":
            self._log.update("wait", self._waiting_for(), "info")
            if self.mode != "running":
                return
        output = control.tick(self._sample(), now)
        if output.status != "moving" or self.watchdog_active:
            self._report(output)
        computed = time.perf_counter()
        if output.status != "moving":  # the control step has commanded zero already
            self._publish_zero(output.command)
            if output.status == "done":
                self.mode = "done"
                self._done_publisher.publish(Bool(data=True))
                self.get_logger().info("motion done: goal reached")
        else:
            self._outputs.publish(output.reference, output.command)
        finished = time.perf_counter()
        self._statistics.add(now, computed - started, finished - started,
                             now + (finished - started) - self._state.received_at,
                             output.delay, output.speed)

    def _waiting_for(self) -> str | None:
        """Start now if autostart allows it; else what the generator waits for (None: it
        does not wait: started, or done, or stopped)."""
        if self.mode == "idle" and self._autostart:
            started, why = self._begin()
            return None if started else f"waiting to start: {why}"
        if self.mode == "idle":
            return "waiting for ~/start (autostart is false)"
        return None

    def _report(self, output: ControlOutput) -> None:
        """Log a hold (zero commanded, with the reason) when it starts, at most once a
        second while it lasts and when it ends; count NaN/inf."""
        status, reason = output.status, output.reason
        if status in ("moving", "done"):
            self._log.update("hold", None)
            self.watchdog_active, self.hold_reason = False, ""
            return
        if "NaN/inf" in reason:
            self.nonfinite_count += 1
        if status == "stale" and self._state.problem:
            reason = self._state.problem  # a malformed message, not a timing problem
        level = "error" if "NaN/inf" in reason or status == "error" else "warning"
        self._log.update("hold", f"{reason}: commanding zero", level)
        self.watchdog_active, self.hold_reason, self._hold_status = True, reason, status

    def _publish_zero(self, zero: FloatArray | None = None) -> None:
        """Zero velocity on every velocity-type output (``zero``, (D,), or the control
        step's stop); position-type outputs hold the last good state (silent before there
        is one); nothing while a managed generator is not active. Never reads the state,
        never raises."""
        if self.model is None or not self._active:
            return
        control = self._control
        try:
            if zero is None:
                zero = control.stop(time.monotonic()) if control else np.zeros(self.model.n_dims)
        except Exception:  # a zero must go out whatever the control step's state
            zero = np.zeros(self.model.n_dims)
        hold = control.last_state if control is not None else None
        try:
            self._outputs.publish(hold, zero, velocity_only=hold is None)
        except Exception as err:  # a zero that cannot be sent must not end the node
            self.get_logger().error(f"could not publish zero: {type(err).__name__}: {err}",
                                    throttle_duration_sec=1.0)
        self._trajectory.hold_once()  # once per hold: the controller then stays there

    def _publish_preview(self, state: FloatArray) -> None:
        """``~/path`` and the markers' planned path from ``state``, on the view worker."""
        self._submit_views(None, state)

    def _submit_views(self, around: StateSample | None, path_from: FloatArray | None) -> None:
        """Hand the markers (of a model not drawn yet, around ``around``) and the planned
        path from ``path_from`` (None: none) to the view worker, newest wins: a rollout of
        a large model must not hold the control thread."""
        model, control = self.model, self._control
        if model is None or control is None or self._views is None:
            return
        goal = None if path_from is None else np.array(control.goal)
        state = None if path_from is None else np.array(path_from)
        stamp = self.get_clock().now().to_msg()
        self._views.submit(functools.partial(self._draw_views, model, control, around,
                                             state, goal, stamp))

    def _draw_views(self, model: MotionModel, control: ControlStep,
                    around: StateSample | None, state: FloatArray | None,
                    goal: FloatArray | None, stamp: Any) -> None:
        """(View worker.) The markers of ``model`` once, then ~/path and the planned path
        from ``state`` towards ``goal``."""
        if model is not self._drawn_model:
            self._markers.publish_static(model, control, lambda: around)
            self._drawn_model = model
        names = view_names(model)
        if state is None or not draws_markers(names):
            return
        positions = to_view(model, planned_path(model, state, self.period, goal))
        frame = self._goal_frame(model)
        self._path_publisher.publish(path_preview(
            model, state, self.period, frame, stamp, goal=goal, positions=positions,
            names=names))
        self._markers.update_path(positions, names, goal)

    def statistics(self) -> dict[str, float]:
        """Rate, tick times, delay and speed over the last 5 s (``TickStatistics.summary``)."""
        return self._statistics.summary()

    def _publish_diagnostics(self) -> None:
        """(Timer, once a second.) Hand the statistics and the message to the diagnostics
        worker: at 1 kHz their percentiles over 5000 ticks would take a period of the
        control thread's."""
        if self._reporter is not None:
            self._reporter.submit(self._send_diagnostics)

    def _send_diagnostics(self) -> None:
        """(Diagnostics worker.) ``/diagnostics`` now. Reading the statistics while the
        control thread adds to them is safe: each window is copied in one C call."""
        array = generator_diagnostics(
            self.get_fully_qualified_name(), self.statistics(), self.rate_hz, self.mode,
            self.hold_reason if self.watchdog_active else "", self.failed_ticks,
            self.nonfinite_count, type(self.model).__name__ if self.model else "none")
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)


def main(args: list[str] | None = None) -> None:
    """Executable ``generator``."""
    from lfd_ros.nodes.runner import run

    run(GeneratorNode, args, deadline_tick=True)
