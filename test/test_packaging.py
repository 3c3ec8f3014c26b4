"""The package installs as ROS expects: package.xml, a colcon build that puts the
executables under lib/lfd_ros, and a README whose test command is what CI runs; and its
declared dependencies (setup.py, requirements*.txt, package.xml) cover what it imports."""

from __future__ import annotations

import ast
import functools
import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, NamedTuple

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_FILES = ["lfd_ros", "package.xml", "setup.py", "setup.cfg", "resource", "config", "bags"]


def test_package_xml_is_format_3_ament_python_with_the_dependencies() -> None:
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "lfd_ros"
    assert root.findtext("export/build_type") == "ament_python"
    exec_depends = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs", "std_srvs",
            "diagnostic_msgs", "python3-numpy", "python3-scipy"} <= exec_depends
    assert {e.text for e in root.findall("test_depend")} >= {"python3-pytest"}
    assert (ROOT / "resource" / "lfd_ros").exists()


def test_ros_wheels_are_kept_out_of_the_core_requirements() -> None:
    core = (ROOT / "requirements.txt").read_text()
    assert "rclpy" not in core and "ros-jazzy" not in core
    assert "ros-jazzy-rclpy" in (ROOT / "requirements-ros.txt").read_text()


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    readme = (ROOT / "README.md").read_text()
    commands = re.findall(r"^(\./scripts/\S+\.sh)\s*#", readme, flags=re.MULTILINE)
    assert commands[:2] == ["./scripts/main.sh", "./scripts/test.sh"]
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert commands[1] in ci_lines


def test_colcon_build_installs_the_executables(tmp_path: Path) -> None:
    bin_dir = Path(sys.executable).parent
    colcon = bin_dir / "colcon"
    assert colcon.exists(), "colcon-common-extensions is installed by requirements-dev.txt"
    package = tmp_path / "src" / "lfd_ros"
    package.mkdir(parents=True)
    for name in PACKAGE_FILES:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, package / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        elif source.exists():
            shutil.copy2(source, package / name)
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}"}
    env.pop("DIST_EXTRA_CONFIG", None)
    build = subprocess.run([str(colcon), "build"], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=300, check=False)
    assert build.returncode == 0, build.stdout + build.stderr
    install = tmp_path / "install" / "lfd_ros"
    executable = install / "lib" / "lfd_ros" / "lfd"
    assert executable.exists()
    from lfd_ros.nodes.launch import NODES  # every node executable, ros2 run can find it

    missing = [name for name in NODES if not (install / "lib" / "lfd_ros" / name).exists()]
    assert not missing, f"not installed under lib/lfd_ros: {missing}"
    assert (install / "share" / "lfd_ros" / "package.xml").exists()
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / "lfd_ros").exists()
    installed_bag = install / "share" / "lfd_ros" / "bags" / "arm_7dof"
    assert (installed_bag / "metadata.yaml").exists()
    # Sourced like a user would, from elsewhere: the installed copy runs and is the one imported.
    script = (
        f"source {tmp_path}/install/setup.bash && cd {tmp_path} && "
        f"lfd_ros_file=$(python -c 'import lfd_ros; print(lfd_ros.__file__)') && "
        f"echo $lfd_ros_file && {executable} inspect {installed_bag} && "
        "python -c 'from lfd_ros.kinematics import bundled_chain; "
        "print(\"bundled panda joints:\", bundled_chain(\"panda\").n_joints)'"
    )
    run = subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True,
                         timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines()[0].startswith(str(install))
    assert "demonstrations on /joint_states" in run.stdout
    assert "bundled panda joints: 7" in run.stdout  # the URDFs are package data


# --------------------------------------------------------------------------- dependencies

PACKAGE_DIR = ROOT / "lfd_ros"
#: Distributions whose rosdep key is not ``python3-<distribution>``.
ROSDEP_KEYS = {"pyyaml": "python3-yaml"}


class Import(NamedTuple):
    """One absolute ``import`` statement of a source file."""

    module: str  # the full dotted name imported from
    names: tuple[str, ...]  # for ``from module import a, b``: a, b
    where: str  # file:line
    optional: bool  # inside ``try:`` with an ``except ImportError`` (or ModuleNotFoundError)


def _catches_import_error(handler: ast.ExceptHandler) -> bool:
    caught = handler.type
    kinds = caught.elts if isinstance(caught, ast.Tuple) else [caught]
    return any(isinstance(k, ast.Name) and k.id in {"ImportError", "ModuleNotFoundError"}
               for k in kinds)


def imports_in(source: str, where: str) -> list[Import]:
    """Every absolute import of ``source``, at module level or inside functions (lazy).

    Parameters
    ----------
    source : str
        Python source code.
    where : str
        File name used in :attr:`Import.where`.

    Returns
    -------
    list of Import
        In source order; relative imports are left out.
    """
    found: list[Import] = []

    def visit(node: ast.AST, optional: bool) -> None:
        if isinstance(node, ast.Import):
            found.extend(Import(alias.name, (), f"{where}:{node.lineno}", optional)
                         for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append(Import(node.module, tuple(a.name for a in node.names),
                                f"{where}:{node.lineno}", optional))
        if isinstance(node, ast.Try) and any(_catches_import_error(h) for h in node.handlers):
            for child in node.body:
                visit(child, True)
            for child in [*node.handlers, *node.orelse, *node.finalbody]:
                visit(child, optional)
            return
        for child in ast.iter_child_nodes(node):
            visit(child, optional)

    visit(ast.parse(source), False)
    return found


def module_file(module: str) -> Path | None:
    """The source file of an lfd_ros module, None if there is none."""
    base = ROOT.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@functools.cache
def _file_imports(path: Path) -> tuple[Import, ...]:
    return tuple(imports_in(path.read_text(), str(path.relative_to(ROOT))))


def file_imports(path: Path) -> list[Import]:
    """The absolute imports of one source file (parsed once per test session)."""
    return list(_file_imports(path))


@functools.cache
def named_modules(path: Path) -> tuple[str, ...]:
    """lfd_ros modules named by a string of one source file, as ``importlib.import_module``
    tables do (``"lfd_ros.models.dmp:DMP"``, ``"lfd_ros.nodes.learner"``)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            match = re.fullmatch(r"(lfd_ros(?:\.\w+)+)(?::\w+)?", node.value)
            if match and module_file(match[1]) is not None:
                names.append(match[1])
    return tuple(names)


def reachable_files(roots: list[str]) -> set[Path]:
    """lfd_ros source files imported (also lazily or by name, and their packages'
    ``__init__``) when the modules ``roots`` run."""
    seen: set[Path] = set()
    pending = list(roots)
    while pending:
        module = pending.pop()
        parts = module.split(".")
        for depth in range(1, len(parts) + 1):  # importing a.b.c runs a and a.b first
            path = module_file(".".join(parts[:depth]))
            if path is None or path in seen:
                continue
            seen.add(path)
            pending += named_modules(path)
            for imported in file_imports(path):
                if imported.module.split(".")[0] != "lfd_ros":
                    continue
                pending.append(imported.module)
                pending += [f"{imported.module}.{name}" for name in imported.names
                            if module_file(f"{imported.module}.{name}") is not None]
    return seen


def third_party(imports: list[Import]) -> list[Import]:
    return [i for i in imports
            if i.module.split(".")[0] not in sys.stdlib_module_names | {"lfd_ros", "__future__"}]


def normalise(distribution: str) -> str:
    """PEP 503 normalised distribution name."""
    return re.sub(r"[-_.]+", "-", distribution).lower()


@functools.cache
def installed_modules() -> dict[str, list[str]]:
    """Top-level module → distributions, of this environment (slow: read once)."""
    return dict(importlib.metadata.packages_distributions())


def distributions_of(module: str) -> set[str] | None:
    """Normalised distributions providing top-level ``module`` in this environment."""
    found = installed_modules().get(module)
    return None if found is None else {normalise(d) for d in found}


def is_ros(module: str) -> bool:
    """ROS 2 packages (from a ROS install or the ros-jazzy-* wheels), not Python ones."""
    distributions = distributions_of(module)
    if distributions is None:  # not in the venv: only ROS packages missing from the wheels
        return module.endswith(("_msgs", "_srvs", "_interfaces"))
    return any(d.startswith("ros-") for d in distributions)


def rosdep_key(module: str) -> str:
    """The package.xml key of a third-party module: the ROS package name for ROS packages,
    ``python3-<distribution>`` for Python ones."""
    if is_ros(module):
        return module
    (distribution,) = sorted(distributions_of(module) or {module})
    return ROSDEP_KEYS.get(distribution, f"python3-{distribution}")


def setup_keyword(name: str) -> Any:
    """A literal keyword argument of the ``setup(...)`` call in setup.py."""
    for node in ast.walk(ast.parse((ROOT / "setup.py").read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            for keyword in node.keywords:
                if keyword.arg == name:
                    return ast.literal_eval(keyword.value)
    raise AssertionError(f"setup.py: setup() has no literal {name}")


def requirement_specs(requirements: list[str]) -> dict[str, str]:
    """Requirement strings → {normalised name: version specifier without spaces}."""
    specs = {}
    for requirement in requirements:
        match = re.fullmatch(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(\[[^\]]*\])?\s*(.*?)\s*",
                             requirement)
        assert match, requirement
        specs[normalise(match[1])] = match[3].replace(" ", "")
    return specs


def requirements_file(name: str) -> dict[str, str]:
    lines = [line.split("#")[0].strip() for line in (ROOT / name).read_text().splitlines()]
    return requirement_specs([line for line in lines if line and not line.startswith("-")])


def core_files() -> list[Path]:
    """The ROS-free core: lfd_ros/ outside lfd_ros/nodes/."""
    return [p for p in sorted(PACKAGE_DIR.rglob("*.py"))
            if "nodes" not in p.relative_to(PACKAGE_DIR).parts]


def executable_roots() -> list[str]:
    """Modules of the console scripts (``lfd``, ``learner``, ``generator``, ``sim_robot``,
    ``teleop_mapping``)."""
    scripts = setup_keyword("entry_points")["console_scripts"]
    return [script.split("=")[1].split(":")[0].strip() for script in scripts]


def main_job_imports() -> list[Import]:
    """Third-party imports of the core and of every module the executables import."""
    files = set(core_files()) | reachable_files(executable_roots())
    return third_party([i for path in sorted(files) for i in file_imports(path)])


def test_import_scan_finds_lazy_and_optional_imports() -> None:
    source = (
        "import numpy as np\n"
        "from lfd_ros import bags\n"
        "def figure():\n"
        "    import matplotlib.pyplot as plt\n"
        "    try:\n"
        "        from tf2_msgs.msg import TFMessage\n"
        "    except (ValueError, ImportError):\n"
        "        import os\n"
        "    try:\n"
        "        import yaml\n"
        "    except KeyError:\n"
        "        pass\n"
    )
    found = {(i.module, i.optional) for i in third_party(imports_in(source, "x.py"))}
    assert found == {("numpy", False), ("matplotlib.pyplot", False), ("tf2_msgs.msg", True),
                     ("yaml", False)}
    # The executables reach lfd demo (a lazy import in lfd_ros.cli) and its plotting module.
    reached = {module_name(p) for p in reachable_files(executable_roots())}
    assert {"lfd_ros", "lfd_ros.cli", "lfd_ros.nodes.demo", "lfd_ros.evaluation.plotting",
            "lfd_ros.nodes.generator", "lfd_ros.pipeline"} <= reached


def test_install_requires_covers_every_import_of_the_core_and_the_demo() -> None:
    declared = set(requirement_specs(setup_keyword("install_requires")))
    # Every third-party import of the core, optional or not, and every required one of the
    # modules the executables run (lfd demo's included); ROS comes from ROS or the extra.
    core = third_party([i for path in core_files() for i in file_imports(path)])
    needed = [i for i in core + main_job_imports()
              if not is_ros(i.module.split(".")[0]) and (i in core or not i.optional)]
    not_installed = sorted({i.where + " " + i.module for i in needed
                            if distributions_of(i.module.split(".")[0]) is None})
    assert not not_installed, "imported but not installed in the test environment"
    missing = sorted({f"{i.where}: {i.module} ({', '.join(sorted(dists))})"
                      for i in needed
                      if not (dists := distributions_of(i.module.split(".")[0])) & declared})
    assert not missing, "imported but not in setup.py install_requires"
    modules = {i.module.split(".")[0] for i in needed}
    assert {"numpy", "scipy", "rosbags", "matplotlib"} <= modules  # the scan is not vacuous
    assert "matplotlib" in declared  # lfd demo draws its figure with it
    # ROS-free core: no ROS import, no rclpy in install_requires (it is the "ros" extra).
    assert not [i for i in core if is_ros(i.module.split(".")[0])]
    assert not [name for name in declared if name.startswith("ros-") or name == "rclpy"]


def test_requirements_txt_lists_what_setup_py_installs() -> None:
    """scripts/setup_env.sh installs requirements.txt, then lfd_ros with --no-deps."""
    assert requirements_file("requirements.txt") == requirement_specs(
        setup_keyword("install_requires"))


def test_package_xml_declares_the_rosdep_keys_of_every_import() -> None:
    root = ET.parse(ROOT / "package.xml").getroot()
    exec_depends = {e.text for e in root.findall("exec_depend")} | {
        e.text for e in root.findall("depend")}
    test_depends = {e.text for e in root.findall("test_depend")}
    assert {"python3-numpy", "python3-scipy", "python3-matplotlib",
            "python3-rosbags"} <= exec_depends
    everything = third_party([i for path in sorted(PACKAGE_DIR.rglob("*.py"))
                              for i in file_imports(path)])
    required = [i for i in main_job_imports() if not i.optional]
    missing_exec = sorted({f"{i.where}: {rosdep_key(i.module.split('.')[0])}"
                           for i in required
                           if rosdep_key(i.module.split(".")[0]) not in exec_depends})
    assert not missing_exec, "imported when the executables run, not an exec_depend"
    missing = sorted({f"{i.where}: {rosdep_key(i.module.split('.')[0])}" for i in everything
                      if rosdep_key(i.module.split(".")[0]) not in exec_depends | test_depends})
    assert not missing, "imported, but no exec_depend or test_depend of package.xml"


def test_mcap_is_a_test_only_dependency_and_test_imports_are_declared() -> None:
    """The package reads and writes bags with rosbags; the tests check the bags with the
    reference MCAP reader (mcap + mcap-ros2-support) from requirements-dev.txt."""
    package_modules = {i.module.split(".")[0] for path in PACKAGE_DIR.rglob("*.py")
                       for i in file_imports(path)}
    assert not package_modules & {"mcap", "mcap_ros2"}
    core, dev = requirements_file("requirements.txt"), requirements_file("requirements-dev.txt")
    assert {"mcap", "mcap-ros2-support"} <= set(dev)
    assert not {"mcap", "mcap-ros2-support"} & set(core)
    test_imports = third_party([i for path in sorted((ROOT / "test").glob("*.py"))
                                for i in file_imports(path)])
    local = {path.stem for path in (ROOT / "test").glob("*.py")}  # test helpers
    python_modules = {i.module.split(".")[0] for i in test_imports
                      if i.module.split(".")[0] not in local and not is_ros(i.module.split(".")[0])}
    assert {"mcap", "mcap_ros2", "pytest"} <= python_modules
    undeclared = sorted(f"{module} ({', '.join(sorted(distributions_of(module) or {'?'}))})"
                        for module in python_modules
                        if not (distributions_of(module) or set()) & (set(core) | set(dev)))
    assert not undeclared, "imported by the tests, not in requirements.txt or -dev.txt"
