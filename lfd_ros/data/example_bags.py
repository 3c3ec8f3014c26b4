"""The example demonstration bags shipped in ``bags/``, and the command that makes them.

``lfd generate-bags -o bags`` records synthetic, human-like demonstrations
(:mod:`lfd_ros.data.synthetic`) the way a robot stack would: header stamps at the sensor rate,
receive times a little later with jitter, a ``std_msgs/Bool`` marker that is ``True`` while
a demonstration is being recorded, and a pause between demonstrations. Every bag is a
rosbag2 folder (mcap, zstd chunks, metadata version 9 for Jazzy).

=================  ==========================================  ========================
bag                what                                         topics
=================  ==========================================  ========================
planar_c_shape     7 C-shaped strokes on a table, 100 Hz        /stylus/point
planar_s_shape     7 S-shaped strokes on a table, 100 Hz        /stylus/point
reach_3d           5 end-effector reaches, pose at 100 Hz       /end_effector/pose, /tf
arm_7dof           5 Panda arm motions, 7 joints + 2 fingers,   /joint_states
                   500 Hz
reach_7dof         10 Panda reaches, the flange to one point    /joint_states
                   from varied postures into varied elbow
                   (null-space) postures, 7 joints + 2
                   fingers, 100 Hz
=================  ==========================================  ========================

Each bag also has ``/demonstration_active`` (the marker). ``reach_7dof`` (the JT-DS bag,
:func:`~lfd_ros.data.synthetic.reach_7dof`: the flange of the bundled Panda at
:data:`~lfd_ros.data.synthetic.REACH_7DOF_TARGET` in ``panda_link0`` at every
demonstration's end) draws from its own random stream, so the bags before it are the same
with or without it.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfd_ros.data import bags, synthetic
from lfd_ros.data import conversions as conv
from lfd_ros.data.demonstration import Demonstration, DemonstrationSet

MARKER_TOPIC = "/demonstration_active"
GAP_S = 1.5
#: Static transform world → base_link of the reach bag: the robot stands 0.2 m above the
#: world origin, turned 90° about z.
WORLD_TO_BASE = np.array([0.0, 0.0, 0.2, 0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])


@dataclass(frozen=True)
class ExampleBag:
    """One bundled bag and how to read its demonstrations."""

    name: str
    description: str
    topic: str
    reading: dict[str, Any] = field(default_factory=dict)

    def read(self, folder: Path | None = None) -> DemonstrationSet:
        """The demonstrations of this bag in ``folder`` (default: the bundled bags)."""
        path = (folder or bundled_bags_dir()) / self.name
        return bags.read_demonstrations(path, self.topic, **self.reading)


EXAMPLES: tuple[ExampleBag, ...] = (
    ExampleBag(
        "planar_c_shape",
        "C-shaped strokes on a table (x, y in m), converging to (0, 0)",
        "/stylus/point",
        {"dims": ("x", "y")},
    ),
    ExampleBag(
        "planar_s_shape",
        "S-shaped strokes on a table (x, y in m), converging to (0, 0)",
        "/stylus/point",
        {"dims": ("x", "y")},
    ),
    ExampleBag(
        "reach_3d",
        "end-effector reaches with orientation (pose of tool0 in base_link)",
        "/end_effector/pose",
    ),
    ExampleBag(
        "arm_7dof",
        "7-joint Panda arm motions at 500 Hz (finger joints ignored)",
        "/joint_states",
        {"joints": synthetic.PANDA_ARM_JOINTS},
    ),
    ExampleBag(
        "reach_7dof",
        "7-joint Panda reaches at 100 Hz, the flange to one Cartesian target from varied "
        "null-space postures (finger joints ignored)",
        "/joint_states",
        {"joints": synthetic.PANDA_ARM_JOINTS},
    ),
)


def bundled_bags_dir() -> Path:
    """Folder of the bundled bags: ``bags/`` of a source checkout (or editable install),
    else ``share/lfd_ros/bags`` of a pip or colcon install."""
    candidates = [
        Path(__file__).resolve().parents[2] / "bags",
        Path(sys.prefix) / "share/lfd_ros/bags",
    ]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "share/lfd_ros/bags")
    for candidate in candidates:
        if (candidate / EXAMPLES[0].name / "metadata.yaml").exists():
            return candidate
    raise FileNotFoundError(
        "no bundled bags found (looked in " + ", ".join(str(c) for c in candidates) + "); "
        "run `lfd generate-bags -o bags`"
    )


def _receive_times(times: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Header stamp + transport latency (0.3–1.5 ms) — what a recorder logs."""
    return times + rng.uniform(3e-4, 1.5e-3, size=times.shape)


def _write_markers(bag: bags.BagWriter, demos: Sequence[Demonstration]) -> None:
    for demo in demos:
        bag.write(MARKER_TOPIC, conv.BOOL, conv.make_bool(bag.types, True), demo.times[0] - 0.05)
        bag.write(MARKER_TOPIC, conv.BOOL, conv.make_bool(bag.types, False), demo.times[-1] + 0.05)


def _write_planar(path: Path, shape: str, rng: np.random.Generator) -> None:
    demos = synthetic.planar_shape(shape, n_demos=7, rate_hz=100.0, rng=rng, t0=1.0, gap_s=GAP_S)  # type: ignore[arg-type]
    with bags.BagWriter(path, overwrite=True) as bag:
        _write_markers(bag, demos)
        for demo in demos:
            for t, received, xy in zip(demo.times, _receive_times(demo.times, rng), demo.positions):
                msg = conv.make_point_stamped(bag.types, t, demo.frame_id, [xy[0], xy[1], 0.0])
                bag.write("/stylus/point", conv.POINT_STAMPED, msg, received)


def _write_reach(path: Path, rng: np.random.Generator) -> None:
    demos = synthetic.reach_3d(n_demos=5, rate_hz=100.0, rng=rng, t0=1.0, gap_s=GAP_S)
    with bags.BagWriter(path, overwrite=True) as bag:
        _write_markers(bag, demos)
        static = conv.make_transform_stamped(bag.types, 0.0, "world", "base_link", WORLD_TO_BASE)
        bag.write("/tf_static", conv.TF_MESSAGE, conv.make_tf_message(bag.types, [static]), 0.5)
        for demo in demos:
            received_times = _receive_times(demo.times, rng)
            for t, received, pose in zip(demo.times, received_times, demo.positions):
                msg = conv.make_pose_stamped(bag.types, t, demo.frame_id, pose)
                bag.write("/end_effector/pose", conv.POSE_STAMPED, msg, received)
                tf = conv.make_transform_stamped(bag.types, t, demo.frame_id, "tool0", pose)
                bag.write("/tf", conv.TF_MESSAGE, conv.make_tf_message(bag.types, [tf]), received)


def _write_arm(path: Path, rng: np.random.Generator) -> None:
    demos = synthetic.joint_motion_7dof(n_demos=5, rate_hz=500.0, rng=rng, t0=1.0, gap_s=GAP_S)
    _write_joint_states(path, demos, rng)


def _write_reach_7dof(path: Path, rng: np.random.Generator) -> None:
    demos = synthetic.reach_7dof(n_demos=10, rate_hz=100.0, rng=rng, t0=1.0, gap_s=GAP_S)
    _write_joint_states(path, demos, rng)


def _write_joint_states(path: Path, demos: Sequence[Demonstration],
                        rng: np.random.Generator) -> None:
    with bags.BagWriter(path, overwrite=True) as bag:
        _write_markers(bag, demos)
        for demo in demos:
            assert demo.velocities is not None
            received = _receive_times(demo.times, rng)
            for t, when, q, dq in zip(demo.times, received, demo.positions, demo.velocities):
                msg = conv.make_joint_state(bag.types, t, demo.names, q, dq, np.zeros_like(q))
                bag.write("/joint_states", conv.JOINT_STATE, msg, when)


def generate_example_bags(output: Path, seed: int = 7) -> list[Path]:
    """Write every bag of :data:`EXAMPLES` into ``output`` (replacing existing ones).

    The same seed gives the same demonstrations (``reach_7dof`` draws from the stream
    ``[seed, 1]``, the others in turn from ``seed``).
    """
    output.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    writers = {
        "planar_c_shape": lambda path: _write_planar(path, "c_shape", rng),
        "planar_s_shape": lambda path: _write_planar(path, "s_shape", rng),
        "reach_3d": lambda path: _write_reach(path, rng),
        "arm_7dof": lambda path: _write_arm(path, rng),
        "reach_7dof": lambda path: _write_reach_7dof(path, np.random.default_rng([seed, 1])),
    }
    paths = []
    for example in EXAMPLES:
        path = output / example.name
        writers[example.name](path)
        paths.append(path)
    return paths
