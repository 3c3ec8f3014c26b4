"""The executables' runner (:mod:`lfd_ros.nodes.runner`): Ctrl-C / SIGTERM repeated during
the shutdown are ignored, so the generator still commands zero and exits cleanly; and the
nodes' default Fast DDS transport is UDPv4 only, unless the user chose another
(``docs/transport.md``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from node_processes import COMMAND_TOPIC, fit_arm_model, start, stop
from std_msgs.msg import Float64MultiArray

from lfd_ros.nodes.harness import RosHarness, unique_domain_id
from lfd_ros.nodes.qos import COMMAND_QOS
from lfd_ros.nodes.runner import DEFAULT_TRANSPORTS, TRANSPORT_VARIABLE, configure_transport

#: After the first signal, the same signal again at these times (s): the generator takes
#: some 0.3 s to shut down, so later ones land in on_exit, destroy_node, rclpy's
#: shutdown or the interpreter's exit.
REPEATS_S = (0.02, 0.05, 0.1, 0.2, 0.4)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A DMP of the bundled 7-joint arm bag, fitted by ``lfd fit``."""
    return fit_arm_model(tmp_path_factory.mktemp("model") / "arm.json")


def stop_one(process: subprocess.Popen[bytes]) -> str:
    """SIGINT if it still runs (SIGKILL after 30 s); its output."""
    return stop([process])[0]


@pytest.mark.parametrize("repeated", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_signal_repeated_during_shutdown_is_ignored(
        model_file: Path, repeated: signal.Signals) -> None:
    with unique_domain_id() as domain_id:
        harness = RosHarness(domain_id=domain_id)
        arrivals: list[tuple[float, bool]] = []
        node = harness.node("observer")
        node.create_subscription(
            Float64MultiArray, COMMAND_TOPIC,
            lambda msg: arrivals.append((time.monotonic(), not np.any(msg.data))), 100)
        sim = start("sim_robot", "--params-file", "config/sim_robot.yaml",
                    domain_id=domain_id)
        generator = start("generator", "--params-file", "config/generator.yaml",
                          "-p", f"model_file:={model_file}", domain_id=domain_id)
        try:
            assert harness.spin_until(
                lambda: sum(not zero for _, zero in arrivals) >= 20, timeout=120), (
                f"the arm did not move: {len(arrivals)} commands")
            stopped_at = time.monotonic()
            generator.send_signal(signal.SIGINT)
            for delay in REPEATS_S:
                time.sleep(max(0.0, stopped_at + delay - time.monotonic()))
                if generator.poll() is None:
                    generator.send_signal(repeated)
            status = generator.wait(timeout=30)
            assert harness.spin_until(
                lambda: any(zero and t > stopped_at for t, zero in arrivals), timeout=10), (
                "no zero command after the stop")
        finally:
            harness.shutdown()
            output = stop_one(generator)
            stop_one(sim)
        assert "Traceback" not in output, output
        assert status == 0, output
        assert arrivals[-1][1], "the last command was not zero"


def test_configure_transport_chooses_udp_only_unless_the_user_chose() -> None:
    environ: dict[str, str] = {}
    assert configure_transport(environ) == DEFAULT_TRANSPORTS == "UDPv4"
    assert environ == {TRANSPORT_VARIABLE: "UDPv4"}
    for chosen in ("DEFAULT", "SHM", "LARGE_DATA", ""):
        environ = {TRANSPORT_VARIABLE: chosen}
        assert configure_transport(environ) == chosen
        assert environ == {TRANSPORT_VARIABLE: chosen}


def _fast_dds_shared_memory(pid: int) -> list[str]:
    """The Fast DDS shared-memory files (ports, segments) process ``pid`` has mapped."""
    lines = Path(f"/proc/{pid}/maps").read_text().splitlines()
    return sorted({line.split()[-1] for line in lines if "/dev/shm/fastrtps_" in line})


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("transports, shared_memory",
                         [(None, False), ("DEFAULT", True)], ids=["default", "user-DEFAULT"])
def test_the_nodes_use_no_shared_memory_unless_the_user_chose_it(
        transports: str | None, shared_memory: bool) -> None:
    with unique_domain_id() as domain_id:
        harness = RosHarness(domain_id=domain_id)
        subscription = harness.node("observer").create_subscription(
            Float64MultiArray, COMMAND_TOPIC, lambda msg: None, COMMAND_QOS)
        generator = start("generator", domain_id=domain_id, transports=transports)
        try:
            # Matched: the participant exists with its transports.
            assert harness.wait_for_publishers(subscription, timeout=60)
            mapped = _fast_dds_shared_memory(generator.pid)
        finally:
            harness.shutdown()
            output = stop_one(generator)
        assert bool(mapped) == shared_memory, mapped
        assert generator.returncode == 0, output


HANGING_NODE = """
import sys, time
import rclpy.node
from lfd_ros.nodes import runner

class HangingNode(rclpy.node.Node):
    def __init__(self):
        super().__init__("hanging")
        self.create_timer(0.05, lambda: print("spinning", flush=True))

    def on_exit(self):  # a teardown that never ends
        time.sleep(600)

runner.SHUTDOWN_TIMEOUT = float(sys.argv[1])
runner.run(HangingNode, [])
"""


def test_a_shutdown_that_hangs_ends_with_tracebacks_and_status_1() -> None:
    with unique_domain_id() as domain_id:
        process = subprocess.Popen(
            [sys.executable, "-c", HANGING_NODE, "2.0"], env={
                **os.environ, "ROS_DOMAIN_ID": str(domain_id)},
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert process.stdout is not None
            assert process.stdout.readline().startswith("spinning")  # it runs
            process.send_signal(signal.SIGINT)
            status = process.wait(timeout=120)  # the hang is 600 s: only the deadline ends it
        finally:
            if process.poll() is None:
                process.kill()
        errors = process.stderr.read() if process.stderr else ""
    assert status == 1, errors
    assert "Timeout" in errors and "in on_exit" in errors, errors
