"""Generator node timing, side by side with a plain Python loop, in one run.

    .venv/bin/python benchmarks/bench_generator.py [--seconds 5 --repeats 5 --chunks 20]
    .venv/bin/python benchmarks/bench_generator.py --quick [--root OTHER_TREE]

For each rate (100, 500, 1000 Hz), with a ``sim_robot`` process publishing the state at
1 kHz to this process, one after the other under that same load:

- a plain absolute-deadline loop (``time.sleep`` to ``t0 + k·T``): the floor a Python
  process can reach on this machine at this moment;
- the generator node driving a 7-joint DMP from that state (velocity commands go back to
  the simulator), its tick called as the ``generator`` executable calls it: by a
  :class:`~lfd_ros.nodes.deadline.DeadlineLoop` (absolute deadlines, the executor served
  between ticks);
- the same node with its tick on an rclpy timer in a SingleThreadedExecutor (as when it
  is spun in one executor with other nodes, e.g. by the test harness or ``lfd demo``).

Then, per rate, the same three interleaved in short chunks (``--chunks`` × ``--chunk-seconds``,
default 20 × 0.5 s each, 10 s per loop in all), their period errors pooled: the machine's
load comes in bursts of seconds, which a 5 s run of one loop may catch and the next run of
the other miss, so the per-repeat ratios scatter widely; chunks let all three sample the
same moments.

Reported: achieved rate, period error |Δt − T| p50/p99/max, tick compute time (state →
command vector → publish) p50/p99, and state-to-command latency (state arrival → command
published, which includes waiting for the next tick). Then the per-tick compute of the
7-joint DMP and of a 2-D SEDS with K = 7 (ticks called directly, 5000 each), and
``lfd fit`` end to end (process start to model file) on a bag of 10 demonstrations × 7
joints × 500 Hz, median of 3.

``intake`` (``--parts intake``, not by default; ``--repeats`` runs): the generator at 200 Hz
on its deadline loop driving the simulator with a slow DMP while another process publishes
a DMP with 10⁶ weights per joint (~139 MB of JSON) on its model topic; the tick-to-tick
gaps from that publisher's start until the large model is installed (p50, p99, max, how
many exceed two periods) and how long it took; beside them, in the same seconds, the gaps of
a plain Python loop at the same rate in a process of its own (what the machine allows any
process meanwhile: the publisher's start and send compete for the 2 cores). All processes
run Fast DDS on UDPv4, as the executables do (``configure_transport``; on Fast DDS's default
shared memory a 136 MB message between two other processes once blocked the generator's
``publish()`` 0.34 s, docs/transport.md).

``compare`` (alone with ``--quick``: 3 repeats × 3 s): the tick inside the running node
(500 Hz on its deadline loop, the simulator's state at 1 kHz) against the same control step
(``ControlStep.tick``) called directly on the same loop, alternating: the node's compute
(state → command vector, with taking the state), its whole tick (with publishing), and
the direct call; the target is the node's tick at most 2 × the direct call. ``--root``
measures another tree (e.g. ``git worktree add /tmp/before HEAD``) with this benchmark,
for before and after in one session.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

import numpy as np


def _root() -> Path:
    """The tree to measure: this checkout, or ``--root PATH`` (e.g. a worktree of an older
    commit, to measure before and after a change with the same benchmark)."""
    if "--root" in sys.argv:
        return Path(sys.argv[sys.argv.index("--root") + 1]).resolve()
    return Path(__file__).resolve().parents[1]


ROOT = _root()
sys.path.insert(0, str(ROOT))

from lfd_ros.nodes.runner import configure_transport  # noqa: E402

configure_transport()  # the executables' transport (UDPv4), for this process and its children

from rclpy.logging import LoggingSeverity  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from lfd_ros.control.step import StateSample  # noqa: E402
from lfd_ros.data import bags, synthetic  # noqa: E402
from lfd_ros.data import conversions as conv  # noqa: E402
from lfd_ros.models.serialization import model_from_json, model_to_json  # noqa: E402
from lfd_ros.nodes.deadline import DeadlineLoop  # noqa: E402
from lfd_ros.nodes.generator import GeneratorNode  # noqa: E402
from lfd_ros.nodes.harness import RosHarness  # noqa: E402
from lfd_ros.pipeline import FitConfig, fit  # noqa: E402

ARM = list(synthetic.PANDA_ARM_JOINTS)
BIN = Path(sys.executable).parent


def period_errors(starts: np.ndarray, period: float) -> np.ndarray:
    return np.abs(np.diff(starts) - period)


def plain_loop(rate: float, seconds: float) -> np.ndarray:
    period = 1.0 / rate
    n = int(seconds * rate)
    wakes = np.empty(n)
    start = time.perf_counter()
    for k in range(n):
        deadline = start + k * period
        delay = deadline - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        wakes[k] = time.perf_counter()
    return wakes


#: A plain absolute-deadline loop in a process of its own (``python -c PEER_LOOP RATE``): it
#: ticks until SIGTERM, then prints its wake times (``time.monotonic``, the clock the
#: generator's tick times use, system-wide) as JSON. The machine's own gaps, in the
#: same seconds as the node's.
PEER_LOOP = """
import json, signal, sys, time
period = 1.0 / float(sys.argv[1])
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
wakes = []
try:
    deadline = time.monotonic()
    while True:
        deadline = max(deadline + period, time.monotonic() - period)
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        wakes.append(time.monotonic())
finally:
    print(json.dumps(wakes), flush=True)
"""


def _start_peer(rate: float) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", PEER_LOOP, str(rate)],
                            stdout=subprocess.PIPE, text=True)


def _peer_wakes(peer: subprocess.Popen[str]) -> np.ndarray:
    peer.terminate()
    output, _ = peer.communicate(timeout=30)
    return np.array(json.loads(output))


def _start_simulator(domain: int) -> subprocess.Popen[bytes]:
    """A sim_robot process at 1 kHz in ``domain`` (the state the generator takes)."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [str(BIN / "sim_robot"), "--ros-args", "--params-file", str(ROOT / "config/sim_robot.yaml"),
         "-p", "rate_hz:=1000.0"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _generator(ros: RosHarness, rate: float, model_json: str,
               max_model_bytes: int | None = None) -> GeneratorNode:
    """A generator at ``rate`` Hz in ``ros`` with the benchmark's model accepted (models
    up to ``max_model_bytes`` on its topic; None: the default)."""
    overrides = [Parameter("rate_hz", value=rate), Parameter("max_velocity", value=[2.0])]
    if max_model_bytes is not None:
        overrides.append(Parameter("max_model_bytes", value=max_model_bytes))
    generator = ros.add(GeneratorNode, parameter_overrides=overrides)
    generator.get_logger().set_level(LoggingSeverity.WARN)  # no "motion done" lines
    generator._accept_model(model_from_json(model_json), "benchmark")
    return generator


def run_generator(rate: float, seconds: float, repeats: int, model_json: str,
                  domain: int) -> list[dict]:
    """With the simulator publishing and this process's DDS receiving, ``repeats`` times:
    the plain loop, the generator on its deadline loop, then on an rclpy timer, for
    ``seconds`` each (the same background load for all, alternating so that slow drifts of
    the machine hit all three)."""
    sim = _start_simulator(domain)
    runs = []
    try:
        with RosHarness(domain_id=domain) as ros:
            generator = _generator(ros, rate, model_json)
            tick = generator.detach_control_timer()
            loop = DeadlineLoop(ros.executor, generator.period, tick)
            assert loop.spin_until(lambda: generator.mode == "running", 60), "no state from sim"

            def measure(spin: Callable[[], None]) -> dict[str, np.ndarray]:
                generator._last_tick = None
                statistics = generator._statistics
                for name in ("starts", "durations", "totals", "latencies"):  # room for the run
                    setattr(statistics, name, deque(maxlen=int(rate * seconds * 2)))
                deadline = time.monotonic() + seconds
                while time.monotonic() < deadline:
                    if generator.mode != "running":  # keep it moving: restart the motion
                        generator._begin()
                    spin()
                return {name: np.array(getattr(statistics, name))
                        for name in ("starts", "durations", "totals", "latencies")}

            for _ in range(repeats):
                plain = plain_loop(rate, seconds)  # the executor is not spun meanwhile
                loop.reset()  # a fresh grid after the pause
                on_deadlines = measure(loop.spin_once)
                timer = generator.create_timer(generator.period, tick)
                on_timer = measure(lambda: ros.executor.spin_once(timeout_sec=0.01))
                generator.destroy_timer(timer)
                runs.append({"plain": plain, "deadline": on_deadlines, "timer": on_timer})
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=30)
    return runs


def compare_tick(rate: float, seconds: float, repeats: int, model_json: str,
                 domain: int) -> list[dict[str, np.ndarray]]:
    """The tick inside the node against the same control step called directly, with a
    ``sim_robot`` process publishing the state at 1 kHz and the velocity commands going
    back to it; ``repeats`` × (``seconds`` of the node, ``seconds`` of the direct call),
    alternating, both on a :class:`DeadlineLoop` at ``rate`` serving the same executor (so
    both wake from the same sleep between ticks: a tick's cost on this machine depends on
    it, cold caches).

    Per repeat, s: ``compute`` (the node's own state → command vector time, with taking
    the state), ``whole`` (the node's tick as called, with publishing and statistics),
    ``latency`` (state arrival → command published), ``direct`` (``ControlStep.tick`` on
    a copy of the node's control step, paced the same way) and ``back_to_back`` (the same
    call 2000 times in a row, warm).
    """
    sim = _start_simulator(domain)
    runs = []
    try:
        with RosHarness(domain_id=domain) as ros:
            generator = _generator(ros, rate, model_json)
            node_tick = generator.detach_control_timer()
            whole: list[float] = []

            def timed_node_tick() -> None:
                started = time.perf_counter()
                node_tick()
                whole.append(time.perf_counter() - started)

            loop = DeadlineLoop(ros.executor, generator.period, timed_node_tick)
            assert loop.spin_until(lambda: generator.mode == "running", 60), "no state from sim"
            control = copy.deepcopy(generator._control)
            position = np.array([0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8])
            direct: list[float] = []

            def direct_tick() -> None:
                now = time.monotonic()
                sample = StateSample(position, now)
                started = time.perf_counter()
                output = control.tick(sample, now)
                direct.append(time.perf_counter() - started)
                if output.status != "moving":
                    control.begin(StateSample(position, now), now)

            def run(tick: Callable[[], None]) -> None:
                loop.tick = tick
                loop.reset()
                deadline = time.monotonic() + seconds
                while time.monotonic() < deadline:
                    if generator.mode != "running":
                        generator._begin()
                    loop.spin_once()

            for _ in range(repeats):
                whole.clear()
                direct.clear()
                statistics = generator._statistics
                for name in ("durations", "latencies"):
                    setattr(statistics, name, deque(maxlen=int(rate * seconds * 2)))
                run(timed_node_tick)
                now = time.monotonic()
                control.begin(StateSample(position, now), now)
                run(direct_tick)
                paced = np.array(direct)
                direct.clear()
                for _ in range(2000):
                    direct_tick()
                skip = 10  # the first ticks after a switch
                runs.append({"compute": np.array(statistics.durations)[skip:],
                             "whole": np.array(whole)[skip:],
                             "latency": np.array(statistics.latencies)[skip:],
                             "direct": paced[skip:], "back_to_back": np.array(direct)[skip:]})
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=30)
    return runs


def report_compare(rate: float, runs: list[dict[str, np.ndarray]]) -> None:
    """Print :func:`compare_tick`'s medians over the repeats and the node / direct ratios."""
    def stat(name: str, q: float) -> list[float]:
        return [float(np.percentile(run[name], q)) * 1e6 for run in runs]

    print(f"tick inside the node against ControlStep.tick called directly, {rate:.0f} Hz, "
          f"DMP 7 joints, sim_robot at 1 kHz; medians over {len(runs)} repeats, µs")
    for name, label in (("compute", "node: state → command vector"),
                        ("whole", "node: whole tick (with publishing)"),
                        ("latency", "node: state arrival → command published"),
                        ("direct", "direct ControlStep.tick, same loop"),
                        ("back_to_back", "direct ControlStep.tick, back to back")):
        print(f"  {label:<42} p50 {median(stat(name, 50)):7.1f}  p99 {median(stat(name, 99)):7.1f}")
    for name in ("compute", "whole"):
        for q in (50, 99):
            ratios = [a / b for a, b in zip(stat(name, q), stat("direct", q))]
            print(f"  ratio {name:<8} p{q} / direct p{q}: {median(ratios):5.2f} "
                  f"({', '.join(f'{r:.2f}' for r in ratios)})")


def large_dmp_json(n_weights: int, slow_down: float = 1.0) -> str:
    """The 7-joint arm DMP with ``n_weights`` RBFs per joint (the 50 fitted weights
    interpolated; 10⁶ gives ~139 MB of JSON), its duration ``slow_down`` × the
    demonstrated one."""
    from lfd_ros.models.serialization import model_to_dict

    data = model_to_dict(fit(FitConfig(bags=(str(ROOT / "bags/arm_7dof"),), joints=tuple(ARM),
                                       model="dmp", n_weights=50)).model)
    weights = np.asarray(data["weights"])
    fitted, wanted = np.linspace(0, 1, len(weights)), np.linspace(0, 1, n_weights)
    data["weights"] = np.stack([np.interp(wanted, fitted, column) for column in weights.T],
                               axis=1).tolist()
    data["hyperparameters"]["n_weights"] = n_weights
    data["tau"] = data["tau"] * slow_down
    return json.dumps(data, separators=(",", ":"))


def _gap_statistics(gaps: np.ndarray, rate: float) -> dict[str, float]:
    return {"ticks": float(len(gaps)), "gap_p50": float(np.percentile(gaps, 50)),
            "gap_p99": float(np.percentile(gaps, 99)), "gap_max": float(gaps.max()),
            "over_two": float((gaps > 2.0 / rate).sum())}


def run_intake(rate: float, domain: int, large_file: Path, timeout: float = 900.0,
               baseline: float = 10.0) -> dict[str, dict[str, float]]:
    """The generator at ``rate`` on its deadline loop (as the executable), a slow DMP
    driving the ``sim_robot`` process (state at 1 kHz): first ``baseline`` s with no model
    arriving (the machine's own gaps, the peer), then another process publishes
    ``large_file`` on the model topic: the tick-to-tick gaps (s) of both windows, the
    second from that publisher's start until the large model is installed, and how long
    that took."""
    sim = _start_simulator(domain)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    try:
        with RosHarness(domain_id=domain) as ros:
            generator = _generator(ros, rate, large_dmp_json(30, slow_down=40.0),
                                   max_model_bytes=2 * large_file.stat().st_size)
            loop = DeadlineLoop(ros.executor, generator.period, generator.detach_control_timer())
            assert loop.spin_until(lambda: generator.mode == "running", 60), "no state from sim"
            loop.spin_until(lambda: False, 1.0)
            statistics = generator._statistics
            statistics.starts = deque(maxlen=int(rate * timeout * 2))
            first = generator.model
            peer = _start_peer(rate)
            loop.spin_until(lambda: False, 1.0)  # the peer's interpreter has started
            quiet_from = time.monotonic()
            loop.spin_until(lambda: False, baseline)
            started = time.monotonic()
            publisher = Path(__file__).resolve().parents[1] / "test/publish_model.py"
            sender = subprocess.Popen([sys.executable, str(publisher),
                                       str(domain), "/learner/model", str(large_file)], env=env)
            try:
                installed = loop.spin_until(lambda: generator.model is not first, timeout)
                took = time.monotonic() - started
                loop.spin_until(lambda: False, 1.0)
            finally:
                sender.terminate()
                sender.wait(timeout=30)
                wakes = _peer_wakes(peer)
            starts = np.array(statistics.starts)

            def gaps(times: np.ndarray, since: float, until: float) -> np.ndarray:
                return np.diff(times[(times >= since) & (times <= until)])

            return {"quiet": _gap_statistics(gaps(starts, quiet_from, started), rate),
                    "arriving": {**_gap_statistics(gaps(starts, started, started + took), rate),
                                 "took": took, "installed": float(installed)},
                    "peer quiet": _gap_statistics(gaps(wakes, quiet_from, started), rate),
                    "peer arriving": _gap_statistics(gaps(wakes, started, started + took),
                                                     rate)}
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=30)


def report_intake(rate: float, runs: list[dict[str, dict[str, float]]]) -> None:
    """Print :func:`run_intake`'s runs and their medians, no model arriving | arriving."""
    print(f"\nintake: a DMP with 10^6 weights per joint arriving on ~/model mid-motion, "
          f"generator {rate:.0f} Hz (deadline loop), sim_robot at 1 kHz; tick-to-tick gaps "
          f"with no model arriving (the same node just before) | from the publisher's start "
          f"until the model is installed; beside it, in the same seconds, a plain "
          f"Python loop at the same rate in a process of its own (the machine's own "
          f"gaps); medians over {len(runs)} runs (each run)")
    for key, label, scale in (("took", "until installed, s", 1.0),
                              ("ticks", "ticks", 1.0),
                              ("gap_p50", "gap p50, ms", 1e3), ("gap_p99", "gap p99, ms", 1e3),
                              ("gap_max", "gap max, ms", 1e3),
                              ("over_two", f"gaps > 2 periods ({2e3 / rate:.0f} ms)", 1.0)):
        for who in ("generator", "plain loop"):
            cells = []
            for window in ("quiet", "arriving"):
                name = window if who == "generator" else f"peer {window}"
                values = [run[name][key] * scale for run in runs if key in run[name]]
                cells.append(f"{median(values):9.2f} ({', '.join(f'{v:.2f}' for v in values)})"
                             if values else f"{'—':>9}")
            if who == "generator" or key != "took":
                print(f"  {label:<28} {who:<10} {cells[0]:<32} | {cells[1]}")


CHUNK_SKIP = 2  # periods dropped at the start of each interleaved chunk
VARIANTS = (("deadline", "generator (deadline loop)"), ("timer", "generator (rclpy timer)"))


def pooled_p99(runs: list[np.ndarray], period: float, skip: int = 0) -> float:
    """p99 of the period errors of several runs' tick times taken together, s, without
    the first ``skip`` periods of each run."""
    errors = [period_errors(r, period)[skip:] for r in runs]
    return float(np.percentile(np.concatenate(errors), 99))


def median(values: list[float]) -> float:
    return float(np.median(values))


def timing(starts: np.ndarray, period: float) -> tuple[float, float, float, float]:
    """Achieved rate (Hz) and period error p50, p99, max (µs) of tick start times."""
    errors = period_errors(starts, period) * 1e6
    return ((len(starts) - 1) / (starts[-1] - starts[0]),
            *np.percentile(errors, [50, 99]), errors.max())


def tick_compute(model_json: str, state: list[float], names: list[str], source: str,
                 n: int = 5000) -> tuple[np.ndarray, np.ndarray]:
    """Per-tick compute (state → model → safety → command) and whole-tick (with
    publishing) times, s, with the tick called directly n times."""
    with RosHarness() as ros:
        overrides = [Parameter("rate_hz", value=1000.0), Parameter("autostart", value=False),
                     Parameter("state_timeout", value=60.0)]
        if source == "pose":
            overrides += [Parameter("state_source", value="pose"),
                          Parameter("outputs", value=["twist"])]
        generator = ros.add(GeneratorNode, parameter_overrides=overrides)
        generator.detach_control_timer()
        generator.get_logger().set_level(LoggingSeverity.WARN)
        generator._accept_model(model_from_json(model_json), "benchmark")
        if source == "pose":
            from geometry_msgs.msg import PoseStamped

            msg: object = PoseStamped()
            conv.fill_pose(msg.pose, [*state, 0.0, 0.0, 0.0, 0.0, 1.0][:7])  # type: ignore[attr-defined]
        else:
            msg = JointState(name=names, position=state)
        publisher = ros.node("state_source").create_publisher(type(msg), "/joint_states", 10)

        def started() -> bool:  # the state taken by the generator, the motion started
            publisher.publish(msg)
            return generator._begin()[0]
        assert ros.spin_until(started, 30), "the generator got no state"
        generator._statistics = type(generator._statistics)(window=n)
        for _ in range(n):
            if generator.mode != "running":
                generator._begin()
            generator._tick()
        statistics = generator._statistics
        return np.array(statistics.durations), np.array(statistics.totals)


def fixed_workload(p50_s: float, n: int = 5000) -> np.ndarray:
    """Times, s, of a fixed numpy workload (16 × 16 matrix products) sized to take about
    ``p50_s``, called n times back to back: the machine's own tail for work of that size,
    measured in the same run as the ticks (a peer for their p99)."""
    a = np.random.default_rng(0).standard_normal((16, 16))

    def work(repeats: int) -> None:
        b = a
        for _ in range(repeats):
            b = a @ b
            b *= 0.01

    started = time.perf_counter()
    work(2000)
    repeats = max(1, round(p50_s / ((time.perf_counter() - started) / 2000)))
    times = np.empty(n)
    for i in range(n):
        started = time.perf_counter()
        work(repeats)
        times[i] = time.perf_counter() - started
    return times


def bench_fit(repeats: int = 3) -> list[float]:
    with tempfile.TemporaryDirectory() as folder:
        bag_path = Path(folder) / "arm_10"
        demos = synthetic.joint_motion_7dof(n_demos=10, rate_hz=500.0, rng=3, t0=1.0, gap_s=1.5)
        with bags.BagWriter(bag_path) as bag:
            for demo in demos:
                assert demo.velocities is not None
                for t, q, dq in zip(demo.times, demo.positions, demo.velocities):
                    bag.write("/joint_states", conv.JOINT_STATE,
                              conv.make_joint_state(bag.types, t, demo.names, q, dq), t)
        times = []
        for _ in range(repeats):
            started = time.perf_counter()
            subprocess.run([str(BIN / "lfd"), "fit", str(bag_path), "--joints", *ARM,
                            "-o", str(Path(folder) / "model.json")], check=True,
                           stdout=subprocess.DEVNULL)
            times.append(time.perf_counter() - started)
        return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--chunks", type=int, default=20,
                        help="interleaved measurement: chunks per loop (0: none)")
    parser.add_argument("--chunk-seconds", type=float, default=0.5)
    parser.add_argument("--parts", default="timing,tick,compare,fit",
                        help="comma-separated: timing (the loops), tick (direct calls), "
                        "compare (the tick in the node against the direct call), fit, "
                        "intake (a 10^6-weight model arriving mid-motion; not by default)")
    parser.add_argument("--quick", action="store_true",
                        help="only the comparison of the tick in the node with the direct "
                        "call: 3 repeats of 3 s at 500 Hz")
    parser.add_argument("--rates", default="100,500,1000",
                        help="comma-separated rates (Hz) of the timing part")
    parser.add_argument("--root", type=Path, default=ROOT,
                        help="the tree to measure (default: this checkout)")
    args = parser.parse_args()
    if args.quick:
        args.parts, args.seconds = "compare", 3.0
    from lfd_ros.nodes.harness import unique_domain_id

    dmp_json = model_to_json(fit(FitConfig(bags=(str(ROOT / "bags/arm_7dof"),),
                                           joints=tuple(ARM), model="dmp")).model)
    sections = set(args.parts.split(","))
    if "timing" in sections:
        print(f"generator timing: {args.repeats} × ({args.seconds:.0f} s plain loop, "
              f"{args.seconds:.0f} s generator on its deadline loop, {args.seconds:.0f} s on an "
              f"rclpy timer) per rate, {os.cpu_count()} cores; each row is the median over the "
              "repeats\n")
        print(f"{'loop':<30} {'rate Hz':>9} {'err p50':>9} {'err p99':>9} {'err max':>9}"
              "   (period error in µs)")
        summary = []
        interleaved = []
        with unique_domain_id() as domain:
            for rate in (float(r) for r in args.rates.split(",")):
                period = 1.0 / rate
                runs = run_generator(rate, args.seconds, args.repeats, dmp_json, domain)
                plain = np.array([timing(run["plain"], period) for run in runs])
                pooled_plain = pooled_p99([run["plain"] for run in runs], period)
                fmt = "{:<30} {:>9.1f} {:>9.1f} {:>9.1f} {:>9.1f}"
                print(fmt.format(f"plain loop {rate:.0f} Hz", *np.median(plain, axis=0)))
                for variant, label in VARIANTS:
                    node = np.array([timing(run[variant]["starts"], period) for run in runs])
                    parts = [run[variant] for run in runs]
                    compute = [np.percentile(p["durations"], [50, 99]) * 1e6 for p in parts]
                    total = [np.percentile(p["totals"], [50, 99]) * 1e6 for p in parts]
                    latency = [np.percentile(p["latencies"], [50, 99]) * 1e6 for p in parts]
                    print(fmt.format(f"{label} {rate:.0f} Hz", *np.median(node, axis=0))
                          + f"  compute p50/p99 {median([c[0] for c in compute]):.0f}/"
                          f"{median([c[1] for c in compute]):.0f} µs, with publish "
                          f"{median([t[0] for t in total]):.0f}/"
                          f"{median([t[1] for t in total]):.0f} µs, state→command "
                          f"{median([q[0] for q in latency]):.0f}/"
                          f"{median([q[1] for q in latency]):.0f} µs")
                    ratios = node[:, 2] / plain[:, 2]
                    pooled = pooled_p99([p["starts"] for p in parts], period) / pooled_plain
                    summary.append((f"{variant} {rate:.0f} Hz", float(np.median(ratios)),
                                    pooled, ratios))
                if args.chunks:
                    chunks = run_generator(rate, args.chunk_seconds, args.chunks, dmp_json, domain)
                    # The first periods of a chunk are its start-up (a new timer or grid).
                    row = [rate, pooled_p99([c["plain"] for c in chunks], period, CHUNK_SKIP)]
                    for variant, _ in VARIANTS:
                        starts = [c[variant]["starts"][CHUNK_SKIP:] for c in chunks]
                        ticks = sum(len(t) - 1 for t in starts)
                        row += [pooled_p99(starts, period),
                                ticks / sum(t[-1] - t[0] for t in starts)]
                    interleaved.append(row)
        print("\nperiod-error p99 ratio generator / plain loop: median of the per-repeat ratios "
              "(each repeat's ratio) | ratio of the p99 over all repeats' periods pooled")
        for label, ratio, pooled, each in summary:
            print(f"  {label:<16} {ratio:5.2f} ({', '.join(f'{r:.2f}' for r in each)}) | "
                  f"pooled {pooled:5.2f}")
        if interleaved:
            chunk = f"{args.chunk_seconds:g} s"
            print(f"\ninterleaved: {args.chunks} × ({chunk} plain loop, {chunk} deadline loop, "
                  f"{chunk} rclpy timer), period errors of all chunks pooled, without the "
                  f"first {CHUNK_SKIP} of each (the loops sample the same moments of the "
                  "machine's load)")
            for rate, plain_p99, deadline_p99, deadline_hz, timer_p99, timer_hz in interleaved:
                print(f"  {rate:6.0f} Hz  p99 plain {plain_p99 * 1e6:6.1f} µs | deadline loop "
                      f"{deadline_p99 * 1e6:6.1f} µs ({deadline_p99 / plain_p99:.2f} ×, "
                      f"{deadline_hz:.1f} Hz) | rclpy timer {timer_p99 * 1e6:6.1f} µs "
                      f"({timer_p99 / plain_p99:.2f} ×, {timer_hz:.1f} Hz)")
    if "tick" in sections:
        print("\ntick, called directly 5000 times: compute (state → model → safety → command)"
              " | whole tick with publishing, µs")

        def report(name: str, *arguments: object) -> None:
            runs = [tick_compute(*arguments) for _ in range(args.repeats)]  # type: ignore[arg-type]
            c = np.median([np.percentile(r[0], [50, 99]) for r in runs], axis=0) * 1e6
            t = np.median([np.percentile(r[1], [50, 99]) for r in runs], axis=0) * 1e6
            peer = np.median([np.percentile(fixed_workload(c[0] * 1e-6), [50, 99])
                              for _ in range(args.repeats)], axis=0) * 1e6
            print(f"  {name:<16} compute p50 {c[0]:6.1f} p99 {c[1]:6.1f} | with publish p50 "
                  f"{t[0]:6.1f} p99 {t[1]:6.1f}   (median of {args.repeats} runs); a fixed "
                  f"numpy workload of that p50, same loop: p50 {peer[0]:.1f} p99 {peer[1]:.1f}")

        report("DMP, 7 joints", dmp_json, [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8], ARM, "joint")
        try:
            seds_json = model_to_json(fit(FitConfig(
                bags=(str(ROOT / "bags/planar_c_shape"),), topic="/stylus/point",
                dims=("x", "y"), model="seds", n_components=7)).model)
            report("SEDS K=7, 2-D", seds_json, [-0.10, 0.03], ["x", "y"], "pose")
        except ImportError as err:
            print(f"  SEDS: not available ({err})")
    if "compare" in sections:
        print(f"\nmeasuring {ROOT}")
        with unique_domain_id() as domain:
            report_compare(500.0, compare_tick(500.0, args.seconds, args.repeats, dmp_json,
                                               domain))
    if "intake" in sections:
        with tempfile.TemporaryDirectory() as folder, unique_domain_id() as domain:
            large = Path(folder) / "dmp_1e6.json"
            large.write_text(large_dmp_json(10**6))
            print(f"\nmeasuring {ROOT}; model file {large.stat().st_size / 1e6:.0f} MB")
            report_intake(200.0, [run_intake(200.0, domain, large)
                                  for _ in range(args.repeats)])
    if "fit" in sections:
        times = bench_fit()
        print(f"\nlfd fit, 10 demonstrations x 7 joints x 500 Hz, end to end: median "
              f"{np.median(times):.2f} s (runs: {', '.join(f'{t:.2f}' for t in times)})")


if __name__ == "__main__":
    threading.current_thread().name = "bench"
    main()
