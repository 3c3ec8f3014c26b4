"""ament_python package lfd_ros: installs with pip (console scripts in the venv's bin/)
and with colcon (executables under install/lfd_ros/lib/lfd_ros/, as `ros2 run` expects)."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "lfd_ros"
HERE = Path(__file__).parent


def tree(folder: str) -> list[tuple[str, list[str]]]:
    """data_files entries installing every file below ``folder`` under share/lfd_ros/."""
    entries: dict[str, list[str]] = {}
    for path in sorted((HERE / folder).rglob("*")):
        if path.is_file():
            relative = path.relative_to(HERE)
            entries.setdefault(f"share/{PACKAGE}/{relative.parent}", []).append(str(relative))
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "benchmarks"]),
    package_data={"lfd_ros.kinematics": ["robots/*.urdf"]},  # the bundled robots
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *tree("config"),
        *tree("bags"),
    ],
    python_requires=">=3.10",
    # Everything `lfd` and the node executables import, except ROS 2 itself (the "ros" extra
    # below, or a sourced ROS Jazzy). requirements.txt lists the same; test_packaging checks
    # both against the imports of lfd_ros/.
    install_requires=[
        "numpy>=1.24",
        "scipy>=1.10",
        "rosbags>=0.11,<0.12",
        "matplotlib>=3.7",  # lfd demo's figure (lfd_ros.evaluation.plotting)
        "clarabel>=0.9,<0.12",  # JT-DS's synergy fit (lfd_ros.models.synergy_fit)
    ],
    extras_require={
        # Only for a plain venv: under a sourced ROS Jazzy these come from the distribution.
        "ros": ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"],
    },
    zip_safe=True,
    maintainer="lfd_ros maintainers",
    maintainer_email="maintainers@lfd-ros.dev",
    description="Learning robot motions from demonstration for ROS 2 Jazzy",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "lfd = lfd_ros.cli:main",
            "learner = lfd_ros.nodes.learner:main",
            "generator = lfd_ros.nodes.generator:main",
            "managed_generator = lfd_ros.nodes.managed_generator:main",
            "sim_robot = lfd_ros.nodes.sim_robot:main",
            "teleop_mapping = lfd_ros.nodes.teleop_mapping:main",
            "scripted_human = lfd_ros.nodes.scripted_human:main",
            "recorder = lfd_ros.nodes.recorder:main",
        ],
    },
)
