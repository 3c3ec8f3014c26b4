"""Recording tele-cooperative demonstrations into rosbag2 (mcap) bags without losing a
message and without holding up the control tick.

The recorder has a node of its own (``<node>_recorder``), spun by its own executor on its
own thread, never by the thread of the control tick. It subscribes to the recorded state
topics (the master and slave states, the contact wrench) reliably with ``KEEP_ALL``
history, as raw CDR bytes — no Python message is built —, so every message the publishers
send while recording reaches the bag, unlike the control loop's depth-1 subscriptions,
which keep only the newest. A topic whose publisher is best effort (which a reliable
subscription does not match) is subscribed best effort, with a warning. The node's own
outputs (``~/reference``, ``~/slave_force``, the master effort / wrench command) are handed
over by the tick as plain numbers (:meth:`DemonstrationRecorder.joint_state`,
:meth:`~DemonstrationRecorder.pose`, :meth:`~DemonstrationRecorder.effort`,
:meth:`~DemonstrationRecorder.wrench`: one queue append each). The node's
``~/record/start`` / ``~/record/stop`` services are the recorder node's too (its
:attr:`~DemonstrationRecorder.node`), answered by its thread however busy the control
loop is.

Everything goes to a :class:`lfd_ros.nodes.bag_stream.BagStream`, which writes it as it
comes into ``<record_directory>/.writing/<name>`` (a chunk to the disk every 0.25 s) and at
the end renames the finished bag to ``<record_directory>/<name>``: a bag at the returned
path is complete (summary, footer, ``metadata.yaml``) or not there yet; one cut off by a
SIGKILL stays in ``.writing/`` and is read up to its last chunk
(:mod:`lfd_ros.data.mcap_recovery`).

The recording window: a state message belongs to the recording when it was published
between :meth:`~DemonstrationRecorder.start` and :meth:`~DemonstrationRecorder.stop` (its
DDS source timestamp; its arrival time when the publisher's clock is more than
:data:`CLOCK_TOLERANCE` off ours, e.g. another host's). After the stop the recorder waits
for the messages still in flight: until each topic has delivered one published after the
stop, while messages keep coming (none for :data:`DRAIN_TIMEOUT` s: the publishers went
quiet), at most :data:`DRAIN_LIMIT` s.

Each bag holds one demonstration, marked like the bundled bags: ``/demonstration_active``
(``std_msgs/Bool``) True at the start and False at the stop. Every state message is
stamped, in its header and as its bag time, with its arrival time on this host's wall
clock (the clock of the markers), so ``read_demonstrations(path, topic, split="marker",
marker_topic="/demonstration_active")`` and ``lfd fit`` cut it whatever clock the robots
stamp with.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from lfd_ros.data import conversions as conv
from lfd_ros.nodes.bag_stream import BagStream
from lfd_ros.nodes.switch_interval import shorten_switch_interval

__all__ = ["CLOCK_TOLERANCE", "DRAIN_LIMIT", "DRAIN_TIMEOUT", "MARKER_TOPIC", "WRENCH_STAMPED",
           "DemonstrationRecorder", "RecordedTopic"]

MARKER_TOPIC = "/demonstration_active"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
#: s a publisher's clock may differ from ours for its source timestamps to be used.
CLOCK_TOLERANCE = 0.5
#: s without any state message after which the stop stops waiting for those in flight.
DRAIN_TIMEOUT = 3.0
#: s the stop waits at most for the messages published before it (a recorder far behind).
DRAIN_LIMIT = 20.0
#: s the recorder's thread rests between rounds of its executor: the messages meanwhile
#: wait in the KEEP_ALL histories and are taken together (one callback per topic and
#: round, not one per message), which keeps its share of the GIL and the CPU small.
BATCH_PERIOD = 0.02

#: Every message, reliably (the state topics' recorder subscriptions).
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: For a best-effort publisher, which a reliable subscription does not match.
RECORD_BEST_EFFORT_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                    reliability=ReliabilityPolicy.BEST_EFFORT,
                                    durability=DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class RecordedTopic:
    """A state topic the recorder subscribes to: its resolved name, its rclpy message
    class and its type name (``sensor_msgs/msg/JointState``); the message starts with a
    ``std_msgs/Header``. A ``required`` topic (the arms' states) must have delivered a
    message before a recording may start; an optional one (a contact wrench) only when it
    has a publisher. ``restamp`` False: a message that does not start with a header
    (``tf2_msgs/TFMessage``) is recorded as it came, only its bag time is its arrival."""

    name: str
    message_class: Any
    msgtype: str
    required: bool = True
    restamp: bool = True


@dataclass
class _Window:
    """One recording: its stream, its times (ns, wall clock) and the topics heard."""

    stream: BagStream
    start_ns: int
    stop_ns: int | None = None
    open: bool = True
    heard: set[str] = field(default_factory=set)
    after_stop: set[str] = field(default_factory=set)
    last_message: float = field(default_factory=time.monotonic)  # its arrival, monotonic


def _restamped(data: bytes, nanoseconds: int) -> bytes:
    """CDR bytes of a message starting with a ``std_msgs/Header``, its stamp set to
    ``nanoseconds`` (the stamp's ``sec``, ``nanosec`` follow the 4-byte encapsulation)."""
    order = "<" if data[1] & 1 else ">"
    seconds, rest = divmod(nanoseconds, 1_000_000_000)
    return data[:4] + struct.pack(order + "iI", seconds, rest) + data[12:]


def _wrench_stamped(types: Any, seconds: float, frame_id: str, force: ArrayLike,
                    torque: ArrayLike) -> Any:
    """``geometry_msgs/WrenchStamped`` of the bag's typestore."""
    vector = "geometry_msgs/msg/Vector3"
    wrench = types["geometry_msgs/msg/Wrench"](force=conv.make_point(types, force, vector),
                                               torque=conv.make_point(types, torque, vector))
    return types[WRENCH_STAMPED](header=conv.make_header(types, seconds, frame_id),
                                 wrench=wrench)


class DemonstrationRecorder:
    """One recording at a time; see the module docstring.

    Parameters
    ----------
    parent : Node
        The node recording (its context, name and namespace, its logger).
    topics : sequence of RecordedTopic
        The state topics recorded whole (resolved names).

    Attributes
    ----------
    path : Path or None
        The bag of the current (or last) recording.
    error : str
        Why the last bag could not be written ("" when it was).
    last_counts : dict
        Messages per topic in the last bag written.
    """

    def __init__(self, parent: Node, topics: Sequence[RecordedTopic]) -> None:
        self.path: Path | None = None
        self.error = ""
        self.last_counts: dict[str, int] = {}
        self._logger = parent.get_logger()
        self._topics = list(topics)
        self._window: _Window | None = None
        self._stream: BagStream | None = None
        self._lock = threading.Lock()
        self._closing = threading.Event()
        shorten_switch_interval()
        self.node = Node(f"{parent.get_name()}_recorder", namespace=parent.get_namespace(),
                         context=parent.context, use_global_arguments=False,
                         start_parameter_services=False)
        self._subscriptions: dict[str, tuple[Any, bool]] = {}
        #: Topics the subscriptions have had a message from since they were made.
        self._heard: set[str] = set()
        for topic in self._topics:
            self._subscribe(topic, reliable=True)
        self._executor = SingleThreadedExecutor(context=parent.context)
        self._executor.add_node(self.node)
        self._spinner = threading.Thread(target=self._spin, name="teleop_recorder",
                                         daemon=True)
        self._spinner.start()

    # ----------------------------------------------------------------- state

    @property
    def recording(self) -> bool:
        """A recording is running."""
        window = self._window
        return window is not None and window.stop_ns is None

    @property
    def writing(self) -> bool:
        """The last recording's bag is still being written."""
        return self._stream is not None and self._stream.writing

    # ----------------------------------------------------------------- subscriptions

    def _spin(self) -> None:
        while not self._closing.is_set() and self.node.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.1)
                self._closing.wait(BATCH_PERIOD)
            except Exception as err:  # a context shut down under it, or a bad message
                if self._closing.is_set() or not self.node.context.ok():
                    return
                self._logger.error(f"recorder: {type(err).__name__}: {err}",
                                   throttle_duration_sec=1.0)

    def _subscribe(self, topic: RecordedTopic, reliable: bool) -> None:
        self._heard.discard(topic.name)
        previous = self._subscriptions.pop(topic.name, None)
        if previous is not None:
            self.node.destroy_subscription(previous[0])

        def receive(data: bytes, info: Any) -> None:
            """One message from the executor, then every other one waiting (a backlog is
            taken in one go, without the executor's work per message)."""
            self._on_message(topic, data, info)
            while True:
                with subscription.handle:
                    taken = subscription.handle.take_message(subscription.msg_type, True)
                if taken is None:
                    return
                self._on_message(topic, *taken)

        subscription: Any = self.node.create_subscription(
            topic.message_class, topic.name, receive,
            RECORD_QOS if reliable else RECORD_BEST_EFFORT_QOS, raw=True)
        self._subscriptions[topic.name] = (subscription, reliable)

    def _match_publishers(self) -> None:
        """Best-effort publishers are not matched by a reliable subscription: such a topic
        is subscribed best effort (warning: the network may then drop messages)."""
        for topic in self._topics:
            infos = self.node.get_publishers_info_by_topic(topic.name)
            best_effort = any(info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                              for info in infos)
            if best_effort == self._subscriptions[topic.name][1]:
                self._logger.warning(
                    f"recording {topic.name}: a publisher is best effort; subscribed best "
                    "effort (messages the network drops are not recorded)" if best_effort
                    else f"recording {topic.name}: its publishers are reliable again")
                self._subscribe(topic, reliable=not best_effort)

    def _on_message(self, topic: RecordedTopic, data: bytes, info: Any) -> None:
        """A state message (recorder thread): into the bag when published in the window."""
        self._heard.add(topic.name)
        window = self._window
        if window is None or len(data) < 12:  # 12: the encapsulation and the stamp
            return
        received = int(info["received_timestamp"])
        source = int(info["source_timestamp"])
        published = source if abs(received - source) < CLOCK_TOLERANCE * 1e9 else received
        with self._lock:
            window.last_message = time.monotonic()
            if not window.open or published < window.start_ns:
                return
            if window.stop_ns is not None and published > window.stop_ns:
                window.after_stop.add(topic.name)
                return
            window.heard.add(topic.name)
            window.stream.put_serialized(topic.name, topic.msgtype, received,
                                         _restamped(bytes(data), received) if topic.restamp
                                         else bytes(data))

    # ----------------------------------------------------------------- recording

    def start(self, directory: str | Path, name: str | None = None) -> Path:
        """Begin a recording into ``directory`` (created); returns the bag's path.

        Raises
        ------
        RuntimeError
            A recording is already running, or a required topic (or an optional one with
            a publisher) has not yet delivered a message to the recorder (starting then
            would lose the first messages: call again).
        FileExistsError
            A bag of that name exists.
        """
        if self.recording:
            raise RuntimeError(f"already recording into {self.path}")
        self._match_publishers()
        # A publisher the recorder has not matched yet sends its messages to nobody: a
        # recording started then would lose its first ones (a whole arm's, when that
        # arm's publisher is not even discovered yet).
        unmatched = [topic.name for topic in self._topics if topic.name not in self._heard
                     and (topic.required or self.node.count_publishers(topic.name) > 0)]
        if unmatched:
            raise RuntimeError(f"not ready: no message from {', '.join(unmatched)} has "
                               "reached the recorder yet (its publisher is not running, "
                               "or not matched yet); call ~/record/start again")
        folder = Path(directory).expanduser()
        folder.mkdir(parents=True, exist_ok=True)
        now = time.time()
        stem = name or time.strftime("teleop_%Y%m%d_%H%M%S", time.localtime(now)) \
            + f"_{int(now * 1000) % 1000:03d}"
        path = folder / stem
        if path.exists() or (folder / ".writing" / stem).exists():
            raise FileExistsError(f"{path} exists")
        stream = BagStream(path, self._written)
        start_ns = time.time_ns()
        stream.put_message(MARKER_TOPIC, conv.BOOL, start_ns * 1e-9,
                           lambda types: conv.make_bool(types, True))
        self.path, self.error, self._stream = path, "", stream
        self._window = _Window(stream, start_ns)
        return path

    def stop(self) -> tuple[Path, int]:
        """End the recording: the bag is finished by the writer thread (:attr:`writing`)
        once the messages published before now have arrived.

        Returns
        -------
        tuple
            The bag's path and the number of messages handed over so far.

        Raises
        ------
        RuntimeError
            No recording is running.
        """
        window = self._window
        if window is None or window.stop_ns is not None or self.path is None:
            raise RuntimeError("not recording")
        with self._lock:
            window.stop_ns = time.time_ns()
        window.stream.close(lambda: self._drain(window))
        return self.path, sum(window.stream.counts.values())

    def _drain(self, window: _Window) -> None:
        """Writer thread, before the bag closes: wait until every topic heard has delivered
        a message published after the stop (see the module docstring), then shut the
        window and write the stop marker."""
        assert window.stop_ns is not None
        limit = time.monotonic() + DRAIN_LIMIT
        while not window.heard <= window.after_stop and not self._closing.is_set():
            now = time.monotonic()
            if now > limit or now - window.last_message > DRAIN_TIMEOUT:
                missing = ", ".join(sorted(window.heard - window.after_stop))
                self._logger.warning(f"recording {window.stream.path}: closed without a "
                                     f"message published after the stop on {missing}")
                break
            time.sleep(0.002)
        with self._lock:
            window.open = False
        window.stream.put_message(MARKER_TOPIC, conv.BOOL, window.stop_ns * 1e-9,
                                  lambda types: conv.make_bool(types, False))

    def _written(self, path: Path, counts: dict[str, int], error: str) -> None:
        """The writer thread's end: the log line with the path and the counts."""
        self.error, self.last_counts = error, counts
        if error:
            self._logger.error(f"recording not written: {error} (what was written so far "
                               f"is in {path.parent / '.writing' / path.name})")
            return
        listed = ", ".join(f"{topic} {count}" for topic, count in sorted(counts.items()))
        self._logger.info(f"recording written to {path}: {sum(counts.values())} messages "
                          f"({listed})")

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the last bag is written; True when it is (or none is being)."""
        stream = self._stream
        return stream is None or stream.wait(timeout)

    def close(self, timeout: float) -> bool:
        """Finish a running recording (stop it, wait up to ``timeout`` s for its bag), then
        stop the recorder's thread and destroy its node; True when no bag is left
        unfinished. A second call only reports."""
        if self._closing.is_set():
            return self.wait(0.0)
        if self.recording:
            self.stop()
        written = self.wait(timeout)
        self._closing.set()
        self._spinner.join(timeout=5.0)
        # As the harness and the executables do: the node leaves its executor before it is
        # destroyed, and the executor goes last (destroying a node an executor may still
        # wait on crashed rclpy once).
        self._executor.remove_node(self.node)
        self.node.destroy_node()
        self._executor.shutdown(timeout_sec=1.0)
        return written

    # ----------------------------------------------------------------- the tick's outputs

    def _hand_over(self, topic: str, msgtype: str, seconds: float,
                   build: Callable[[Any], Any]) -> None:
        window = self._window
        if window is None:
            return
        with self._lock:  # not after the stop: the bag may be closing
            if window.stop_ns is None:
                window.stream.put_message(topic, msgtype, seconds, build)

    def joint_state(self, topic: str, seconds: float, names: Sequence[str],
                    positions: ArrayLike, velocities: ArrayLike | None = None,
                    efforts: ArrayLike | None = None) -> None:
        """Record a ``sensor_msgs/JointState`` (ignored when not recording)."""
        if not self.recording:
            return
        payload = (tuple(names), np.array(positions, dtype=np.float64),
                   None if velocities is None else np.array(velocities, dtype=np.float64),
                   None if efforts is None else np.array(efforts, dtype=np.float64))
        self._hand_over(topic, conv.JOINT_STATE, seconds,
                        lambda types: conv.make_joint_state(types, seconds, *payload))

    def pose(self, topic: str, seconds: float, frame_id: str, pose: ArrayLike) -> None:
        """Record a ``geometry_msgs/PoseStamped`` (x y z qx qy qz qw)."""
        if not self.recording:
            return
        values = np.array(pose, dtype=np.float64)
        self._hand_over(topic, conv.POSE_STAMPED, seconds,
                        lambda types: conv.make_pose_stamped(types, seconds, frame_id, values))

    def effort(self, topic: str, seconds: float, values: ArrayLike) -> None:
        """Record a ``std_msgs/Float64MultiArray`` (the coupling force on the master)."""
        if not self.recording:
            return
        data = np.array(values, dtype=np.float64)
        self._hand_over(topic, conv.FLOAT64_MULTI_ARRAY, seconds,
                        lambda types: conv.make_multi_array(types, data))

    def wrench(self, topic: str, seconds: float, frame_id: str, force: ArrayLike,
               torque: ArrayLike) -> None:
        """Record a ``geometry_msgs/WrenchStamped`` (the slave's contact, the master's
        force)."""
        if not self.recording:
            return
        forces = np.array(force, dtype=np.float64), np.array(torque, dtype=np.float64)
        self._hand_over(topic, WRENCH_STAMPED, seconds,
                        lambda types: _wrench_stamped(types, seconds, frame_id, *forces))
