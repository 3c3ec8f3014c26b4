"""Tele-cooperative teleop_mapping node (issue 11): latency and rate, tracking under command
latency, assisted against unassisted — each next to a peer measured in the same run.

    .venv/bin/python benchmarks/bench_teleop.py [--repeats 3 --seconds 3 --track-seconds 5]
    .venv/bin/python benchmarks/bench_teleop.py --quick          # 1 repeat, shorter runs
    .venv/bin/python benchmarks/bench_teleop.py --parts rate assist

The node processes run in a ROS domain of their own (:func:`lfd_ros.nodes.domain.
unique_domain_id`) on Fast DDS over UDPv4 (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, as the
nodes' runner sets it); their logs go to a temporary folder. Medians over the repeats.

1. ``rate`` — **master publish → slave command latency at 500 Hz.** ``teleop_mapping`` as a
   separate process (the parameters of ``config/teleop_mapping.yaml`` with overrides: joint
   space, ``rate_hz: 500``, velocity interface, 3 master joints → 2 slave joints following
   master joints 0 and 2, ``start_enabled: true``, ``state_timeout: 1.0``, ``max_velocity``
   lifted to 1e6). This process publishes the master and slave ``JointState`` at 500 Hz
   (absolute deadlines on ``time.monotonic``, the executor spun in between); the master
   positions are constant and the slave sits exactly on their mapped reference, so the PID
   term is zero and the velocity command is the mapped master velocity (feedforward), into
   which each master message writes its sequence number. A command carrying number k for
   the first time gives one latency sample: its arrival here minus the publication of
   master message k (both ``time.monotonic`` in this process; it includes DDS both ways,
   the node's executor and the wait for its next tick). Reported: latency p50 / p99,
   the share of master messages a command reflected (at most one per tick gets through),
   the command rate received and its period error |Δt − T| p50 / p99. Peers in the same
   run: a plain Python loop at 500 Hz (sleep to ``t0 + k·T`` on ``time.monotonic``,
   nothing else) — achieved rate and period error p50 / p99; and this process's own
   publishing loop. Then the core ``JointTeleoperation.tick`` called directly (the node's
   settings, 5000 ticks) against one iteration of an empty timed loop.
2. ``track`` — **tracking error with slave command latency.** ``teleop_mapping`` (the same
   mapping, config gains kp 5, ki 0.5, ``max_velocity`` 1 rad/s, ``--track-rate`` Hz) and a
   ``sim_robot`` slave process (velocity interface, same rate), both as processes; the
   ``sim_robot`` ``latency`` parameter (command latency) is set to 0, 0.02, 0.05 s in
   turn (``ros2 param set`` equivalent, then ``~/reset``). The master (published from
   here at the same rate) follows q₀ = 0.3 sin(2π·0.4 t), q₂ = 0.2 sin(2π·0.4 t + π/3) (peak
   0.75 rad/s); the error is each slave state (its stamp) minus the mapped master
   reference at that stamp, after the first second. Reported: RMS and max |error| over both
   slave joints per latency and the ratio to latency 0 (the peer: the same chain without
   added latency).
3. ``assist`` — **assisted against unassisted, ROS-free core, simulated time.** Four
   tele-cooperative demonstrations as ``test/test_assistance.py`` generates them (a weak,
   late, trembling :class:`~lfd_ros.control.scripted_human.ScriptedChild` on a 2 kg,
   8 N s/m mass–damper slave, the therapist's coupling ``K(φ) e + D ė`` with K(φ) = 20 +
   60 sin(πφ) N/m, D = 8 N s/m; minimum-jerk reaches of 0.3 m with a 0.1 m arc whose
   amplitude and duration vary per demonstration); an
   :class:`~lfd_ros.models.assistance.AssistanceModel` fitted to them; then the child alone
   (new seeds) on the same slave, toward the task's true reference (the mean demonstration:
   amplitude 1, duration 4.3 s), with the learned assistance
   ``F = sat(g·[K(φ)(x_ref(φ) − x) + D(φ)(ẋ_ref(φ) − ẋ)])``, φ advancing with the ticks
   at the demonstrated pace (the core
   :class:`lfd_ros.control.assistance_control.AssistanceControl`, effort interface, what
   teleop_mapping's assistance mode runs; |F_i| ≤ 20 N) for g ∈ {0, 0.25, 0.5, 1}.
   Reported: the child's mean and max distance to the true reference over the motion
   (median over the child seeds) and the ratio to g = 0 (the unassisted peer); and, for
   scale, the demonstrations' own slave error (the therapist's coupling with the true
   gains).

4. ``record`` — **the tick while a bag is written.** ``teleop_mapping`` as a process at
   ``--record-rate`` Hz (part 1's mapping, the recorder of ``lfd_ros/nodes/
   teleop_recorder.py``); this process publishes the master (a sinusoid, so the velocity
   command is never zero while tracking) and the slave (on the reference) reliably at the
   same rate and receives the commands. Per repeat three phases of ``--record-seconds``
   each: not recording (the peer), recording (the bag streams to the disk all along), and
   the ``--record-seconds`` after ``~/record/stop`` (the bag finished). Reported per
   phase: the command gaps (arrival here) p50 / p99 / max in ms and in periods, the
   target being p99 ≤ 2 periods; the share of zero commands (ticks that held on a stale
   state); and the state messages in each bag against those published while recording.

Parts 1, 2 and 4 run the real node processes (not the core); the machine's few shared cores
(``os.cpu_count()`` is printed) carry the node, the simulator and this process at once.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from lfd_ros.control.assistance_control import (  # noqa: E402
    AssistanceControl,
    AssistanceSettings,
)
from lfd_ros.control.mass_damper import MassDamper, MassDamperSettings  # noqa: E402
from lfd_ros.control.scripted_human import ChildSettings, ScriptedChild  # noqa: E402
from lfd_ros.control.teleoperation import JointTeleoperation, TeleopInputs  # noqa: E402
from lfd_ros.models.assistance import AssistanceModel  # noqa: E402
from lfd_ros.nodes.domain import unique_domain_id  # noqa: E402
from lfd_ros.nodes.harness import RosHarness  # noqa: E402
from lfd_ros.nodes.launch import NodeProcess, stop_all  # noqa: E402
from lfd_ros.nodes.qos import STATE_QOS  # noqa: E402
from lfd_ros.nodes.teleop_parameters import SPECS, joint_settings_from  # noqa: E402

ROS_DEFAULTS = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
MASTER = ["m1", "m2", "m3"]
SLAVE = ["s1", "s2"]
MASTER_TOPIC, SLAVE_TOPIC, COMMAND_TOPIC = "/master/joint_states", "/slave/joint_states", \
    "/slave/commands"
#: The master pose of part 1 (constant; the sequence number travels in the velocity).
MASTER_POSE = [0.1, 0.2, 0.3]


def median(values: list[float]) -> float:
    return float(np.median(values))


# Processes ------------------------------------------------------------------------------


def child_environment(domain_id: int) -> dict[str, str]:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id), "PYTHONUNBUFFERED": "1"}
    for name, value in ROS_DEFAULTS.items():
        env.setdefault(name, value)
    return env


def teleop_parameters(rate: float, **overrides: Any) -> dict[str, Any]:
    """``config/teleop_mapping.yaml`` with the benchmark's mapping (3 master → 2 slave
    joints, slave 0 ← master 0, slave 1 ← master 2) and ``overrides``."""
    with (ROOT / "config/teleop_mapping.yaml").open() as stream:
        values = dict(yaml.safe_load(stream)["teleop_mapping"]["ros__parameters"])
    values.update(
        rate_hz=float(rate), mapping_space="joint", master_joints=MASTER, slave_joints=SLAVE,
        master_index=[0, 2], sign=[1.0, 1.0], scale=[1.0], offset=[0.0, 0.0],
        slave_lower=[-3.14, -3.14], slave_upper=[3.14, 3.14], command_interface="velocity",
        master_state_topic=MASTER_TOPIC, slave_state_topic=SLAVE_TOPIC,
        command_topic=COMMAND_TOPIC, start_enabled=True, state_timeout=1.0,
        record_directory=tempfile.gettempdir())
    values.update(overrides)
    return values


def core_settings(parameters: Mapping[str, Any]) -> Any:
    """The core settings the node builds from ``parameters`` (the defaults for the rest)."""
    values = {spec.name: spec.default for spec in SPECS}
    values.update(parameters)
    return joint_settings_from(values, 1.0 / float(values["rate_hz"]))


def joint_state(names: list[str], position: list[float], velocity: list[float]) -> JointState:
    return JointState(name=names, position=position, velocity=velocity)


class Paced:
    """This process's loop: ``step(k)`` at ``t0 + k·T`` (``time.monotonic``), the executor
    spun until each deadline (callbacks are served as they arrive)."""

    def __init__(self, ros: RosHarness, rate: float) -> None:
        self.ros = ros
        self.period = 1.0 / rate

    def run(self, seconds: float, step: Callable[[int], None]) -> np.ndarray:
        """Run ``seconds``; returns the wake times (``time.monotonic``) of the steps."""
        n = round(seconds / self.period)
        wakes = np.empty(n)
        executor = self.ros.executor
        start = time.monotonic()
        for k in range(n):
            deadline = start + k * self.period
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                executor.spin_once(timeout_sec=remaining)
            wakes[k] = time.monotonic()
            step(k)
        return wakes


def plain_loop(rate: float, seconds: float) -> np.ndarray:
    """The plain peer: sleep to ``t0 + k·T`` on ``time.monotonic``, nothing else."""
    period = 1.0 / rate
    n = round(seconds * rate)
    wakes = np.empty(n)
    start = time.monotonic()
    for k in range(n):
        delay = start + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        wakes[k] = time.monotonic()
    return wakes


def timing(times: np.ndarray, period: float) -> tuple[float, float, float]:
    """Achieved rate (Hz) and period error |Δt − T| p50, p99 (µs) of event times."""
    if len(times) < 3:
        return math.nan, math.nan, math.nan
    errors = np.abs(np.diff(times) - period) * 1e6
    return ((len(times) - 1) / (times[-1] - times[0]), *np.percentile(errors, [50, 99]))


# Part 1: rate and latency ---------------------------------------------------------------


def measure_rate(rate: float, seconds: float, repeats: int, log_dir: Path) -> list[dict]:
    """``repeats`` × (plain loop, ``seconds``; node driven from here, ``seconds``)."""
    runs: list[dict] = []
    parameters = teleop_parameters(rate, max_velocity=[1.0e6])
    with unique_domain_id() as domain:
        node = NodeProcess("teleop_mapping", parameters, log_dir / "rate_teleop_mapping.log",
                             child_environment(domain))
        ros = RosHarness(domain_id=domain)
        try:
            helper = ros.node("bench_teleop")
            master = helper.create_publisher(JointState, MASTER_TOPIC, STATE_QOS)
            slave = helper.create_publisher(JointState, SLAVE_TOPIC, STATE_QOS)
            commands: list[tuple[float, float]] = []
            helper.create_subscription(
                Float64MultiArray, COMMAND_TOPIC,
                lambda m: commands.append((time.monotonic(), m.data[0])), 100)
            slave_pose = [MASTER_POSE[0], MASTER_POSE[2]]  # exactly on the mapped reference
            published: dict[int, float] = {}
            sequence = [0]

            def publish(number: int) -> None:
                slave.publish(joint_state(SLAVE, slave_pose, [0.0, 0.0]))
                published[number] = time.monotonic()
                master.publish(joint_state(MASTER, MASTER_POSE,
                                           [float(number), 0.0, float(number)]))

            def step(_: int) -> None:
                sequence[0] += 1
                publish(sequence[0])

            def warm(_: int) -> None:
                publish(0)  # velocity 0: no sequence number

            paced = Paced(ros, rate)
            if not ros.spin_until(lambda: master.get_subscription_count() > 0
                                  and slave.get_subscription_count() > 0, 60):
                raise RuntimeError("teleop_mapping did not subscribe:\n" + node.describe_exit())
            paced.run(1.0, warm)
            if not any(c[1] == 0.0 for c in commands):
                raise RuntimeError("no command from teleop_mapping:\n" + node.describe_exit())
            for _ in range(repeats):
                plain = plain_loop(rate, seconds)
                paced.run(0.5, warm)  # the node tracks again (it held during the pause)
                commands.clear()
                published.clear()
                first = sequence[0] + 1
                wakes = paced.run(seconds, step)
                last = sequence[0]
                ros.spin_for(0.1)  # the last commands
                inside = [c for c in commands if c[0] <= wakes[-1] + 1.0 / rate]
                runs.append({"plain": plain, "loop": wakes,
                             **command_statistics(inside, published, first, last)})
            ros.spin_for(0.0)
        finally:
            ros.shutdown()
            stop_all([node])
    return runs


def command_statistics(commands: list[tuple[float, float]], published: dict[int, float],
                       first: int, last: int) -> dict[str, Any]:
    """Latency of each sequence number a command carried first, the share of master
    messages reflected, and the arrival times of the commands of the window."""
    seen: dict[int, float] = {}
    arrivals = []
    for arrival, value in commands:
        number = round(value)
        if first <= number <= last:
            arrivals.append(arrival)
            seen.setdefault(number, arrival)
    latencies = np.array([arrival - published[n] for n, arrival in seen.items()])
    return {"latency": latencies, "reflected": len(seen) / max(1, last - first + 1),
            "arrivals": np.array(arrivals)}


def tick_compute(parameters: Mapping[str, Any], n: int = 5000) -> tuple[np.ndarray, np.ndarray]:
    """``JointTeleoperation.tick`` called directly n times (the node's settings), and n
    iterations of an empty timed loop; s per call."""
    core = JointTeleoperation(core_settings(parameters))
    ages = {"master state": 0.001, "slave state": 0.001}
    ticks, empty = np.empty(n), np.empty(n)
    for k in range(n):
        phase = 0.3 * math.sin(0.01 * k)
        inputs = TeleopInputs(np.array([phase, 0.2, -phase]), np.array([0.1, 0.0, -0.1]),
                              np.array([phase + 0.01, -phase]), None, ages)
        started = time.perf_counter()
        core.tick(inputs)
        ticks[k] = time.perf_counter() - started
    for k in range(n):
        started = time.perf_counter()
        empty[k] = time.perf_counter() - started
    return ticks, empty


def report_rate(rate: float, runs: list[dict], ticks: list[tuple[np.ndarray, np.ndarray]],
                seconds: float) -> None:
    period = 1.0 / rate

    def med(values: list[float]) -> str:
        return f"{median(values):8.1f}"

    print(f"\n## 1. teleop_mapping at {rate:.0f} Hz, 3 master → 2 slave joints, velocity "
          f"interface; {len(runs)} repeats × {seconds:g} s, medians over the repeats\n")
    print(f"{'':<52} {'rate Hz':>8} {'p50 µs':>8} {'p99 µs':>8}")
    rows = [("plain Python loop: period error |Δt − T|", [timing(r["plain"], period)
                                                          for r in runs]),
            ("this process's publishing loop: period error", [timing(r["loop"], period)
                                                               for r in runs]),
            ("commands received: period error", [timing(r["arrivals"], period)
                                                 for r in runs])]
    for label, values in rows:
        print(f"{label:<52} {med([v[0] for v in values])} {med([v[1] for v in values])} "
              f"{med([v[2] for v in values])}")
    p50 = [float(np.percentile(r["latency"], 50)) * 1e6 for r in runs]
    p99 = [float(np.percentile(r["latency"], 99)) * 1e6 for r in runs]
    print(f"{'master publish → slave command arrival: latency':<52} {'':>8} {med(p50)} "
          f"{med(p99)}")
    print(f"  (per repeat p50 {', '.join(f'{v:.0f}' for v in p50)} µs; p99 "
          f"{', '.join(f'{v:.0f}' for v in p99)} µs; samples "
          f"{', '.join(str(len(r['latency'])) for r in runs)}; master messages reflected "
          f"{', '.join(format(r['reflected'], '.0%') for r in runs)})")
    plain_rate = median([timing(r["plain"], period)[0] for r in runs])
    node_rate = median([timing(r["arrivals"], period)[0] for r in runs])
    plain_p99 = [timing(r["plain"], period)[2] for r in runs]
    node_p99 = [timing(r["arrivals"], period)[2] for r in runs]
    print(f"  command rate / plain loop rate: {node_rate / plain_rate:.3f}; command period "
          f"error p99 / plain loop p99: "
          f"{median([a / b for a, b in zip(node_p99, plain_p99)]):.1f}")
    tick50 = [float(np.percentile(t, 50)) * 1e6 for t, _ in ticks]
    tick99 = [float(np.percentile(t, 99)) * 1e6 for t, _ in ticks]
    empty50 = [float(np.percentile(e, 50)) * 1e6 for _, e in ticks]
    empty99 = [float(np.percentile(e, 99)) * 1e6 for _, e in ticks]
    print(f"\n{'JointTeleoperation.tick, direct (5000 calls)':<52} {'':>8} {med(tick50)} "
          f"{med(tick99)}")
    print(f"{'empty timed loop iteration (5000)':<52} {'':>8} {med(empty50)} {med(empty99)}")
    print(f"  tick p50 / empty p50: {median([a / b for a, b in zip(tick50, empty50)]):.0f}; "
          f"tick p50 / period: {median(tick50) / (period * 1e6):.1%}")


# Part 2: tracking with command latency --------------------------------------------------


FREQUENCY = 0.4  # Hz, of the master sinusoid


def master_motion(t: float) -> tuple[list[float], list[float]]:
    """The master's positions and velocities at ``t`` s from the start (part 2)."""
    w = 2.0 * math.pi * FREQUENCY
    return ([0.3 * math.sin(w * t), 0.0, 0.2 * math.sin(w * t + math.pi / 3)],
            [0.3 * w * math.cos(w * t), 0.0, 0.2 * w * math.cos(w * t + math.pi / 3)])


def mapped(t: np.ndarray) -> np.ndarray:
    """The slave reference (T, 2) at ``t`` s from the start (slave 0 ← master 0, 1 ← 2)."""
    w = 2.0 * math.pi * FREQUENCY
    return np.column_stack([0.3 * np.sin(w * t), 0.2 * np.sin(w * t + math.pi / 3)])


def set_double(ros: RosHarness, node: Any, service: str, name: str, value: float) -> None:
    request = SetParameters.Request(parameters=[ParameterMsg(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                        double_value=float(value)))])
    response = ros.call(node, SetParameters, service, request)
    if response is None or not response.results[0].successful:
        raise RuntimeError(f"could not set {service} {name} = {value}: {response}")


def measure_tracking(rate: float, latencies: list[float], seconds: float, repeats: int,
                     log_dir: Path) -> dict[float, list[dict[str, float]]]:
    """Per latency, ``repeats`` runs: RMS and max |slave − reference|, rad."""
    results: dict[float, list[dict[str, float]]] = {latency: [] for latency in latencies}
    start_pose = mapped(np.zeros(1))[0].tolist()
    with unique_domain_id() as domain:
        env = child_environment(domain)
        sim = NodeProcess("sim_robot", {
            "mode": "joint", "command_interface": "velocity", "joint_names": SLAVE,
            "initial_positions": start_pose, "command_topic": COMMAND_TOPIC,
            "state_topic": SLAVE_TOPIC, "rate_hz": float(rate), "latency": 0.0},
            log_dir / "track_sim_robot.log", env)
        node = NodeProcess("teleop_mapping", teleop_parameters(rate),
                           log_dir / "track_teleop_mapping.log", env)
        ros = RosHarness(domain_id=domain)
        try:
            helper = ros.node("bench_teleop_track")
            master = helper.create_publisher(JointState, MASTER_TOPIC, STATE_QOS)
            states: list[tuple[float, list[float]]] = []
            helper.create_subscription(
                JointState, SLAVE_TOPIC,
                lambda m: states.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                                         list(m.position))), 100)
            origin = [0.0]

            def hold(_: int) -> None:
                position, _velocity = master_motion(0.0)
                master.publish(joint_state(MASTER, position, [0.0, 0.0, 0.0]))

            def move(_: int) -> None:
                position, velocity = master_motion(time.time() - origin[0])
                master.publish(joint_state(MASTER, position, velocity))

            paced = Paced(ros, rate)
            if not ros.spin_until(lambda: master.get_subscription_count() > 0 and states, 60):
                raise RuntimeError("no slave state or no teleop subscription:\n"
                                   + sim.describe_exit() + "\n" + node.describe_exit())
            for _ in range(repeats):
                for latency in latencies:
                    set_double(ros, helper, "/sim_robot/set_parameters", "latency", latency)
                    paced.run(0.3, hold)
                    if ros.call(helper, Trigger, "/sim_robot/reset") is None:
                        raise RuntimeError("/sim_robot/reset did not answer")
                    paced.run(0.7 + latency, hold)
                    states.clear()
                    origin[0] = time.time()
                    paced.run(seconds, move)
                    results[latency].append(tracking_errors(states, origin[0], seconds))
        finally:
            ros.shutdown()
            stop_all([node, sim])
    return results


def tracking_errors(states: list[tuple[float, list[float]]], origin: float,
                    seconds: float, skip: float = 1.0) -> dict[str, float]:
    stamps = np.array([s for s, _ in states]) - origin
    positions = np.array([p for _, p in states])
    keep = (stamps >= skip) & (stamps <= seconds)
    if keep.sum() < 10:
        raise RuntimeError(f"only {int(keep.sum())} slave states in the window")
    error = positions[keep] - mapped(stamps[keep])
    return {"rms": float(np.sqrt(np.mean(error**2))), "max": float(np.abs(error).max()),
            "states": int(keep.sum())}


def report_tracking(rate: float, results: dict[float, list[dict[str, float]]],
                    seconds: float) -> None:
    print(f"\n## 2. slave tracking error under command latency: teleop_mapping + sim_robot "
          f"(velocity) processes at {rate:.0f} Hz; master sinusoid {FREQUENCY} Hz, peak "
          f"0.75 rad/s; {len(next(iter(results.values())))} repeats × {seconds:g} s (first "
          "1 s skipped), medians\n")
    print(f"{'latency s':>9} {'RMS rad':>9} {'max rad':>9} {'RMS / lat 0':>12} "
          f"{'max / lat 0':>12} {'states':>7}")
    base = results[min(results)]
    base_rms, base_max = median([r["rms"] for r in base]), median([r["max"] for r in base])
    for latency, runs in sorted(results.items()):
        rms, worst = median([r["rms"] for r in runs]), median([r["max"] for r in runs])
        print(f"{latency:9.3f} {rms:9.4f} {worst:9.4f} {rms / base_rms:12.2f} "
              f"{worst / base_max:12.2f} {int(median([r['states'] for r in runs])):7d}")


# Part 3: assisted against unassisted ----------------------------------------------------


DT = 0.01
COUPLING_DAMPING = 8.0
ARM = MassDamperSettings(mass=2.0, damping=8.0)
TASK_DURATION = 4.3  # s, the mean of the demonstrations' durations (4.0 + 0.2 · seed)


def coupling_stiffness(phase: float) -> float:
    """The therapist's K(φ) = 20 + 60 sin(πφ), N/m (as in test/test_assistance.py)."""
    return 20.0 + 60.0 * math.sin(math.pi * phase)


def reach(duration: float, amplitude: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times, reference (T, 2), its velocity) of one reach (test/test_assistance.py)."""
    times = np.arange(0.0, duration + DT / 2, DT)
    s = np.clip(times / (duration - 0.5), 0.0, 1.0)
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    reference = np.column_stack([0.3 * amplitude * s, 0.1 * amplitude * np.sin(np.pi * s)])
    return times, reference, np.gradient(reference, times, axis=0)


def child(seed: int) -> ScriptedChild:
    return ScriptedChild(ChildSettings(gain=20.0, delay=0.3, tremor_amplitude=1.5,
                                       noise_std=0.5, seed=seed), 2)


def demonstration(seed: int) -> tuple[np.ndarray, ...]:
    """One tele-cooperative demonstration as test/test_assistance.py makes it: (times,
    reference, slave, force, distance of the slave to its reference)."""
    rng = np.random.default_rng(100 + seed)
    duration = 4.0 + 0.2 * seed
    times, reference, reference_velocity = reach(duration, 1.0 + 0.05 * (seed - 1.5))
    arm = MassDamper(ARM, reference[0])
    hand = child(seed)
    slave, force = [], []
    for k, t in enumerate(times):
        position, velocity = arm.state
        coupling = (coupling_stiffness(t / duration) * (reference[k] - position)
                    + COUPLING_DAMPING * (reference_velocity[k] - velocity))
        effort = hand.effort(t, reference[k], position, velocity)
        slave.append(position)
        force.append(coupling + rng.normal(0.0, 0.05, 2))
        arm.step(effort + coupling, None, DT)
    slave_array = np.array(slave)
    return (times, reference, slave_array, np.array(force),
            np.linalg.norm(slave_array - reference, axis=1))


def assisted_run(model: AssistanceModel, gain: float, seed: int,
                 max_force: float = 20.0) -> np.ndarray:
    """The child (``seed``) alone on the slave toward the true reference, with the learned
    assistance at ``gain`` from the core
    :class:`lfd_ros.control.assistance_control.AssistanceControl` (effort interface, what
    teleop_mapping's assistance mode runs; its phase advanced by the ticks' dt); the
    distance to the true reference per step (T,)."""
    control = AssistanceControl(model, AssistanceSettings(
        command_interface="effort", assistance_gain=gain, max_force=max_force, period=DT))
    times, reference, _ = reach(TASK_DURATION, 1.0)
    arm = MassDamper(ARM, reference[0])
    hand = child(seed)
    distance = np.empty(len(times))
    for k, t in enumerate(times):
        position, velocity = arm.state
        distance[k] = float(np.linalg.norm(position - reference[k]))
        output = control.tick(position, velocity, 0.0, 0.0 if k == 0 else DT)
        arm.step(hand.effort(t, reference[k], position, velocity) + output.force, None, DT)
    return distance


def measure_assistance(gains: list[float], seeds: list[int]) -> dict[str, Any]:
    started = time.perf_counter()
    demos = [demonstration(seed) for seed in range(4)]
    model = AssistanceModel(n_components=8, max_iter=1000).fit(
        [d[0] for d in demos], [d[1] for d in demos], [d[2] for d in demos],
        [d[3] for d in demos])
    fitted = time.perf_counter() - started
    runs = {gain: [assisted_run(model, gain, seed) for seed in seeds] for gain in gains}
    return {"runs": runs, "demos": [d[4] for d in demos], "fit_s": fitted, "model": model}


def report_assistance(result: dict[str, Any], seeds: list[int]) -> None:
    runs = result["runs"]
    model = result["model"]
    print(f"\n## 3. assisted vs unassisted (ROS-free core, simulated time, dt {DT} s): the "
          f"scripted child alone on a 2 kg / 8 N s/m slave toward the true reference (0.3 m "
          f"reach, {TASK_DURATION} s), learned assistance (AssistanceModel, 4 demonstrations, "
          f"fit {result['fit_s']:.2f} s, mean_duration_ {model.mean_duration_:.2f} s), "
          f"|F_i| ≤ 20 N (AssistanceControl); child seeds {seeds}, medians\n")
    print(f"{'gain g':>7} {'mean mm':>9} {'max mm':>9} {'mean / g=0':>11} {'max / g=0':>10}")
    base = runs[0.0] if 0.0 in runs else runs[min(runs)]
    base_mean = median([float(d.mean()) for d in base])
    base_max = median([float(d.max()) for d in base])
    for gain, distances in runs.items():
        mean = median([float(d.mean()) for d in distances])
        worst = median([float(d.max()) for d in distances])
        print(f"{gain:7.2f} {mean * 1e3:9.2f} {worst * 1e3:9.2f} {mean / base_mean:11.2f} "
              f"{worst / base_max:10.2f}")
    demo_mean = median([float(d.mean()) for d in result["demos"]])
    demo_max = median([float(d.max()) for d in result["demos"]])
    print(f"{'demos':>7} {demo_mean * 1e3:9.2f} {demo_max * 1e3:9.2f} "
          f"{demo_mean / base_mean:11.2f} {demo_max / base_max:10.2f}   (the therapist's "
          "coupling, true K(φ), D; each demonstration's own reference)")


# Part 4: the tick while a bag is written ------------------------------------------------


RECORD_QOS_DEPTH = 100


def gap_statistics(times: list[float], period: float) -> dict[str, float]:
    """Command gaps (s) p50 / p99 / max, in ms and periods."""
    gaps = np.diff(np.asarray(times)) if len(times) > 2 else np.array([math.nan])
    p50, p99 = np.percentile(gaps, [50, 99])
    return {"p50": p50 * 1e3, "p99": p99 * 1e3, "max": float(gaps.max()) * 1e3,
            "p99_periods": p99 / period, "count": float(len(times))}


def measure_recording(rate: float, seconds: float, repeats: int, log_dir: Path
                      ) -> list[dict[str, Any]]:
    """``repeats`` × (idle, recording, after the stop), ``seconds`` each."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from lfd_ros.data.bags import bag_info

    runs: list[dict[str, Any]] = []
    period = 1.0 / rate
    parameters = teleop_parameters(rate, record_directory=str(log_dir / "bags"),
                                   state_timeout=0.1)
    qos = QoSProfile(depth=RECORD_QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    with unique_domain_id() as domain:
        node = NodeProcess("teleop_mapping", parameters, log_dir / "record_teleop_mapping.log",
                           child_environment(domain))
        ros = RosHarness(domain_id=domain)
        try:
            helper = ros.node("bench_record")
            master = helper.create_publisher(JointState, MASTER_TOPIC, qos)
            slave = helper.create_publisher(JointState, SLAVE_TOPIC, qos)
            commands: list[tuple[float, bool]] = []
            helper.create_subscription(
                Float64MultiArray, COMMAND_TOPIC,
                lambda m: commands.append((time.monotonic(), not any(m.data))), 1000)
            published = [0]

            def step(k: int) -> None:
                t = k * period
                q0, v0 = 0.3 * math.sin(2 * math.pi * 0.4 * t), \
                    0.3 * 2 * math.pi * 0.4 * math.cos(2 * math.pi * 0.4 * t) + 0.5
                master.publish(joint_state(MASTER, [q0, 0.0, 0.1], [v0, 0.0, v0]))
                slave.publish(joint_state(SLAVE, [q0, 0.1], [0.0, 0.0]))
                published[0] += 1

            paced = Paced(ros, rate)
            if not ros.spin_until(lambda: master.get_subscription_count() > 0
                                  and slave.get_subscription_count() > 0, 60):
                raise RuntimeError("teleop_mapping did not subscribe:\n" + node.describe_exit())
            paced.run(2.0, step)
            for _ in range(repeats):
                phases: dict[str, dict[str, float]] = {}
                for phase in ("idle", "recording", "after stop"):
                    if phase == "recording":
                        started = ros.call(helper, Trigger, "/teleop_mapping/record/start")
                        while (started is not None and not started.success
                               and started.message.startswith("not ready")):
                            paced.run(0.2, step)  # the recorder's subscriptions matching
                            started = ros.call(helper, Trigger,
                                               "/teleop_mapping/record/start")
                        if started is None or not started.success:
                            raise RuntimeError(f"record/start: {started}")
                        first = published[0]
                    commands.clear()
                    paced.run(seconds, step)
                    if phase == "recording":
                        stopped = ros.call(helper, Trigger, "/teleop_mapping/record/stop")
                        if stopped is None or not stopped.success:
                            raise RuntimeError(f"record/stop: {stopped}")
                        sent = published[0] - first
                    times = [c[0] for c in commands]
                    phases[phase] = {**gap_statistics(times, period),
                                     "held": sum(c[1] for c in commands) / max(1, len(times))}
                bag = Path(stopped.message)
                if not ros.spin_until(lambda b=bag: (b / "metadata.yaml").exists(), 60):
                    raise RuntimeError(f"{bag} not written")
                counts = {t.name: t.count for t in bag_info(bag).topics}
                runs.append({"phases": phases, "sent": sent, "master": counts[MASTER_TOPIC],
                             "slave": counts[SLAVE_TOPIC]})
        finally:
            ros.shutdown()
            stop_all([node])
    return runs


def report_recording(rate: float, runs: list[dict[str, Any]], seconds: float) -> None:
    period_ms = 1e3 / rate
    print(f"\n## 4. the tick while a bag is written: teleop_mapping at {rate:.0f} Hz (period "
          f"{period_ms:.1f} ms), {len(runs)} repeats × 3 phases × {seconds:g} s, medians; "
          "command gaps at this process\n")
    print(f"{'phase':>11} {'gap p50 ms':>11} {'gap p99 ms':>11} {'p99 periods':>12} "
          f"{'gap max ms':>11} {'held':>6} {'commands':>9}")
    for phase in ("idle", "recording", "after stop"):
        rows = [run["phases"][phase] for run in runs]
        print(f"{phase:>11} {median([r['p50'] for r in rows]):11.2f} "
              f"{median([r['p99'] for r in rows]):11.2f} "
              f"{median([r['p99_periods'] for r in rows]):12.2f} "
              f"{median([r['max'] for r in rows]):11.2f} "
              f"{median([r['held'] for r in rows]):6.3f} "
              f"{int(median([r['count'] for r in rows])):9d}")
    for number, run in enumerate(runs):
        print(f"bag {number}: master {run['master']}, slave {run['slave']} state messages; "
              f"{run['sent']} of each published while recording (the bag also holds the ones "
              "published between the calls and their answers)")


# Main -----------------------------------------------------------------------------------


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", nargs="+", default=["rate", "track", "assist", "record"],
                        choices=["rate", "track", "assist", "record"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=3.0, help="part 1, per loop")
    parser.add_argument("--rate", type=float, default=500.0, help="part 1, Hz")
    parser.add_argument("--track-seconds", type=float, default=5.0, help="part 2, per run")
    parser.add_argument("--track-rate", type=float, default=200.0,
                        help="part 2: teleop_mapping, sim_robot and master rate, Hz")
    parser.add_argument("--latencies", type=float, nargs="+", default=[0.0, 0.02, 0.05],
                        help="part 2: sim_robot command latencies, s")
    parser.add_argument("--gains", type=float, nargs="+", default=[0.0, 0.25, 0.5, 1.0],
                        help="part 3: assistance gains")
    parser.add_argument("--seeds", type=int, nargs="+", default=[10, 11, 12, 13, 14],
                        help="part 3: child seeds")
    parser.add_argument("--record-rate", type=float, default=200.0, help="part 4, Hz")
    parser.add_argument("--record-seconds", type=float, default=10.0,
                        help="part 4, per phase")
    parser.add_argument("--quick", action="store_true",
                        help="1 repeat, 2 s per loop, 3 s per tracking run, 2 child seeds")
    args = parser.parse_args(argv)
    if args.quick:
        args.repeats, args.seconds, args.track_seconds = 1, 2.0, 3.0
        args.record_seconds = 4.0
        args.seeds = args.seeds[:2]
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_arguments(argv)
    for name, value in ROS_DEFAULTS.items():  # this process talks to the children alike
        os.environ.setdefault(name, value)
    started = time.monotonic()
    print(f"# bench_teleop: {os.cpu_count()} CPUs, parts {' '.join(args.parts)}"
          + (" (--quick)" if args.quick else ""))
    with tempfile.TemporaryDirectory(prefix="bench_teleop_") as folder:
        log_dir = Path(folder)
        if "rate" in args.parts:
            runs = measure_rate(args.rate, args.seconds, args.repeats, log_dir)
            parameters = teleop_parameters(args.rate, max_velocity=[1.0e6])
            ticks = [tick_compute(parameters) for _ in range(args.repeats)]
            report_rate(args.rate, runs, ticks, args.seconds)
        if "track" in args.parts:
            results = measure_tracking(args.track_rate, args.latencies, args.track_seconds,
                                       args.repeats, log_dir)
            report_tracking(args.track_rate, results, args.track_seconds)
        if "record" in args.parts:
            runs = measure_recording(args.record_rate, args.record_seconds, args.repeats,
                                     log_dir)
            report_recording(args.record_rate, runs, args.record_seconds)
    if "assist" in args.parts:
        result = measure_assistance(args.gains, args.seeds)
        report_assistance(result, args.seeds)
    print(f"\nwall time {time.monotonic() - started:.0f} s")


if __name__ == "__main__":
    main()
