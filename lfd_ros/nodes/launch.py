"""Starting the nodes as separate processes, as users run them beside a robot stack.

The child side, one node executable by name from the installed package::

    python -m lfd_ros.nodes.launch generator --ros-args -p rate_hz:=200.0

runs what the console script ``generator`` runs (``learner``, ``generator``,
``managed_generator``, ``sim_robot``,
``teleop_mapping``, ``scripted_human``).
``--stop-with PID`` makes the node stop (SIGTERM, a clean stop) when the process ``PID``
that started it dies, even by SIGKILL (Linux), so no node outlives ``lfd demo``.

The parent side, :class:`NodeProcess`: one such child with its output in a log file, whether
it is still running, the last lines it wrote, and :func:`stop_all`: SIGINT (the node stops
itself, the generator commands zero), then SIGKILL after a grace period.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

#: Node executables: name → module whose ``main(args)`` runs it.
NODES = {
    "learner": "lfd_ros.nodes.learner",
    "generator": "lfd_ros.nodes.generator",
    "managed_generator": "lfd_ros.nodes.managed_generator",
    "sim_robot": "lfd_ros.nodes.sim_robot",
    "teleop_mapping": "lfd_ros.nodes.teleop_mapping",
    "scripted_human": "lfd_ros.nodes.scripted_human",
    "recorder": "lfd_ros.nodes.recorder",
}
_PR_SET_PDEATHSIG = 1


def parameter_arguments(parameters: Mapping[str, Any]) -> list[str]:
    """``--ros-args -p name:=value …`` for ``parameters``; values are written as JSON, which
    the ROS argument parser reads as YAML (``[0.5]`` a double array, ``"/a b"`` a string).

    Parameters
    ----------
    parameters : mapping of str to bool, int, float, str or a list of one of them
        Parameter values; floats keep their decimal point, so doubles stay doubles.

    Returns
    -------
    list of str
        The arguments, one list element each (no shell quoting needed).
    """
    arguments = ["--ros-args"]
    for name, value in parameters.items():
        arguments += ["-p", f"{name}:={json.dumps(value)}"]
    return arguments


class NodeProcess:
    """One node executable running as a child process, its output in ``log_path``.

    Parameters
    ----------
    node : str
        One of :data:`NODES`.
    parameters : mapping
        The node's parameters (see :func:`parameter_arguments`).
    log_path : Path
        File for the node's stdout and stderr (its ROS log lines); its folder is the
        child's working directory, so the child imports ``lfd_ros`` from the installed
        package, never from a folder named ``lfd_ros`` below the caller's working directory.
    env : mapping of str to str
        The child's environment.
    name : str, optional
        The node's name (``-r __node:=name``), for two of one executable side by side
        (default: the executable's own); :attr:`node` is this name.
    """

    def __init__(self, node: str, parameters: Mapping[str, Any], log_path: Path,
                 env: Mapping[str, str], name: str | None = None) -> None:
        if node not in NODES:
            raise ValueError(f"unknown node {node!r}; nodes: {', '.join(NODES)}")
        self.node = name or node
        self.log_path = log_path
        log_path.parent.mkdir(parents=True, exist_ok=True)
        rename = [] if name is None else ["-r", f"__node:={name}"]
        self.command = [sys.executable, "-m", __name__, "--stop-with", str(os.getpid()), node,
                        *parameter_arguments(parameters), *rename]
        self._log: IO[bytes] = log_path.open("wb")
        try:
            # A session of its own: Ctrl-C in the terminal reaches only the parent, which
            # then stops its children in order.
            self.process = subprocess.Popen(
                self.command, cwd=log_path.parent, env=dict(env), stdin=subprocess.DEVNULL,
                stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)
        except BaseException:
            self._log.close()
            raise
        self.pid = self.process.pid

    @property
    def returncode(self) -> int | None:
        """The exit status once the child has exited (negative: killed by that signal),
        else None."""
        return self.process.poll()

    def tail(self, lines: int = 15) -> list[str]:
        """The last ``lines`` lines the node wrote."""
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return []
        return text.rstrip("\n").splitlines()[-lines:]

    def describe_exit(self) -> str:
        """``generator exited with status 2; its last lines: …`` (indented)."""
        code = self.returncode
        how = (f"was killed by signal {-code}" if code is not None and code < 0
               else f"exited with status {code}")
        lines = self.tail() or ["(no output)"]
        return (f"{self.node} (pid {self.pid}) {how}; its last lines ({self.log_path}):\n"
                + "\n".join(f"    | {line}" for line in lines))

    def close(self) -> None:
        """Close the log file (after the child has exited)."""
        self._log.close()


def stop_all(processes: Iterable[NodeProcess], grace: float = 10.0) -> list[str]:
    """Stop the children: SIGINT to each (a clean stop), SIGKILL to those still running
    after ``grace`` s; wait for all of them.

    A second Ctrl-C while waiting kills the rest at once (and is raised again).

    Returns
    -------
    list of str
        One note per child that had to be killed.
    """
    processes = list(processes)
    notes: list[str] = []
    try:
        for child in processes:
            if child.returncode is None:
                child.process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        for child in processes:
            try:
                child.process.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                notes.append(f"{child.node} (pid {child.pid}) did not stop within {grace:g} s "
                             "after SIGINT: killed")
    finally:
        for child in processes:
            if child.returncode is None:
                child.process.kill()
            try:
                child.process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:  # pragma: no cover - unkillable (D state)
                notes.append(f"{child.node} (pid {child.pid}) survived SIGKILL")
            child.close()
    return notes


def _stop_with(parent: int) -> None:
    """SIGTERM this process when its parent dies (Linux ``PR_SET_PDEATHSIG``); exit at once
    if the parent ``parent`` is already gone."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):  # pragma: no cover - no prctl in this libc
            pass
    if os.getppid() != parent:
        sys.exit(0)


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m lfd_ros.nodes.launch [--stop-with PID] NODE [--ros-args …]``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    parser = argparse.ArgumentParser(
        prog="python -m lfd_ros.nodes.launch",
        description="Run one lfd_ros node executable: " + ", ".join(NODES) + ".")
    parser.add_argument("node", choices=list(NODES))
    parser.add_argument("--stop-with", type=int, metavar="PID",
                        help="stop (SIGTERM) when the process PID dies")
    args = parser.parse_args(argv[:split])
    if args.stop_with is not None:
        _stop_with(args.stop_with)
    try:
        module = importlib.import_module(NODES[args.node])
        module.main([args.node, *argv[split:]])
    except KeyboardInterrupt:  # SIGINT before the node set up its own handling
        sys.exit(130)


if __name__ == "__main__":
    main()
