"""A starved generator process, for real: sim_robot and generator run as separate
processes (the executables, configured from config/*.yaml), and the generator is frozen
(SIGSTOP) for 0.45 s of every 0.55 s mid-motion — what an overloaded computer does to a
control loop. The robot must still reach the goal, with every command within the
configured limit and never farther from the goal than its start plus a margin."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
from node_processes import start, stop
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from lfd_ros.data.synthetic import PANDA_ARM_JOINTS
from lfd_ros.models.serialization import model_to_json
from lfd_ros.nodes.harness import RosHarness, unique_domain_id
from lfd_ros.pipeline import FitConfig, fit

ARM_START = np.array([0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8])  # config/sim_robot.yaml
MAX_VELOCITY = 0.5  # config/generator.yaml
MARGIN = 0.25


def test_a_frozen_generator_process_never_runs_the_robot_away(tmp_path: Path) -> None:
    result = fit(FitConfig(bags=("bags/arm_7dof",), joints=tuple(PANDA_ARM_JOINTS),
                           model="dmp"))
    model_file = tmp_path / "arm.json"
    model_file.write_text(model_to_json(result.model))
    goal = np.asarray(result.model.goal)
    with unique_domain_id() as domain_id:
        harness = RosHarness(domain_id=domain_id)
        states: list[np.ndarray] = []
        commands: list[np.ndarray] = []
        node = harness.node("observer")
        node.create_subscription(JointState, "/joint_states",
                                 lambda m: states.append(np.array(m.position)), 10)
        node.create_subscription(Float64MultiArray, "/forward_velocity_controller/commands",
                                 lambda m: commands.append(np.array(m.data)), 10)
        processes = [
            start("sim_robot", "--params-file", "config/sim_robot.yaml", domain_id=domain_id),
            start("generator", "--params-file", "config/generator.yaml",
                  "-p", f"model_file:={model_file}", domain_id=domain_id),
        ]
        generator = processes[1]
        try:
            assert harness.spin_until(
                lambda: len(commands) > 20 and bool(np.abs(commands[-1]).max() > 0), 120), \
                "the generator did not start moving"
            for _ in range(6):  # 3.3 s of starvation
                generator.send_signal(signal.SIGSTOP)
                harness.spin_for(0.45)
                generator.send_signal(signal.SIGCONT)
                harness.spin_for(0.10)

            def at_goal() -> bool:
                return bool(states) and float(np.abs(states[-1] - goal).max()) < 5e-3

            assert harness.spin_until(at_goal, 120), (
                f"not at the goal: {np.abs(states[-1] - goal).max():.4f} rad away")
            assert harness.spin_until(lambda: not commands[-1].any(), 30)
        finally:
            harness.shutdown()
            outputs = stop(processes)
        assert "Traceback" not in "".join(outputs), outputs
        assert "stalled" in outputs[1], outputs[1]  # the resumes were seen and stopped
    sent = np.array(commands)
    assert np.isfinite(sent).all()
    assert np.abs(sent).max() <= MAX_VELOCITY + 1e-9
    distances = np.linalg.norm(np.array(states) - goal, axis=1)
    assert distances.max() <= (1 + MARGIN) * np.linalg.norm(ARM_START - goal)
