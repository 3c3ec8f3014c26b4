"""The code base stays ruff-clean, and its layers hold: the ROS-free core never imports
rclpy or the nodes, each core package imports only the layers below it, and no production
module imports pytest."""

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


def _imports(path: Path) -> list[str]:
    """Every module ``path`` imports, at any depth (lazy imports inside functions too)."""
    names: list[str] = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split(".")[0] == "lfd_ros":
                # ``from lfd_ros import metrics`` is lfd_ros.metrics (the metrics layer);
                # ``from lfd_ros.data.bags import read`` stays in the layer of data.
                names += [f"{node.module}.{alias.name}" for alias in node.names]
            else:
                names.append(node.module)
    return names


def _layer(module: str) -> str:
    """The layer of an ``lfd_ros`` module: its package below ``lfd_ros``, or the module."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "lfd_ros"


#: What each layer of the core may import from lfd_ros. Trajectory distances
#: (``metrics``) only need data, and the models use them to choose their size.
ALLOWED: dict[str, set[str]] = {
    "errors": set(),
    "kinematics": {"errors", "kinematics"},
    "data": {"errors", "data", "kinematics"},  # synthetic arm motions need the arm's FK
    "metrics": {"errors", "data", "metrics"},
    "models": {"errors", "data", "metrics", "kinematics", "models"},
    "control": {"errors", "models", "control"},
    "evaluation": {"errors", "data", "metrics", "models", "evaluation"},
    "pipeline": {"errors", "data", "metrics", "models", "evaluation"},
    "inbound": {"errors", "data", "models", "control", "inbound"},
}


def _core_files() -> list[Path]:
    """The ROS-free core: every module of lfd_ros except the nodes and the CLI on top."""
    package = ROOT / "lfd_ros"
    return [path for path in sorted(package.rglob("*.py"))
            if path.relative_to(package).parts[0] not in ("nodes", "cli.py")]


def test_core_does_not_import_ros() -> None:
    offenders = [f"{path}: {name}" for path in _core_files() for name in _imports(path)
                 if _is_ros(name.split(".")[0])]
    assert not offenders


def test_core_does_not_import_the_nodes() -> None:
    offenders = [f"{path}: {name}" for path in _core_files() for name in _imports(path)
                 if name.startswith("lfd_ros.nodes")]
    assert not offenders


def test_each_core_layer_imports_only_the_layers_below() -> None:
    offenders = []
    for path in _core_files():
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if module.endswith(".__init__"):
            module = module.removesuffix(".__init__")
        own = _layer(module)
        if own == "lfd_ros":
            continue  # the package root re-exports the data layer
        for name in _imports(path):
            if name.startswith("lfd_ros.") and _layer(name) not in ALLOWED[own]:
                offenders.append(f"{path.relative_to(ROOT)} ({own}) imports {name}")
    assert not offenders


def test_layer_check_sees_a_violation(tmp_path: Path) -> None:
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from lfd_ros.nodes.generator import GeneratorNode\n"
                      "from lfd_ros import models\n")
    names = _imports(module)
    assert any(name.startswith("lfd_ros.nodes.generator") for name in names)
    assert "lfd_ros.models" in names
    assert _layer("lfd_ros.models") not in ALLOWED["data"]
    assert _layer("lfd_ros.evaluation.rollout") not in ALLOWED["metrics"]
    assert _layer("lfd_ros.metrics.time_warping") in ALLOWED["models"]


def test_only_the_pytest_plugin_imports_pytest() -> None:
    plugin = ROOT / "lfd_ros" / "nodes" / "pytest_plugin.py"
    offenders = [str(path.relative_to(ROOT)) for path in sorted((ROOT / "lfd_ros").rglob("*.py"))
                 if path != plugin and any(name.split(".")[0] == "pytest"
                                           for name in _imports(path))]
    assert not offenders
    assert "pytest" in _imports(plugin)
