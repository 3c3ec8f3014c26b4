"""teleop_mapping's recorder loses nothing (issue 19, item 4): every state message published
while recording is in the bag, a stop, SIGINT or SIGTERM at any moment ends with a complete
bag at its final path and a log line naming it with its per-topic counts, and a bag cut off
mid-write (SIGKILL, power loss) is read up to its last complete chunk by ``lfd inspect``,
``lfd fit`` and the learner, with a warning.

The arms are a separate process (``test/sequenced_arms.py``) numbering each JointState in
its ``header.frame_id`` and logging the wall-clock time around each ``publish``;
teleop_mapping runs as its executable, as users start it. Behaviour is asserted by
conditions and by comparing sets of sequence numbers, never by timing.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NamedTuple

import pytest
from node_processes import ROOT, start, stop
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from test_generator_inbound import Rosout

from lfd_ros.cli import main
from lfd_ros.data import bags
from lfd_ros.data.mcap_recovery import recover_mcap
from lfd_ros.nodes.harness import RosHarness, unique_domain_id
from lfd_ros.nodes.learner import LearnerNode
from lfd_ros.nodes.qos import MODEL_QOS

MASTER, SLAVE = "/master/joint_states", "/slave/joint_states"
MARKER = "/demonstration_active"
COMMAND_TOPIC = "/slave/forward_velocity_controller/commands"
MASTER_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
RATE_HZ = 200.0
RECORD_SECONDS = 20.0
WRITTEN = re.compile(r"recording written to (\S+): (\d+) messages \(([^)]*)\)")


class Published(NamedTuple):
    """One message the arms published: wall-clock ns just before and after ``publish``."""

    before: int
    after: int


class Window(NamedTuple):
    """One recording as the client saw it (wall-clock ns around the two service calls)."""

    path: Path
    start_sent: int
    start_answered: int
    stop_sent: int
    stop_answered: int


class Session(NamedTuple):
    """The arms and teleop_mapping, after they ended."""

    windows: list[Window]
    published: dict[str, dict[int, Published]]
    teleop_status: int
    teleop_output: str


def read_published(log: Path) -> dict[str, dict[int, Published]]:
    """The arms' log: per topic, sequence number → publish times."""
    published: dict[str, dict[int, Published]] = {MASTER: {}, SLAVE: {}}
    for line in log.read_text().splitlines():
        topic, seq, before, after = line.split()
        published[topic][int(seq)] = Published(int(before), int(after))
    return published


def recorded(path: Path) -> tuple[dict[str, list[int]], list[tuple[int, bool]]]:
    """Per state topic the sequence numbers in the bag (bag order), and the markers."""
    sequences: dict[str, list[int]] = {MASTER: [], SLAVE: []}
    markers = []
    bag, = bags.find_bags(path)  # a cut bag's folder has no metadata.yaml: its .mcap
    with bags.open_bag(bag) as reader:
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic in sequences:
                sequences[connection.topic].append(int(msg.header.frame_id))
                # stamped with its arrival, in its header as in its bag time
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == timestamp
            elif connection.topic == MARKER:
                markers.append((timestamp, bool(msg.data)))
    return sequences, sorted(markers)


def logged_counts(output: str, path: Path) -> dict[str, int]:
    """The per-topic counts of the log line that says ``path`` was written."""
    for match in WRITTEN.finditer(output):
        if Path(match.group(1)) == path:
            counts = dict(item.rsplit(" ", 1) for item in match.group(3).split(", "))
            assert sum(map(int, counts.values())) == int(match.group(2))
            return {topic: int(count) for topic, count in counts.items()}
    raise AssertionError(f"no 'recording written to {path}' line in:\n{output}")


def record_start(harness: RosHarness, client: Any) -> tuple[int, Any]:
    """``~/record/start`` until it succeeds (it refuses while the recorder's subscriptions
    are still being matched): the last request's time (ns) and its answer."""
    deadline = time.monotonic() + 60.0
    while True:
        sent = time.time_ns()
        started = harness.call(client, Trigger, "/teleop_mapping/record/start")
        assert started is not None, "~/record/start was not answered"
        if started.success or time.monotonic() > deadline:
            assert started.success, started
            return sent, started
        assert started.message.startswith("not ready"), started
        harness.spin_for(0.2)


def record(tmp_path: Path, seconds: list[float], end: signal.Signals,
           end_after_stop: bool) -> Session:
    """Recordings of ``seconds`` each; ``end`` is sent to teleop_mapping 0.025 s after the
    last stop answered (``end_after_stop``) or during the last recording instead of its
    stop."""
    log = tmp_path / "published.txt"
    with unique_domain_id() as domain_id:
        harness = RosHarness(domain_id=domain_id)
        client = harness.node("record_client")
        commands: list[int] = []
        client.create_subscription(Float64MultiArray, COMMAND_TOPIC,
                                   lambda msg: commands.append(1), 10)
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
        env.pop("FASTDDS_BUILTIN_TRANSPORTS", None)  # the nodes' default, as start() does
        arms = subprocess.Popen([sys.executable, str(ROOT / "test" / "sequenced_arms.py"),
                                 str(log), str(RATE_HZ)], cwd=ROOT, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        teleop = start("teleop_mapping", "--params-file", "config/teleop_mapping.yaml",
                       "-p", "start_enabled:=true",
                       "-p", f"record_directory:={tmp_path / 'demos'}", domain_id=domain_id)
        # Its output is read as it comes: a full pipe would block the node in a log call.
        output: list[bytes] = []
        reader = threading.Thread(target=lambda: output.append(teleop.stdout.read()),  # type: ignore[union-attr]
                                  daemon=True)
        reader.start()
        windows = []
        try:
            assert harness.spin_until(lambda: len(commands) > 100, timeout=120), \
                "teleop_mapping never commanded the slave"
            harness.spin_for(1.0)  # the recorder's subscriptions matched like the loop's
            for number, duration in enumerate(seconds):
                last = number == len(seconds) - 1
                start_sent, started = record_start(harness, client)
                start_answered = time.time_ns()
                harness.spin_for(duration)
                if last and not end_after_stop:
                    teleop.send_signal(end)
                    windows.append(Window(Path(started.message), start_sent, start_answered,
                                          time.time_ns(), time.time_ns()))
                    break
                stop_sent = time.time_ns()
                stopped = harness.call(client, Trigger, "/teleop_mapping/record/stop")
                stop_answered = time.time_ns()
                if last:
                    time.sleep(0.025)
                    teleop.send_signal(end)
                assert stopped is not None and stopped.success, stopped
                assert stopped.message == started.message
                windows.append(Window(Path(started.message), start_sent, start_answered,
                                      stop_sent, stop_answered))
            status = teleop.wait(timeout=120)
        finally:
            harness.shutdown()
            stop([teleop, arms])
            reader.join(timeout=30)
            teleop_output = b"".join(output).decode()
            print(teleop_output)  # shown by pytest when the test fails
    return Session(windows, read_published(log), status, teleop_output)


def check_nothing_lost(session: Session, window: Window, stopped: bool) -> None:
    """The bag at ``window.path`` is complete and holds exactly the state messages
    published while it recorded."""
    path = window.path
    assert (path / "metadata.yaml").exists(), sorted(path.parent.rglob("*"))
    assert not (path.parent / ".writing" / path.name).exists()
    sequences, markers = recorded(path)
    assert [value for _, value in markers] == [True, False], markers
    (true_ns, _), (false_ns, _) = markers
    info = bags.bag_info(path)
    assert logged_counts(session.teleop_output, path) == {t.name: t.count for t in info.topics}
    for topic in (MASTER, SLAVE):
        published = session.published[topic]
        seqs = sequences[topic]
        assert len(seqs) == len(set(seqs)), f"{topic}: duplicates"
        in_bag = set(seqs)
        # between the markers (the recorder's start and stop) by the publish times, leaving
        # out only a message whose publish call straddles a marker
        inside = {s for s, p in published.items() if true_ns <= p.before and p.after <= false_ns}
        outside = {s for s, p in published.items() if p.after < true_ns or p.before > false_ns}
        lost = sorted(inside - in_bag)
        assert not lost, (f"{topic}: {len(lost)} of {len(inside)} lost, {lost[:3]}…{lost[-3:]}; "
                          f"markers {true_ns} {false_ns}, published {published[lost[0]]}; "
                          f"bag {min(seqs)}–{max(seqs)}")
        assert not in_bag & outside, f"{topic}: {sorted(in_bag & outside)[:5]} not recorded"
        assert in_bag == set(range(min(seqs), max(seqs) + 1)), f"{topic}: a gap"
        # and by the client's calls: all published between the answers (up to the stop
        # request) are in; nothing published before the start request or after the stop
        # answer is
        answered = {s for s, p in published.items()
                    if window.start_answered <= p.before and p.after <= window.stop_sent}
        assert answered <= in_bag, f"{topic}: {len(answered - in_bag)} lost"
        if stopped:
            assert all(window.start_sent <= published[s].after
                       and published[s].before <= window.stop_answered for s in in_bag)
        assert len(answered) > 0.9 * RATE_HZ * (window.stop_sent - window.start_answered) * 1e-9


def test_three_recordings_of_20_s_at_200_hz_lose_nothing_and_a_sigint_after_the_stop_waits(
        tmp_path: Path) -> None:
    session = record(tmp_path, [RECORD_SECONDS] * 3, signal.SIGINT, end_after_stop=True)
    assert session.teleop_status == 0, session.teleop_output
    assert "Traceback" not in session.teleop_output, session.teleop_output
    assert len(session.windows) == 3
    for window in session.windows:
        check_nothing_lost(session, window, stopped=True)


# --------------------------------------------------------------------------- SIGTERM, cut bags


@pytest.fixture(scope="module")
def sigterm_session(tmp_path_factory: pytest.TempPathFactory) -> Session:
    """A recording of 4 s ended by SIGTERM (no ~/record/stop)."""
    return record(tmp_path_factory.mktemp("sigterm"), [4.0], signal.SIGTERM,
                  end_after_stop=False)


def test_sigterm_during_a_recording_leaves_a_complete_bag_and_a_log_line(
        sigterm_session: Session) -> None:
    assert sigterm_session.teleop_status == 0, sigterm_session.teleop_output
    window, = sigterm_session.windows
    assert "recording stopped by the shutdown" in sigterm_session.teleop_output
    check_nothing_lost(sigterm_session, window, stopped=False)


@pytest.fixture(scope="module")
def cut_bags(sigterm_session: Session, tmp_path_factory: pytest.TempPathFactory
             ) -> Iterator[list[tuple[Path, int]]]:
    """The SIGTERM recording's mcap cut at 30, 60 and 90 % and 1 byte short, each as a
    folder like the recorder's ``.writing/<name>``; with the cut offsets."""
    window, = sigterm_session.windows
    mcap, = window.path.glob("*.mcap")
    data = mcap.read_bytes()
    cuts = []
    for offset in (int(len(data) * 0.3), int(len(data) * 0.6), int(len(data) * 0.9),
                   len(data) - 1):
        folder = tmp_path_factory.mktemp("cut") / ".writing" / f"cut_{offset}"
        folder.mkdir(parents=True)
        (folder / f"cut_{offset}.mcap").write_bytes(data[:offset])
        cuts.append((folder, offset))
    yield cuts


def test_a_cut_bag_is_read_up_to_its_last_chunk_with_a_warning(
        sigterm_session: Session, cut_bags: list[tuple[Path, int]]) -> None:
    window, = sigterm_session.windows
    whole, _ = recorded(window.path)
    recovered_counts = []
    for folder, offset in cut_bags:
        with pytest.warns(bags.TruncatedBagWarning, match="recovered") as caught:
            sequences, _ = recorded(folder)
        message = str(caught[0].message)
        mcap, = folder.glob("*.mcap")
        recovery = recover_mcap(mcap)
        assert f"recovered {len(recovery.messages)} messages" in message
        for topic in (MASTER, SLAVE):  # a prefix of what the whole bag holds, in order
            assert sequences[topic] == whole[topic][:len(sequences[topic])], (topic, offset)
        recovered_counts.append(len(sequences[MASTER]))
    assert recovered_counts == sorted(recovered_counts)
    assert 0 < recovered_counts[0] < len(whole[MASTER])
    assert recovered_counts[-1] == len(whole[MASTER])  # only the footer was cut


def test_lfd_inspect_and_fit_read_a_cut_bag_and_print_the_warning(
        cut_bags: list[tuple[Path, int]], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    folder, _ = cut_bags[1]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the CLI turns it into its line, nothing escapes
        assert main(["inspect", str(folder)]) == 0
    out, err = capsys.readouterr()
    assert MASTER in out
    assert err.count("lfd: warning:") == 1 and "truncated bag" in err, err
    assert re.search(r"recovered \d+ messages on \d+ topics", err), err
    model = tmp_path / "model.json"
    assert main(["fit", str(folder), "--topic", MASTER, "--joints", *MASTER_JOINTS,
                 "--split", "none", "--model", "dmp", "-o", str(model)]) == 0
    _, err = capsys.readouterr()
    assert "lfd: warning:" in err and model.exists()


def test_the_learner_fits_from_a_cut_bag(cut_bags: list[tuple[Path, int]],
                                         ros: RosHarness) -> None:
    folder, _ = cut_bags[0]
    log = Rosout(ros, "learner")
    learner = ros.add(LearnerNode, parameter_overrides=[
        Parameter("bag_paths", value=[str(folder)]), Parameter("topic", value=MASTER),
        Parameter("joints", value=MASTER_JOINTS), Parameter("split", value="none"),
        Parameter("model_type", value="dmp")])
    received: list[String] = []
    ros.node("model_listener").create_subscription(String, "/learner/model",
                                                   received.append, MODEL_QOS)
    assert ros.spin_until(lambda: bool(received) and not learner.busy, 120)
    # the recovery is said on the learner's log, naming the bag and what was recovered
    assert ros.spin_until(lambda: log.matching("TruncatedBagWarning"), 10)
    warning = log.matching("TruncatedBagWarning")[0]
    assert str(folder) in warning and re.search(r"recovered \d+ messages", warning), warning
    assert learner.last_result is not None
