"""The clean-room MCAP recovery (lfd_ros/data/mcap_recovery.py) and the readers on it: a bag
cut at any byte is read up to its last complete chunk (a prefix of its messages, in order)
or refused with one clear error; a chunk whose CRC does not match ends the recovery; a
whole file is recognised as complete; ``BagWriter.flush`` puts the messages so far on the
disk as complete chunks.
"""

from __future__ import annotations

import struct
import warnings
import zlib
from pathlib import Path

import pytest
from rosbags.rosbag2.storage_mcap import zstd  # rosbags' own decompressor
from rosbags.typesys import Stores, get_typestore

from lfd_ros.data import bags
from lfd_ros.data import conversions as conv
from lfd_ros.data.mcap_recovery import MAGIC, McapMessage, recover_mcap
from lfd_ros.errors import BagError

TOPIC = "/arm/joint_states"
N = 120
FLUSH_EVERY = 20


def write_bag(folder: Path) -> Path:
    """A bag of N JointStates (position = index), flushed every FLUSH_EVERY; its .mcap."""
    with bags.BagWriter(folder) as bag:
        types = bag.types
        bag.write("/demonstration_active", conv.BOOL, conv.make_bool(types, True), 1.0)
        for i in range(N):
            msg = conv.make_joint_state(types, 1.0 + 0.01 * i, ["j"], [float(i)])
            bag.write(TOPIC, conv.JOINT_STATE, msg, 1.0 + 0.01 * i)
            if i % FLUSH_EVERY == FLUSH_EVERY - 1:
                bag.flush()
    mcap, = folder.glob("*.mcap")
    return mcap


@pytest.fixture(scope="module")
def whole(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bag(tmp_path_factory.mktemp("whole") / "bag")


def positions(recovered_messages: list[McapMessage]) -> list[float]:
    """The first position of each JointState message, decoded from its CDR bytes."""
    store = get_typestore(Stores.ROS2_JAZZY)
    return [float(store.deserialize_cdr(m.data, conv.JOINT_STATE).position[0])
            for m in recovered_messages]


def test_a_whole_file_is_complete_with_every_message(whole: Path) -> None:
    recovered = recover_mcap(whole)
    assert recovered.complete and recovered.lost == ""
    assert recovered.counts() == {"/demonstration_active": 1, TOPIC: N}
    assert recovered.chunks == N // FLUSH_EVERY


def test_flush_writes_complete_chunks_while_the_bag_is_open(tmp_path: Path) -> None:
    with bags.BagWriter(tmp_path / "open") as bag:
        for i in range(30):
            bag.write(TOPIC, conv.JOINT_STATE,
                      conv.make_joint_state(bag.types, float(i), ["j"], [float(i)]), float(i))
        bag.flush()
        mcap, = (tmp_path / "open").glob("*.mcap")
        recovered = recover_mcap(mcap)  # read while the writer is still open
        assert not recovered.complete
        assert recovered.counts() == {TOPIC: 30}


def test_a_cut_at_any_offset_recovers_a_prefix_or_is_refused(whole: Path,
                                                             tmp_path: Path) -> None:
    data = whole.read_bytes()
    seen = set()
    for offset in [*range(0, len(data), len(data) // 30), len(data) - 1]:
        cut = tmp_path / f"cut_{offset}.mcap"
        cut.write_bytes(data[:offset])
        try:
            recovered = recover_mcap(cut)
        except ValueError as err:  # not even the magic and header
            assert offset < 64 and str(cut) in str(err)
            continue
        values = positions([m for m in recovered.messages
                            if recovered.channels[m.channel_id].topic == TOPIC])
        assert values == [float(i) for i in range(len(values))], offset
        assert len(values) % FLUSH_EVERY == 0  # whole chunks only
        seen.add(len(values))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                demos = bags.read_demonstrations(cut, TOPIC, split="none", min_samples=1)
            except BagError as err:
                assert not values and "before its first complete chunk" in str(err)
                continue
        assert demos[0].positions.shape[0] == len(values)
        assert any(issubclass(w.category, bags.TruncatedBagWarning)
                   and f"recovered {len(recovered.messages)} messages" in str(w.message)
                   for w in caught)
    assert seen == set(range(0, N + 1, FLUSH_EVERY))


def test_a_chunk_with_a_wrong_crc_ends_the_recovery(whole: Path, tmp_path: Path) -> None:
    data = bytearray(whole.read_bytes())
    at = len(MAGIC)
    chunks = []
    while at + 9 <= len(data):  # the offsets of the top-level chunk records
        opcode, length = data[at], struct.unpack_from("<Q", data, at + 1)[0]
        if opcode == 0x06:
            chunks.append(at)
        if opcode == 0x0F:
            break
        at += 9 + length
    third = chunks[2] + 9
    size = struct.unpack_from("<Q", data, third + 16)[0]
    compression_length = struct.unpack_from("<I", data, third + 28)[0]
    records_at = third + 32 + compression_length + 8
    compressed = bytes(data[records_at:records_at + struct.unpack_from(
        "<Q", data, third + 32 + compression_length)[0]])
    raw = zstd.decompress(compressed)
    assert len(raw) == size
    struct.pack_into("<I", data, third + 24, (zlib.crc32(raw) + 1) & 0xFFFFFFFF)
    broken = tmp_path / "crc.mcap"
    broken.write_bytes(bytes(data[:chunks[4]]))  # cut as well: no summary to lean on
    recovered = recover_mcap(broken)
    assert recovered.chunks == 2 and "CRC" in recovered.lost
    assert recovered.counts()[TOPIC] == 2 * FLUSH_EVERY
