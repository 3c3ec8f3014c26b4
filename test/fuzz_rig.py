"""What the fuzz tests (``test/test_fuzz_*.py``) share: a node's WARN/ERROR lines from
``/rosout``, timestamped recordings of its outputs, publishing a message repeatedly while
the executor spins, and asking whether the node's services still answer.

A callback that raises inside the harness's executor raises out of ``spin_once`` into the
test, so "the node survives" is checked by every spin; :func:`answers` checks its services
on top (the node is not wedged).
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
from rcl_interfaces.msg import Log
from rcl_interfaces.srv import ListParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from lfd_ros.nodes.harness import RosHarness

#: ``rcl_interfaces/Log`` levels.
INFO, WARN = 20, 30
#: Subscribes to /rosout as a logging tool does (rclpy publishes it reliable, latched).
ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


class Rosout:
    """The lines of the node ``node_name`` on ``/rosout`` at ``level`` or above (WARN and
    ERROR by default), with their arrival (``time.monotonic``, s)."""

    def __init__(self, ros: RosHarness, node_name: str, level: int = WARN) -> None:
        self.node_name, self.level = node_name, level
        self.lines: list[tuple[float, str]] = []
        self._node = ros.node(f"rosout_reader_{level}_{node_name.replace('/', '_')}")
        self._node.create_subscription(Log, "/rosout", self._take, ROSOUT_QOS)

    def _take(self, msg: Log) -> None:
        if msg.level >= self.level and msg.name.split(".")[-1] == self.node_name:
            self.lines.append((time.monotonic(), msg.msg))

    def naming(self, names: Sequence[str], since: float = -math.inf) -> list[str]:
        """Lines since ``since`` that contain one of ``names`` (a topic's spellings)."""
        return [text for at, text in self.lines
                if at >= since and any(name in text for name in names)]

    def count(self, since: float = -math.inf) -> int:
        """WARN/ERROR lines since ``since``."""
        return sum(1 for at, _ in self.lines if at >= since)


class Outputs:
    """Messages of one topic with their arrival (``time.monotonic``), and their values
    through ``values`` (message → list of floats)."""

    def __init__(self, ros: RosHarness, kind: Any, topic: str,
                 values: Callable[[Any], Sequence[float]], qos: Any = 10) -> None:
        self.topic = topic
        self.values = values
        self.messages: list[tuple[float, Any]] = []
        node = ros.node(f"outputs_{abs(hash(topic)) % 10**8}")
        self.subscription = node.create_subscription(
            kind, topic, lambda msg: self.messages.append((time.monotonic(), msg)), qos)

    def since(self, at: float) -> np.ndarray:
        """Values of the messages that arrived from ``at`` on, (M, N) (ragged: object)."""
        rows = [list(self.values(m)) for t, m in self.messages if t >= at]
        if not rows:
            return np.zeros((0, 0))
        if len({len(r) for r in rows}) > 1:
            raise AssertionError(f"{self.topic}: messages of different lengths "
                                 f"{sorted({len(r) for r in rows})}")
        return np.array(rows, dtype=np.float64)

    def last(self) -> np.ndarray | None:
        """The newest message's values (None before one)."""
        return (np.array(list(self.values(self.messages[-1][1])), dtype=np.float64)
                if self.messages else None)


def check_bounded(outputs: Outputs, since: float, limit: Sequence[float] | float,
                  what: str, lower: Sequence[float] | None = None,
                  upper: Sequence[float] | None = None) -> None:
    """Every value on ``outputs`` since ``since`` is finite, within ``±limit`` (or within
    ``[lower, upper]`` when those are given)."""
    values = outputs.since(since)
    if values.size == 0:
        return
    assert np.isfinite(values).all(), f"{what}: a non-finite value was published: {values}"
    if lower is not None and upper is not None:
        low, high = np.asarray(lower), np.asarray(upper)
        bad = (values < low - 1e-9) | (values > high + 1e-9)
        assert not bad.any(), f"{what}: outside [{low}, {high}]: {values[bad.any(axis=1)]}"
        return
    bound = np.asarray(limit, dtype=np.float64)
    excess = np.abs(values) - bound
    assert (excess <= 1e-9 * np.maximum(1.0, bound)).all(), (
        f"{what}: beyond the limit {bound}: {values[(excess > 1e-9).any(axis=1)]}")


def pump(ros: RosHarness, publish: Callable[[], None], seconds: float,
         period: float = 0.01) -> None:
    """Call ``publish`` every ``period`` s for ``seconds`` s, spinning in between."""
    deadline = time.monotonic() + seconds
    while True:
        publish()
        next_at = time.monotonic() + period
        ros.spin_for(max(0.0, min(next_at, deadline) - time.monotonic()))
        if time.monotonic() >= deadline:
            return


def answers(ros: RosHarness, node_name: str, timeout: float = 30.0) -> bool:
    """Whether ``node_name``'s parameter services answer (the node is alive, not wedged)
    within ``timeout`` s. Asked again every few seconds: Fast DDS may drop a response
    while the client's reader is not yet matched ("failed to send response (timeout)"),
    and a single call would then wait out the whole timeout."""
    client_node = next((n for n in ros.nodes if n.get_name() == "liveness_probe"), None)
    client_node = client_node or ros.node("liveness_probe")
    end = time.monotonic() + timeout
    while True:
        left = end - time.monotonic()
        if left <= 0:
            return False
        response = ros.call(client_node, ListParameters, f"{node_name}/list_parameters",
                            ListParameters.Request(), min(5.0, left))
        if response is not None:
            return True


def all_zero(values: np.ndarray | None) -> bool:
    """Whether the newest command is zero everywhere (None: nothing published, zero)."""
    return values is None or not np.any(values)


def first(items: Iterable[Any]) -> Any:
    """The first item, or None."""
    return next(iter(items), None)


def steady_stamp_publisher(publish: Callable[[Any], None], msg: Any) -> Callable[[], None]:
    """A closure publishing ``msg`` again and again with its header stamp moved on by the
    time since the first publish, so the stamp keeps its distance to the clock (an unset
    stamp, 0, stays unset; seconds stay within ``int32``)."""
    stamp = msg.header.stamp
    sec, nanosec = stamp.sec, stamp.nanosec
    first: list[float] = []

    def again() -> None:
        if sec or nanosec:
            now = time.monotonic()
            first.append(now) if not first else None
            total = sec * 1_000_000_000 + nanosec + int((now - first[0]) * 1e9)
            total = min(total, (2**31 - 1) * 1_000_000_000 + 999_999_999)
            stamp.sec, stamp.nanosec = divmod(total, 1_000_000_000)
        publish(msg)

    return again


#: A line about a state's age (``… is 0.12 s old …``): not the reason a message was refused.
AGE_LINE = re.compile(r"\d s old\b")


class RefusalLog:
    """The logging half of the contract, checked for every refused example and reported
    at the end (:meth:`assert_clean`), so the safety properties (checked at once, each
    failure a hypothesis counterexample) still run over all examples: a refusal is logged
    (WARN/ERROR) with the topic name, and not once per message.

    Each kind of problem is waited for (``wait`` s, generous: a model text is parsed in the
    node's child process) until it has failed once; later examples of that kind are not
    waited for again. Lines about a state's age do not count as the refusal's line (the
    pause while hypothesis draws an example can let a state age beyond its timeout: the
    node rightly says so, but that is not why it refused).
    """

    def __init__(self, ros: RosHarness, rosout: Rosout, wait: float = 10.0) -> None:
        self.ros, self.rosout, self.wait = ros, rosout, wait
        self.failures: dict[str, str] = {}

    def check(self, topics: Sequence[str], since: float, problem: str, msg: Any,
              burst_limit: int = 3) -> None:
        """After a refused ``msg`` (refused for ``problem``), published from ``since`` until
        now: at least one line naming the topic (waited for), at most ``burst_limit``
        lines naming it while it was published."""
        until = time.monotonic()
        burst = [text for at, text in self.rosout.lines
                 if since <= at <= until and any(name in text for name in topics)]
        kind = problem.split(" (")[0]
        if kind not in self.failures and not self.ros.spin_until(
                lambda: self.reasons(topics, since), self.wait):
            self.failures[kind] = (
                f"a message with {problem} on {topics[0]}: no WARN/ERROR naming the topic "
                f"(the node logged {[t for at, t in self.rosout.lines if at >= since]}); "
                f"message: {str(msg)[:400]}")
        if len(burst) > burst_limit:
            self.failures.setdefault(f"{kind}: per message", (
                f"{len(burst)} lines for one burst of a message with {problem} on "
                f"{topics[0]} (one line per message): {burst[:5]}"))

    def reasons(self, topics: Sequence[str], since: float) -> list[str]:
        """Lines since ``since`` naming one of ``topics`` that are not about a state's age."""
        return [text for text in self.rosout.naming(topics, since) if not AGE_LINE.search(text)]

    def assert_clean(self) -> None:
        """Fail with every logging failure found (none: pass)."""
        assert not self.failures, "refusals not logged as the contract says:\n" + \
            "\n".join(f"- {text}" for text in self.failures.values())
