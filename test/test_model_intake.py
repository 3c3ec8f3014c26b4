"""A model on the generator's topic is received, parsed and vetted off the control thread
(lfd_ros.nodes.model_intake): a DMP with 10⁶ weights per joint (~139 MB of JSON) arriving
mid-motion does not stop the commands, the old model drives until the new one is
installed, and the new run starts from zero within the acceleration limit. Waits are on
conditions with generous timeouts; the large message is published from a process of its
own, so its conversion does not hold this process's GIL."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.parameter import Parameter
from std_msgs.msg import String

from lfd_ros.models.serialization import model_to_dict
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.model_intake import ModelIntake
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.nodes.sim_robot import SimRobotNode
from lfd_ros.pipeline import FitConfig, fit

ROOT = Path(__file__).resolve().parents[1]
ARM = [f"panda_joint{i}" for i in range(1, 8)]
ARM_START = [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]
MODEL_TOPIC = "/learner/model"
P = Parameter


def arm_model(n_weights: int, slow_down: float = 1.0) -> dict[str, Any]:
    """The arm DMP's dict with ``n_weights`` RBFs per joint (its 50 fitted weights
    interpolated), its duration ``slow_down`` times the demonstrated one."""
    data = model_to_dict(fit(FitConfig(bags=(str(ROOT / "bags/arm_7dof"),), joints=tuple(ARM),
                                       model="dmp", n_weights=50)).model)
    weights = np.asarray(data["weights"])
    fitted, wanted = np.linspace(0, 1, len(weights)), np.linspace(0, 1, n_weights)
    data["weights"] = np.stack([np.interp(wanted, fitted, column) for column in weights.T],
                               axis=1).tolist()
    data["hyperparameters"]["n_weights"] = n_weights
    data["tau"] = data["tau"] * slow_down
    return data


class PublishedCommands:
    """Every velocity command the generator publishes, with its tick time, and where the
    model installs fall among them (recorded on the control thread itself)."""

    def __init__(self, generator: GeneratorNode) -> None:
        self.times: list[float] = []
        self.commands: list[np.ndarray] = []
        self.installs: list[int] = []  # index of the first command after each install
        self.holds: list[tuple[float, str]] = []
        publish_command = generator._outputs.publish
        outputs, install, report = generator._outputs, generator._install, generator._report

        def publish(reference: Any, command: Any, **options: Any) -> None:
            self.times.append(time.monotonic())
            self.commands.append(np.array(command, dtype=float))
            publish_command(reference, command, **options)

        def installing(prepared: Any) -> None:
            install(prepared)
            self.installs.append(len(self.commands))

        def reporting(output: Any) -> None:
            if output.status != "moving":
                self.holds.append((time.monotonic(), output.status))
            report(output)

        outputs.publish = publish  # type: ignore[method-assign]
        generator._install = installing  # type: ignore[method-assign]
        generator._report = reporting  # type: ignore[method-assign]


def test_a_large_model_arriving_mid_motion_keeps_the_commands_going(
        ros: RosHarness, tmp_path: Path) -> None:
    big = tmp_path / "dmp_1e6.json"
    big.write_text(json.dumps(arm_model(10**6), separators=(",", ":")))
    assert big.stat().st_size > 100e6  # the size that held the loop 8.5 s before
    rate, max_acceleration = 200.0, 1.0
    sim = ros.add(SimRobotNode, parameter_overrides=[
        P("joint_names", value=ARM), P("initial_positions", value=ARM_START)])
    generator = ros.add(GeneratorNode, parameter_overrides=[
        P("rate_hz", value=rate), P("max_acceleration", value=[max_acceleration]),
        P("state_timeout", value=0.5),
        P("max_model_bytes", value=256 * 2**20)])  # taken, not refused by its size
    published = PublishedCommands(generator)
    small = ros.node("model_source").create_publisher(String, MODEL_TOPIC, MODEL_QOS)
    # A slow first model: it still drives while the large one is received and prepared.
    small.publish(String(data=json.dumps(arm_model(30, slow_down=40.0))))
    assert ros.spin_until(lambda: generator.mode == "running" and len(published.commands) > 50,
                          120)
    first = generator.model
    sender = subprocess.Popen(
        [sys.executable, str(ROOT / "test/publish_model.py"), str(ros.domain_id), MODEL_TOPIC,
         str(big)], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        sent_from = len(published.commands)
        started = time.monotonic()
        assert ros.spin_until(lambda: generator.model is not first, 600), "never installed"
        elapsed = time.monotonic() - started
        during = published.commands[sent_from:published.installs[-1]]
        times = np.array(published.times[sent_from:published.installs[-1]])
        # The old model drove all along: commands at (generously) a quarter of the rate,
        # none of them zero, no watchdog hold, no gap anywhere near the state timeout.
        assert len(during) > 0.25 * rate * elapsed, (len(during), elapsed)
        assert all(command.any() for command in during)
        assert not [h for h in published.holds if h[0] >= started], published.holds
        assert np.diff(times).max() < 0.5
        assert generator.model is not None and generator.model.weights_.shape == (10**6, 7)
        # Then the new one drives, from zero: its first command is one acceleration step
        # (one period's worth at most) from zero, not from the old run's last command.
        assert ros.spin_until(lambda: len(published.commands) > published.installs[-1] + 20, 60)
        first_new = published.commands[published.installs[-1]]
        assert np.abs(first_new).max() <= max_acceleration / rate + 1e-12
        assert any(c.any() for c in published.commands[published.installs[-1]:])
        assert generator.failed_ticks == 0
        assert sim.state is not None
    finally:
        sender.terminate()
        try:
            sender.wait(timeout=30)
        except subprocess.TimeoutExpired:
            sender.kill()
            sender.wait()


def test_a_newer_model_supersedes_one_being_prepared(ros: RosHarness) -> None:
    node = ros.node("intake_host")
    prepared: list[int] = []
    intake: ModelIntake[int] | None = None

    def prepare(model: Any, origin: str) -> int:
        n_weights = int(model.n_weights)
        prepared.append(n_weights)
        if len(prepared) == 1:  # slow: the newer model arrives meanwhile
            assert intake is not None
            deadline = time.monotonic() + 60
            while not intake._newer_waiting() and time.monotonic() < deadline:
                time.sleep(0.01)
        return n_weights

    intake = ModelIntake(node, MODEL_TOPIC, prepare)
    try:
        publisher = node.create_publisher(String, MODEL_TOPIC, MODEL_QOS)
        publisher.publish(String(data=json.dumps(arm_model(20))))
        assert ros.spin_until(lambda: len(prepared) == 1, 120)
        publisher.publish(String(data="{not a model"))  # refused in the child, logged
        publisher.publish(String(data=json.dumps(arm_model(40))))
        assert ros.spin_until(lambda: len(prepared) == 2, 120)
        assert ros.spin_until(lambda: intake._ready is not None, 30)
        assert intake.take() == 40  # the newest; the one prepared first never handed over
        assert intake.take() is None  # once
        assert intake.superseded >= 1
    finally:
        intake.close()
    assert intake._child.poll() is not None  # the receiver process is gone


def test_a_refused_message_leaves_the_running_model(ros: RosHarness) -> None:
    sim = ros.add(SimRobotNode, parameter_overrides=[
        P("joint_names", value=ARM), P("initial_positions", value=ARM_START)])
    generator = ros.add(GeneratorNode, parameter_overrides=[P("rate_hz", value=100.0)])
    publisher = ros.node("model_source").create_publisher(String, MODEL_TOPIC, MODEL_QOS)
    publisher.publish(String(data=json.dumps(arm_model(30, slow_down=20.0))))
    assert ros.spin_until(lambda: generator.mode == "running", 120)
    first = generator.model
    assert generator._intake is not None
    received = generator._intake.received
    bad = arm_model(30)
    bad["weights"][3][2] = float("nan")  # NaN in the weights: refused by the receiver
    publisher.publish(String(data=json.dumps(bad)))
    assert ros.spin_until(lambda: generator._intake.received > received, 120)
    ros.spin_for(0.5)
    assert generator.model is first and generator.mode == "running"
    assert sim.state is not None


def _file_frame(path: Path, max_bytes: int = 1 << 20) -> tuple[str, Any]:
    """What the receiver's file mode (``model_receiver --file``) answers for ``path``, read
    as the intake reads it."""
    import io

    from lfd_ros.nodes.model_receiver import read_frame

    child = subprocess.run([sys.executable, "-m", "lfd_ros.nodes.model_receiver", "--file",
                            str(path), str(max_bytes)], capture_output=True, timeout=120,
                           env={**os.environ, "PYTHONPATH": str(ROOT)}, check=True)
    frame = read_frame(io.BytesIO(child.stdout))  # type: ignore[arg-type]
    assert frame is not None
    return frame


def test_the_file_mode_answers_a_model_or_a_refusal_naming_the_file(tmp_path: Path) -> None:
    good = tmp_path / "arm.json"
    good.write_text(json.dumps(arm_model(300)))
    kind, data = _file_frame(good)
    assert kind == "model" and data["weights"].shape == (300, 7)  # a float64 buffer
    hostile = {"deep.json": "[" * 100_000 + "]" * 100_000,
               "huge_integer.json": json.dumps({**arm_model(10), "tau": int("9" * 401)}),
               "not_json.json": "{not json"}
    for name, text in hostile.items():
        (tmp_path / name).write_text(text)
        kind, reason = _file_frame(tmp_path / name)
        assert kind == "refused" and name in reason, (name, reason)
    kind, reason = _file_frame(good, max_bytes=100)
    assert kind == "refused" and "over the limit of 100 bytes" in reason
    kind, reason = _file_frame(tmp_path / "missing.json")
    assert kind == "refused" and "cannot read the model file" in reason
