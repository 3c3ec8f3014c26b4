"""``lfd demo``'s tele-cooperative scenario (issue 11): demonstrations recorded through a
master/slave pair of different arms, the therapist's assistance learned from them, then
given by the slave alone to the child.

Six processes in a ROS domain of their own (:mod:`lfd_ros.nodes.launch`):

* ``master_sim`` — a 3-joint haptic master (``sim_robot``, effort mode: a mass–damper per
  joint), ``slave_sim`` — a 2-joint arm of other limits, mass and damping;
* ``teleop_mapping`` — the slave follows the master (effort PID), the master feels the
  slave, demonstrations are recorded;
* ``therapist`` and ``child`` — :mod:`lfd_ros.nodes.scripted_human`: the therapist moves
  the master along the motion and corrects the child's lag, the child pushes the slave
  weakly, late and with tremor toward the same motion (mapped to the slave's joints);
* ``learner`` — told where the demonstrations are once they are written (its
  ``bag_paths`` parameter, then ``~/fit``): fits ``model_type: assistance`` and publishes
  it on ``/learner/model``, where teleop_mapping takes it.

This process observes and drives the session through the nodes' services and parameters:
it records :data:`N_DEMONSTRATIONS` demonstrations (``~/record/start`` / ``~/record/stop``),
waits for the learner's model, switches teleop_mapping to ``mode: assistance``, and runs
the child alone on the slave for each ``assistance_gain`` of :data:`GAINS` (0 = no help),
measuring the distance of the slave to the child's target (the scripted child's
``~/target``) at each target message. The scenario succeeds when the child moves closer
to the motion with full assistance than without.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from lfd_ros.errors import LfdError
from lfd_ros.models.assistance import AssistanceModel
from lfd_ros.models.serialization import model_from_json
from lfd_ros.nodes.demo import ScenarioFailedError, observer_node, wait_until
from lfd_ros.nodes.launch import NodeProcess, stop_all
from lfd_ros.nodes.qos import MODEL_QOS

__all__ = ["GAINS", "N_DEMONSTRATIONS", "TeleopOutcome", "format_teleop_summary",
           "run_teleop_scenario"]

NAME = "tele_coop"
MASTER_JOINTS = ["touch_waist", "touch_shoulder", "touch_elbow"]
SLAVE_JOINTS = ["arm_shoulder", "arm_elbow"]
#: Slave joint i follows master joint MASTER_INDEX[i]: q_s = sign · scale · q_m + offset.
MASTER_INDEX, SIGN, SCALE, OFFSET = [1, 2], [1.0, -1.0], [1.5, 1.0], [0.2, 0.3]
#: The motion the therapist demonstrates, in the master's joints (rad): a reach and a turn.
WAYPOINT_TIMES = [0.0, 2.0, 4.0]
MASTER_WAYPOINTS = [[0.0, 0.0, 0.0], [0.0, 0.4, 0.5], [0.0, 0.2, 0.9]]
N_DEMONSTRATIONS = 3
GAINS = (0.0, 0.5, 1.0)
MARKER_TOPIC = "/demonstration_active"
MASTER_STATE, SLAVE_STATE = "/master/joint_states", "/slave/joint_states"
RATE_HZ = 200.0


def slave_waypoints() -> list[list[float]]:
    """The master's waypoints mapped to the slave's joints (the mapping is affine per
    joint, so the minimum-jerk motions between them map onto each other)."""
    master = np.asarray(MASTER_WAYPOINTS)
    slave = np.asarray(SIGN) * np.asarray(SCALE) * master[:, MASTER_INDEX] + np.asarray(OFFSET)
    return slave.tolist()


def _flat(rows: Sequence[Sequence[float]]) -> list[float]:
    return [float(v) for row in rows for v in row]


def node_parameters(record_directory: Path) -> dict[str, tuple[str, dict[str, Any]]]:
    """Process name → (executable, parameters) of the scenario's nodes."""
    slave_start = slave_waypoints()[0]
    sims = {"command_interface": "effort", "rate_hz": RATE_HZ, "command_timeout": 0.3,
            "external_force_topic": "~/external_force"}
    humans = {"rate_hz": 100.0, "state_timeout": 0.2, "reference_times": WAYPOINT_TIMES}
    slave_of_master = ["", SLAVE_JOINTS[0], SLAVE_JOINTS[1]]
    master_sign = [1.0, SIGN[0], SIGN[1]]
    master_scale = [1.0, SCALE[0], SCALE[1]]
    master_offset = [0.0, OFFSET[0], OFFSET[1]]
    return {
        "master_sim": ("sim_robot", {
            **sims, "joint_names": MASTER_JOINTS, "initial_positions": MASTER_WAYPOINTS[0],
            "command_topic": "/master/effort_controller/commands",
            "state_topic": MASTER_STATE, "mass": [0.5], "damping": [2.0],
            "position_lower": [-1.0, -1.0, -1.0], "position_upper": [1.0, 1.0, 1.5]}),
        "slave_sim": ("sim_robot", {
            **sims, "joint_names": SLAVE_JOINTS, "initial_positions": slave_start,
            "command_topic": "/slave/effort_controller/commands",
            "state_topic": SLAVE_STATE, "mass": [2.0], "damping": [8.0],
            "position_lower": [-1.5, -1.5], "position_upper": [1.5, 1.5]}),
        "teleop_mapping": ("teleop_mapping", {
            "rate_hz": RATE_HZ, "master_joints": MASTER_JOINTS, "slave_joints": SLAVE_JOINTS,
            "master_index": MASTER_INDEX, "sign": SIGN, "scale": SCALE, "offset": OFFSET,
            "slave_lower": [-1.4, -1.4], "slave_upper": [1.4, 1.4],
            "master_state_topic": MASTER_STATE, "slave_state_topic": SLAVE_STATE,
            "command_interface": "effort", "command_topic": "/slave/effort_controller/commands",
            "master_effort_topic": "/master/effort_controller/commands",
            "kp": [60.0], "ki": [0.0], "kd": [6.0], "max_effort": [30.0],
            "coupling_stiffness": [3.0], "coupling_damping": [0.0], "max_force": 10.0,
            "max_master_effort": [3.0], "state_timeout": 0.2, "start_enabled": True,
            "record_directory": str(record_directory), "admittance_damping": [20.0]}),
        "therapist": ("scripted_human", {
            **humans, "role": "therapist", "joint_names": MASTER_JOINTS,
            "state_topic": MASTER_STATE, "force_topic": "/master_sim/external_force",
            "reference_positions": _flat(MASTER_WAYPOINTS), "slave_state_topic": SLAVE_STATE,
            "slave_joints": slave_of_master, "slave_sign": master_sign,
            "slave_scale": master_scale, "slave_offset": master_offset,
            "tracking_stiffness": [60.0], "tracking_damping": [6.0],
            "correction_stiffness": [20.0], "correction_damping": [0.0], "max_effort": 20.0}),
        "child": ("scripted_human", {
            **humans, "role": "child", "joint_names": SLAVE_JOINTS, "state_topic": SLAVE_STATE,
            "force_topic": "/slave_sim/external_force",
            "reference_positions": _flat(slave_waypoints()), "gain": [20.0],
            "damping": [0.0], "delay": 0.3, "tremor_amplitude": [1.5],
            "tremor_frequency": 4.0, "noise_std": 0.5, "seed": 3}),
        # bag_paths is set once the demonstrations are written
        "learner": ("learner", {
            "topic": SLAVE_STATE, "joints": SLAVE_JOINTS, "split": "marker",
            "marker_topic": MARKER_TOPIC, "model_type": "assistance", "n_components": 5}),
    }


@dataclass
class TeleopOutcome:
    """What the tele-cooperative scenario measured (None / empty: not measured).

    ``errors``: per assistance gain, the child's (mean, max) distance to its target, rad
    (Euclidean over the slave's joints)."""

    name: str
    demonstrations: int = 0
    fit_time_s: float | None = None
    errors: dict[float, tuple[float, float]] = field(default_factory=dict)
    failure: str = ""

    @property
    def reached(self) -> bool:
        """The child moved closer to the motion with full assistance than without."""
        if self.failure or 0.0 not in self.errors or 1.0 not in self.errors:
            return False
        return self.errors[1.0][0] < self.errors[0.0][0]


class _Session:
    """This process's one node: the child's target and the slave's state, the learner's
    model, and blocking calls of the nodes' services and parameters (each with a
    timeout, raising :class:`~lfd_ros.nodes.demo.ScenarioFailedError`)."""

    def __init__(self, domain_id: int, children: Sequence[NodeProcess]) -> None:
        self.children = list(children)
        self.context, self.node, self.executor = observer_node("lfd_demo_teleop", domain_id)
        self.slave: np.ndarray | None = None
        self.master_seen = False
        self.distances: list[float] | None = None
        self.model: AssistanceModel | None = None
        self.model_at: float | None = None
        self.model_error = ""
        self.node.create_subscription(JointState, SLAVE_STATE, self._on_slave, 10)
        self.node.create_subscription(JointState, MASTER_STATE, self._on_master, 10)
        self.node.create_subscription(JointState, "/child/target", self._on_target, 10)
        self.node.create_subscription(String, "/learner/model", self._on_model, MODEL_QOS)
        self._clients: dict[str, Any] = {}

    def _on_slave(self, msg: JointState) -> None:
        positions = dict(zip(msg.name, msg.position))
        if all(name in positions for name in SLAVE_JOINTS):
            self.slave = np.array([positions[name] for name in SLAVE_JOINTS])

    def _on_master(self, msg: JointState) -> None:
        self.master_seen = True

    def _on_target(self, msg: JointState) -> None:
        if self.distances is None or self.slave is None or len(msg.position) != 2:
            return
        self.distances.append(float(np.linalg.norm(self.slave - np.asarray(msg.position))))

    def _on_model(self, msg: String) -> None:
        try:
            model = model_from_json(msg.data, "topic /learner/model")
        except (LfdError, ValueError) as err:
            self.model_error = str(err)
            return
        if isinstance(model, AssistanceModel):
            self.model, self.model_at = model, time.monotonic()

    def spin_once(self, timeout: float = 0.05) -> None:
        """Serve the subscriptions for up to ``timeout`` s."""
        self.executor.spin_once(timeout_sec=timeout)

    def spin_for(self, seconds: float) -> None:
        self.wait(lambda: False, seconds, quiet=True)

    def wait(self, condition: Callable[[], bool], timeout: float, what: str = "",
             quiet: bool = False) -> bool:
        """Spin until ``condition()`` or ``timeout`` s (:func:`~lfd_ros.nodes.demo.
        wait_until`: a node that exits raises); on timeout raise (naming ``what``) unless
        ``quiet``."""
        if wait_until(self, self.children, condition, timeout) or quiet:
            return True
        raise ScenarioFailedError(f"{what}: not within {timeout:g} s")

    def call(self, service: str, request: Any = None, kind: Any = Trigger,
             timeout: float = 20.0, accept: bool = False) -> Any:
        """Call ``service`` and wait for the response (raises on timeout, and on a refusal
        unless ``accept``)."""
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = self.node.create_client(kind, service)
        self.wait(client.service_is_ready, timeout, f"service {service}")
        future = client.call_async(request if request is not None else kind.Request())
        self.wait(future.done, timeout, f"the response of {service}")
        response = future.result()
        if kind is Trigger and not response.success and not accept:
            raise ScenarioFailedError(f"{service} refused: {response.message}")
        return response

    def set_parameters(self, node: str, **values: Any) -> None:
        request = SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
        response = self.call(f"/{node}/set_parameters", request, SetParameters)
        for name, result in zip(values, response.results):
            if not result.successful:
                raise ScenarioFailedError(f"{node}: {name} refused: {result.reason}")

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _to_start(session: _Session, sims: Sequence[str]) -> None:
    """Disable teleop_mapping (the slave holds: zero effort), reset the simulated arms to
    their start and wait until the slave is back (``~/enable`` resumes)."""
    start = np.asarray(slave_waypoints()[0])
    session.call("/teleop_mapping/disable")
    session.spin_for(0.1)  # its zero effort replaces any command on the way
    for sim in sims:
        session.call(f"/{sim}/reset")
    session.wait(lambda: session.slave is not None
                 and float(np.linalg.norm(session.slave - start)) < 1e-3,
                 20.0, "the slave back at its start after the reset")


def _start_recording(session: _Session, timeout: float = 30.0) -> Path:
    """``~/record/start`` until it succeeds: it refuses ("not ready") while the recorder's
    subscriptions have not yet had a message from both arms."""
    deadline = time.monotonic() + timeout
    while True:
        response = session.call("/teleop_mapping/record/start", kind=Trigger, accept=True)
        if response.success:
            return Path(response.message)
        if not response.message.startswith("not ready") or time.monotonic() > deadline:
            raise ScenarioFailedError(f"/teleop_mapping/record/start refused: "
                                      f"{response.message}")
        session.spin_for(0.2)


def _record_demonstrations(session: _Session, say: Callable[[str], None]) -> list[Path]:
    duration = WAYPOINT_TIMES[-1] + 0.5
    paths = []
    for number in range(1, N_DEMONSTRATIONS + 1):
        _to_start(session, ("master_sim", "slave_sim"))
        session.call("/teleop_mapping/enable")
        session.spin_for(0.3)  # the PID settles on the reset arms
        path = _start_recording(session)
        session.call("/therapist/start")
        session.call("/child/start")
        session.spin_for(duration)
        session.call("/teleop_mapping/record/stop")
        session.call("/therapist/stop")
        session.call("/child/stop")
        say(f"  demonstration {number} of {N_DEMONSTRATIONS} recorded: {path.name}")
        paths.append(path)
    for path in paths:
        session.wait(lambda p=path: (p / "metadata.yaml").exists(), 60.0,
                     f"the bag {path} written")
    return paths


def _assisted_runs(session: _Session, say: Callable[[str], None]
                   ) -> dict[float, tuple[float, float]]:
    errors: dict[float, tuple[float, float]] = {}
    session.set_parameters("teleop_mapping", mode="assistance")
    for gain in GAINS:
        session.set_parameters("teleop_mapping", assistance_gain=gain)
        _to_start(session, ("slave_sim",))
        session.call("/teleop_mapping/assistance/start")
        session.call("/teleop_mapping/enable")
        session.distances = []
        session.call("/child/start")
        session.spin_for(WAYPOINT_TIMES[-1] + 0.3)
        session.call("/child/stop")
        distances, session.distances = session.distances, None
        if len(distances) < 50:
            raise ScenarioFailedError(f"only {len(distances)} targets of the child observed")
        errors[gain] = (float(np.mean(distances)), float(np.max(distances)))
        what = "the child alone" if gain == 0.0 else f"assistance_gain {gain:g}"
        say(f"  {what}: distance to the motion mean {errors[gain][0]:.4f} rad, max "
            f"{errors[gain][1]:.4f} rad")
    return errors


def run_teleop_scenario(logs: Path, env: dict[str, str], domain_id: int,
                        say: Callable[[str], None], fit_timeout: float = 180.0,
                        stop_grace: float = 10.0) -> TeleopOutcome:
    """Run the scenario of the module docstring (nodes' output in ``logs/<node>.log``,
    the demonstrations under ``logs/demonstrations``); the nodes are stopped in any case."""
    outcome = TeleopOutcome(NAME)
    # absolute: the nodes run in their log folder (NodeProcess), this process elsewhere
    record_directory = (logs / "demonstrations").resolve()
    nodes: dict[str, NodeProcess] = {}
    session: _Session | None = None
    try:
        for name, (executable, parameters) in node_parameters(record_directory).items():
            nodes[name] = NodeProcess(executable, parameters, logs / f"{name}.log", env,
                                      name=name)
        say("  started " + ", ".join(f"{name} (pid {child.pid})"
                                     for name, child in nodes.items())
            + f" in ROS domain {domain_id}; logs in {logs}")
        session = _Session(domain_id, list(nodes.values()))
        session.wait(lambda: session is not None and session.slave is not None
                     and session.master_seen, 60.0, "the master's and the slave's states")
        session.spin_for(1.0)  # every node hears every other before the first demonstration
        paths = _record_demonstrations(session, say)
        outcome.demonstrations = len(paths)
        say(f"  fitting the assistance on {len(paths)} demonstrations …")
        started = time.monotonic()
        session.set_parameters("learner", bag_paths=[str(record_directory)])
        session.call("/learner/fit", timeout=fit_timeout)
        session.wait(lambda: session is not None and session.model is not None, fit_timeout,
                     "the learner's assistance model" + (f" ({session.model_error})"
                                                         if session.model_error else ""))
        assert session.model is not None and session.model_at is not None
        outcome.fit_time_s = session.model_at - started
        stiffness = session.model.stiffness_nodes_
        say(f"  model received after {outcome.fit_time_s:.1f} s: AssistanceModel "
            f"({', '.join(SLAVE_JOINTS)}), {session.model.mean_duration_:.2f} s, "
            f"stiffness {stiffness.min():.1f}–{stiffness.max():.1f} N m/rad")
        outcome.errors = _assisted_runs(session, say)
        if not outcome.reached:
            outcome.failure = "the assisted child was not closer to the motion than alone"
    except ScenarioFailedError as err:
        say(f"  failed: {err}")
        outcome.failure = str(err).splitlines()[0]
    finally:
        for note in stop_all(list(nodes.values()), stop_grace):
            say(f"  {note}")
        if session is not None:
            session.close()
    return outcome


def format_teleop_summary(outcome: TeleopOutcome) -> str:
    """The lines the demo prints for this scenario."""
    if not outcome.errors:
        return f"{outcome.name}: not measured ({outcome.failure or 'no run'})"
    alone = outcome.errors.get(0.0)
    lines = [f"{outcome.name}: the child's distance to the motion, rad (mean / max), after "
             f"{outcome.demonstrations} demonstrations"]
    for gain, (mean, largest) in sorted(outcome.errors.items()):
        ratio = "" if alone is None or gain == 0.0 or alone[0] == 0 else \
            f"  ({mean / alone[0]:.2f} of alone)"
        label = "alone (gain 0)" if gain == 0.0 else f"assisted, gain {gain:g}"
        lines.append(f"  {label:<20} {mean:.4f} / {largest:.4f}{ratio}")
    return "\n".join(lines)

