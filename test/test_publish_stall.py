"""The generator's watchdog when the robot process dies: sim_robot is killed with SIGKILL
mid-motion, and the generator (500 Hz, its own process, as users run it) must go on
commanding zero at its rate.

A safety property, not a performance target: no publish may hold the control tick, which
is also the watchdog, for long. With Fast DDS's shared-memory transport a peer killed at
the wrong moment left a port locked and each publish then blocked for 1 s (in some 6 % of
the kills on a loaded machine); the nodes therefore run on UDPv4 (``docs/transport.md``).
The bounds are generous, so a loaded 2-core machine passes (its worst starvation in 80
runs beside two busy processes: 0.52 s without a command, 20 % of the rate), while a 1 s
stall fails."""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from node_processes import COMMAND_TOPIC, fit_arm_model, start, stop
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from lfd_ros.nodes.harness import RosHarness, unique_domain_id

RATE_HZ = 500.0
STATE_TIMEOUT_S = 0.1  # the generator's watchdog: zero once the state is older
#: Largest time allowed between consecutive commands, and from the kill to the first zero
#: (7.5 state timeouts; Fast DDS's shared-memory lock timeout is 1 s).
MAX_GAP_S = 0.75
#: Window after the kill whose commands are checked, s.
WINDOW_S = 2.0
#: Share of the configured rate the zero commands must reach in the window.
MIN_RATE_SHARE = 0.15

#: The observer keeps every command: a deep history, so a slow test process drops none.
OBSERVER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A DMP of the bundled 7-joint arm bag, fitted by ``lfd fit``."""
    return fit_arm_model(tmp_path_factory.mktemp("model") / "arm.json")


def test_after_the_robot_process_is_killed_zero_commands_keep_coming_at_the_rate(
        model_file: Path) -> None:
    with unique_domain_id() as domain_id:
        harness = RosHarness(domain_id=domain_id)
        # (DDS reception time at the observer in ns, all values zero): reception times are
        # taken by Fast DDS's receive thread, so the test process's own scheduling does not
        # show up as gaps.
        arrivals: list[tuple[int, bool]] = []

        def on_command(msg: Float64MultiArray, info: Any) -> None:
            arrivals.append((int(info["received_timestamp"]), not np.any(msg.data)))

        node = harness.node("observer")
        node.create_subscription(Float64MultiArray, COMMAND_TOPIC, on_command, OBSERVER_QOS)
        sim = start("sim_robot", "--params-file", "config/sim_robot.yaml",
                    domain_id=domain_id)
        generator = start("generator", "--params-file", "config/generator.yaml",
                          "-p", f"rate_hz:={RATE_HZ}", "-p", f"model_file:={model_file}",
                          "-p", f"state_timeout:={STATE_TIMEOUT_S}", domain_id=domain_id)
        try:
            assert harness.spin_until(
                lambda: sum(not zero for _, zero in arrivals) >= 100, timeout=120), (
                f"the arm did not move: {len(arrivals)} commands")
            assert not arrivals[-1][1], "the motion ended before the kill"
            killed_at = time.time_ns()  # received_timestamp is system time too
            sim.send_signal(signal.SIGKILL)
            sim.wait(timeout=30)

            def zeros_after_kill() -> list[int]:
                return [t for t, zero in arrivals if zero and t > killed_at]

            assert harness.spin_until(lambda: len(zeros_after_kill()) > 0, timeout=30), (
                "no zero command after the robot process was killed")
            # Spin half a second past the window, so what arrived in it has been taken.
            window_end = killed_at + int(WINDOW_S * 1e9)
            harness.spin_until(lambda: time.time_ns() > window_end + int(0.5e9), timeout=30)
        finally:
            harness.shutdown()
            outputs = stop([generator, sim])

        times = np.array([t for t, _ in arrivals], dtype=np.int64)
        zeros = np.array([zero for _, zero in arrivals])
        first_zero = zeros_after_kill()[0]
        # The watchdog: zero within the state timeout, plus a generous allowance.
        assert (first_zero - killed_at) * 1e-9 < MAX_GAP_S, (
            f"first zero {(first_zero - killed_at) * 1e-6:.0f} ms after the kill")
        # No gap, from the last command before the kill to the end of the window.
        last_before = times[times <= killed_at].max()
        checked = times[(times >= last_before) & (times <= window_end)]
        gaps = np.diff(checked) * 1e-9
        assert gaps.max() < MAX_GAP_S, (
            f"{gaps.max() * 1e3:.0f} ms without a command, "
            f"{(checked[gaps.argmax()] - killed_at) * 1e-6:.0f} ms after the kill")
        # Zero commands at the configured rate, and nothing but zero once it began.
        after_first = (times >= first_zero) & (times <= window_end)
        span = (window_end - first_zero) * 1e-9
        assert zeros[after_first].sum() >= MIN_RATE_SHARE * RATE_HZ * span, (
            f"{zeros[after_first].sum()} zero commands in {span:.2f} s at {RATE_HZ:.0f} Hz")
        assert zeros[after_first].all(), "a non-zero command after the watchdog's zero"
        assert "Traceback" not in outputs[0], outputs[0]
