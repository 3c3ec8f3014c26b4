"""What :func:`lfd_ros.nodes.latest_message.take_latest` relies on in rclpy: a subscription
that no executor spins can be taken from (``subscription.handle.take_message``), one
message per call, the oldest first, ``None`` once the queue is empty, with the reception
time in ``info["received_timestamp"]`` (ns, system clock); raw takes give the CDR bytes.
The generator reads its robot state this way (:mod:`lfd_ros.nodes.state_input`)."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from std_msgs.msg import Int32

from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.latest_message import take_latest

TOPIC = "/latest_message_test"
#: Reliable and deep enough to hold every message of a test: "newest" is then a choice.
QUEUE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def unspun(ros: RosHarness) -> Iterator[Node]:
    """A node that no executor spins (its subscriptions' callbacks never run)."""
    node = rclpy.create_node("unspun_reader", context=ros.context)
    yield node
    node.destroy_node()


def publish_and_wait(ros: RosHarness, values: list[int]) -> None:
    """Publish ``values`` and wait until a spun subscriber has received them all (the
    unspun subscription of the same process has them by then)."""
    seen: list[int] = []
    listener = ros.node("listener")
    listener.create_subscription(Int32, TOPIC, lambda msg: seen.append(msg.data), QUEUE)
    publisher = ros.node("talker").create_publisher(Int32, TOPIC, QUEUE)
    assert ros.spin_until(lambda: publisher.get_subscription_count() >= 2, 30)
    for value in values:
        publisher.publish(Int32(data=value))
    assert ros.spin_until(lambda: seen == values, 30)


def wait_for_newest(subscription: Subscription, expected: int, raw: bool = False,
                    timeout: float = 30.0) -> tuple[object, float] | None:
    """take_latest until it returns ``expected`` (data), or None after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        taken = take_latest(subscription, raw=raw)
        if taken is not None:
            message = deserialize_message(taken[0], Int32) if raw else taken[0]
            if message.data == expected:  # type: ignore[attr-defined]
                return taken
        time.sleep(0.01)
    return None


def test_the_newest_of_several_waiting_messages_is_returned_then_none(
    ros: RosHarness, unspun: Node,
) -> None:
    calls: list[Int32] = []
    subscription = unspun.create_subscription(Int32, TOPIC, calls.append, QUEUE)
    assert take_latest(subscription) is None  # nothing published yet
    before = time.time()
    publish_and_wait(ros, [1, 2, 3])
    taken = take_latest(subscription)
    assert taken is not None
    message, received = taken
    assert isinstance(message, Int32) and message.data == 3  # 1 and 2 were skipped
    assert before - 1.0 <= received <= time.time() + 1.0  # seconds, system clock
    assert take_latest(subscription) is None  # the queue is empty now
    assert not calls  # never spun: the callback never ran


def test_a_raw_take_returns_the_serialized_newest_message(ros: RosHarness,
                                                          unspun: Node) -> None:
    subscription = unspun.create_subscription(Int32, TOPIC, lambda _msg: None, QUEUE)
    publish_and_wait(ros, [7, 8])
    taken = take_latest(subscription, raw=True)
    assert taken is not None
    data, _ = taken
    assert isinstance(data, bytes)
    assert deserialize_message(data, Int32).data == 8
    assert take_latest(subscription, raw=True) is None


def test_with_depth_one_the_newest_message_is_kept(ros: RosHarness, unspun: Node) -> None:
    # The generator's STATE_QOS keeps one sample: each take sees the newest that arrived.
    subscription = unspun.create_subscription(Int32, TOPIC, lambda _msg: None, 1)
    publish_and_wait(ros, [4, 5, 6])
    assert wait_for_newest(subscription, 6) is not None
    assert take_latest(subscription) is None
