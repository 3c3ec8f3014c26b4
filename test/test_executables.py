"""The installed executables as separate processes, configured from config/*.yaml like a
user would run them: commands arrive, and Ctrl-C on the generator mid-motion commands zero
before it exits."""

from __future__ import annotations

import signal
import time

import numpy as np
from node_processes import ARM, start, stop
from std_msgs.msg import Float64MultiArray

from lfd_ros.nodes.harness import RosHarness, unique_domain_id

RATE_HZ = 100.0


def test_three_processes_run_the_arm_and_ctrl_c_commands_zero() -> None:
    with unique_domain_id() as domain_id:
        # The observer subscribes first, so it sees the commands from the first one on.
        harness = RosHarness(domain_id=domain_id)
        arrivals: list[tuple[float, list[float]]] = []
        node = harness.node("observer")
        node.create_subscription(
            Float64MultiArray, "/forward_velocity_controller/commands",
            lambda msg: arrivals.append((time.monotonic(), list(msg.data))), 10)
        processes = [
            start("sim_robot", "--params-file", "config/sim_robot.yaml", domain_id=domain_id),
            start("generator", "--params-file", "config/generator.yaml",
                  "-p", f"rate_hz:={RATE_HZ}", domain_id=domain_id),
            start("learner", "--params-file", "config/learner.yaml",
                  "-p", "bag_paths:=[bags/arm_7dof]",
                  "-p", f"joints:=[{','.join(ARM)}]", domain_id=domain_id),
        ]
        try:
            # The motion lasts about 3 s (≈ 300 commands): 100 leave room for a slow start.
            assert harness.spin_until(lambda: len(arrivals) >= 100, timeout=120), (
                f"{len(arrivals)} commands arrived"
            )
            # (How regularly they come is measured in benchmarks/, not asserted here.)
            assert all(len(values) == 7 for _, values in arrivals)
            assert np.abs(arrivals[-1][1]).max() > 0  # still moving
            generator = processes[1]
            generator.send_signal(signal.SIGINT)
            assert generator.wait(timeout=30) == 0
            assert harness.spin_until(lambda: not any(arrivals[-1][1]), timeout=30)
        finally:
            harness.shutdown()
            outputs = stop(processes)
        assert "fitted and published" in outputs[2], outputs[2]
        assert "Traceback" not in "".join(outputs), outputs
