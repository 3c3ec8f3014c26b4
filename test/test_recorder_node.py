"""The ``recorder`` node (issue 22, item 1): start / stop by service or by a Bool trigger
into one bag per demonstration, marked on ``/demonstration_active``, each announced on
``~/recorded``; a start before a required topic was heard is refused; the learner refits
on the announced bags. Launch-free (:mod:`lfd_ros.nodes.harness`); every wait is on a
condition, nothing asserts timing."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from lfd_ros.data import bags
from lfd_ros.models.serialization import model_from_json
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.learner import LearnerNode
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.nodes.recorder import RECORDED_QOS, RecorderNode
from lfd_ros.nodes.teleop_recorder import DemonstrationRecorder, RecordedTopic

JS = "/joint_states"
MARKER = "/demonstration_active"
RATE_HZ = 300.0
P = Parameter
#: As a pedal or a GUI button would publish: reliable, depth 10.
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class Arm:
    """A JointState publisher (a timer at ``rate_hz``): each message numbered in its
    ``header.frame_id``, with the wall-clock ns just before and after its ``publish``."""

    def __init__(self, ros: RosHarness, topic: str = JS, rate_hz: float = RATE_HZ,
                 publishing: bool = True) -> None:
        self.node = ros.node("arm")
        self.publisher = self.node.create_publisher(JointState, topic, RELIABLE)
        self.times: list[tuple[int, int]] = []
        self.publishing = publishing
        self.node.create_timer(1.0 / rate_hz, self.publish)

    def publish(self) -> None:
        if not self.publishing:
            return
        t = time.monotonic()
        msg = JointState(name=["j1", "j2"], position=[math.sin(t), math.cos(t)])
        msg.header.frame_id = str(len(self.times))
        before = time.time_ns()
        self.publisher.publish(msg)
        self.times.append((before, time.time_ns()))


def recorder(ros: RosHarness, tmp_path: Path, *parameters: Parameter) -> RecorderNode:
    return ros.add(RecorderNode, parameter_overrides=[
        P("record_directory", value=str(tmp_path / "demos")), *parameters])


def start_when_ready(ros: RosHarness, client: Any) -> Any:
    """``~/start`` until it succeeds (refused "not ready" while the recorder's
    subscriptions are being matched)."""
    deadline = time.monotonic() + 60.0
    while True:
        started = ros.call(client, Trigger, "/recorder/start")
        assert started is not None, "~/start was not answered"
        if started.success or time.monotonic() > deadline:
            assert started.success, started
            return started
        assert started.message.startswith("not ready"), started
        ros.spin_for(0.2)


def read_bag(path: Path) -> tuple[dict[str, list[Any]], list[tuple[int, bool]]]:
    """Per topic the messages (bag order, with their bag times), and the markers."""
    messages: dict[str, list[Any]] = {}
    markers = []
    bag, = bags.find_bags(path)
    with bags.open_bag(bag) as reader:
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == MARKER:
                markers.append((timestamp, bool(msg.data)))
            else:
                messages.setdefault(connection.topic, []).append((timestamp, msg))
    return messages, sorted(markers)


def test_start_and_stop_by_service_record_exactly_the_messages_published_between(
        ros: RosHarness, tmp_path: Path) -> None:
    node = recorder(ros, tmp_path, P("topics", value=[JS]))
    client = ros.node("client")
    arm = Arm(ros)
    assert ros.spin_until(lambda: node.recorder is not None, timeout=60), node.waiting_reason
    start_sent = time.time_ns()
    started = start_when_ready(ros, client)
    start_answered = time.time_ns()
    path = Path(started.message)
    assert path.parent == tmp_path / "demos"
    first = len(arm.times)
    assert ros.spin_until(lambda: len(arm.times) >= first + 300, timeout=60)
    stopped = ros.call(client, Trigger, "/recorder/stop", timeout=60)
    assert stopped is not None and stopped.success, stopped
    assert (path / "metadata.yaml").exists()  # answered once the bag is complete
    messages, markers = read_bag(path)
    # The markers are the recorder's window: True at its start, False at its stop.
    assert [value for _, value in markers] == [True, False]
    (start_ns, _), (stop_ns, _) = markers
    assert start_sent <= start_ns <= start_answered
    numbers = [int(msg.header.frame_id) for _, msg in messages[JS]]
    assert numbers == list(range(numbers[0], numbers[-1] + 1))  # none lost, in order
    # Every message published wholly inside the window is in, none wholly outside.
    inside = {n for n, (before, after) in enumerate(arm.times)
              if before >= start_ns and after <= stop_ns}
    outside = {n for n, (before, after) in enumerate(arm.times)
               if after < start_ns or before > stop_ns}
    assert inside <= set(numbers) and not outside & set(numbers)
    assert len(inside) >= 300
    # Restamped with its arrival, header and bag time.
    assert all(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == timestamp
               for timestamp, msg in messages[JS])
    assert stopped.message == (f"{path}: {len(numbers) + 2} messages ({MARKER} 2, {JS} "
                               f"{len(numbers)})")
    demonstrations = bags.read_demonstrations(path, JS, split="marker", marker_topic=MARKER)
    assert len(demonstrations) == 1
    assert len(demonstrations[0].times) == len(numbers)
    assert node.recorded == [path]
    # A second stop: nothing to stop.
    again = ros.call(client, Trigger, "/recorder/stop")
    assert again is not None and not again.success and again.message == "not recording"


def test_the_trigger_topic_records_two_demonstrations_announced_on_recorded(
        ros: RosHarness, tmp_path: Path) -> None:
    node = recorder(ros, tmp_path, P("topics", value=[JS]))
    helper = ros.node("pedal")
    trigger = helper.create_publisher(Bool, "/recorder/trigger", RELIABLE)
    announced: list[str] = []
    helper.create_subscription(String, "/recorder/recorded",
                               lambda msg: announced.append(msg.data), RECORDED_QOS)
    arm = Arm(ros)
    assert ros.wait_for_subscribers(trigger)
    def recording() -> bool:
        return node.recorder is not None and node.recorder.recording

    for demonstration in range(2):
        # True until it starts (refused while the recorder's subscriptions are matched).
        deadline = time.monotonic() + 60.0
        while not recording():
            assert time.monotonic() < deadline, node.waiting_reason
            trigger.publish(Bool(data=True))
            ros.spin_until(recording, timeout=0.5)
        assert node.recorder is not None
        path = node.recorder.path
        trigger.publish(Bool(data=True))  # a repeat: ignored, the same recording goes on
        until = len(arm.times) + 150
        assert ros.spin_until(lambda: len(arm.times) >= until, timeout=60)  # noqa: B023
        assert recording() and node.recorder.path == path
        trigger.publish(Bool(data=False))
        trigger.publish(Bool(data=False))  # a repeat: ignored
        count = demonstration + 1
        assert ros.spin_until(lambda: len(announced) == count, timeout=60), announced  # noqa: B023
    assert len(set(announced)) == 2
    assert [str(p) for p in node.recorded] == announced
    for text in announced:
        messages, markers = read_bag(Path(text))
        assert [value for _, value in markers] == [True, False]
        assert len(messages[JS]) >= 150
        demonstrations = bags.read_demonstrations(text, JS, split="marker",
                                                  marker_topic=MARKER)
        assert len(demonstrations) == 1


def test_a_start_before_a_required_topic_was_heard_is_refused_with_the_reason(
        ros: RosHarness, tmp_path: Path) -> None:
    node = recorder(ros, tmp_path, P("topics", value=[JS]), P("required_topics", value=[JS]))
    client = ros.node("client")
    # No publisher yet: the type is unknown.
    refused = ros.call(client, Trigger, "/recorder/start")
    assert refused is not None and not refused.success
    assert refused.message.startswith("not ready") and JS in refused.message
    assert "type unknown" in refused.message
    # A publisher that has sent nothing: the type is known, no message has come.
    arm = Arm(ros, publishing=False)
    assert ros.spin_until(lambda: node.recorder is not None, timeout=60), node.waiting_reason
    assert ros.spin_until(lambda: arm.publisher.get_subscription_count() >= 1, timeout=60)
    refused = ros.call(client, Trigger, "/recorder/start")
    assert refused is not None and not refused.success
    assert refused.message.startswith(f"not ready: no message from {JS}"), refused.message
    assert "~/start" in refused.message
    assert not (tmp_path / "demos").exists() or not any((tmp_path / "demos").iterdir())
    arm.publishing = True
    started = start_when_ready(ros, client)
    assert Path(started.message).parent == tmp_path / "demos"


def test_the_learner_refits_on_a_recorded_bag_and_publishes_a_model(
        ros: RosHarness, tmp_path: Path) -> None:
    recorder(ros, tmp_path, P("topics", value=[JS]))
    learner = ros.add(LearnerNode, parameter_overrides=[
        P("refit_on_recorded", value="/recorder/recorded"),
        P("split", value="marker"), P("marker_topic", value=MARKER), P("topic", value=JS),
        P("n_weights", value=10)])
    models: list[str] = []
    client = ros.node("client")
    client.create_subscription(String, "/learner/model", lambda msg: models.append(msg.data),
                               MODEL_QOS)
    arm = Arm(ros, rate_hz=200.0)
    started = start_when_ready(ros, client)
    first = len(arm.times)
    assert ros.spin_until(lambda: len(arm.times) >= first + 300, timeout=60)
    stopped = ros.call(client, Trigger, "/recorder/stop", timeout=60)
    assert stopped is not None and stopped.success, stopped
    assert ros.spin_until(lambda: bool(models), timeout=120), "no model published"
    assert learner.get_parameter("bag_paths").value == [started.message]
    model = model_from_json(models[-1])
    assert model.n_dims == 2


def test_a_topic_not_restamped_keeps_its_stamps(ros: RosHarness, tmp_path: Path) -> None:
    """``RecordedTopic(restamp=False)`` (the recorder's TFMessage, whose CDR does not start
    with a header): recorded as published; its bag time is still its arrival."""
    parent = ros.node("parent")
    recording = DemonstrationRecorder(parent, [RecordedTopic(
        JS, JointState, "sensor_msgs/msg/JointState", restamp=False)])
    try:
        arm = Arm(ros)
        deadline = time.monotonic() + 60.0
        while True:
            try:
                path = recording.start(tmp_path, "kept")
                break
            except RuntimeError:
                assert time.monotonic() < deadline
                ros.spin_for(0.2)
        until = len(arm.times) + 60
        assert ros.spin_until(lambda: len(arm.times) >= until, timeout=60)
        recording.stop()
        assert ros.spin_until(lambda: not recording.writing, timeout=60)
    finally:
        recording.close(timeout=30.0)
    messages, _ = read_bag(path)
    assert len(messages[JS]) >= 60
    assert all(msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 0
               for _, msg in messages[JS])
