"""The bundled example bags: what they hold, their size, and that the generator command
reproduces them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lfd_ros.cli import main
from lfd_ros.data import bags, example_bags, synthetic
from lfd_ros.kinematics import load_chain

BUNDLED = Path(__file__).resolve().parents[1] / "bags"
EXPECTED = {  # name: (demonstrations, dimensions, rate Hz)
    "planar_c_shape": (7, 2, 100.0),
    "planar_s_shape": (7, 2, 100.0),
    "reach_3d": (5, 7, 100.0),
    "arm_7dof": (5, 7, 500.0),
    "reach_7dof": (10, 7, 100.0),
}


@pytest.mark.parametrize("example", example_bags.EXAMPLES, ids=lambda e: e.name)
def test_bundled_bag_holds_the_documented_demonstrations(example: example_bags.ExampleBag) -> None:
    count, dims, rate = EXPECTED[example.name]
    demos = example.read(BUNDLED)
    assert len(demos) == count
    assert demos.n_dims == dims
    for demo in demos:
        assert demo.mean_rate == pytest.approx(rate, rel=1e-3)
        assert 2.0 < demo.duration < 4.5
    goals = np.array([demo.goal[:3] for demo in demos])
    if example.name == "reach_7dof":  # one Cartesian target from many postures
        goals = load_chain("panda").position(np.array([demo.goal for demo in demos]))
    assert np.ptp(goals, axis=0).max() < 0.01  # a common target, up to noise
    size = sum(f.stat().st_size for f in (BUNDLED / example.name).rglob("*") if f.is_file())
    assert size < 2e6


def test_arm_bag_has_gripper_joints_that_selection_ignores() -> None:
    everything = bags.read_demonstrations(BUNDLED / "arm_7dof")
    assert set(synthetic.PANDA_FINGER_JOINTS) <= set(everything.names)
    arm = example_bags.EXAMPLES[3].read(BUNDLED)
    assert arm.names == synthetic.PANDA_ARM_JOINTS
    assert arm[0].velocities is not None


def test_markers_and_gaps_find_the_same_demonstrations() -> None:
    path = BUNDLED / "planar_c_shape"
    by_gap = bags.read_demonstrations(path, "/stylus/point")
    by_marker = bags.read_demonstrations(
        path, "/stylus/point", split="marker", marker_topic=example_bags.MARKER_TOPIC
    )
    assert [d.n_samples for d in by_gap] == [d.n_samples for d in by_marker]


def test_reach_bag_pose_topic_agrees_with_the_tf_chain() -> None:
    path = BUNDLED / "reach_3d"
    pose = bags.read_demonstrations(path, "/end_effector/pose")
    tf = bags.read_demonstrations(path, "/tf", parent_frame="base_link", child_frame="tool0")
    np.testing.assert_allclose(tf[0].positions, pose[0].positions, atol=1e-9)
    world = bags.read_demonstrations(path, "/tf", parent_frame="world", child_frame="tool0")
    # world→base_link lifts by 0.2 m: heights differ by exactly that.
    np.testing.assert_allclose(world[0].positions[:, 2], pose[0].positions[:, 2] + 0.2, atol=1e-9)


def test_generate_bags_reproduces_the_bundled_bags(tmp_path: Path) -> None:
    assert main(["generate-bags", "-o", str(tmp_path), "--seed", "7"]) == 0
    for example in example_bags.EXAMPLES:
        fresh, shipped = example.read(tmp_path), example.read(BUNDLED)
        assert len(fresh) == len(shipped)
        for a, b in zip(fresh, shipped):
            np.testing.assert_allclose(a.positions, b.positions, atol=1e-12)
            np.testing.assert_allclose(a.times, b.times, atol=1e-9)


def test_bundled_bags_dir_finds_the_checkout() -> None:
    assert example_bags.bundled_bags_dir() == BUNDLED
