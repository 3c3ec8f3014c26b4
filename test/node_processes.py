"""The installed executables as separate processes, for the process-level tests: start one
like a user would (from the repository root, in a given ROS domain), stop a group and
collect their output."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
ARM = [f"panda_joint{i}" for i in range(1, 8)]
COMMAND_TOPIC = "/forward_velocity_controller/commands"
#: Fast DDS's transport selection (the nodes default to UDPv4; see docs/transport.md).
TRANSPORT_VARIABLE = "FASTDDS_BUILTIN_TRANSPORTS"


def fit_arm_model(path: Path) -> Path:
    """A DMP of the bundled 7-joint arm bag written to ``path`` by ``lfd fit``."""
    subprocess.run([str(BIN / "lfd"), "fit", "bags/arm_7dof", "--joints", *ARM,
                    "--model", "dmp", "-o", str(path)],
                   cwd=ROOT, check=True, capture_output=True, timeout=120)
    return path


def start(executable: str, *arguments: str, domain_id: int,
          transports: str | None = None) -> subprocess.Popen[bytes]:
    """Start an installed executable with ROS arguments ``arguments``; ``transports``: its
    ``FASTDDS_BUILTIN_TRANSPORTS`` (None: unset, the nodes' default)."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    env.pop(TRANSPORT_VARIABLE, None)
    if transports is not None:
        env[TRANSPORT_VARIABLE] = transports
    return subprocess.Popen([str(BIN / executable), "--ros-args", *arguments], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def stop(processes: list[subprocess.Popen[bytes]]) -> list[str]:
    """SIGCONT and SIGINT what still runs (SIGKILL after 30 s); the processes' output."""
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGCONT)  # a frozen process cannot stop itself
            process.send_signal(signal.SIGINT)
    for process in processes:
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    return [p.stdout.read().decode() if p.stdout else "" for p in processes]
