"""Every bag lfd_ros writes decodes with the reference MCAP reader.

The reference reader is ``mcap`` with ``mcap-ros2-support`` (``mcap.reader.make_reader`` with
``mcap_ros2.decoder.DecoderFactory``): the implementation Foxglove and ``ros2 bag`` share,
independent of ``rosbags``, which writes and reads the bags inside lfd_ros. Decoded content
must equal what was written: topics, message types, every field, log times and counts.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from lfd_ros.cli import main
from lfd_ros.data import bags, example_bags
from lfd_ros.data import conversions as conv

BUNDLED = Path(__file__).resolve().parents[1] / "bags"
#: Topics and types of the bundled bags, as the README documents them.
BUNDLED_TOPICS = {
    "planar_c_shape": {"/stylus/point": conv.POINT_STAMPED, "/demonstration_active": conv.BOOL},
    "planar_s_shape": {"/stylus/point": conv.POINT_STAMPED, "/demonstration_active": conv.BOOL},
    "reach_3d": {"/end_effector/pose": conv.POSE_STAMPED, "/tf": conv.TF_MESSAGE,
                 "/tf_static": conv.TF_MESSAGE, "/demonstration_active": conv.BOOL},
    "arm_7dof": {"/joint_states": conv.JOINT_STATE, "/demonstration_active": conv.BOOL},
    "reach_7dof": {"/joint_states": conv.JOINT_STATE, "/demonstration_active": conv.BOOL},
}


class Record(NamedTuple):
    """One message of a bag, decoder-independent."""

    topic: str
    msgtype: str
    log_time_ns: int
    content: Any


class ReferenceBag(NamedTuple):
    """What the reference reader finds in a rosbag2 folder's .mcap file."""

    profile: str
    records: list[Record]
    channel_counts: dict[str, int]  # topic → count from the file's summary statistics
    message_encodings: set[str]
    schema_encodings: set[str]


def plain(value: Any) -> Any:
    """A message as nested dicts (with a ``_type`` short type name), lists and scalars.

    Works for ``rosbags`` messages (dataclasses, numpy arrays) and messages decoded by
    ``mcap_ros2`` (classes with ``__slots__``, lists), so the two can be compared with ``==``.

    Parameters
    ----------
    value : Any
        A message, a field value or a sequence of either.

    Returns
    -------
    Any
        The same content built from dict, list, str, bool, int and float.
    """
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, str | bytes | bool | int | float):
        return value
    if isinstance(value, list | tuple):
        return [plain(item) for item in value]
    if dataclasses.is_dataclass(value):
        fields = [f.name for f in dataclasses.fields(value) if not f.name.startswith("__")]
        name = value.__msgtype__.rsplit("/", 1)[-1]
    else:
        fields = list(type(value).__slots__)
        name = type(value).__name__
    return {"_type": name, **{field: plain(getattr(value, field)) for field in fields}}


def read_reference(folder: Path) -> ReferenceBag:
    """Decode the single .mcap file of a rosbag2 folder with the reference reader.

    Parameters
    ----------
    folder : Path
        rosbag2 folder holding ``metadata.yaml`` and one ``.mcap`` file.

    Returns
    -------
    ReferenceBag
        The header profile, every message in file order and the summary's counts.
    """
    (file,) = sorted(folder.glob("*.mcap"))
    with file.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        profile = reader.get_header().profile
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, f"{file}: no summary"
        channel_counts = {
            summary.channels[channel_id].topic: count
            for channel_id, count in summary.statistics.channel_message_counts.items()
        }
        records = [
            Record(channel.topic, schema.name, message.log_time, plain(decoded))
            for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=False
            )
        ]
        assert summary.statistics.message_count == len(records)
        return ReferenceBag(
            profile,
            records,
            channel_counts,
            {channel.message_encoding for channel in summary.channels.values()},
            {schema.encoding for schema in summary.schemas.values()},
        )


def by_topic(records: list[Record]) -> dict[str, list[Record]]:
    """Records grouped by topic, each group in its original order."""
    groups: dict[str, list[Record]] = {}
    for record in records:
        groups.setdefault(record.topic, []).append(record)
    return groups


def assert_same_records(decoded: list[Record], expected: list[Record], where: str) -> None:
    """Per topic, the same records in the same order; names the first difference."""
    decoded_topics, expected_topics = by_topic(decoded), by_topic(expected)
    assert sorted(decoded_topics) == sorted(expected_topics), where
    for topic, wanted in expected_topics.items():
        got = decoded_topics[topic]
        assert len(got) == len(wanted), f"{where} {topic}: {len(got)} != {len(wanted)} messages"
        for index, (a, b) in enumerate(zip(got, wanted)):
            assert a == b, f"{where} {topic} message {index}: {a} != {b}"


def assert_counts_match_metadata(folder: Path, reference: ReferenceBag) -> None:
    """metadata.yaml, the mcap summary and the decoded messages agree on topics, types and
    counts."""
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    listed = {
        t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
        for t in info["topics_with_message_count"]
    }
    decoded_counts = Counter(record.topic for record in reference.records)
    decoded_types = {record.topic: record.msgtype for record in reference.records}
    assert listed == {topic: (decoded_types[topic], n) for topic, n in decoded_counts.items()}
    assert reference.channel_counts == dict(decoded_counts)
    assert info["message_count"] == len(reference.records)
    times = [record.log_time_ns for record in reference.records]
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(times)
    assert info["duration"]["nanoseconds"] == max(times) - min(times)


# --------------------------------------------------------------------------- BagWriter


@pytest.mark.parametrize("version", [9, 8])
def test_bag_writer_messages_decode_with_the_reference_reader(tmp_path: Path,
                                                              version: int) -> None:
    path = tmp_path / "recording"
    pose = [0.1, -0.2, 0.3, 0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8)]
    twist = [0.01, -0.02, 0.03, 0.1, -0.2, 0.3]
    joints = ["panda_joint1", "panda_joint2", "panda_joint3"]
    written: list[Record] = []
    with bags.BagWriter(path, version=version) as bag:  # type: ignore[arg-type]
        t = bag.types
        base_to_tool = conv.make_transform_stamped(t, 3.25, "base_link", "tool0", pose)
        world_to_base = conv.make_transform_stamped(t, 3.25, "world", "base_link",
                                                    example_bags.WORLD_TO_BASE)
        messages = [  # topic, type, message, receive time in s
            ("/demonstration_active", conv.BOOL, conv.make_bool(t, True), 1.0),
            ("/end_effector/pose", conv.POSE_STAMPED,
             conv.make_pose_stamped(t, 1.000000001, "base_link", pose), 1.0005),
            ("/servo_node/delta_twist_cmds", conv.TWIST_STAMPED,
             conv.make_twist_stamped(t, 1.5, "tool0", twist), 1.5),
            ("/joint_states", conv.JOINT_STATE,
             conv.make_joint_state(t, 2.0, joints, [0.1, -0.7, 2.5], [0.0, 1e-9, -3.0],
                                   [1.0, 2.0, 3.0]), 2.000001),
            ("/forward_velocity_controller/commands", conv.FLOAT64_MULTI_ARRAY,
             conv.make_multi_array(t, [0.5, -1.25, 3e-7], label="joints"), 2.5),
            ("/tf", conv.TF_MESSAGE, conv.make_tf_message(t, [world_to_base, base_to_tool]), 3.25),
            ("/demonstration_active", conv.BOOL, conv.make_bool(t, False), 4.0),
        ]
        for topic, msgtype, msg, seconds in messages:
            bag.write(topic, msgtype, msg, seconds)
            written.append(Record(topic, msgtype, round(seconds * 1e9), plain(msg)))

    reference = read_reference(path)
    assert reference.profile == "ros2"
    assert reference.message_encodings == {"cdr"}
    assert reference.schema_encodings == {"ros2msg"}
    assert_same_records(reference.records, written, str(path))
    assert_counts_match_metadata(path, reference)
    assert yaml.safe_load((path / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]["version"] == version

    # The same values spelled out, so a fault shared by plain() and the writer shows too.
    records = by_topic(reference.records)
    assert [r.log_time_ns for r in records["/demonstration_active"]] == [10**9, 4 * 10**9]
    assert [r.content["data"] for r in records["/demonstration_active"]] == [True, False]
    (pose_record,) = records["/end_effector/pose"]
    assert pose_record.msgtype == "geometry_msgs/msg/PoseStamped"
    assert pose_record.log_time_ns == 1_000_500_000
    header = pose_record.content["header"]
    assert (header["stamp"]["sec"], header["stamp"]["nanosec"]) == (1, 1)
    assert header["frame_id"] == "base_link"
    position, orientation = (pose_record.content["pose"][k] for k in ("position", "orientation"))
    assert [position[k] for k in "xyz"] + [orientation[k] for k in "xyzw"] == pose
    (twist_record,) = records["/servo_node/delta_twist_cmds"]
    body = twist_record.content["twist"]
    assert [body["linear"][k] for k in "xyz"] + [body["angular"][k] for k in "xyz"] == twist
    assert twist_record.content["header"]["frame_id"] == "tool0"
    (joint_record,) = records["/joint_states"]
    assert joint_record.log_time_ns == 2_000_001_000
    assert joint_record.content["name"] == joints
    assert joint_record.content["position"] == [0.1, -0.7, 2.5]
    assert joint_record.content["velocity"] == [0.0, 1e-9, -3.0]
    assert joint_record.content["effort"] == [1.0, 2.0, 3.0]
    (command_record,) = records["/forward_velocity_controller/commands"]
    assert command_record.content["data"] == [0.5, -1.25, 3e-7]
    assert command_record.content["layout"]["dim"] == [
        {"_type": "MultiArrayDimension", "label": "joints", "size": 3, "stride": 3}
    ]
    (tf_record,) = records["/tf"]
    transforms = tf_record.content["transforms"]
    assert [(tr["header"]["frame_id"], tr["child_frame_id"]) for tr in transforms] == [
        ("world", "base_link"), ("base_link", "tool0")]
    rotation = transforms[1]["transform"]["rotation"]
    assert [rotation[k] for k in "xyzw"] == pose[3:]
    assert transforms[0]["transform"]["translation"]["z"] == 0.2
    assert (transforms[0]["header"]["stamp"]["sec"],
            transforms[0]["header"]["stamp"]["nanosec"]) == (3, 250_000_000)


# --------------------------------------------------------------------------- example bags


def test_generated_bags_decode_with_the_reference_reader(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """``lfd generate-bags``: every message written, as the reference reader decodes it."""
    written: dict[Path, list[Record]] = {}
    original_write = bags.BagWriter.write

    def recording_write(self: bags.BagWriter, topic: str, msgtype: str, msg: Any,
                        seconds: float) -> None:
        original_write(self, topic, msgtype, msg, seconds)
        written.setdefault(self.path, []).append(
            Record(topic, msgtype, round(seconds * 1e9), plain(msg)))

    monkeypatch.setattr(bags.BagWriter, "write", recording_write)
    assert main(["generate-bags", "-o", str(tmp_path), "--seed", "7"]) == 0
    assert sorted(written) == sorted(tmp_path / e.name for e in example_bags.EXAMPLES)
    for path, expected in written.items():
        reference = read_reference(path)
        assert reference.profile == "ros2"
        assert reference.message_encodings == {"cdr"}
        assert {r.topic: r.msgtype for r in reference.records} == BUNDLED_TOPICS[path.name]
        assert_same_records(reference.records, expected, str(path))
        assert_counts_match_metadata(path, reference)


def rosbags_records(folder: Path) -> list[Record]:
    """Every message of a bag as lfd_ros's own reader (rosbags) deserialises it."""
    with bags.open_bag(folder) as reader:
        return [
            Record(connection.topic, connection.msgtype, timestamp,
                   plain(reader.deserialize(data, connection.msgtype)))
            for connection, timestamp, data in reader.messages()
        ]


@pytest.mark.parametrize("example", example_bags.EXAMPLES, ids=lambda e: e.name)
def test_bundled_bags_decode_with_the_reference_reader(example: example_bags.ExampleBag) -> None:
    """bags/: the reference reader and rosbags decode the same messages, as documented."""
    folder = BUNDLED / example.name
    reference = read_reference(folder)
    assert reference.profile == "ros2"
    assert reference.message_encodings == {"cdr"}
    assert {r.topic: r.msgtype for r in reference.records} == BUNDLED_TOPICS[example.name]
    assert_same_records(reference.records, rosbags_records(folder), str(folder))
    assert_counts_match_metadata(folder, reference)
    markers = [r.content["data"] for r in reference.records if r.topic == "/demonstration_active"]
    count = len(example.read(BUNDLED))
    assert markers == [True, False] * count  # one start and one stop per demonstration
