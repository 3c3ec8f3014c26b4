"""The package installs as ROS expects: package.xml, a colcon build that puts the
executables under lib/lfd_ros, and a README whose test command is what CI runs."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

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
    assert (install / "share" / "lfd_ros" / "package.xml").exists()
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / "lfd_ros").exists()
    installed_bag = install / "share" / "lfd_ros" / "bags" / "arm_7dof"
    assert (installed_bag / "metadata.yaml").exists()
    # Sourced like a user would, from elsewhere: the installed copy runs and is the one imported.
    script = (
        f"source {tmp_path}/install/setup.bash && cd {tmp_path} && "
        f"lfd_ros_file=$(python -c 'import lfd_ros; print(lfd_ros.__file__)') && "
        f"echo $lfd_ros_file && {executable} inspect {installed_bag}"
    )
    run = subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True,
                         timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines()[0].startswith(str(install))
    assert "demonstrations on /joint_states" in run.stdout
