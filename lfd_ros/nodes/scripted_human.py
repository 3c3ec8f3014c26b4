"""Scripted human node: a therapist or a child pushing a (simulated) arm, as a separate
process, for tests and the demo of tele-cooperative assistance (issue 11, item 8).

A thin translation layer around the ROS-free core
:mod:`lfd_ros.control.scripted_human`: each tick (``rate_hz``, default 100) the newest
``sensor_msgs/JointState`` of the arm this human holds (``state_topic``, the joints
``joint_names`` by name) goes to the core, and the human's push goes out on
``force_topic`` (``std_msgs/Float64MultiArray``, one value per joint in ``joint_names``
order, N m or N: meant for ``sim_robot``'s ``~/external_force`` in effort mode, e.g.
``/slave/sim_robot/external_force``).

**The motion** (both roles): waypoints ``reference_times`` (K,) s, strictly increasing from
0, and ``reference_positions`` (K·D, row major: waypoint after waypoint, D =
``len(joint_names)``), joined by minimum-jerk segments at rest at each waypoint
(:func:`lfd_ros.control.waypoints.minimum_jerk`, ``x_k + (x_{k+1} − x_k)(10s³ − 15s⁴ +
6s⁵)``) sampled at :data:`REFERENCE_RATE_HZ` into a
:class:`~lfd_ros.control.scripted_human.ReferenceTrajectory`. The script time ``t`` runs
from ``~/start`` (``time.monotonic()``); before 0 and after the last waypoint the
reference is at rest at its first / last point.

**role: therapist** — its arm is the master. Effort
(:class:`~lfd_ros.control.scripted_human.ScriptedTherapist`, all in master space)::

    u_th = K_t (x_ref − x_m) + D_t (ẋ_ref − ẋ_m) + K_c (x_ref − x_s) + D_c (ẋ_ref − ẋ_s)

``K_t, D_t, K_c, D_c`` = ``tracking_stiffness``, ``tracking_damping``,
``correction_stiffness``, ``correction_damping``; ``‖u_th‖ ≤ max_effort``. The slave
(``slave_state_topic``, joints ``slave_joints``: one per master joint, ``""`` = none;
``[]`` or ``[""]``: no slave, no correction at all) is seen in master space through the
inverse of the diagonal map ``q_s = sign · scale · q_m + offset`` (``slave_sign``,
``slave_scale``, ``slave_offset``)::

    x_s = (q_s − offset) / (sign · scale),      ẋ_s = q̇_s / (sign · scale)

A master joint without a slave joint gets no correction (``x_s = x_ref``); a stale,
missing or NaN slave state drops the correction on every joint (a therapist keeps moving
the master along the motion when she cannot see the slave), logged once per change.

**role: child** — its arm is the slave, its target the reference (in its own joint
space). Effort (:class:`~lfd_ros.control.scripted_human.ScriptedChild`)::

    u_ch(t) = k (r(t − δ) − x(t − δ)) − d ẋ(t − δ) + A sin(2π f t + φ) + n(t)

``k, d, δ, A, f, σ`` = ``gain``, ``damping``, ``delay``, ``tremor_amplitude``,
``tremor_frequency``, ``noise_std`` (seeded by ``seed``), ``‖u_ch‖ ≤ max_effort``. ``~/start``
resets it (the seed's first draw, nothing perceived for the first δ s).

Velocities come from the JointState; a message without velocities gives the finite
difference of the last two positions over their arrival times (zero before two).

Topics out: ``force_topic`` every tick (zero when not pushing); ``~/target``
(``sensor_msgs/JointState``, ``joint_names``, position = the reference now, velocity = its
velocity) every tick while started, for an observer measuring the distance to it.

Services (``std_srvs/Trigger``): ``~/start`` (the script from t = 0 now; again while
running: restart), ``~/stop`` (stop pushing: zero at once, then zero at the rate).
``start_on_launch: true`` starts at construction. Before the start and after a stop the
node publishes zero at the rate (safe for a sim that times a force out and for one that
holds the last one).

Safety: an own-arm state older than ``state_timeout`` (or none yet, or malformed, or
NaN/inf) → zero force, logged once per change; every tick is guarded (an exception → zero,
logged throttled, the node goes on); no NaN or inf is ever published; zero on ``~/stop``
and on shutdown (Ctrl-C, SIGTERM: :mod:`lfd_ros.nodes.runner`). Parameters: :data:`SPECS`
(``config/scripted_human.yaml``); the parameters of the other role are checked but unused.
Bad values (negative gains, wrong sizes, times that do not increase, an unknown role) are
refused at start (the constructor raises ``ValueError``) and at set time, with a reason
naming the parameter. A change at run time rebuilds the human at once (the script time
runs on; a child starts perceiving again, δ s late).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from lfd_ros.control.scripted_human import (
    ChildSettings,
    ReferenceTrajectory,
    ScriptedChild,
    ScriptedTherapist,
    TherapistSettings,
)
from lfd_ros.control.waypoints import minimum_jerk
from lfd_ros.data import conversions as conv
from lfd_ros.models.inputs import check_per_axis
from lfd_ros.nodes.condition_logger import ConditionLogger
from lfd_ros.nodes.construction import destroyed_on_failure
from lfd_ros.nodes.delivery import wait_for_delivery
from lfd_ros.nodes.parameters import Spec, current_values, declare, in_range, one_of
from lfd_ros.nodes.qos import COMMAND_QOS, STATE_QOS
from lfd_ros.nodes.teleop_inputs import JointStateInput

FloatArray = NDArray[np.float64]

__all__ = ["REFERENCE_RATE_HZ", "ROLES", "SPECS", "ScriptedHumanNode", "build", "main"]

ROLES = ("therapist", "child")

#: Samples per second of the minimum-jerk reference built from the waypoints.
REFERENCE_RATE_HZ = 100.0

STRINGS = Parameter.Type.STRING_ARRAY
DOUBLES = Parameter.Type.DOUBLE_ARRAY

#: Arrivals closer than this (s) do not update a finite-difference velocity.
MIN_INTERVAL = 1e-4

SPECS = (
    Spec("role", "therapist", "therapist (pushes the master along the motion, corrects the "
         "slave) | child (its own weak, late, trembling effort on the slave)",
         read_only=True, check=one_of(*ROLES)),
    Spec("joint_names", ["joint1"], "the joints of the arm this human holds, read by name "
         "from state_topic; the order of force_topic and ~/target", read_only=True,
         list_type=STRINGS),
    Spec("state_topic", "/master/joint_states", "sensor_msgs/JointState of the arm this "
         "human holds (therapist: the master, child: the slave)", read_only=True),
    Spec("force_topic", "/master/sim_robot/external_force", "the push out, "
         "std_msgs/Float64MultiArray in joint_names order, N m (sim_robot's "
         "~/external_force)", read_only=True),
    Spec("rate_hz", 100.0, "tick (and publishing) rate, Hz", read_only=True,
         check=in_range(0.0, 2000.0, low_open=True)),
    Spec("state_timeout", 0.1, "a state older than this (s) counts as missing: own arm -> "
         "zero force, therapist's slave -> no correction", check=in_range(0.0, 60.0,
                                                                         low_open=True)),
    Spec("start_on_launch", False, "start the script at construction (else ~/start)",
         read_only=True),
    Spec("reference_times", [0.0, 2.0], "waypoint times, s: strictly increasing from 0.0 "
         "(K >= 2)", list_type=DOUBLES),
    Spec("reference_positions", [0.0, 0.5], "waypoint positions, K x D row major (waypoint "
         "after waypoint), in this arm's joint space, rad", list_type=DOUBLES),
    # therapist
    Spec("slave_state_topic", "/slave/joint_states", "therapist: the slave's "
         "sensor_msgs/JointState", read_only=True),
    Spec("slave_joints", [], "therapist: per master joint the slave joint it maps to "
         "('' = none: no correction on it); [] or [''] = no slave, no correction at all",
         read_only=True, list_type=STRINGS),
    Spec("slave_sign", [1.0], "therapist: per master joint +1 or -1 of the map q_s = sign "
         "scale q_m + offset (one value or one per joint)", list_type=DOUBLES),
    Spec("slave_scale", [1.0], "therapist: per master joint slave rad per master rad, > 0 "
         "(one value or one per joint)", list_type=DOUBLES),
    Spec("slave_offset", [0.0], "therapist: per master joint rad added after the scaling "
         "(one value or one per joint)", list_type=DOUBLES),
    Spec("tracking_stiffness", [200.0], "therapist: K_t >= 0, N m/rad, moving the master "
         "along the motion (one value or one per joint)", list_type=DOUBLES),
    Spec("tracking_damping", [30.0], "therapist: D_t >= 0, N m s/rad (one value or one per "
         "joint)", list_type=DOUBLES),
    Spec("correction_stiffness", [100.0], "therapist: K_c >= 0, N m/rad, on the slave's "
         "deviation from the reference (one value or one per joint)", list_type=DOUBLES),
    Spec("correction_damping", [0.0], "therapist: D_c >= 0, N m s/rad, on the slave's "
         "velocity error (one value or one per joint)", list_type=DOUBLES),
    # child
    Spec("gain", [20.0], "child: k >= 0, N m/rad, its (weak) pull toward the target (one "
         "value or one per joint)", list_type=DOUBLES),
    Spec("damping", [0.0], "child: d >= 0, N m s/rad, on its own perceived velocity (one "
         "value or one per joint)", list_type=DOUBLES),
    Spec("delay", 0.3, "child: delta, s, how late it perceives the target and its arm",
         check=in_range(0.0, 10.0)),
    Spec("tremor_amplitude", [1.0], "child: A >= 0, N m, of the tremor sinusoid (one value "
         "or one per joint)", list_type=DOUBLES),
    Spec("tremor_frequency", 4.0, "child: f, Hz, of the tremor",
         check=in_range(0.0, 1000.0, low_open=True)),
    Spec("noise_std", 0.3, "child: sigma, N m, of the white noise on its effort",
         check=in_range(0.0, 1e3)),
    Spec("seed", 0, "child: seed of the tremor phases and the noise, >= 0",
         check=in_range(0, 2**62)),
    # both
    Spec("max_effort", 0.0, "limit on the norm of the push, N m (0.0 = none)",
         check=in_range(0.0, math.inf)),
)


# ---------------------------------------------------------------------------- the core


@dataclass(frozen=True)
class SlaveMap:
    """The therapist's view of the slave: ``names`` (the slave joints used, in order),
    ``used`` (D,) which master joints have one, and per master joint ``gain`` = sign ·
    scale and ``offset``."""

    names: tuple[str, ...]
    used: NDArray[np.bool_]
    gain: FloatArray
    offset: FloatArray

    def to_master(self, position: FloatArray, velocity: FloatArray,
                  reference: tuple[FloatArray, FloatArray]) -> tuple[FloatArray, FloatArray]:
        """The slave's state (positions, velocities of ``names``) in master space (D,)
        each; master joints without a slave joint get the reference (no correction)."""
        x_ref, v_ref = reference
        x_s, v_s = x_ref.copy(), v_ref.copy()
        used = self.used
        x_s[used] = (position - self.offset[used]) / self.gain[used]
        v_s[used] = velocity / self.gain[used]
        return x_s, v_s


@dataclass(frozen=True)
class Human:
    """What :func:`build` makes of the parameters."""

    reference: ReferenceTrajectory
    therapist: ScriptedTherapist | None
    child: ScriptedChild | None
    slave: SlaveMap | None


def _names(values: dict[str, Any]) -> list[str]:
    names = list(values["joint_names"])
    if not names:
        raise ValueError("joint_names is empty: name at least one joint")
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"joint_names names {', '.join(duplicates)} more than once")
    return names


def _per_joint(values: dict[str, Any], name: str, size: int, *, low: float | None = 0.0,
               low_open: bool = False) -> FloatArray:
    """A per-joint list parameter: one value (every joint) or one per joint → (D,)."""
    entries = [float(v) for v in values[name]]
    if len(entries) not in (1, size):
        raise ValueError(f"{name} has {len(entries)} values; needs 1 or {size} (one per "
                         "joint of joint_names)")
    return check_per_axis(name, entries[0] if len(entries) == 1 else entries, size, low=low,
                          low_open=low_open)


def _reference(values: dict[str, Any], size: int) -> ReferenceTrajectory:
    times = [float(v) for v in values["reference_times"]]
    positions = [float(v) for v in values["reference_positions"]]
    if len(times) < 2:
        raise ValueError(f"reference_times has {len(times)} values; needs at least 2 "
                         "waypoints")
    if not all(math.isfinite(v) for v in times):
        raise ValueError("reference_times must be finite")
    if times[0] != 0.0:
        raise ValueError(f"reference_times[0] = {times[0]}: must be 0.0 (the script's start)")
    for k in range(1, len(times)):
        if not times[k] > times[k - 1]:
            raise ValueError(f"reference_times must increase strictly: reference_times[{k}] "
                             f"= {times[k]} after reference_times[{k - 1}] = {times[k - 1]}")
    if len(positions) != len(times) * size:
        raise ValueError(f"reference_positions has {len(positions)} values; needs "
                         f"{len(times) * size} ({len(times)} waypoints x {size} joints, row "
                         "major)")
    if not all(math.isfinite(v) for v in positions):
        raise ValueError("reference_positions must be finite")
    samples, sampled = minimum_jerk(times, np.reshape(positions, (len(times), size)),
                                    REFERENCE_RATE_HZ)
    return ReferenceTrajectory(samples, sampled)


def _slave_map(values: dict[str, Any], size: int) -> SlaveMap | None:
    names = [str(n) for n in values["slave_joints"]]
    sign = _per_joint(values, "slave_sign", size, low=None)
    scale = _per_joint(values, "slave_scale", size, low_open=True)
    offset = _per_joint(values, "slave_offset", size, low=None)
    bad = [i for i in range(size) if abs(sign[i]) != 1.0]
    if bad:
        raise ValueError(f"slave_sign[{bad[0]}] = {sign[bad[0]]}: must be +1 or -1")
    used_names = [n for n in names if n not in ("", "-")]
    if not used_names:  # [] or [""]: no slave
        return None
    if len(names) != size:
        raise ValueError(f"slave_joints has {len(names)} entries; needs one per joint of "
                         f"joint_names ({size}; '' = none) or none at all")
    duplicates = sorted({n for n in used_names if used_names.count(n) > 1})
    if duplicates:
        raise ValueError(f"slave_joints names {', '.join(duplicates)} more than once")
    used = np.array([n not in ("", "-") for n in names])
    return SlaveMap(tuple(used_names), used, sign * scale, offset)


def _limit(values: dict[str, Any]) -> float | None:
    limit = float(values["max_effort"])
    return limit if limit > 0 else None


def build(values: dict[str, Any]) -> Human:
    """The reference and the human of the parameter ``values`` (both roles' settings
    checked, the role's human built).

    Raises
    ------
    ValueError
        Naming the parameter.
    """
    if values["role"] not in ROLES:
        raise ValueError(f"role must be one of {', '.join(ROLES)}, got {values['role']!r}")
    size = len(_names(values))
    reference = _reference(values, size)
    slave = _slave_map(values, size)
    therapist_settings = TherapistSettings(
        tracking_stiffness=_per_joint(values, "tracking_stiffness", size),
        tracking_damping=_per_joint(values, "tracking_damping", size),
        correction_stiffness=_per_joint(values, "correction_stiffness", size),
        correction_damping=_per_joint(values, "correction_damping", size),
        max_effort=_limit(values))
    child_settings = ChildSettings(
        gain=_per_joint(values, "gain", size), damping=_per_joint(values, "damping", size),
        delay=float(values["delay"]),
        tremor_amplitude=_per_joint(values, "tremor_amplitude", size),
        tremor_frequency=float(values["tremor_frequency"]),
        noise_std=float(values["noise_std"]), seed=int(values["seed"]),
        max_effort=_limit(values))
    if values["role"] == "therapist":
        return Human(reference, ScriptedTherapist(reference, therapist_settings), None, slave)
    return Human(reference, None, ScriptedChild(child_settings, size), None)


# ---------------------------------------------------------------------------- inputs


class ArmState:
    """The newest state of one arm (a :class:`~lfd_ros.nodes.teleop_inputs.
    JointStateInput`), with a finite-difference velocity when the messages have none."""

    def __init__(self, names: list[str] | tuple[str, ...], topic: str) -> None:
        self.topic = topic
        self.input = JointStateInput(list(names), topic)
        self.velocity = np.zeros(len(names))
        self._previous: tuple[float, FloatArray] | None = None

    def take(self, msg: JointState) -> None:
        """Read ``msg``."""
        state = self.input
        state.take(msg)
        if state.problem or state.position is None:
            return
        if state.velocity is not None:
            self.velocity = state.velocity
        elif self._previous is not None:
            interval = state.received_at - self._previous[0]
            if interval > MIN_INTERVAL:
                self.velocity = (state.position - self._previous[1]) / interval
        self._previous = (state.received_at, state.position)

    def state(self, now: float, timeout: float
              ) -> tuple[FloatArray | None, FloatArray | None, str]:
        """``(position, velocity, problem)``: the state, or None and why not."""
        state = self.input
        age = state.age(now)
        if state.received_at == -math.inf:
            return None, None, f"no state yet on {self.topic}"
        if age > timeout:
            return None, None, (f"the state on {self.topic} is {age:.2f} s old "
                                f"(state_timeout {timeout} s)")
        if state.problem:
            return None, None, state.problem
        position, velocity = state.position, self.velocity
        if position is None:
            return None, None, f"no state yet on {self.topic}"
        if not (np.isfinite(position).all() and np.isfinite(velocity).all()):
            return None, None, f"the state on {self.topic} has a NaN or inf value"
        return position, velocity, ""


# ---------------------------------------------------------------------------- the node


class ScriptedHumanNode(Node):
    """A scripted therapist or child; see the module docstring.

    Public state: ``role``, ``joint_names``, ``started``, ``script_time`` (s since
    ``~/start`` at the last tick, None when not started), ``reason`` (why the force is zero,
    "" while pushing), ``correction_reason`` (therapist: why there is no correction, ""
    while correcting), ``last_effort`` (D,) the last force published, ``failed_ticks``,
    ``nonfinite_count`` (ticks zeroed for a NaN/inf value the core computed; a NaN state is
    refused where it comes in and ``reason`` names it), ``human`` (the core objects).
    """

    @destroyed_on_failure
    def __init__(self, node_name: str = "scripted_human", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._log = ConditionLogger(self)
        values = declare(self, SPECS, self._validate)
        self.role = values["role"]
        self.joint_names = tuple(values["joint_names"])
        self.rate_hz = float(values["rate_hz"])
        self.period = 1.0 / self.rate_hz
        self.started = False
        self.script_time: float | None = None
        self.reason = "not started"
        self.correction_reason = ""
        self.failed_ticks = self.nonfinite_count = 0
        self.last_effort = np.zeros(len(self.joint_names))
        self._start_time = 0.0
        self._idle_reason = "not started"
        self._on_parameters_set([])
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.arm = ArmState(self.joint_names, self.resolve_topic_name(values["state_topic"]))
        self.create_subscription(JointState, values["state_topic"], self.arm.take, STATE_QOS)
        self.slave: ArmState | None = None
        if self.human.slave is not None:
            self.slave = ArmState(self.human.slave.names,
                                  self.resolve_topic_name(values["slave_state_topic"]))
            self.create_subscription(JointState, values["slave_state_topic"], self.slave.take,
                                     STATE_QOS)
        self._force = self.create_publisher(Float64MultiArray, values["force_topic"],
                                            COMMAND_QOS)
        self._target = self.create_publisher(JointState, "~/target", 10)
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/stop", self._on_stop)
        self.create_timer(self.period, self._tick)
        if values["start_on_launch"]:
            self.start()

    # ----------------------------------------------------------------- parameters

    def _raw_values(self, values: dict[str, Any]) -> dict[str, Any]:
        """``values`` with ``slave_joints`` as set (its ``""`` entries mean "none" here;
        :func:`~lfd_ros.nodes.parameters.declare` drops them)."""
        try:
            raw = self.get_parameter("slave_joints").value
        except ParameterUninitializedException:
            raw = None
        return {**values, "slave_joints": list(raw or [])}

    def _validate(self, values: dict[str, Any]) -> None:
        build(self._raw_values(values))

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        """A new (already validated) configuration: a new human, at once."""
        self.human = build(self._raw_values(current_values(self, SPECS)))
        if parameters:
            self.get_logger().info("parameters changed: " + ", ".join(
                p.name for p in parameters))

    # ----------------------------------------------------------------- services

    def start(self) -> None:
        """Run the script from t = 0 now (the child starts again from its seed)."""
        if self.human.child is not None:
            self.human.child.reset()
        self._start_time = time.monotonic()
        self.started = True
        self.get_logger().info(f"{self.role}: script started "
                               f"({self.human.reference.duration:.2f} s motion)")

    def stop(self) -> None:
        """Stop pushing: zero now, and zero at the rate from now on."""
        self.started = False
        self.script_time = None
        self._idle_reason = "stopped"
        self._publish_zero("stopped")

    def _on_start(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.start()
        response.success, response.message = True, "started"
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        self.stop()
        response.success, response.message = True, "stopped; zero force (~/start restarts)"
        return response

    def on_exit(self) -> None:
        """Zero force, and wait for it to be acknowledged (called by the executable)."""
        self.started = False
        self._publish_zero("shutting down")
        if wait_for_delivery((self._force,)):
            self.get_logger().warning("zero force not acknowledged")

    # ----------------------------------------------------------------- control

    def _tick(self) -> None:
        """One guarded tick: whatever fails, zero is published and the cause logged."""
        try:
            self._control_tick()
        except Exception as err:  # the loop must survive anything
            self.failed_ticks += 1
            self.get_logger().error(f"tick failed ({type(err).__name__}: {err}): zero force",
                                    throttle_duration_sec=1.0)
            self._publish_zero(f"{type(err).__name__}: {err}")

    def _control_tick(self) -> None:
        if not self.started:
            self._publish(None, self._idle_reason)
            return
        now = time.monotonic()
        t = now - self._start_time
        self.script_time = t
        reference = self.human.reference.at(t)
        self._publish_target(*reference)
        timeout = float(self.get_parameter("state_timeout").value)
        position, velocity, problem = self.arm.state(now, timeout)
        if problem:
            if "NaN or inf" in problem:
                self.nonfinite_count += 1
            self._publish(None, problem)
            return
        assert position is not None and velocity is not None
        if self.human.therapist is not None:
            x_s, v_s = self._slave_in_master(now, timeout, reference)
            effort = self.human.therapist.effort(t, position, velocity, x_s, v_s).effort
        else:
            assert self.human.child is not None
            effort = self.human.child.effort(t, reference[0], position, velocity)
        self._publish(effort, "")

    def _slave_in_master(self, now: float, timeout: float,
                         reference: tuple[FloatArray, FloatArray]
                         ) -> tuple[FloatArray, FloatArray]:
        """The slave's state in master space; the reference (no correction) where there is
        no slave joint or no usable slave state (logged once per change)."""
        slave_map = self.human.slave
        if slave_map is None or self.slave is None:
            return reference[0].copy(), reference[1].copy()
        position, velocity, problem = self.slave.state(now, timeout)
        if problem != self.correction_reason:
            if problem:
                self.get_logger().warning(f"{problem}: moving the master without correcting "
                                          "the slave")
            else:
                self.get_logger().info("correcting the slave's deviation")
            self.correction_reason = problem
        if problem or position is None or velocity is None:
            return reference[0].copy(), reference[1].copy()
        return slave_map.to_master(position, velocity, reference)

    def _report(self, reason: str) -> None:
        """Log the start of pushing and of a deliberate pause; a hold for a missing, old
        or refused state at its start, once a second while it lasts and at its end."""
        deliberate = reason in ("not started", "stopped", "shutting down")
        self._log.update("hold", f"{reason}: zero force" if reason and not deliberate
                         else None)
        if reason != self.reason:
            if not reason:
                self.get_logger().info(f"{self.role}: pushing")
            elif deliberate:
                self.get_logger().info(f"{self.role} {reason}: zero force")
        self.reason = reason

    def _publish(self, effort: FloatArray | None, reason: str) -> None:
        """Publish ``effort`` (None, wrongly sized or not finite: zero)."""
        size = len(self.joint_names)
        if effort is not None and (np.shape(effort) != (size,)
                                   or not np.isfinite(effort).all()):
            reason = reason or "the effort is not finite"
            self.get_logger().error(f"{reason}: zero force", throttle_duration_sec=1.0)
            effort = None
        if effort is None:
            effort = np.zeros(size)
        self._report(reason)
        self.last_effort = np.array(effort, dtype=np.float64)
        self._force.publish(Float64MultiArray(data=conv.float64_sequence(self.last_effort)))

    def _publish_zero(self, reason: str) -> None:
        """Zero force (never raises)."""
        try:
            self._publish(None, reason)
        except Exception as err:  # a zero that cannot be sent must not end the node
            self.get_logger().error(f"could not publish zero: {type(err).__name__}: {err}",
                                    throttle_duration_sec=1.0)

    def _publish_target(self, position: FloatArray, velocity: FloatArray) -> None:
        msg = JointState(name=list(self.joint_names))
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.position = conv.float64_sequence(position)
        msg.velocity = conv.float64_sequence(velocity)
        self._target.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Executable ``scripted_human``."""
    from lfd_ros.nodes.runner import run

    run(ScriptedHumanNode, args)
