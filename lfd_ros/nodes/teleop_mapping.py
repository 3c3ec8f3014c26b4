"""Tele-cooperative mapping node: a slave manipulator follows a master of another model, and
the master feels the slave (the setup of Najafi et al. 2017, issue 11).

Each tick (``rate_hz``, default 200) the newest master and slave states go to the ROS-free
:class:`lfd_ros.control.teleoperation.JointTeleoperation`: the master joints (names
``master_joints``) are mapped to a slave reference (``slave_joints``: per slave joint a
``master_index``, ``sign``, ``scale``, ``offset``, ``slave_lower`` / ``slave_upper``); a
PID tracks it and the command goes out on ``command_topic`` (``std_msgs/Float64MultiArray``
in ``slave_joints`` order; ``command_interface`` velocity — the mapped master velocity as
feedforward —, position or effort); the coupling ``K (q_s − q_ref) − D q̇_ref`` (plus the
reflected slave contact) is mapped back to the master joints and published as efforts on
``master_effort_topic``, saturated.

``mapping_space: pose`` (:class:`lfd_ros.control.pose_teleoperation.PoseTeleoperation`):
the states are ``geometry_msgs/PoseStamped``; the master pose is mapped to a slave pose
target (``position_scale``, ``base_rotation``, ``base_translation``, the workspace box,
``orientation`` pass / fixed / ignore), the slave is commanded a ``TwistStamped``
(velocity: PID on the position plus the mapped master velocity, a proportional law on the
orientation, for MoveIt Servo or ``sim_robot`` pose mode) or a ``PoseStamped`` target
(position), and the master gets a ``geometry_msgs/WrenchStamped`` force on
``master_wrench_topic`` (the Geomagic Touch / Phantom drivers' convention).

Inputs: ``master_state_topic``, ``slave_state_topic`` (``sensor_msgs/JointState``, joints
by name; pose: ``PoseStamped``), optionally ``contact_wrench_topic``
(``geometry_msgs/WrenchStamped``).

Services (``std_srvs/Trigger``): ``~/enable`` / ``~/disable`` (a dead-man: disabled, the
slave holds and the force is zero), ``~/stop`` (disable and command zero at once),
``~/record/start`` / ``~/record/stop`` (:mod:`lfd_ros.nodes.teleop_recorder`: one mcap
bag per demonstration under ``record_directory``, its path in the response; every state
message published while recording is in it, through the recorder's own reliable
subscriptions on its own thread; the bag is streamed to the disk and finished on a stop,
Ctrl-C or SIGTERM, with a log line naming it and its per-topic counts).

``mode: assistance`` (joint space; :class:`lfd_ros.control.assistance_control.
AssistanceControl`): the slave alone gives the learned assistance to the user holding it,
``F = g [K(φ) (q_ref(φ) − q) + D(φ) (q̇_ref(φ) − q̇)]`` with ``g`` = ``assistance_gain``,
commanded as effort or (velocity, position interfaces) an admittance velocity
``F / admittance_damping``, within ``max_effort`` / ``max_velocity``; the master's force
is zero. The model (:class:`~lfd_ros.models.assistance.AssistanceModel`) comes from
``assistance_model_file`` or ``assistance_model_topic`` (the learner's ``~/model``); one
of another type or whose axes are not ``slave_joints`` is refused (at set time with the
reason; from the topic with a log line, the last good model kept). ``~/assistance/start``
begins a run at phase 0; the phase advances with time at the demonstrated pace, and not
while the slave holds.

While recording, each tick also writes the assistance's channels: ``~/reference``
(``sensor_msgs/JointState``, the mapped reference in ``slave_joints``) and
``~/slave_force`` (``std_msgs/Float64MultiArray``: the effort command, or with the
velocity and position interfaces the virtual coupling ``K (q_ref − q_s) + D q̇_ref``),
stamped with the arrival of the slave state the tick used, so ``lfd fit --model
assistance`` pairs them with the slave state they were computed from.

Safety: an input older than ``state_timeout`` (or none yet, or malformed, or NaN/inf) →
the slave holds (zero velocity / zero effort / the position it had) and the force is zero,
from the first tick after the timeout, logged once per change; no NaN or inf is ever
published; every tick is guarded (an exception → zero, logged, the node goes on); zero on
``~/stop`` and on shutdown (Ctrl-C, SIGTERM: :mod:`lfd_ros.nodes.runner`). Parameters:
:mod:`lfd_ros.nodes.teleop_parameters` (bad values refused at set time with the reason).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from numpy.typing import NDArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from lfd_ros.control.assistance_control import (
    AssistanceControl,
    AssistanceOutput,
    check_model,
)
from lfd_ros.control.pose_teleoperation import PoseInputs, PoseOutput, PoseTeleoperation
from lfd_ros.control.teleoperation import (
    HOLD,
    JointTeleoperation,
    TeleopInputs,
    TeleopOutput,
    TeleopSettings,
)
from lfd_ros.data import conversions as conv
from lfd_ros.errors import LfdError
from lfd_ros.inbound import check_wrench
from lfd_ros.models.assistance import AssistanceModel
from lfd_ros.models.base import MotionModel
from lfd_ros.nodes.condition_logger import ConditionLogger
from lfd_ros.nodes.construction import destroyed_on_failure
from lfd_ros.nodes.delivery import wait_for_delivery
from lfd_ros.nodes.model_intake import ModelIntake
from lfd_ros.nodes.parameters import current_values, declare
from lfd_ros.nodes.qos import COMMAND_QOS, STATE_QOS
from lfd_ros.nodes.teleop_inputs import JointStateInput, PoseInput
from lfd_ros.nodes.teleop_parameters import (
    SPECS,
    assistance_settings_from,
    load_assistance,
    settings_from,
    validate,
)
from lfd_ros.nodes.teleop_recorder import DemonstrationRecorder, RecordedTopic

FloatArray = NDArray[np.float64]

__all__ = ["TeleopMappingNode", "main"]


#: s ``on_exit`` waits for a running recording to be written.
RECORDING_WRITE_TIMEOUT = 30.0


class TeleopMappingNode(Node):
    """Master → slave mapping, slave tracking and force feedback; see the module docstring.

    Public state: ``enabled`` (the dead-man), ``status`` (``tracking`` / ``holding``),
    ``hold_reason``, ``failed_ticks`` (ticks that raised, turned into zero),
    ``nonfinite_count`` (ticks held for a NaN/inf input), ``last_output`` (the last
    :class:`~lfd_ros.control.teleoperation.TeleopOutput` or
    :class:`~lfd_ros.control.pose_teleoperation.PoseOutput`), ``recorder``,
    ``teleoperation`` (the control core).
    """

    #: s the executable's shutdown may take (:mod:`lfd_ros.nodes.runner`): the zero's
    #: acknowledgements and the recording's writing (:data:`RECORDING_WRITE_TIMEOUT`).
    shutdown_timeout = 45.0

    @destroyed_on_failure
    def __init__(self, node_name: str = "teleop_mapping", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = declare(self, SPECS, validate)
        self.rate_hz = float(values["rate_hz"])
        self.period = 1.0 / self.rate_hz
        self.enabled = bool(values["start_enabled"])
        self.status, self.hold_reason = HOLD, "not started"
        self.failed_ticks = self.nonfinite_count = 0
        self.last_output: TeleopOutput | PoseOutput | AssistanceOutput | None = None
        self.assistance_model: AssistanceModel | None = None
        #: Why the last assistance model from the topic or a changed file was refused ("").
        self.assistance_refusal = ""
        self.assistance: AssistanceControl | None = None
        self._last_tick = math.nan
        self._log = ConditionLogger(self)
        self._on_parameters_set([])
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.space = values["mapping_space"]
        self._topics = {name: values[name] for name in (
            "master_state_topic", "slave_state_topic", "contact_wrench_topic",
            "master_effort_topic", "master_wrench_topic")}
        self._frames = values["master_frame"], values["slave_frame"]
        self._wrench: FloatArray | None = None
        self._wrench_received_at = -math.inf
        self._slave_arrival = time.time()  # wall-clock arrival of the newest slave state
        self.master: JointStateInput | PoseInput
        self.slave: JointStateInput | PoseInput
        state_type: Any
        if self.space == "pose":
            self.master, self.slave = (
                PoseInput(self.resolve_topic_name(values["master_state_topic"])),
                PoseInput(self.resolve_topic_name(values["slave_state_topic"])))
            state_type = PoseStamped
            command_type: Any = (TwistStamped if values["command_interface"] == "velocity"
                                 else PoseStamped)
            feedback_type, feedback_topic = WrenchStamped, values["master_wrench_topic"]
        else:
            self.master = JointStateInput(values["master_joints"],
                                          self.resolve_topic_name(values["master_state_topic"]))
            self.slave = JointStateInput(values["slave_joints"],
                                         self.resolve_topic_name(values["slave_state_topic"]))
            state_type, command_type = JointState, Float64MultiArray
            feedback_type, feedback_topic = Float64MultiArray, values["master_effort_topic"]
        self.create_subscription(state_type, values["master_state_topic"], self._on_master,
                                 STATE_QOS)
        self.create_subscription(state_type, values["slave_state_topic"], self._on_slave,
                                 STATE_QOS)
        if values["contact_wrench_topic"]:
            self.create_subscription(WrenchStamped, values["contact_wrench_topic"],
                                     self._on_wrench, STATE_QOS)
        self.recorder = self._make_recorder(state_type)
        self._command = self.create_publisher(command_type, values["command_topic"],
                                              COMMAND_QOS)
        self._feedback = self.create_publisher(feedback_type, feedback_topic, COMMAND_QOS)
        #: Assistance mode's force on the master (joint space): zero, built once.
        self._master_zero = Float64MultiArray(
            data=conv.float64_sequence(np.zeros(len(values["master_joints"]))))
        self.create_service(Trigger, "~/enable", self._on_enable)
        self.create_service(Trigger, "~/disable", self._on_disable)
        self.create_service(Trigger, "~/stop", self._on_stop)
        # Served by the recorder's thread: answered at once however busy the control loop.
        self.recorder.node.create_service(
            Trigger, f"{self.get_fully_qualified_name()}/record/start", self._on_record_start)
        self.recorder.node.create_service(
            Trigger, f"{self.get_fully_qualified_name()}/record/stop", self._on_record_stop)
        self.create_service(Trigger, "~/assistance/start", self._on_assistance_start)
        #: The assistance model topic, received, parsed and checked off the control
        #: thread (:mod:`lfd_ros.nodes.model_intake`); the tick installs the result.
        #: A changed ``assistance_model_file`` is read through it too (no receiver process
        #: when there is no topic).
        self._intake: ModelIntake[tuple[AssistanceModel, str]] | None = ModelIntake(
            self, values["assistance_model_topic"], self._check_assistance,
            int(values["max_model_bytes"]))
        self._channel_topics = (f"{self.get_fully_qualified_name()}/reference",
                                f"{self.get_fully_qualified_name()}/slave_force")
        self._timer: Any = self.create_timer(self.period, self._tick)
        self.get_logger().info(  # also the process's first log call (~70 ms), not in a tick
            f"ready at {self.rate_hz:g} Hz: {values['mode']}, {self.space} space, master "
            f"{values['master_state_topic']}, slave {values['slave_state_topic']}")

    def _make_recorder(self, state_type: Any) -> DemonstrationRecorder:
        """The recorder, subscribed to the state topics (and the contact wrench) itself."""
        state_name = ("geometry_msgs/msg/PoseStamped" if state_type is PoseStamped
                      else conv.JOINT_STATE)
        topics = [RecordedTopic(self.resolve_topic_name(self._topics[name]), state_type,
                                state_name)
                  for name in ("master_state_topic", "slave_state_topic")]
        if self._topics["contact_wrench_topic"]:
            topics.append(RecordedTopic(
                self.resolve_topic_name(self._topics["contact_wrench_topic"]), WrenchStamped,
                "geometry_msgs/msg/WrenchStamped", required=False))
        return DemonstrationRecorder(self, topics)

    def detach_control_timer(self) -> Callable[[], None]:
        """Remove the control timer and return the tick, for a
        :class:`~lfd_ros.nodes.deadline.DeadlineLoop` to call every ``self.period`` s (the
        executable does: its ticks keep to absolute deadlines, as the generator's)."""
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        return self._tick

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        """A new (already validated) configuration: a new control core (the PID starts
        again from zero; an assistance run keeps its phase), unless only
        ``record_directory`` changed; a changed ``assistance_model_file`` is loaded."""
        self._values = current_values(self, SPECS)
        changed = {p.name for p in parameters}
        if parameters and changed == {"record_directory"}:
            return
        settings = settings_from(self._values, self.period)
        self.teleoperation: JointTeleoperation | PoseTeleoperation = (
            JointTeleoperation(settings) if isinstance(settings, TeleopSettings)
            else PoseTeleoperation(settings))
        path = self._values["assistance_model_file"]
        self._rebuild_assistance()
        if path and not parameters:  # at start, before the loop: a bad file stops the node
            self._use_assistance(load_assistance(path, list(self._values["slave_joints"]),
                                                 int(self._values["max_model_bytes"])),
                                 f"file {path}")
        elif path and "assistance_model_file" in changed and self._intake is not None:
            self.get_logger().info(f"reading assistance_model_file {path} (off the control "
                                   f"thread; the running model stays until it is checked)")
            self._intake.load_file(path)
        if parameters:
            self.get_logger().info("parameters changed: " + ", ".join(sorted(changed)))

    # ----------------------------------------------------------------- assistance

    def _use_assistance(self, model: AssistanceModel, origin: str) -> None:
        """A new (checked) assistance model: its run starts at phase 0."""
        self.assistance_model = model
        self.assistance = None
        self._rebuild_assistance()
        self.get_logger().info(f"assistance model from {origin}: {model.n_dims} joints, "
                               f"{model.mean_duration_:.2f} s")

    def _rebuild_assistance(self) -> None:
        """The assistance core for the current parameters (the run's phase is kept)."""
        if self.assistance_model is None or self._values["mode"] != "assistance":
            return
        previous = self.assistance
        self.assistance = AssistanceControl(
            self.assistance_model, assistance_settings_from(self._values, self.period))
        if previous is not None and previous.model is self.assistance_model:
            self.assistance.runner = previous.runner

    def _check_assistance(self, model: MotionModel, origin: str
                          ) -> tuple[AssistanceModel, str] | None:
        """(Intake worker.) A model from ``assistance_model_topic`` or a changed
        ``assistance_model_file``: the assistance model for the slave's joints and where it
        came from, else None with a log line (the last good model stays)."""
        try:
            return check_model(model, list(self._values["slave_joints"])), origin
        except ValueError as err:
            kept = "the last one" if self.assistance_model is not None else "none"
            self.assistance_refusal = f"assistance model from {origin} refused: {err}"
            self.get_logger().error(f"{self.assistance_refusal}; keeping {kept}")
            return None

    def _on_assistance_start(self, request: Trigger.Request, response: Trigger.Response
                             ) -> Trigger.Response:
        if self._values["mode"] != "assistance" or self.assistance_model is None:
            response.success = False
            response.message = ("not in mode assistance" if self._values["mode"] != "assistance"
                                else "no assistance model yet")
            return response
        if self.assistance is None:
            self._rebuild_assistance()
        assert self.assistance is not None
        self.assistance.restart()
        self.get_logger().info("assistance run started at phase 0")
        response.success, response.message = True, "assistance run started at phase 0"
        return response

    # ----------------------------------------------------------------- inputs

    def _on_master(self, msg: Any) -> None:
        self.master.take(msg)
        self._log_refusal(self.master)

    def _on_slave(self, msg: Any, info: Any) -> None:
        self.slave.take(msg)
        self._log_refusal(self.slave)
        # Its DDS reception time (wall clock): the recorder stamps the recorded slave state
        # with the same, so the recorded channels pair with it exactly.
        self._slave_arrival = int(info["received_timestamp"]) * 1e-9

    def _log_refusal(self, arm: JointStateInput | PoseInput) -> None:
        """A refused state message is logged whether or not the slave is enabled (at its
        start, once a second, at its end)."""
        self._log.update(arm.where, f"refused: {arm.problem}" if arm.problem else None)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        topic = self.resolve_topic_name(self._topics["contact_wrench_topic"])
        try:
            self._wrench = check_wrench(msg.wrench, topic)
        except LfdError as err:
            self._log.refused(topic, err)  # the wrench goes stale: the slave holds
            return
        self._log.accepted(topic)
        self._wrench_received_at = time.monotonic()

    # ----------------------------------------------------------------- services

    def _on_enable(self, request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        self.teleoperation.pid.reset()
        self.enabled = True
        self.get_logger().info("enabled")
        response.success, response.message = True, "enabled"
        return response

    def _on_disable(self, request: Trigger.Request, response: Trigger.Response
                    ) -> Trigger.Response:
        self.enabled = False
        self.get_logger().info("disabled: the slave holds, force zero")
        response.success, response.message = True, "disabled"
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        self.stop()
        response.success, response.message = True, "stopped; zero commanded (~/enable resumes)"
        return response

    def _on_record_start(self, request: Trigger.Request, response: Trigger.Response
                         ) -> Trigger.Response:
        try:
            path = self.recorder.start(self._values["record_directory"])
        except (RuntimeError, OSError) as err:
            response.success, response.message = False, str(err)
            return response
        self.get_logger().info(f"recording into {path}")
        response.success, response.message = True, str(path)
        return response

    def _on_record_stop(self, request: Trigger.Request, response: Trigger.Response
                        ) -> Trigger.Response:
        try:
            path, count = self.recorder.stop()
        except RuntimeError as err:
            response.success, response.message = False, str(err)
            return response
        self.get_logger().info(f"recording stopped: finishing {path} ({count} messages so "
                               "far)")
        response.success, response.message = True, str(path)
        return response

    # ----------------------------------------------------------------- control

    def stop(self) -> None:
        """Disable and command zero now; ``~/enable`` resumes."""
        self.enabled = False
        self._publish_zero("stopped")

    def on_exit(self) -> None:
        """Command zero, and finish a running recording (called by the executable)."""
        self.enabled = False
        self._publish_zero("shutting down")
        missing = wait_for_delivery((self._command, self._feedback))  # the zero must get out
        if missing:
            self.get_logger().warning(f"zero not acknowledged on {', '.join(missing)}")
        if self.recorder.recording:
            path, _ = self.recorder.stop()
            self.get_logger().info(f"recording stopped by the shutdown: finishing {path}")
        if not self.recorder.wait(timeout=RECORDING_WRITE_TIMEOUT):  # stopped, still writing
            self.get_logger().error(
                f"recording {self.recorder.path} not finished in {RECORDING_WRITE_TIMEOUT} s; "
                "what was written so far is in its .writing/ folder")

    def stop_background(self) -> None:
        """Finish the recording, stop the recorder's thread and node and the model intake
        (its receiver process): every thread that logs through this node (the harness
        calls it on every node before it destroys any)."""
        recorder = getattr(self, "recorder", None)  # None when construction failed early
        if recorder is not None:
            recorder.close(timeout=RECORDING_WRITE_TIMEOUT)
        intake = getattr(self, "_intake", None)
        if intake is not None:
            intake.close()
            self._intake = None

    def destroy_node(self) -> None:
        """:meth:`stop_background`, then destroy this node."""
        self.stop_background()
        super().destroy_node()

    def _slave_measurement(self) -> FloatArray | None:
        """The slave's newest position (joints) or pose, for holding it."""
        slave = self.slave
        return slave.pose if isinstance(slave, PoseInput) else slave.position

    def _inputs(self, now: float) -> TeleopInputs | PoseInputs:
        ages = {"master state": self.master.age(now), "slave state": self.slave.age(now)}
        if self._topics["contact_wrench_topic"]:
            ages["contact wrench"] = now - self._wrench_received_at
        master, slave = self.master, self.slave
        if isinstance(master, PoseInput) and isinstance(slave, PoseInput):
            force = None if self._wrench is None else self._wrench[:3]
            return PoseInputs(master.pose, master.velocity, slave.pose, force, ages)
        assert isinstance(master, JointStateInput) and isinstance(slave, JointStateInput)
        return TeleopInputs(master.position, master.velocity, slave.position, self._wrench,
                            ages)

    def _tick(self) -> None:
        """One guarded tick: whatever fails, zero is published and the cause logged."""
        try:
            taken = self._intake.take() if self._intake is not None else None
            if taken is not None:  # checked on the intake's worker: a swap between ticks
                self._use_assistance(*taken)
            self._control_tick()
        except Exception as err:  # the loop must survive anything
            self.failed_ticks += 1
            self.get_logger().error(f"control tick failed ({type(err).__name__}: {err}): "
                                    "commanding zero", throttle_duration_sec=1.0)
            self._publish_zero(f"{type(err).__name__}: {err}")

    def _control_tick(self) -> None:
        now = time.monotonic()
        dt = 0.0 if math.isnan(self._last_tick) else now - self._last_tick
        self._last_tick = now
        if self._values["mode"] == "assistance":
            self._assistance_tick(now, dt)
            return
        inputs = self._inputs(now)
        problem = self.master.problem or self.slave.problem
        if problem and self.enabled:
            output = self.teleoperation.hold(problem, self._slave_measurement())
        else:
            output = self.teleoperation.tick(inputs, self.enabled)  # type: ignore[arg-type]
        self._report(output)
        self._publish(output)

    def _assistance_tick(self, now: float, dt: float) -> None:
        """Mode assistance: the slave alone, the master's force zero."""
        slave = self.slave
        assert isinstance(slave, JointStateInput)  # validate(): assistance needs joints
        if self.assistance is None:
            output = self._assistance_hold("no assistance model (assistance_model_file or "
                                           "assistance_model_topic)")
        elif slave.problem and self.enabled:
            output = self.assistance.hold(slave.problem, slave.position)
        else:
            output = self.assistance.tick(slave.position, slave.velocity, slave.age(now), dt,
                                          self.enabled)
        self._report(output)
        self._publish_assistance(output)

    def _assistance_hold(self, reason: str) -> AssistanceOutput:
        """Holding without an assistance core: the teleoperation's hold (same commands)."""
        held = self.teleoperation.hold(reason, self._slave_measurement())
        return AssistanceOutput(held.command, held.slave_force, None, 0.0, held.status,
                                reason, False)

    def _publish_assistance(self, output: AssistanceOutput) -> None:
        if output.command is not None:
            self._command.publish(Float64MultiArray(data=conv.float64_sequence(output.command)))
        self._feedback.publish(self._master_zero)
        if self.recorder.recording and output.reference is not None:
            self._record_channels(output.reference, output.force)

    def _record_channels(self, reference: FloatArray, force: FloatArray) -> None:
        """The reference and the force on the slave, slave joint order (the assistance
        model's ``reference`` and ``force`` channels), stamped with the arrival time of
        the slave state this tick used, so each pairs with the state it was computed from
        (the reader averages the samples of ticks that used one state)."""
        stamp = self._slave_arrival
        reference_topic, force_topic = self._channel_topics
        self.recorder.joint_state(reference_topic, stamp, self._values["slave_joints"],
                                  reference)
        self.recorder.effort(force_topic, stamp, force)

    def _report(self, output: TeleopOutput | PoseOutput | AssistanceOutput) -> None:
        """Log a hold (with its reason) when it starts, at most once a second while it
        lasts and when it ends; and the start of tracking."""
        nonfinite = "NaN or inf" in output.reason  # check_vector's wording
        if nonfinite:
            self.nonfinite_count += 1
        holding = output.status == HOLD and output.reason != "disabled"  # ~/disable said so
        self._log.update("hold", f"{output.reason}: the slave holds, force zero"
                         if holding else None, "error" if nonfinite else "warning")
        if output.status != self.status and output.status != HOLD:
            self.get_logger().info("assisting along the learned reference"
                                   if self._values["mode"] == "assistance"
                                   else "tracking the master")
        self.status, self.hold_reason = output.status, output.reason
        self.last_output = output

    def _publish(self, output: TeleopOutput | PoseOutput) -> None:
        if isinstance(output, PoseOutput):
            self._publish_pose(output)
            return
        if output.command is not None:
            self._command.publish(Float64MultiArray(data=conv.float64_sequence(output.command)))
        self._feedback.publish(
            Float64MultiArray(data=conv.float64_sequence(output.master_effort)))
        if self.recorder.recording:
            self.recorder.effort(self._topics["master_effort_topic"], time.time(),
                                 output.master_effort)
            if output.reference is not None:
                self._record_channels(output.reference, self._slave_force(output))

    def _slave_force(self, output: TeleopOutput) -> FloatArray:
        """The force the coupling put on the slave: the effort command (effort interface),
        else the virtual coupling ``K (q_ref − q_s) + D q̇_ref`` (the master's, negated)."""
        if self.teleoperation.settings.command_interface == "effort" \
                and output.command is not None:
            return output.command
        return -output.slave_force

    def _publish_pose(self, output: PoseOutput) -> None:
        stamp = self.get_clock().now().to_msg()
        master_frame, slave_frame = self._frames
        command = output.command
        if command is not None and command.size == 6:
            twist = TwistStamped()
            twist.header.stamp, twist.header.frame_id = stamp, slave_frame
            conv.fill_vector3(twist.twist.linear, command[:3])
            conv.fill_vector3(twist.twist.angular, command[3:])
            self._command.publish(twist)
        elif command is not None:
            target = PoseStamped()
            target.header.stamp, target.header.frame_id = stamp, slave_frame
            conv.fill_pose(target.pose, command)
            self._command.publish(target)
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = stamp, master_frame
        conv.fill_vector3(wrench.wrench.force, output.master_force)
        self._feedback.publish(wrench)
        if self.recorder.recording:
            self.recorder.wrench(self._topics["master_wrench_topic"], time.time(),
                                 master_frame, output.master_force, np.zeros(3))

    def _publish_zero(self, reason: str) -> None:
        """The holding output (never NaN, never raises)."""
        try:
            if self._values["mode"] == "assistance":
                self._publish_assistance(
                    self.assistance.hold(reason, self._slave_measurement())
                    if self.assistance is not None else self._assistance_hold(reason))
                return
            self._publish(self.teleoperation.hold(reason, self._slave_measurement()))
        except Exception as err:  # a zero that cannot be sent must not end the node
            self.get_logger().error(f"could not publish zero: {type(err).__name__}: {err}",
                                    throttle_duration_sec=1.0)


def main(args: list[str] | None = None) -> None:
    """Executable ``teleop_mapping``."""
    from lfd_ros.nodes.runner import run

    run(TeleopMappingNode, args, deadline_tick=True)
