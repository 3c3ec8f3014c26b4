"""``lfd demo``: the end-to-end main job on the bundled bags, with no robot.

Each scenario runs its nodes as users run them beside a robot stack: the learner, the
generator and sim_robot are separate processes (:mod:`lfd_ros.nodes.launch`), in a ROS
domain of their own (:mod:`lfd_ros.nodes.domain`), each node's output in
``output/demo_logs/<scenario>/<node>.log``. The learner fits a model from a bundled bag
and publishes it, the generator runs it at 200 Hz, sim_robot plays the robot, started away
from every demonstration.

This process only observes, with one rclpy node (:class:`Observer`): it records the state
and the commands, takes the learner's ``~/model`` and ``~/summary`` and the generator's
``~/motion_done`` and ``/diagnostics``, and prints progress while the model is fitted and
the robot moves; it also records the generator's RViz markers (``/generator/markers``,
latched). At the end it prints a summary (fit time, time to converge, final error,
achieved rate, tick time p50/p99), writes the recording to a bag and draws a PNG of the
demonstrations, the robot's path and the SEDS vector field, and one of the markers as RViz
shows them, rendered from the bag (``output/demo_markers.png``, docs/rviz.md).

1. ``planar_seds``: SEDS on the C-shaped strokes, a pose robot driven by TwistStamped
   commands (as MoveIt Servo would be).
2. ``arm_dmp``: a DMP on the 7-joint arm motions, a joint robot driven by a ros2_control
   style Float64MultiArray velocity command.
3. ``arm_jtds``: JT-DS on the 7-joint reaches (one Cartesian target, many postures); the
   demo gives the generator a target on ``~/goal`` (x, y, z) that no demonstration ended
   at, and the arm reaches it in task space from a start in no demonstration; it prints
   how far the final posture is from the demonstrated ones.
4. ``tele_coop``: tele-cooperative demonstrations through a 3-joint master and a 2-joint
   slave with a scripted therapist and child, the assistance learned from them, then given
   by the slave alone; it prints how much closer to the motion the child moves with
   assistance than without (:mod:`lfd_ros.nodes.demo_teleop`).

Every wait has a timeout; a node that exits early is reported with its last lines; the
nodes are stopped (SIGINT, SIGKILL after a grace period) whatever happens, Ctrl-C included.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from lfd_ros.data import bags, synthetic
from lfd_ros.data import conversions as conv
from lfd_ros.data.example_bags import bundled_bags_dir
from lfd_ros.errors import LfdError
from lfd_ros.evaluation.plotting import plot_markers, plot_planar, read_marker_arrays
from lfd_ros.models.base import MotionModel
from lfd_ros.models.serialization import model_from_json
from lfd_ros.nodes import learner
from lfd_ros.nodes.domain import unique_domain_id
from lfd_ros.nodes.launch import NodeProcess, stop_all
from lfd_ros.nodes.loopback_transport import PROFILE_VARIABLE, write_loopback_profile
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.pipeline import FitConfig, read

if TYPE_CHECKING:
    from lfd_ros.nodes.demo_teleop import TeleopOutcome

PLANAR_START = [-0.13, 0.11, 0.0, 0.0, 0.0, 0.0, 1.0]  # above and left of every C stroke
ARM_START = [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]
#: The JT-DS scenario: where the arm starts (in no demonstration) and how far from the
#: demonstrated Cartesian target the target given on ~/goal is, m.
REACH_START = [0.3, -0.5, -0.3, -2.0, 0.2, 1.9, 0.5]
REACH_GOAL_OFFSET = (0.06, -0.08, 0.05)
#: Set in the environment of the nodes and of the observer unless the user set them.
ROS_DEFAULTS = {
    # UDP only: a shared-memory publish stall (docs/transport.md).
    "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
}
#: Set by the user, any of these says how far the nodes discover: then the demo leaves
#: discovery as it is; otherwise its nodes (and its robot commands) stay on this machine
#: through the loopback-only UDP profile (lfd_ros.nodes.loopback_transport; not
#: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, which brings shared memory back).
DISCOVERY_CHOICES = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS",
                     PROFILE_VARIABLE, "FASTDDS_DEFAULT_PROFILES_FILE")
#: The nodes' default names, hence their topics.
MODEL_TOPIC, SUMMARY_TOPIC = "/learner/model", "/learner/summary"
DONE_TOPIC, DIAGNOSTICS_TOPIC = "/generator/motion_done", "/diagnostics"
START_SERVICE, GOAL_TOPIC = "/generator/start", "/generator/goal"
MARKERS_TOPIC, MARKER_ARRAY = "/generator/markers", "visualization_msgs/msg/MarkerArray"
#: Recording: best effort matches reliable and best-effort publishers alike and never makes
#: a node's publisher wait for this process.
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.BEST_EFFORT)
#: The generator's markers are latched: reliable and transient local, so none is missed.
MARKERS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Keys of the generator's /diagnostics kept for the summary.
STATISTICS = ("achieved_rate_hz", "tick_p50_us", "tick_p99_us")


@dataclass(frozen=True)
class Scenario:
    """One learner + generator + sim_robot run: each node's parameters, the state and
    command topics (topic, message type), and the unit of the distance to the target."""

    name: str
    description: str
    learner: dict[str, Any]
    generator: dict[str, Any]
    sim: dict[str, Any]
    state: tuple[str, Any]
    command: tuple[str, Any]
    unit: str
    #: A target for ``~/goal`` before the start: the model's goal shifted by this (None:
    #: the model's own goal).
    goal_offset: tuple[float, ...] | None = None

    def fit_config(self) -> FitConfig:
        """The learner's :class:`FitConfig` (its defaults with this scenario's values)."""
        values = {spec.name: spec.default for spec in learner.SPECS}
        return learner.config_from_parameters({**values, **self.learner})

    def what_is_fitted(self) -> str:
        """E.g. ``SEDS on planar_c_shape``."""
        names = ", ".join(Path(path).name for path in self.learner["bag_paths"])
        return f"{self.learner['model_type'].upper()} on {names}"


def scenarios(bag_folder: Path) -> list[Scenario]:
    """The learner + generator scenarios of the demo, reading bags from ``bag_folder``."""
    arm = list(synthetic.PANDA_ARM_JOINTS)
    return [
        Scenario(
            "planar_seds",
            "SEDS on the C strokes, pose robot, TwistStamped commands",
            learner={"bag_paths": [str(bag_folder / "planar_c_shape")],
                     "topic": "/stylus/point", "dims": ["x", "y"], "model_type": "seds",
                     "n_components": 5},
            generator={"rate_hz": 200.0, "state_source": "pose",
                       "state_topic": "/end_effector/pose", "outputs": ["twist"],
                       "max_velocity": [0.5], "autostart": False,
                       # ~/markers: the demonstrations drawn as the learner reads them
                       "demonstration_bags": [str(bag_folder / "planar_c_shape")],
                       "demonstration_topic": "/stylus/point"},
            sim={"mode": "pose", "command_topic": "/servo_node/delta_twist_cmds",
                 "state_topic": "/end_effector/pose", "initial_positions": PLANAR_START},
            state=("/end_effector/pose", PoseStamped),
            command=("/servo_node/delta_twist_cmds", TwistStamped),
            unit="m",
        ),
        Scenario(
            "arm_dmp",
            "DMP on the 7-joint arm motions, joint robot, velocity controller commands",
            learner={"bag_paths": [str(bag_folder / "arm_7dof")], "joints": arm,
                     "model_type": "dmp"},
            generator={"rate_hz": 200.0, "max_velocity": [2.0], "autostart": False},
            sim={"joint_names": arm, "initial_positions": ARM_START},
            state=("/joint_states", JointState),
            command=("/forward_velocity_controller/commands", Float64MultiArray),
            unit="rad",
        ),
        Scenario(
            "arm_jtds",
            "JT-DS on the 7-joint reaches, a target on ~/goal no demonstration ended at, "
            "joint robot, velocity controller commands",
            learner={"bag_paths": [str(bag_folder / "reach_7dof")], "joints": arm,
                     "model_type": "jtds", "n_components": 0, "goal_tolerance": 0.001},
            generator={"rate_hz": 200.0, "max_velocity": [1.0], "autostart": False},
            sim={"joint_names": arm, "initial_positions": REACH_START},
            state=("/joint_states", JointState),
            command=("/forward_velocity_controller/commands", Float64MultiArray),
            unit="m",
            goal_offset=REACH_GOAL_OFFSET,
        ),
    ]


@dataclass(frozen=True)
class Timeouts:
    """How long each wait of a scenario lasts at most, s."""

    #: From starting the nodes to the learner's model.
    fit: float = 180.0
    #: From the model to the generator's first command.
    start: float = 30.0
    #: From the accepted ``~/start`` request to ``motion_done``.
    motion: float = 60.0
    #: From SIGINT to SIGKILL when the nodes are stopped.
    stop_grace: float = 10.0


@dataclass
class Outcome:
    """What one scenario measured (None: not measured, the scenario failed before)."""

    name: str
    model: str
    fit_time_s: float | None
    converge_time_s: float | None
    final_error: float | None
    reached: bool
    #: From the generator's last /diagnostics: :data:`STATISTICS`.
    statistics: dict[str, float]
    #: Every recorded state: poses (T, 7) or joint positions (T, J).
    states: np.ndarray
    motion_model: MotionModel | None = None
    recorded: dict[str, list[tuple[float, Any]]] = field(default_factory=dict)
    #: Why the scenario did not reach its goal ("" when it did).
    failure: str = ""


class ScenarioFailedError(Exception):
    """A scenario cannot go on; the message says why (with a node's last lines)."""


def observer_node(name: str, domain_id: int
                  ) -> tuple[rclpy.Context, Node, SingleThreadedExecutor]:
    """A node ``name`` (no parameter services) in a context of its own on ``domain_id``,
    and an executor spinning it; rclpy installs no signal handlers (the demo stops its
    nodes itself on Ctrl-C)."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(name, context=context, start_parameter_services=False)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
    except BaseException:
        rclpy.try_shutdown(context=context)
        raise
    return context, node, executor


class Observer:
    """The demo's one ROS node, in a context of its own on ``domain_id``.

    It records the state and command topics (wall time of arrival, message), and keeps the
    learner's model and summary, the generator's ``motion_done`` and its last statistics,
    with the ``time.monotonic()`` of their arrival.
    """

    def __init__(self, scenario: Scenario, domain_id: int) -> None:
        self.context, self.node, self.executor = observer_node("lfd_demo_observer", domain_id)
        self.recorded: dict[str, list[tuple[float, Any]]] = {}
        for topic, kind in (scenario.state, scenario.command):
            samples: list[tuple[float, Any]] = []
            self.recorded[topic] = samples
            self.node.create_subscription(
                kind, topic, lambda msg, s=samples: s.append((time.time(), msg)), RECORD_QOS)
        markers: list[tuple[float, Any]] = []
        self.recorded[MARKERS_TOPIC] = markers
        self.node.create_subscription(MarkerArray, MARKERS_TOPIC,
                                      lambda msg: markers.append((time.time(), msg)),
                                      MARKERS_QOS)
        self.state_topic, self.command_topic = scenario.state[0], scenario.command[0]
        self.model: MotionModel | None = None
        self.model_at: float | None = None
        self.model_error = ""
        self.summary: dict[str, Any] | None = None
        self.done_at: float | None = None
        self.statistics: dict[str, float] = {}
        self.statistics_at: float | None = None
        #: The class name of the generator's model, from its /diagnostics ("": not yet).
        self.generator_model = ""
        self.first_command_at: float | None = None
        #: When the ``~/start`` request that the generator accepted was sent (monotonic s).
        self.started_at: float | None = None
        self._start_client = self.node.create_client(Trigger, START_SERVICE)
        self._goal_publisher = self.node.create_publisher(Float64MultiArray, GOAL_TOPIC, 10)
        #: The target given on ``~/goal`` (None: the model's own).
        self.goal: np.ndarray | None = None
        self._start_call: tuple[float, Any] | None = None
        self.node.create_subscription(String, MODEL_TOPIC, self._on_model, MODEL_QOS)
        self.node.create_subscription(String, SUMMARY_TOPIC, self._on_summary, MODEL_QOS)
        self.node.create_subscription(Bool, DONE_TOPIC, self._on_done, MODEL_QOS)
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                      self._on_diagnostics, 10)

    def _on_model(self, msg: String) -> None:
        try:
            self.model = model_from_json(msg.data, f"topic {MODEL_TOPIC}")
        except (LfdError, ValueError) as err:
            self.model_error = str(err)
            return
        self.model_at = time.monotonic()

    def _on_summary(self, msg: String) -> None:
        with contextlib.suppress(ValueError):
            self.summary = json.loads(msg.data)

    def _on_done(self, msg: Bool) -> None:
        if msg.data and self.done_at is None:
            self.done_at = time.monotonic()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {item.key: item.value for item in status.values}
            if "achieved_rate_hz" not in values:
                continue  # not the generator's
            self.generator_model = values.get("model", "")
            statistics = {}
            for key in STATISTICS:
                with contextlib.suppress(KeyError, ValueError):
                    statistics[key] = float(values[key])
            self.statistics, self.statistics_at = statistics, time.monotonic()

    def spin_once(self, timeout: float = 0.05) -> None:
        """Serve the subscriptions for up to ``timeout`` s."""
        self.executor.spin_once(timeout_sec=timeout)
        if self.first_command_at is None and self.recorded[self.command_topic]:
            self.first_command_at = time.monotonic()

    def observing(self) -> bool:
        """True once the state and the generator's commands reach this node (so a motion
        started now is recorded from its first command)."""
        return bool(self.recorded[self.state_topic]) and \
            self.node.count_publishers(self.command_topic) > 0

    def try_start(self) -> bool:
        """Ask the generator to start (once at a time); True once it has accepted."""
        if self.started_at is not None:
            return True
        if self._start_call is not None:
            sent, future = self._start_call
            if not future.done():
                return False
            self._start_call = None
            response = future.result()
            if response is not None and response.success:
                self.started_at = sent
                return True
        if self._start_client.service_is_ready():
            self._start_call = (time.monotonic(),
                                self._start_client.call_async(Trigger.Request()))
        return False

    def give_goal(self, goal: np.ndarray) -> bool:
        """Publish ``goal`` on ``~/goal`` once the generator subscribes; True once sent
        (it is then the target :meth:`distance` measures against)."""
        if self._goal_publisher.get_subscription_count() == 0:
            return False
        self._goal_publisher.publish(Float64MultiArray(data=[float(v) for v in goal]))
        self.goal = np.array(goal, dtype=np.float64)
        return True

    def fit_time(self) -> float | None:
        """The learner's fit time from its summary, s (None before the summary)."""
        value = None if self.summary is None else self.summary.get("fit_time_s")
        return float(value) if isinstance(value, (int, float)) else None

    def distance(self) -> float | None:
        """Distance of the newest state to the target — the one given on ``~/goal``, else
        the model's —, in the model's task space when it has one (JT-DS: the tool point's,
        m), else in its state space (None before a model and a state)."""
        samples = self.recorded[self.state_topic]
        if self.model is None or not samples:
            return None
        try:
            state = _model_state(samples[-1][1], self.model.names_)
        except (KeyError, LfdError):  # the state lacks a dimension of the model
            return None
        target = np.asarray(self.model.goal if self.goal is None else self.goal)
        task = self.model.task_space
        point = state if task is None else task.position(state)
        return float(np.linalg.norm(point - target))

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _model_state(msg: Any, names: Sequence[str]) -> np.ndarray:
    """The model's dimensions ``names`` of a PoseStamped or JointState."""
    if isinstance(msg, PoseStamped):
        return conv.pose_to_array(msg.pose)[conv.pose_index(names)]
    positions = dict(zip(msg.name, msg.position))
    return np.array([positions[name] for name in names], dtype=np.float64)


def _state_vector(msg: Any) -> np.ndarray:
    if isinstance(msg, PoseStamped):
        return conv.pose_to_array(msg.pose)
    return np.asarray(msg.position, dtype=np.float64)


class Spinning(Protocol):
    """What :func:`wait_until` spins: an :class:`Observer` or the tele_coop session."""

    def spin_once(self, timeout: float = 0.05) -> None: ...


def wait_until(observer: Spinning, children: Sequence[NodeProcess],
               condition: Callable[[], bool], timeout: float,
               report: Callable[[], None] | None = None, every: float = 1.0) -> bool:
    """Spin the observer until ``condition()`` (True) or ``timeout`` s (False), calling
    ``report()`` every ``every`` s; raise :class:`ScenarioFailedError` when a node exits."""
    now = time.monotonic()
    deadline, next_report = now + timeout, now + every
    while not condition():
        for child in children:
            if child.returncode is not None:
                raise ScenarioFailedError(child.describe_exit())
        now = time.monotonic()
        if now >= deadline:
            return False
        if report is not None and now >= next_report:
            report()
            next_report = now + every
        observer.spin_once()
    return True


def _say(text: str) -> None:
    print(text, flush=True)


def _observe(scenario: Scenario, observer: Observer, nodes: Mapping[str, NodeProcess],
             timeouts: Timeouts) -> Outcome:
    """Follow one scenario from the start of its nodes to the goal (or a failure)."""
    children = list(nodes.values())
    started = time.monotonic()

    def tail(node: str, lines: int = 8) -> str:
        return "\n".join(f"    | {line}" for line in nodes[node].tail(lines) or ["(no output)"])

    _say(f"  fitting {scenario.what_is_fitted()} …")
    if not wait_until(observer, children, lambda: observer.model is not None, timeouts.fit,
                 lambda: _say(f"  … fitting ({time.monotonic() - started:.0f} s)"), every=10.0):
        reason = observer.model_error or f"no model within {timeouts.fit:g} s"
        raise ScenarioFailedError(f"learner: {reason}; its last lines:\n{tail('learner')}")
    assert observer.model is not None and observer.model_at is not None
    model = observer.model
    wait_until(observer, children, lambda: observer.summary is not None, 5.0)
    fit_time = observer.fit_time()
    names = model.names_
    dimensions = ", ".join(names) if len(names) <= 3 else f"{names[0]} … {names[-1]}"
    _say(f"  model received after {observer.model_at - started:.1f} s: {type(model).__name__} "
         f"({dimensions})" + ("" if fit_time is None else f", fitted in {fit_time:.3f} s"))

    if scenario.goal_offset is not None:  # a target no demonstration ended at
        goal = np.asarray(model.goal) + np.asarray(scenario.goal_offset)
        # Once the generator runs the model (a goal before it would be ignored).
        if not wait_until(observer, children, lambda: observer.generator_model
                          == type(model).__name__ and observer.give_goal(goal),
                          timeouts.start):
            raise ScenarioFailedError(
                f"the generator did not take the model and subscribe to {GOAL_TOPIC} within "
                f"{timeouts.start:g} s (its model: {observer.generator_model or 'none'}); "
                f"its last lines:\n{tail('generator')}")
        _say(f"  target given on {GOAL_TOPIC}: {np.round(goal, 3).tolist()} (the "
             f"demonstrations ended at {np.round(np.asarray(model.goal), 3).tolist()})")
    # The demo starts the motion (generator autostart off) once it sees the state and the
    # command publisher, so the time to converge counts from the motion's first command.
    if not wait_until(observer, children, lambda: observer.observing() and observer.try_start()
                 and observer.first_command_at is not None, timeouts.start):
        states = len(observer.recorded[scenario.state[0]])
        raise ScenarioFailedError(
            f"the generator sent no command within {timeouts.start:g} s of the model "
            f"({states} states from sim_robot); its last lines:\n{tail('generator')}")
    assert observer.first_command_at is not None
    distance = observer.distance()
    _say(f"  moving from {distance:.3f} {scenario.unit} away from the target" if distance
         is not None else "  moving")

    def report() -> None:
        distance = observer.distance()
        if distance is not None:
            _say(f"  moving: distance to the target {distance:.3f} {scenario.unit}")

    reached = wait_until(observer, children, lambda: observer.done_at is not None, timeouts.motion,
                    report)
    # The last state, and statistics the generator published after the goal (once a second).
    settle = time.monotonic()
    wait_until(observer, children, lambda: time.monotonic() - settle > 0.3 and (
        observer.statistics_at or 0.0) > settle, 3.0)
    final_error = _number(observer.distance(), ".2e")
    if not reached:
        failure = f"not reached within {timeouts.motion:g} s"
        _say(f"  {failure}: distance to the target {final_error} {scenario.unit}; the "
             f"generator's last lines:\n{tail('generator')}")
        return _outcome(scenario, observer, failure=failure)
    assert observer.done_at is not None
    assert observer.started_at is not None
    tolerance = getattr(model, "tolerance", None)
    distance = observer.distance()
    if observer.goal is not None and tolerance is not None and (
            distance is None or distance > 2 * tolerance):
        failure = (f"done, but {final_error} {scenario.unit} from the target given on "
                   f"{GOAL_TOPIC} (tolerance {tolerance:g})")
        _say(f"  {failure}")
        return _outcome(scenario, observer, failure=failure)
    converge_time = observer.done_at - observer.started_at
    _say(f"  reached in {converge_time:.1f} s, final error {final_error} {scenario.unit}")
    if model.task_space is not None:
        _say(f"  {_posture_note(scenario, observer, model)}")
    return _outcome(scenario, observer, converge_time=converge_time)


def _posture_note(scenario: Scenario, observer: Observer, model: MotionModel) -> str:
    """How far the final joint posture is from the demonstrated end postures (a
    task-space goal leaves the posture to the model: JT-DS keeps the demonstrated one)."""
    samples = observer.recorded[scenario.state[0]]
    try:
        final = _model_state(samples[-1][1], model.names_)
        demos = read(scenario.fit_config()).select(model.names_)
    except (KeyError, LfdError) as err:
        return f"posture not compared: {err}"
    ends = np.array([demo.positions[-1] for demo in demos])
    start = _model_state(samples[0][1], model.names_)
    return (f"final posture {np.linalg.norm(ends - final, axis=1).min():.3f} rad from the "
            f"nearest demonstrated end posture (the start: "
            f"{np.linalg.norm(ends - start, axis=1).min():.3f} rad)")


def _outcome(scenario: Scenario, observer: Observer, converge_time: float | None = None,
             failure: str = "") -> Outcome:
    """What ``observer`` saw of ``scenario``: reached when ``converge_time`` is given."""
    states = [_state_vector(msg) for _, msg in observer.recorded[scenario.state[0]]]
    model = observer.model
    return Outcome(scenario.name, "-" if model is None else type(model).__name__,
                   observer.fit_time(), converge_time, observer.distance(),
                   converge_time is not None, dict(observer.statistics), np.array(states),
                   model, observer.recorded, failure)


@contextlib.contextmanager
def _environment(defaults: Mapping[str, str]) -> Iterator[None]:
    """``os.environ`` with ``defaults`` for the names it lacks, restored afterwards."""
    added = [name for name in defaults if name not in os.environ]
    os.environ.update({name: defaults[name] for name in added})
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


@contextlib.contextmanager
def _ros_domain(logs: Path) -> Iterator[tuple[int, dict[str, str]]]:
    """A ROS domain of the scenario's own and the nodes' environment (:data:`ROS_DEFAULTS`
    where the user set nothing else; the loopback profile, written to ``logs``, unless the
    user chose the discovery: :data:`DISCOVERY_CHOICES`)."""
    defaults = dict(ROS_DEFAULTS)
    if not any(name in os.environ for name in DISCOVERY_CHOICES):
        defaults[PROFILE_VARIABLE] = str(write_loopback_profile(logs))
    with unique_domain_id() as domain_id, _environment(defaults):
        yield domain_id, {
            **os.environ, "ROS_DOMAIN_ID": str(domain_id), "PYTHONUNBUFFERED": "1",
            "RCUTILS_COLORIZED_OUTPUT": os.environ.get("RCUTILS_COLORIZED_OUTPUT", "0")}


def run_scenario(scenario: Scenario, logs: Path, timeouts: Timeouts | None = None) -> Outcome:
    """Run one scenario: its nodes as processes (their output in ``logs/<node>.log``), this
    process observing, until the goal, a failure or a timeout; the nodes are stopped in
    any case. Returns what was measured (``reached`` False and ``failure`` on failure)."""
    timeouts = timeouts or Timeouts()
    _say(f"{scenario.name}: {scenario.description}")
    with _ros_domain(logs) as (domain_id, env):
        observer = Observer(scenario, domain_id)  # first: it hears every node from the start
        nodes: dict[str, NodeProcess] = {}
        try:
            try:
                for node, parameters in (("sim_robot", scenario.sim),
                                         ("generator", scenario.generator),
                                         ("learner", scenario.learner)):
                    nodes[node] = NodeProcess(node, parameters, logs / f"{node}.log", env)
                _say("  started " + ", ".join(f"{name} (pid {child.pid})"
                                              for name, child in nodes.items())
                     + f" in ROS domain {domain_id}; logs in {logs}")
                return _observe(scenario, observer, nodes, timeouts)
            except ScenarioFailedError as err:
                _say(f"  failed: {err}")
                return _outcome(scenario, observer, failure=str(err).splitlines()[0])
            finally:
                generator_first = sorted(nodes.values(), key=lambda c: c.node != "generator")
                for note in stop_all(generator_first, timeouts.stop_grace):
                    _say(f"  {note}")
        finally:
            observer.close()


def run_teleop(logs: Path, timeouts: Timeouts | None = None) -> TeleopOutcome:
    """The tele-cooperative scenario (:mod:`lfd_ros.nodes.demo_teleop`) in a domain of its
    own."""
    from lfd_ros.nodes.demo_teleop import NAME, run_teleop_scenario

    timeouts = timeouts or Timeouts()
    _say(f"{NAME}: tele-cooperative demonstrations (3-joint master, 2-joint slave), "
         "the assistance learned, then given to the child alone")
    with _ros_domain(logs) as (domain_id, env):
        return run_teleop_scenario(logs, env, domain_id, _say, timeouts.fit,
                                   timeouts.stop_grace)


def write_recording(path: Path, outcomes: list[Outcome]) -> Path:
    """All recorded states and commands of the scenarios into one rosbag2 (mcap) bag."""
    with bags.BagWriter(path, overwrite=True) as bag:
        for outcome in outcomes:
            prefix = f"/{outcome.name}"
            for topic, samples in outcome.recorded.items():
                for seconds, msg in samples:
                    header = getattr(msg, "header", None)
                    stamp = seconds if header is None else conv.stamp_to_seconds(header.stamp)
                    if isinstance(msg, PoseStamped):
                        out = conv.make_pose_stamped(bag.types, stamp, msg.header.frame_id,
                                                     conv.pose_to_array(msg.pose))
                        bag.write(prefix + topic, conv.POSE_STAMPED, out, seconds)
                    elif isinstance(msg, TwistStamped):
                        twist = np.concatenate([conv.point_to_array(msg.twist.linear),
                                                conv.point_to_array(msg.twist.angular)])
                        out = conv.make_twist_stamped(bag.types, stamp, msg.header.frame_id, twist)
                        bag.write(prefix + topic, conv.TWIST_STAMPED, out, seconds)
                    elif isinstance(msg, MarkerArray):  # through CDR into rosbags' type
                        out = bag.typestore.deserialize_cdr(serialize_message(msg),
                                                            MARKER_ARRAY)
                        bag.write(prefix + topic, MARKER_ARRAY, out, seconds)
                    elif isinstance(msg, JointState):
                        out = conv.make_joint_state(bag.types, stamp, msg.name, msg.position,
                                                    msg.velocity)
                        bag.write(prefix + topic, conv.JOINT_STATE, out, seconds)
                    else:
                        out = conv.make_multi_array(bag.types, msg.data)
                        bag.write(prefix + topic, conv.FLOAT64_MULTI_ARRAY, out, seconds)
    return path


def _number(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def format_summary(outcomes: list[Outcome]) -> str:
    """The summary table the demo prints ("-": not measured)."""
    header = (f"{'scenario':<12} {'model':<8} {'fit [s]':>8} {'converge [s]':>13} "
              f"{'final error':>12} {'rate [Hz]':>10} {'tick p50 [us]':>14} {'tick p99 [us]':>14}")
    lines = [header, "-" * len(header)]
    for o in outcomes:
        converge = _number(o.converge_time_s, ".2f") if o.reached else "not reached"
        statistics = o.statistics.get
        lines.append(
            f"{o.name:<12} {o.model:<8} {_number(o.fit_time_s, '.3f'):>8} {converge:>13} "
            f"{_number(o.final_error, '.2e'):>12} "
            f"{_number(statistics('achieved_rate_hz'), '.1f'):>10} "
            f"{_number(statistics('tick_p50_us'), '.1f'):>14} "
            f"{_number(statistics('tick_p99_us'), '.1f'):>14}"
        )
    return "\n".join(lines)


def run_demo(output: Path, timeouts: Timeouts | None = None
             ) -> list[Outcome | TeleopOutcome]:
    """Run every scenario, write ``output/demo_run`` (bag), ``output/demo_planar.png`` and
    ``output/demo_markers.png``, print the summary; returns the outcomes."""
    cases = scenarios(bundled_bags_dir())
    outcomes = [run_scenario(case, output / "demo_logs" / case.name, timeouts)
                for case in cases]
    from lfd_ros.nodes.demo_teleop import NAME as TELEOP_NAME
    from lfd_ros.nodes.demo_teleop import format_teleop_summary

    teleop = run_teleop(output / "demo_logs" / TELEOP_NAME, timeouts)
    bag = write_recording(output / "demo_run", outcomes)
    planar = outcomes[0]
    figure = "not drawn: no model and path of planar_seds"
    if planar.motion_model is not None and len(planar.states):
        figure = str(plot_planar(
            output / "demo_planar.png",
            read(cases[0].fit_config()),  # the demonstrations, as the learner read them
            planar.states[:, :2],
            planar.motion_model,
            title=f"{planar.model} on the C strokes: robot from an unseen start",
        ))
    markers = "not drawn: no markers of planar_seds recorded"
    if planar.recorded.get(MARKERS_TOPIC):
        markers = str(plot_markers(
            output / "demo_markers.png",
            read_marker_arrays(bag, f"/{planar.name}{MARKERS_TOPIC}"),
            title=f"{planar.model} on the C strokes: /generator/markers (from the bag)"))
    _say("")
    _say(format_summary(outcomes))
    _say("\nfinal error: m for planar_seds, rad (Euclidean over 7 joints) for arm_dmp, m "
         "(the tool point's, to the target given on ~/goal) for arm_jtds")
    _say("\n" + format_teleop_summary(teleop))
    for result in [*outcomes, teleop]:
        if result.failure:
            _say(f"{result.name}: {result.failure}")
    _say(f"recorded run: {bag}\nfigure: {figure}\nmarkers: {markers}\n"
         f"node logs: {output / 'demo_logs'}")
    return [*outcomes, teleop]
