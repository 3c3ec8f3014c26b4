"""Generator robustness to feedback delay and CPU load, the control law before and after.

The law from before (``delay_compensation:=false``, ``tracking_gain:=10``:
``v = v_ref + K (y_ref − y)`` on the newest state) and the current one (the defaults:
prediction over the delay, gain bound, slow-down) side by side, in one run.

    .venv/bin/python benchmarks/bench_robustness.py [--runs 10] [--latencies 0 20 50 100 200]
        [--loads 0 2] [--scenarios arm_dmp planar_seds] [--laws before after]
        [--latency-kind state|command|both] [--timeout 30] [--output FILE]

For each scenario (``arm_dmp``: a DMP on the 7-joint arm, velocity controller commands;
``planar_seds``: SEDS on the C strokes, a pose robot driven by TwistStamped), each load
(busy-looping processes beside the nodes), each latency and each law, ``sim_robot`` and
``generator`` run as separate processes in a ROS domain of their own (one *cell*), and the
motion is repeated ``--runs`` times without restarting them: stop the generator, reset the
robot (``/sim_robot/reset``), wait until the observed state is back at the start, start the
generator, observe until ``/generator/motion_done`` or the per-run timeout. This process
only observes (one rclpy node recording the state and the commands).

The latency is the robot's: ``state`` (sim_robot ``state_latency``: each state published
that late with its measurement stamp, which the generator measures), ``command``
(sim_robot ``latency``: commands take effect that late; the current law is told
``actuation_delay`` of the same value, the law from before is not) or ``both``. Both laws
run with ``state_timeout`` 0.15 s, so 100 ms is inside the watchdog's timeout and 200 ms is
beyond it.

Printed: one markdown table per scenario (rows latency × load, each metric before | after)
to stdout, progress (one line per run) to stderr; every run goes to ``--output`` (JSON).
The metrics are defined in docs/robustness.md and in the header printed with the tables.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool, Float64MultiArray  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from lfd_ros.models.serialization import load_model  # noqa: E402
from lfd_ros.nodes.domain import unique_domain_id  # noqa: E402
from lfd_ros.nodes.harness import RosHarness  # noqa: E402
from lfd_ros.nodes.qos import MODEL_QOS  # noqa: E402

BIN = Path(sys.executable).parent
ARM = [f"panda_joint{i}" for i in range(1, 8)]
ARM_START = [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]
PLANAR_START = [-0.13, 0.11, 0.0, 0.0, 0.0, 0.0, 1.0]
STATE_TIMEOUT = 0.15
RATE_HZ = 200.0
#: The laws: generator parameters of each (the limits are the scenario's, the same for both).
LAWS = {
    "before": {"delay_compensation": False, "tracking_gain": 10.0},
    "after": {"delay_compensation": True, "tracking_gain": 5.0},
}
#: Set in the children's environment unless already set (and in this process's).
ROS_DEFAULTS = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
#: Commands within the first this many seconds of a run are not counted as sign flips.
FLIP_SKIP_S = 0.5
#: Command values within this fraction of the component's max |value| carry no sign.
FLIP_DEADBAND = 0.01
#: Joints whose start-to-goal distance is below this (rad) are left out of the overshoot.
MIN_TRAVEL = 0.05
#: Planar: the approach direction is taken where the path enters this fraction of the
#: start distance around the goal.
APPROACH_RADIUS = 0.2
#: A state counts as "at the start" within this distance (units of the state).
AT_START = 1e-6
#: How long ~/start is retried while it is refused (no fresh state), s.
START_RETRY_S = 5.0
#: After a refused start, how long the robot is watched for motion, s.
WATCH_AFTER_REFUSAL_S = 1.0
#: Keys of the generator's /diagnostics kept per run (over its last 5 s, published at 1 Hz).
DIAGNOSTICS = ("delay_p50_ms", "delay_p99_ms", "achieved_rate_hz", "tick_p99_us")


class CellError(Exception):
    """A cell cannot go on (a child died, a service did not answer); the message says why."""


# Scenarios ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    """One robot and model: the children's parameters, topics and what a run measures.

    Attributes
    ----------
    name : str
    sim : dict
        sim_robot parameters (``-p``), besides the latencies.
    sim_params_file : str or None
        sim_robot ``--params-file`` (relative to the repository root).
    generator : dict
        generator parameters (``-p``), besides the law and ``actuation_delay``.
    state_topic, state_type, command_topic, command_type
        What the observer records.
    start, goal : ndarray, shape (D,)
        The robot's start and the model's goal, in model dimensions.
    tolerance : float
        A run converged when its final error is below this (units of the state).
    distance : str
        ``max_abs`` (largest joint error) or ``euclidean``.
    units : tuple of str
        Unit of the state and of the command, e.g. ``("rad", "rad/s")``.
    """

    name: str
    sim: dict[str, Any]
    sim_params_file: str | None
    generator: dict[str, Any]
    state_topic: str
    state_type: Any
    command_topic: str
    command_type: Any
    start: np.ndarray
    goal: np.ndarray
    tolerance: float
    distance: str
    units: tuple[str, str]

    def error(self, position: np.ndarray) -> float:
        """Distance of ``position`` (D,) to the goal, in this scenario's metric."""
        delta = np.asarray(position) - self.goal
        return float(np.abs(delta).max() if self.distance == "max_abs" else np.linalg.norm(delta))


def fit_models(folder: Path) -> dict[str, Path]:
    """Fit the two models with ``lfd fit`` (as ``lfd demo`` learns them) into ``folder``."""
    arm, planar = folder / "arm.json", folder / "c_shape.json"
    commands = {
        "arm_dmp": [str(BIN / "lfd"), "fit", str(ROOT / "bags/arm_7dof"), "--joints", *ARM,
                    "--model", "dmp", "-o", str(arm)],
        "planar_seds": [str(BIN / "lfd"), "fit", str(ROOT / "bags/planar_c_shape"), "--topic",
                        "/stylus/point", "--dims", "x", "y", "--model", "seds",
                        "--n-components", "5", "-o", str(planar)],
    }
    for name, command in commands.items():
        result = subprocess.run(command, capture_output=True, text=True, timeout=600)
        if result.returncode != 0:
            raise SystemExit(f"lfd fit for {name} failed:\n{result.stdout}{result.stderr}")
    return {"arm_dmp": arm, "planar_seds": planar}


def model_tolerance(model: Any) -> float:
    """The model's own goal tolerance (DMP: ``params_.goal_tolerance``, max over joints;
    SEDS: ``goal_tolerance_``, Euclidean)."""
    params = getattr(model, "params_", None)
    if params is not None and hasattr(params, "goal_tolerance"):
        return float(params.goal_tolerance)
    return float(model.goal_tolerance_)


def make_scenarios(models: dict[str, Path], tolerance_factor: float) -> dict[str, Scenario]:
    """The two scenarios, with goals and tolerances read from the fitted models."""
    arm, planar = load_model(str(models["arm_dmp"])), load_model(str(models["planar_seds"]))
    return {
        "arm_dmp": Scenario(
            "arm_dmp", sim={}, sim_params_file="config/sim_robot.yaml",
            generator={"model_file": str(models["arm_dmp"]), "rate_hz": RATE_HZ,
                       "max_velocity": [1.0], "max_acceleration": [2.0]},
            state_topic="/joint_states", state_type=JointState,
            command_topic="/forward_velocity_controller/commands",
            command_type=Float64MultiArray, start=np.array(ARM_START),
            goal=np.asarray(arm.goal, dtype=float),
            tolerance=tolerance_factor * model_tolerance(arm), distance="max_abs",
            units=("rad", "rad/s")),
        "planar_seds": Scenario(
            "planar_seds",
            sim={"mode": "pose", "command_topic": "/servo_node/delta_twist_cmds",
                 "state_topic": "/end_effector/pose", "initial_positions": PLANAR_START},
            sim_params_file=None,
            generator={"model_file": str(models["planar_seds"]), "rate_hz": RATE_HZ,
                       "state_source": "pose", "state_topic": "/end_effector/pose",
                       "outputs": ["twist"], "max_velocity": [0.3],
                       "max_acceleration": [1.0]},
            state_topic="/end_effector/pose", state_type=PoseStamped,
            command_topic="/servo_node/delta_twist_cmds", command_type=TwistStamped,
            start=np.array(PLANAR_START[:2]), goal=np.asarray(planar.goal, dtype=float),
            tolerance=tolerance_factor * model_tolerance(planar), distance="euclidean",
            units=("m", "m/s")),
    }


@dataclass(frozen=True)
class Cell:
    """One configuration: scenario × law × latency × load."""

    scenario: str
    law: str
    latency_ms: float
    load: int
    kind: str

    @property
    def latency(self) -> float:
        return self.latency_ms / 1000.0

    @property
    def state_latency(self) -> float:
        return self.latency if self.kind in ("state", "both") else 0.0

    @property
    def command_latency(self) -> float:
        return self.latency if self.kind in ("command", "both") else 0.0

    @property
    def label(self) -> str:
        return (f"{self.scenario} {self.kind} {self.latency_ms:g} ms load {self.load} "
                f"{self.law}")

    @property
    def slug(self) -> str:
        return (f"{self.scenario}_{self.kind}{self.latency_ms:g}ms_load{self.load}_"
                f"{self.law}")


def sim_parameters(scenario: Scenario, cell: Cell) -> dict[str, Any]:
    return {**scenario.sim, "state_latency": cell.state_latency,
            "latency": cell.command_latency}


def generator_parameters(scenario: Scenario, cell: Cell) -> dict[str, Any]:
    """The scenario's generator parameters with the law's; the current law knows the
    robot's command latency (``actuation_delay``), the law from before does not."""
    values = {**scenario.generator, **LAWS[cell.law], "autostart": False,
              "state_timeout": STATE_TIMEOUT}
    if cell.law == "after" and cell.command_latency > 0:
        values["actuation_delay"] = cell.command_latency
    return values


def ros_arguments(parameters: dict[str, Any], params_file: str | None = None) -> list[str]:
    """``--ros-args [--params-file F] -p name:=value …`` (values as JSON: doubles keep their
    decimal point, lists are arrays)."""
    arguments = ["--ros-args"]
    if params_file:
        arguments += ["--params-file", str(ROOT / params_file)]
    for name, value in parameters.items():  # floats keep their ".0": ROS parameters are typed
        arguments += ["-p", f"{name}:={json.dumps(value)}"]
    return arguments


# Child processes ------------------------------------------------------------------------


def child_environment(domain_id: int) -> dict[str, str]:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id), "PYTHONUNBUFFERED": "1"}
    for name, value in ROS_DEFAULTS.items():
        env.setdefault(name, value)
    return env


class Child:
    """One node executable as a child process, its output in ``log_path``."""

    def __init__(self, executable: str, arguments: list[str], log_path: Path,
                 env: dict[str, str]) -> None:
        self.name = executable
        self.log_path = log_path
        self._log = log_path.open("wb")
        self.process = subprocess.Popen([str(BIN / executable), *arguments], cwd=ROOT, env=env,
                                        stdout=self._log, stderr=subprocess.STDOUT)

    def alive(self) -> bool:
        return self.process.poll() is None

    def tail(self, lines: int = 20) -> str:
        """The last ``lines`` lines the child wrote."""
        self._log.flush()
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def stop(self, grace: float = 10.0) -> None:
        """SIGINT (the node stops itself; the generator commands zero), SIGKILL after
        ``grace`` s."""
        if self.alive():
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=grace)
        self._log.close()


@contextmanager
def busy_processes(count: int) -> Iterator[list[subprocess.Popen[bytes]]]:
    """``count`` processes spinning a CPU each, killed at the end whatever happens."""
    processes: list[subprocess.Popen[bytes]] = []
    try:
        for _ in range(count):
            processes.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
        yield processes
    finally:
        for process in processes:
            process.kill()
        for process in processes:
            process.wait(timeout=10)


def log_summary(path: Path, top: int = 6) -> dict[str, int]:
    """The generator's warnings and errors, numbers masked, with their counts (most
    frequent first)."""
    pattern = re.compile(r"\[(WARN|ERROR)\] \[[\d.]+\] \[[^\]]+\]: (.*)")
    number = re.compile(r"[0-9]+(\.[0-9]+)?")
    counts: Counter[str] = Counter()
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return {}
    for line in lines:
        match = pattern.search(line)
        if match:
            counts[f"{match[1]}: {number.sub('#', match[2])}"] += 1
    return dict(counts.most_common(top))


# Observer -------------------------------------------------------------------------------


class Observer:
    """This process's rclpy node: records state, commands and ``motion_done`` (arrival
    times in wall-clock s, like the header stamps), calls the services, and checks that the
    children are alive during every wait."""

    def __init__(self, ros: RosHarness, scenario: Scenario, children: Sequence[Child]) -> None:
        self.ros = ros
        self.scenario = scenario
        self.children = children
        self.node = ros.node("robustness_observer")
        #: (measurement stamp s, position (D,)) of every state since :meth:`clear`.
        self.states: list[tuple[float, np.ndarray]] = []
        #: (arrival s, command vector) since :meth:`clear`.
        self.commands: list[tuple[float, np.ndarray]] = []
        #: (arrival s, data) of every motion_done message.
        self.done: list[tuple[float, bool]] = []
        #: (arrival s, {key: value}) of the generator's /diagnostics since :meth:`clear`.
        self.diagnostics: list[tuple[float, dict[str, float]]] = []
        self._joint_index: list[int] | None = None
        self.node.create_subscription(scenario.state_type, scenario.state_topic,
                                      self._on_state, 100)
        self.node.create_subscription(scenario.command_type, scenario.command_topic,
                                      self._on_command, 100)
        self.node.create_subscription(Bool, "/generator/motion_done",
                                      lambda m: self.done.append((time.time(), m.data)),
                                      MODEL_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                      10)
        self.clients = {name: self.node.create_client(Trigger, service) for name, service in
                        (("start", "/generator/start"), ("stop", "/generator/stop"),
                         ("reset", "/sim_robot/reset"))}

    # Recording

    def _on_state(self, msg: Any) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if isinstance(msg, JointState):
            if self._joint_index is None:
                self._joint_index = [list(msg.name).index(name) for name in ARM]
            position = np.asarray(msg.position)[self._joint_index]
        else:
            position = np.array([msg.pose.position.x, msg.pose.position.y])
        self.states.append((stamp, position))

    def _on_command(self, msg: Any) -> None:
        if isinstance(msg, TwistStamped):
            linear = msg.twist.linear
            command = np.array([linear.x, linear.y, linear.z])
        else:
            command = np.asarray(msg.data, dtype=float)
        self.commands.append((time.time(), command))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if "generator" in status.name:
                values = {kv.key: float(kv.value) for kv in status.values
                          if kv.key in DIAGNOSTICS}
                self.diagnostics.append((time.time(), values))

    def clear(self) -> None:
        self.states.clear()
        self.commands.clear()
        self.diagnostics.clear()

    def diagnostics_summary(self, since: float) -> dict[str, float | None]:
        """Over the /diagnostics arriving from ``since`` on: the worst delay p99 and tick
        p99, the highest delay p50 and the lowest achieved rate the generator reported."""
        reports = [values for t, values in self.diagnostics if t >= since]

        def pick(key: str, choose: Callable[..., float]) -> float | None:
            found = [r[key] for r in reports if key in r]
            return choose(found) if found else None

        return {"delay_p50_ms_max": pick("delay_p50_ms", max),
                "delay_p99_ms_max": pick("delay_p99_ms", max),
                "tick_p99_us_max": pick("tick_p99_us", max),
                "achieved_rate_hz_min": pick("achieved_rate_hz", min)}

    # Waiting

    def check_children(self) -> None:
        for child in self.children:
            if not child.alive():
                raise CellError(f"{child.name} exited with status {child.process.returncode}; "
                                f"its last lines:\n{child.tail()}")

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``condition()`` (True) or ``timeout`` s (False); a dead child raises."""
        deadline = time.monotonic() + timeout
        next_check = 0.0
        while not condition():
            now = time.monotonic()
            if now > deadline:
                return False
            if now > next_check:
                self.check_children()
                next_check = now + 0.5
            self.ros.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def call(self, name: str, timeout: float = 10.0) -> Any:
        """Call a Trigger service; the response, or CellError when it does not answer."""
        client = self.clients[name]
        if not self.spin_until(client.service_is_ready, timeout):
            raise CellError(f"service {client.srv_name} not available after {timeout} s")
        future = client.call_async(Trigger.Request())
        if not self.spin_until(future.done, timeout):
            raise CellError(f"service {client.srv_name} did not answer within {timeout} s")
        return future.result()

    def wait_ready(self, timeout: float = 60.0) -> None:
        """Until states arrive, the generator's command publisher is matched (by this node
        and the robot) and the services are up."""
        topic = self.scenario.command_topic
        ready = self.spin_until(
            lambda: (len(self.states) > 5
                     and self.node.count_publishers(topic) >= 1
                     and self.node.count_subscribers(topic) >= 2
                     and all(c.service_is_ready() for c in self.clients.values())),
            timeout)
        if not ready:
            raise CellError(f"not ready after {timeout} s: {len(self.states)} states, "
                            f"{self.node.count_publishers(topic)} command publishers, "
                            f"{self.node.count_subscribers(topic)} command subscribers")

    def reset_robot(self, settle: float, timeout: float = 10.0, attempts: int = 3) -> int:
        """Reset the robot and wait until states measured at least ``settle`` s after the
        reset all show it at the start; returns how many resets it took."""
        for attempt in range(1, attempts + 1):
            if not self.call("reset").success:
                raise CellError("/sim_robot/reset refused")
            reset_at = time.time()
            until = reset_at + settle
            if not self.spin_until(lambda until=until: bool(self.states)
                                   and self.states[-1][0] >= until, timeout):
                raise CellError(f"no state measured {settle:.2f} s after the reset within "
                                f"{timeout} s")
            after = [p for t, p in self.states if t >= reset_at]
            if all(np.abs(p - self.scenario.start).max() <= AT_START for p in after):
                return attempt
        raise CellError(f"the robot moved after {attempts} resets (late commands)")

    def start(self, retry_for: float) -> tuple[float | None, int, str]:
        """Call ``~/start`` until it succeeds or ``retry_for`` s pass: (wall time of the
        successful request or None, attempts, last message)."""
        deadline = time.monotonic() + retry_for
        attempts = 0
        while True:
            attempts += 1
            requested_at = time.time()
            response = self.call("start")
            if response.success:
                return requested_at, attempts, response.message
            if time.monotonic() > deadline:
                return None, attempts, response.message
            self.spin_for(0.2)

    def wait_done(self, since: int, timeout: float) -> float | None:
        """Wall time of the first ``motion_done`` true after message ``since``, or None."""
        def done() -> bool:
            return any(data for _, data in self.done[since:])

        if not self.spin_until(done, timeout):
            return None
        return next(t for t, data in self.done[since:] if data)


# Metrics --------------------------------------------------------------------------------


def overshoot_beyond_start(positions: np.ndarray, start: np.ndarray, goal: np.ndarray) -> float:
    """``max_t (|x(t) − g| − |x0 − g|)⁺`` (Euclidean, units of the state): how much
    farther from the goal than at the start the robot went."""
    if not len(positions):
        return 0.0
    distances = np.linalg.norm(positions - goal, axis=1)
    return float(max(0.0, distances.max() - np.linalg.norm(start - goal)))


def overshoot_joints(positions: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Per joint j, ``max_t ((x_j(t) − g_j) sign(g_j − x0_j))⁺ / |g_j − x0_j|``: how far
    past its goal the joint went in its direction of travel, relative to its travel
    (0.1 = 10 %); 0 for joints that travel less than :data:`MIN_TRAVEL`. The overshoot of
    the run is the max over the joints."""
    travel = goal - start
    moving = np.abs(travel) >= MIN_TRAVEL
    result = np.zeros(len(start))
    if not len(positions) or not moving.any():
        return result
    past = (positions[:, moving] - goal[moving]) * np.sign(travel[moving])
    result[moving] = np.maximum(0.0, past.max(axis=0) / np.abs(travel[moving]))
    return result


def overshoot_planar(positions: np.ndarray, start: np.ndarray,
                     goal: np.ndarray) -> float | None:
    """``max_t ((x(t) − g) · u)⁺`` after the path first comes within
    :data:`APPROACH_RADIUS` × ``|x0 − g|`` of the goal, with ``u`` the unit vector from
    that entry point to the goal (the approach direction), units of the state; None if the
    path never comes that close."""
    if not len(positions):
        return None
    distances = np.linalg.norm(positions - goal, axis=1)
    inside = np.flatnonzero(distances <= APPROACH_RADIUS * np.linalg.norm(start - goal))
    if not len(inside):
        return None
    entry = positions[inside[0]]
    length = np.linalg.norm(goal - entry)
    if length == 0.0:
        return 0.0
    u = (goal - entry) / length
    return float(max(0.0, ((positions[inside[0]:] - goal) @ u).max()))


def sign_flips(values: np.ndarray, deadband: float = FLIP_DEADBAND) -> int:
    """Sign changes of ``values`` (T,), leaving out those within ``deadband`` × max |value|
    (zeros of the watchdog, the crawl at the goal)."""
    if not len(values):
        return 0
    limit = deadband * np.abs(values).max()
    signs = np.sign(values[np.abs(values) > limit])
    return int(np.count_nonzero(np.diff(signs) != 0)) if len(signs) > 1 else 0


def run_metrics(scenario: Scenario, states: list[tuple[float, np.ndarray]],
                commands: list[tuple[float, np.ndarray]], started_at: float) -> dict[str, Any]:
    """Overshoot, max |command| and sign flips of one run, from the recording (states
    measured and commands arriving from ``started_at`` on)."""
    positions = np.array([p for t, p in states if t >= started_at]).reshape(
        -1, len(scenario.start))
    recorded = [(t, c) for t, c in commands if t >= started_at]
    width = 3 if scenario.command_type is TwistStamped else len(scenario.start)
    values = np.array([c for _, c in recorded]).reshape(len(recorded), width)
    times = np.array([t for t, _ in recorded])
    extra: dict[str, Any] = {}
    if scenario.distance == "max_abs":
        per_joint = overshoot_joints(positions, scenario.start, scenario.goal)
        overshoot = float(per_joint.max())
        extra = {"overshoot_per_joint": per_joint.tolist(),
                 "overshoot_joint": ARM[int(per_joint.argmax())] if overshoot > 0 else None}
        max_command = float(np.abs(values).max()) if len(values) else 0.0
        component = int(np.argmax(np.abs(scenario.goal - scenario.start)))
    else:
        overshoot = overshoot_planar(positions, scenario.start, scenario.goal)
        max_command = float(np.linalg.norm(values, axis=1).max()) if len(values) else 0.0
        component = 0
    late = times >= started_at + FLIP_SKIP_S
    flips = sign_flips(values[late, component]) if len(values) else 0
    errors = [scenario.error(position) for position in positions]
    return {"overshoot": overshoot, "closest_error": min(errors, default=None),
            "overshoot_beyond_start": overshoot_beyond_start(positions, scenario.start,
                                                             scenario.goal),
            "max_command": max_command, "sign_flips": flips, "flip_component": component,
            "states": len(positions), "commands": len(values),
            "max_displacement": (float(np.abs(positions - scenario.start).max())
                                 if len(positions) else 0.0), **extra}


# Runs and cells -------------------------------------------------------------------------


def downsampled_path(states: list[tuple[float, np.ndarray]], started_at: float,
                     rate_hz: float = 10.0) -> list[list[float]]:
    """``[t − started_at, *position]`` of the states measured from ``started_at`` on, at
    most ``rate_hz`` of them per second (rounded to 1e-5)."""
    path, next_time = [], started_at
    for stamp, position in states:
        if stamp >= next_time:
            path.append([round(stamp - started_at, 3), *np.round(position, 5).tolist()])
            next_time = stamp + 1.0 / rate_hz
    return path


def one_run(observer: Observer, scenario: Scenario, cell: Cell, timeout: float,
            save_path: bool = False) -> dict[str, Any]:
    """Stop, reset, wait for the start state, start, observe until done or ``timeout``
    (``save_path``: keep the observed path at 10 Hz in the record)."""
    observer.call("stop")
    observer.clear()
    resets = observer.reset_robot(settle=0.1 + cell.command_latency)
    observer.clear()
    watch_from, since = time.time(), len(observer.done)
    started_at, attempts, message = observer.start(START_RETRY_S)
    record: dict[str, Any] = {"resets": resets, "start_attempts": attempts,
                              "start_message": message}
    if started_at is None:
        return {**record, **refused_run(observer, scenario, watch_from)}
    done_at = observer.wait_done(since, timeout)
    if done_at is None:
        observer.call("stop")
    # The commands still in flight take effect, the last states arrive.
    observer.spin_for(0.3 + cell.command_latency + cell.state_latency)
    final = observer.states[-1][1] if observer.states else scenario.start
    final_error = scenario.error(final)
    if save_path:
        record["path"] = downsampled_path(observer.states, started_at)
    converged = done_at is not None and final_error < scenario.tolerance
    status = "converged" if converged else ("timeout" if done_at is None else "missed")
    # The generator's statistics cover its last 1000 running ticks (5 s): from 1 s on,
    # mostly this run's (the rest from the previous run of the same cell).
    diagnostics = observer.diagnostics_summary(started_at + 1.0)
    return {**record, **run_metrics(scenario, observer.states, observer.commands, started_at),
            **diagnostics, "status": status, "converged": converged,
            "time": None if done_at is None else done_at - started_at,
            "final_error": final_error, "final_position": final.tolist()}


def refused_run(observer: Observer, scenario: Scenario, watch_from: float) -> dict[str, Any]:
    """A run whose start was never accepted: watched a while more, "stopped safely" if
    the robot did not move and no non-zero command was sent."""
    observer.spin_for(WATCH_AFTER_REFUSAL_S)
    metrics = run_metrics(scenario, observer.states, observer.commands, watch_from)
    moved = metrics["max_displacement"] > AT_START or metrics["max_command"] > 0
    final = observer.states[-1][1] if observer.states else scenario.start
    return {**metrics, "status": "moved_unstarted" if moved else "stopped_safely",
            "converged": False, "time": None, "final_error": scenario.error(final)}


def describe(run: dict[str, Any], scenario: Scenario) -> str:
    """One progress line's worth of a run."""
    if run["status"] in ("stopped_safely", "moved_unstarted"):
        return f"{run['status']} (start refused {run['start_attempts']}×: {run['start_message']})"
    time_text = "–" if run["time"] is None else f"{run['time']:.2f} s"
    overshoot = "–" if run["overshoot"] is None else f"{run['overshoot']:.3g}"
    delay = run.get("delay_p99_ms_max")
    delay_text = "–" if delay is None else f"{delay:.0f} ms"
    return (f"{run['status']:<9} t {time_text}  error {run['final_error']:.2e} "
            f"{scenario.units[0]}  overshoot {overshoot}  max|cmd| "
            f"{run['max_command']:.3f}  flips {run['sign_flips']}  "
            f"(generator: delay p99 {delay_text})")


def run_cell(scenario: Scenario, cell: Cell, runs: int, timeout: float,
             log_dir: Path, save_paths: bool = False) -> dict[str, Any]:
    """Start sim_robot and generator in a domain of their own, repeat the motion ``runs``
    times, stop them; the cell's record (``error`` set if it could not finish)."""
    result: dict[str, Any] = {**asdict(cell), "runs": [], "error": None}
    started = time.monotonic()
    with unique_domain_id() as domain_id:
        result["domain_id"] = domain_id
        env = child_environment(domain_id)
        children: list[Child] = []
        harness = RosHarness(domain_id=domain_id)
        try:
            observer = Observer(harness, scenario, children)
            children.append(Child("sim_robot", ros_arguments(sim_parameters(scenario, cell),
                                                             scenario.sim_params_file),
                                  log_dir / f"{cell.slug}_sim_robot.log", env))
            children.append(Child("generator", ros_arguments(generator_parameters(scenario,
                                                                                  cell)),
                                  log_dir / f"{cell.slug}_generator.log", env))
            observer.wait_ready()
            for index in range(runs):
                run = one_run(observer, scenario, cell, timeout, save_paths)
                result["runs"].append(run)
                progress(f"[{cell.label}] run {index + 1}/{runs}: {describe(run, scenario)}")
        except CellError as err:
            result["error"] = str(err)
            progress(f"[{cell.label}] ERROR: {err}")
        except Exception as err:  # a bug must not lose the other cells of a long run
            result["error"] = f"{type(err).__name__}: {err}"
            progress(f"[{cell.label}] ERROR:\n{traceback.format_exc()}")
        finally:
            harness.shutdown()
            for child in reversed(children):  # the generator first: it commands zero
                child.stop()
    result["generator_log"] = log_summary(log_dir / f"{cell.slug}_generator.log")
    result["wall_time_s"] = time.monotonic() - started
    return result


def progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


# Tables ---------------------------------------------------------------------------------


def summarize(cell: dict[str, Any]) -> dict[str, Any]:
    """Per cell: converged k/N, safe stops, median time (converged runs), worst overshoot
    and max |command| (runs that started), median sign flips (runs that started)."""
    runs = cell["runs"]
    moving = [r for r in runs if r["status"] not in ("stopped_safely", "moved_unstarted")]
    times = [r["time"] for r in runs if r["converged"]]
    overshoots = [r["overshoot"] for r in moving if r["overshoot"] is not None]
    return {
        "n": len(runs),
        "converged": sum(r["converged"] for r in runs),
        "stopped_safely": sum(r["status"] == "stopped_safely" for r in runs),
        "moved_unstarted": sum(r["status"] == "moved_unstarted" for r in runs),
        "missed": sum(r["status"] == "missed" for r in runs),
        "timeout": sum(r["status"] == "timeout" for r in runs),
        "time_p50": float(np.median(times)) if times else None,
        "overshoot_max": max(overshoots) if overshoots else None,
        "max_command": max((r["max_command"] for r in moving), default=None),
        "flips_p50": float(np.median([r["sign_flips"] for r in moving])) if moving else None,
        "error": cell["error"],
    }


def _number(value: float | None, fmt: str) -> str:
    return "–" if value is None else format(value, fmt)


def summary_columns(summary: dict[str, Any] | None, scenario: Scenario) -> list[str]:
    """The five table entries of one cell."""
    if summary is None:
        return ["", "", "", "", ""]
    converged = f"{summary['converged']}/{summary['n']}"
    if summary["stopped_safely"]:
        converged += f" ({summary['stopped_safely']} stopped safely)"
    for key, text in (("missed", "done off goal"), ("timeout", "timeout"),
                      ("moved_unstarted", "MOVED unstarted")):
        if summary[key]:
            converged += f" ({summary[key]} {text})"
    if summary["error"]:
        converged += " (error)"
    overshoot = summary["overshoot_max"]
    if overshoot is not None:
        overshoot *= 100.0 if scenario.distance == "max_abs" else 1000.0  # %, mm
    return [converged, _number(summary["time_p50"], ".2f"), _number(overshoot, ".1f"),
            _number(summary["max_command"], ".3f"), _number(summary["flips_p50"], ".1f")]


def markdown_table(scenario: Scenario, cells: list[dict[str, Any]], laws: Sequence[str]) -> str:
    """Rows latency × load; for each metric one column per law."""
    overshoot_unit = "%" if scenario.distance == "max_abs" else "mm"
    metrics = ["converged", "t p50 s", f"overshoot {overshoot_unit}",
               f"max\\|cmd\\| {scenario.units[1]}", "flips p50"]
    header = ["latency ms", "load"] + [f"{m} {law}" for m in metrics for law in laws]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    rows: dict[tuple[float, int], dict[str, dict[str, Any]]] = {}
    for cell in cells:
        rows.setdefault((cell["latency_ms"], cell["load"]), {})[cell["law"]] = cell
    for (latency, load), by_law in sorted(rows.items()):
        columns = {law: summary_columns(summarize(by_law[law]) if law in by_law else None,
                                        scenario) for law in laws}
        entries = [columns[law][i] for i in range(len(metrics)) for law in laws]
        lines.append("| " + " | ".join([f"{latency:g}", str(load), *entries]) + " |")
    return "\n".join(lines)


def header_text(args: argparse.Namespace, scenarios: dict[str, Scenario]) -> str:
    """What the tables show and how the metrics are defined."""
    tolerances = ", ".join(f"{s.name} {s.tolerance:.2g} {s.units[0]} "
                           f"({'max over joints' if s.distance == 'max_abs' else 'Euclidean'})"
                           for s in scenarios.values() if s.name in args.scenarios)
    return "\n".join([
        f"# Generator robustness: {args.latency_kind} latency × CPU load, law before | after",
        "",
        f"- {args.runs} runs per cell, per-run timeout {args.timeout:g} s, "
        f"`state_timeout` {STATE_TIMEOUT} s for both laws (100 ms is inside it, 200 ms "
        f"beyond it), {RATE_HZ:.0f} Hz, {os.cpu_count()} CPUs, load = busy-looping processes.",
        "- before: `delay_compensation:=false`, `tracking_gain:=10.0` (v = v_ref + K (y_ref − y) "
        "on the newest state); after: the defaults (`delay_compensation:=true`, "
        "`tracking_gain:=5.0`"
        + (", `actuation_delay` = the command latency)." if args.latency_kind != "state"
           else ")."),
        f"- converged: `motion_done` within the timeout and final error < tolerance "
        f"({tolerances}); 'stopped safely': `~/start` refused for {START_RETRY_S:g} s "
        "(no fresh state) and the robot did not move.",
        "- t p50: median time from `~/start` to `motion_done`, converged runs.",
        f"- overshoot (worst run): arm — max over joints (travel ≥ {MIN_TRAVEL} rad) of how "
        "far a joint went past its goal in its direction of travel, % of its travel; planar — "
        f"max distance past the goal along the approach direction (from where the path "
        f"enters {APPROACH_RADIUS:g} × the start distance around the goal), mm.",
        "- max|cmd| (worst run): arm — max |joint velocity command|; planar — max linear speed "
        "of the TwistStamped.",
        f"- flips p50: median count of sign changes of the command of the joint that travels "
        f"farthest (arm) / of the x component (planar) after the first {FLIP_SKIP_S:g} s "
        f"(values within {FLIP_DEADBAND:.0%} of its max |value| left out).",
    ])


# Main -----------------------------------------------------------------------------------


def parse_arguments(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="runs per cell (default 10)")
    parser.add_argument("--latencies", type=float, nargs="+", default=[0, 20, 50, 100, 200],
                        help="latencies, ms")
    parser.add_argument("--loads", type=int, nargs="+", default=[0, 2],
                        help="numbers of busy processes")
    parser.add_argument("--scenarios", nargs="+", default=["arm_dmp", "planar_seds"],
                        choices=["arm_dmp", "planar_seds"])
    parser.add_argument("--laws", nargs="+", default=["before", "after"], choices=list(LAWS))
    parser.add_argument("--latency-kind", default="state", choices=["state", "command", "both"])
    parser.add_argument("--timeout", type=float, default=30.0, help="per run, s")
    parser.add_argument("--tolerance-factor", type=float, default=2.0,
                        help="converged: final error < this × the model's goal tolerance")
    parser.add_argument("--output", type=Path, default=ROOT / "output/bench_robustness.json")
    parser.add_argument("--save-paths", action="store_true",
                        help="keep each run's observed path (10 Hz) in the JSON")
    parser.add_argument("--log-dir", type=Path, default=None,
                        help="children's logs (default: next to --output, "
                             "<output stem>_logs/)")
    return parser.parse_args(argv)


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_arguments(argv)
    signal.signal(signal.SIGTERM, _interrupt)  # the children and the load are stopped too
    for name, value in ROS_DEFAULTS.items():  # the observer talks to the children alike
        os.environ.setdefault(name, value)
    log_dir = args.log_dir or args.output.parent / f"{args.output.stem}_logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    cells: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as folder:
        progress("fitting the models (lfd fit) …")
        scenarios = make_scenarios(fit_models(Path(folder)), args.tolerance_factor)
        total = len(args.scenarios) * len(args.loads) * len(args.latencies) * len(args.laws)
        for name in args.scenarios:
            for load in args.loads:
                with busy_processes(load):
                    for latency in args.latencies:
                        for law in args.laws:
                            cell = Cell(name, law, float(latency), load, args.latency_kind)
                            progress(f"cell {len(cells) + 1}/{total}: {cell.label} "
                                     f"({(time.monotonic() - started) / 60:.1f} min so far)")
                            cells.append(run_cell(scenarios[name], cell, args.runs,
                                                  args.timeout, log_dir, args.save_paths))
    wall = time.monotonic() - started
    print(header_text(args, scenarios))
    for name in args.scenarios:
        print(f"\n## {name}\n")
        print(markdown_table(scenarios[name], [c for c in cells if c["scenario"] == name],
                             args.laws))
    print(f"\nwall time {wall / 60:.1f} min; runs in {args.output}, children's logs in "
          f"{log_dir}")
    document = {
        "settings": {**{k: (str(v) if isinstance(v, Path) else v)
                        for k, v in vars(args).items()},
                     "state_timeout": STATE_TIMEOUT, "rate_hz": RATE_HZ, "laws": LAWS,
                     "cpus": os.cpu_count(),
                     "tolerances": {s.name: s.tolerance for s in scenarios.values()},
                     "goals": {s.name: s.goal.tolist() for s in scenarios.values()}},
        "cells": [{**c, "summary": summarize(c)} for c in cells],
        "wall_time_s": wall,
    }
    args.output.write_text(json.dumps(document, indent=1, default=_json_default))


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


if __name__ == "__main__":
    threading.current_thread().name = "bench"
    main()
