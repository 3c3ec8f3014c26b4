"""Bag writing and reading: round trips per storage and message type, TF chains,
splitting, timestamps, and every bad input named in the foundation issue."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from lfd_ros.data import bags, quaternion
from lfd_ros.data import conversions as conv
from lfd_ros.errors import (
    BagError,
    DemonstrationError,
    InputError,
    LfdError,
    MissingNameError,
    TopicNotFoundError,
    UnsupportedMessageTypeError,
)

RATE = 50.0
JOINTS = ["j1", "j2", "j3"]
EXTRA = ["finger_left", "finger_right"]


def joint_positions(t: np.ndarray) -> np.ndarray:
    """Smooth test signal, shape (T, 3)."""
    return np.stack([np.sin(t), np.cos(2 * t), 0.5 * t], axis=1)


def write_joint_bag(
    path: Path,
    storage: bags.StorageName = "mcap",
    *,
    starts: tuple[float, ...] = (1.0,),
    n: int = 40,
    velocities: bool = True,
) -> None:
    """Bag with /joint_states (3 arm joints + 2 fingers, fingers first) at RATE, one
    segment of n samples per start time."""
    with bags.BagWriter(path, storage=storage) as bag:
        for start in starts:
            for t in start + np.arange(n) / RATE:
                q = joint_positions(np.array([t]))[0]
                msg = conv.make_joint_state(
                    bag.types,
                    t,
                    EXTRA + JOINTS,
                    np.concatenate([[0.04, 0.04], q]),
                    np.concatenate([[0.0, 0.0], 10 * q]) if velocities else None,
                )
                bag.write("/joint_states", conv.JOINT_STATE, msg, t)


STORAGES: list[bags.StorageName] = ["mcap", "sqlite3"]


@pytest.mark.parametrize("storage", STORAGES)
def test_joint_state_round_trip_selects_orders_and_ignores_extra_joints(
    tmp_path: Path, storage: bags.StorageName
) -> None:
    path = tmp_path / "bag"
    write_joint_bag(path, storage)
    demos = bags.read_demonstrations(path, "/joint_states", joints=["j3", "j1"])
    assert len(demos) == 1
    demo = demos[0]
    assert demo.names == ("j3", "j1")
    times = 1.0 + np.arange(40) / RATE
    np.testing.assert_allclose(demo.times, times, atol=1e-9)
    expected = joint_positions(times)[:, [2, 0]]
    np.testing.assert_allclose(demo.positions, expected, atol=1e-12)
    assert demo.velocities is not None
    np.testing.assert_allclose(demo.velocities, 10 * expected, atol=1e-12)
    assert demo.source.topic == "/joint_states"
    assert demo.source.path == str(path)


def test_joint_state_defaults_to_all_joints_and_no_velocities_when_absent(
    tmp_path: Path,
) -> None:
    path = tmp_path / "bag"
    write_joint_bag(path, velocities=False)
    demo = bags.read_demonstrations(path)[0]  # default topic /joint_states
    assert demo.names == tuple(EXTRA + JOINTS)
    assert demo.velocities is None


def test_joint_order_changing_between_messages_is_followed(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with bags.BagWriter(path) as bag:
        for i in range(10):
            names = ["a", "b"] if i % 2 else ["b", "a"]
            values = [i, -i] if i % 2 else [-i, i]
            bag.write("/joint_states", conv.JOINT_STATE,
                      conv.make_joint_state(bag.types, 1 + i / 10, names, values), 1 + i / 10)
    demo = bags.read_demonstrations(path, joints=["a", "b"])[0]
    np.testing.assert_allclose(demo.positions[:, 0], np.arange(10))
    np.testing.assert_allclose(demo.positions[:, 1], -np.arange(10))


def poses(t: np.ndarray) -> np.ndarray:
    """Poses (T, 7): a line and a rotation about z."""
    angle = 0.5 * t
    q = np.stack([0 * t, 0 * t, np.sin(angle / 2), np.cos(angle / 2)], axis=1)
    return np.concatenate([np.stack([t, 2 * t, 0.1 + 0 * t], axis=1), q], axis=1)


@pytest.mark.parametrize("storage", STORAGES)
def test_pose_point_multiarray_and_path_round_trip(
    tmp_path: Path, storage: bags.StorageName
) -> None:
    path = tmp_path / "bag"
    times = 2.0 + np.arange(30) / RATE
    with bags.BagWriter(path, storage=storage) as bag:
        for t, pose in zip(times, poses(times)):
            bag.write("/pose", conv.POSE_STAMPED,
                      conv.make_pose_stamped(bag.types, t, "base", pose), t)
            bag.write("/point", conv.POINT_STAMPED,
                      conv.make_point_stamped(bag.types, t, "table", pose[:3]), t)
            bag.write("/array", conv.FLOAT64_MULTI_ARRAY,
                      conv.make_multi_array(bag.types, pose[:2]), t)
        for k in range(2):  # two paths: each one demonstration
            bag.write("/path", conv.PATH,
                      conv.make_path(bag.types, times + 10 * k, "map", poses(times)), 5.0 + k)

    pose_demo = bags.read_demonstrations(path, "/pose")[0]
    assert pose_demo.names == conv.POSE_NAMES
    assert pose_demo.frame_id == "base"
    np.testing.assert_allclose(pose_demo.positions, poses(times), atol=1e-12)

    point_demo = bags.read_demonstrations(path, "/point", dims=["x", "y"])[0]
    assert point_demo.names == ("x", "y")
    assert point_demo.frame_id == "table"
    np.testing.assert_allclose(point_demo.positions, poses(times)[:, :2], atol=1e-12)

    array_demo = bags.read_demonstrations(path, "/array")[0]
    assert array_demo.names == ("q0", "q1")
    np.testing.assert_allclose(array_demo.times, times, atol=1e-9)  # receive times
    np.testing.assert_allclose(array_demo.positions, poses(times)[:, :2], atol=1e-12)

    path_demos = bags.read_demonstrations(path, "/path")
    assert len(path_demos) == 2
    np.testing.assert_allclose(path_demos[1].times, times + 10, atol=1e-9)
    np.testing.assert_allclose(path_demos[1].positions, poses(times), atol=1e-12)
    assert path_demos[0].frame_id == "map"


def test_written_mcap_is_jazzy_version_9_with_zstd_chunks(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    write_joint_bag(path, n=20)
    metadata = yaml.safe_load((path / "metadata.yaml").read_text())
    info = metadata["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    mcap_file = next(path.glob("*.mcap"))
    with mcap_file.open("rb") as stream:  # read back with the independent mcap library
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        assert {s.name for s in summary.schemas.values()} == {"sensor_msgs/msg/JointState"}
        assert summary.statistics is not None and summary.statistics.message_count == 20
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_bare_mcap_file_and_ros1_bag_are_read(tmp_path: Path) -> None:
    folder = tmp_path / "bag"
    write_joint_bag(folder)
    bare = next(folder.glob("*.mcap"))
    demo = bags.read_demonstrations(bare, joints=JOINTS)[0]
    assert demo.n_samples == 40

    ros1 = tmp_path / "demo.bag"
    write_joint_bag(ros1, "ros1")
    demo1 = bags.read_demonstrations(ros1, joints=JOINTS)[0]
    np.testing.assert_allclose(demo1.positions, demo.positions)
    assert bags.bag_info(ros1).storage == "ros1"


def test_folder_of_bags_reads_every_bag(tmp_path: Path) -> None:
    write_joint_bag(tmp_path / "a", starts=(1.0,))
    write_joint_bag(tmp_path / "b", starts=(1.0, 5.0))
    demos = bags.read_demonstrations(tmp_path, joints=JOINTS)
    assert len(demos) == 3
    assert {Path(d.source.path).name for d in demos} == {"a", "b"}


def test_split_on_gaps(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    write_joint_bag(path, starts=(1.0, 3.0, 6.0), n=25)
    demos = bags.read_demonstrations(path, joints=JOINTS, max_gap=0.5)
    assert len(demos) == 3
    assert [d.n_samples for d in demos] == [25, 25, 25]
    np.testing.assert_allclose([d.times[0] for d in demos], [1.0, 3.0, 6.0], atol=1e-9)
    whole = bags.read_demonstrations(path, joints=JOINTS, split="none")
    assert len(whole) == 1 and whole[0].n_samples == 75


def test_split_on_markers(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    times = 1.0 + np.arange(200) / RATE  # one continuous stream, no gaps
    with bags.BagWriter(path) as bag:
        for t in times:
            bag.write("/joint_states", conv.JOINT_STATE,
                      conv.make_joint_state(bag.types, t, ["a"], [t]), t)
        for t, value in [(1.5, True), (2.0, False), (2.5, True), (3.2, False), (3.5, True)]:
            bag.write("/recording", conv.BOOL, conv.make_bool(bag.types, value), t)
    demos = bags.read_demonstrations(path, split="marker", marker_topic="/recording")
    assert len(demos) == 3
    spans = [(d.times[0], d.times[-1]) for d in demos]
    np.testing.assert_allclose(spans, [(1.5, 2.0), (2.5, 3.2), (3.5, times[-1])], atol=1e-9)


def test_zero_stamps_fall_back_to_receive_time(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with bags.BagWriter(path) as bag:
        for i in range(10):
            msg = conv.make_joint_state(bag.types, 0.0, ["a"], [i])  # stamp 0
            bag.write("/joint_states", conv.JOINT_STATE, msg, 7.0 + i / 10)
    demo = bags.read_demonstrations(path)[0]
    np.testing.assert_allclose(demo.times, 7.0 + np.arange(10) / 10, atol=1e-9)


def test_unsorted_stamps_and_duplicates_are_cleaned(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    stamps = [1.0, 1.2, 1.1, 1.3, 1.3, 1.4]  # out of order, and 1.3 twice
    values = [0.0, 2.0, 1.0, 3.0, 5.0, 6.0]
    with bags.BagWriter(path) as bag:
        for k, (stamp, value) in enumerate(zip(stamps, values)):
            msg = conv.make_joint_state(bag.types, stamp, ["a"], [value])
            bag.write("/joint_states", conv.JOINT_STATE, msg, 10.0 + k)  # receive order
    demo = bags.read_demonstrations(path, split="none")[0]
    np.testing.assert_allclose(demo.times, [1.0, 1.1, 1.2, 1.3, 1.4])
    np.testing.assert_allclose(demo.positions[:, 0], [0.0, 1.0, 2.0, 4.0, 6.0])


def write_tf_bag(path: Path) -> np.ndarray:
    """/tf_static world→base (shift + 90° about z), /tf base→ee moving; returns times."""
    times = 1.0 + np.arange(20) / RATE
    with bags.BagWriter(path) as bag:
        quarter = [0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]
        static = conv.make_transform_stamped(bag.types, 0.0, "world", "base", [1, 0, 0, *quarter])
        bag.write("/tf_static", conv.TF_MESSAGE, conv.make_tf_message(bag.types, [static]), 1.0)
        for t, pose in zip(times, poses(times)):
            moving = conv.make_transform_stamped(bag.types, t, "base", "ee", pose)
            other = conv.make_transform_stamped(
                bag.types, t, "base", "camera", [0, 0, 1, 0, 0, 0, 1]
            )
            bag.write("/tf", conv.TF_MESSAGE, conv.make_tf_message(bag.types, [moving, other]), t)
    return times


def test_tf_chain_is_composed_through_intermediate_frames(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    times = write_tf_bag(path)
    demo = bags.read_demonstrations(path, "/tf", parent_frame="world", child_frame="ee")[0]
    expected = poses(times)
    # world→ee = world→base ∘ base→ee: rotate by 90° about z, then shift x by 1.
    x, y = expected[:, 0].copy(), expected[:, 1].copy()
    expected[:, 0], expected[:, 1] = 1 - y, x
    turn = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    expected[:, 3:] = quaternion.multiply(turn, expected[:, 3:])
    np.testing.assert_allclose(demo.times, times, atol=1e-9)
    np.testing.assert_allclose(demo.positions, expected, atol=1e-9)
    assert demo.frame_id == "world"
    # Walking the edge backwards gives the inverse transform: same distance.
    inverse = bags.read_demonstrations(path, "/tf", parent_frame="ee", child_frame="base")[0]
    np.testing.assert_allclose(
        np.linalg.norm(inverse.positions[:, :3], axis=1),
        np.linalg.norm(poses(times)[:, :3], axis=1),
        atol=1e-9,
    )


# --------------------------------------------------------------------------- bad input


def test_missing_path(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no_such_bag: no such file or folder"):
        bags.read_demonstrations(tmp_path / "no_such_bag")


def test_folder_with_no_bag(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("not a bag")
    with pytest.raises(BagError, match="folder holds no bag"):
        bags.read_demonstrations(tmp_path)


def test_file_that_is_not_a_bag(tmp_path: Path) -> None:
    path = tmp_path / "notes.txt"
    path.write_text("x")
    with pytest.raises(BagError, match=r"notes\.txt: not a bag"):
        bags.bag_info(path)


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_truncated_or_corrupt_bag(tmp_path: Path, damage: str) -> None:
    folder = tmp_path / "bag"
    write_joint_bag(folder, n=200)
    mcap_file = next(folder.glob("*.mcap"))
    data = mcap_file.read_bytes()
    if damage == "truncate":
        mcap_file.write_bytes(data[: len(data) // 2])
    else:
        mcap_file.write_bytes(data[:100] + bytes(range(256)) * 8 + data[2148:])
    with pytest.raises(BagError, match=r"bag: cannot (open|read) the bag, it is truncated or") \
            as error:
        bags.read_demonstrations(folder)
    assert isinstance(error.value.__cause__, bags.BAG_READ_ERRORS)  # the cause is kept


@pytest.mark.parametrize("seed", range(6))
def test_randomly_damaged_bags_are_bag_errors(tmp_path: Path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    folder = tmp_path / "bag"
    write_joint_bag(folder, n=300)
    mcap_file = next(folder.glob("*.mcap"))
    data = bytearray(mcap_file.read_bytes())
    if seed % 2:
        data = data[: int(rng.integers(1, len(data) - 1))]
    else:
        index = rng.integers(0, len(data), size=40)
        data_array = np.frombuffer(bytes(data), dtype=np.uint8).copy()
        data_array[index] = rng.integers(0, 256, size=40)
        data = bytearray(data_array.tobytes())
    mcap_file.write_bytes(bytes(data))
    try:
        bags.read_demonstrations(folder)
    except LfdError:
        pass  # a BagError naming the bag (or a typed error about what is left of it)


def test_a_bug_while_reading_is_not_reported_as_a_corrupt_bag(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "bag"
    write_joint_bag(folder, n=50)

    def broken(*args: object, **kwargs: object) -> None:
        raise AssertionError("a bug, not a bad bag")

    monkeypatch.setattr(bags, "_recording", broken)
    with pytest.raises(AssertionError, match="a bug"):
        bags.read_demonstrations(folder)


def test_topic_not_in_bag_lists_the_topics(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    write_joint_bag(path)
    with pytest.raises(TopicNotFoundError) as error:
        bags.read_demonstrations(path, "/pose")
    assert "topic '/pose' is not in the bag" in str(error.value)
    assert "/joint_states (sensor_msgs/msg/JointState)" in str(error.value)


def test_unreadable_message_type(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with bags.BagWriter(path) as bag:
        msg = bag.types["std_msgs/msg/String"](data="hello")
        bag.write("/chatter", "std_msgs/msg/String", msg, 1.0)
    with pytest.raises(UnsupportedMessageTypeError, match="/chatter has type std_msgs/msg/String"):
        bags.read_demonstrations(path, "/chatter")


def test_missing_joint_names_the_joint_and_the_available_ones(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    write_joint_bag(path)
    with pytest.raises(MissingNameError) as error:
        bags.read_demonstrations(path, joints=["j1", "elbow"])
    message = str(error.value)
    assert "elbow" in message and "/joint_states" in message and "j2" in message


def test_missing_frame_and_missing_frames(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    write_tf_bag(path)
    with pytest.raises(MissingNameError, match="frame 'tool0' is not in the TF tree"):
        bags.read_demonstrations(path, "/tf", parent_frame="world", child_frame="tool0")
    with pytest.raises(MissingNameError, match="needs a parent and a child frame"):
        bags.read_demonstrations(path, "/tf")


def test_nan_sample_names_demonstration_and_sample(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with bags.BagWriter(path) as bag:
        for i in range(10):
            value = np.nan if i == 6 else float(i)
            bag.write("/joint_states", conv.JOINT_STATE,
                      conv.make_joint_state(bag.types, 1 + i / 10, ["a"], [value]), 1 + i / 10)
    with pytest.raises(DemonstrationError, match=r"demonstration 0 .*NaN or inf value at sample 6"):
        bags.read_demonstrations(path)


def test_a_joint_named_twice_in_a_bag_is_refused_like_a_live_message(tmp_path: Path) -> None:
    """The bag reader and the nodes share one selector (lfd_ros.data.joint_selector): a
    recorded JointState that names a joint twice is refused, not read at its first value."""
    path = tmp_path / "bag"
    with bags.BagWriter(path) as bag:
        for i in range(10):
            t = 1 + i / 10
            bag.write("/joint_states", conv.JOINT_STATE, conv.make_joint_state(
                bag.types, t, ["a", "b", "a"], [-3.0, float(i), float(i)]), t)
    with pytest.raises(InputError, match=r"/joint_states.*name\[2\].*'a' is named twice"):
        bags.read_demonstrations(path, joints=["a", "b"])


def test_too_few_samples_and_empty_topic(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with bags.BagWriter(path) as bag:
        bag.write("/joint_states", conv.JOINT_STATE,
                  conv.make_joint_state(bag.types, 1.0, ["a"], [0.0]), 1.0)
    with pytest.raises(DemonstrationError, match="too few samples"):
        bags.read_demonstrations(path, min_samples=1)
    with pytest.raises(DemonstrationError, match="no demonstration found"):
        bags.read_demonstrations(path)  # the single sample is dropped as too short


def test_bag_writer_refuses_to_overwrite(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    write_joint_bag(path, n=3)
    with pytest.raises(BagError, match="already exists"):
        bags.BagWriter(path)
    write_joint_bag_again = bags.BagWriter(path, overwrite=True)
    assert not path.exists() and write_joint_bag_again.path == path


def test_bag_info_counts_and_rates(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    write_joint_bag(path, n=51)
    info = bags.bag_info(path)
    topic = info.topic("/joint_states")
    assert topic.count == 51
    assert topic.rate_hz == pytest.approx(RATE)
    assert info.duration == pytest.approx(1.0)
    with pytest.raises(TopicNotFoundError, match="/joint_states"):
        info.topic("/nope")
