"""The code base stays ruff-clean, and the ROS-free core never imports rclpy."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_is_clean() -> None:
    ruff = Path(sys.executable).parent / "ruff"
    result = subprocess.run([str(ruff), "check", "--no-cache", str(ROOT)], capture_output=True,
                            text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stdout + result.stderr


def _is_ros(module: str) -> bool:
    return module in {"rclpy", "rosidl_runtime_py", "std_srvs"} or module.endswith("_msgs")


def test_core_does_not_import_ros() -> None:
    offenders = []
    for path in (ROOT / "lfd_ros").rglob("*.py"):
        if "nodes" in path.relative_to(ROOT / "lfd_ros").parts:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [f"{path}: {n}" for n in names if _is_ros(n.split(".")[0])]
    assert not offenders
