"""Recorder node: demonstrations of kinesthetic teaching (or any other) into bags, one per
start / stop (issue 22).

The recording itself is :mod:`lfd_ros.nodes.teleop_recorder`'s
(:class:`~lfd_ros.nodes.teleop_recorder.DemonstrationRecorder`): its own node
(``recorder_recorder``) and thread, reliable ``KEEP_ALL`` raw-CDR subscriptions of
``topics``, a writer thread, a bag that is complete at its final path or not there, the
``/demonstration_active`` marker (True at the start, False at the stop) the readers split
on (``read_demonstrations(path, topic, split="marker",
marker_topic="/demonstration_active")``, ``lfd fit --split marker``, the learner).

Each topic's type comes from the ROS graph (``get_topic_names_and_types``), waited for: the
recorder's subscriptions are made once every topic has a supported type
(:data:`SUPPORTED_TYPES`; a topic without one is named in the log, every
:data:`WAIT_LOG_PERIOD` s). Messages starting with a ``std_msgs/Header`` are stamped with
their arrival (header and bag time); ``tf2_msgs/TFMessage`` (when the ``tf2_msgs``
package of a ROS 2 installation is there: it is not among the PyPI wheels) keeps its
stamps (bag time: its arrival).

Start / stop: the services ``~/start`` / ``~/stop`` (``std_srvs/Trigger``; start answers
with the bag's path, stop once the bag is complete with its path and the messages per
topic, or the reason it failed) and ``trigger_topic`` (``std_msgs/Bool``, reliable: True
starts, False stops, a repeated value is ignored; a foot pedal, a button). A start is
refused ("not ready …") until every topic of ``required_topics`` has delivered a message
to the recorder. Each complete bag's path is published on ``~/recorded``
(``std_msgs/String``, reliable, transient local, depth 10), for the learner's
``refit_on_recorded``. Ctrl-C / SIGTERM (:mod:`lfd_ros.nodes.runner`) finish a running
recording first.
"""

from __future__ import annotations

import queue
import time
from pathlib import Path
from typing import Any

from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from lfd_ros.nodes.construction import destroyed_on_failure
from lfd_ros.nodes.parameters import Spec, current_values, declare
from lfd_ros.nodes.teleop_recorder import DemonstrationRecorder, RecordedTopic

__all__ = ["RECORDED_QOS", "SPECS", "SUPPORTED_TYPES", "RecorderNode", "main", "validate"]

STRINGS = Parameter.Type.STRING_ARRAY
#: type name → (message class, starts with a std_msgs/Header: restamped with its arrival).
SUPPORTED_TYPES: dict[str, tuple[Any, bool]] = {
    "sensor_msgs/msg/JointState": (JointState, True),
    "geometry_msgs/msg/PoseStamped": (PoseStamped, True),
    "geometry_msgs/msg/PointStamped": (PointStamped, True),
    "geometry_msgs/msg/WrenchStamped": (WrenchStamped, True),
}
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
try:  # in a ROS 2 installation; not among the PyPI wheels
    from tf2_msgs.msg import TFMessage

    SUPPORTED_TYPES[TF_MESSAGE] = (TFMessage, False)
except ImportError:
    pass
#: ``~/recorded``: a learner started later still gets the last bags.
RECORDED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The trigger: reliable, a press is not lost.
TRIGGER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: s between looks at the ROS graph for the topics' types.
GRAPH_PERIOD = 0.2
#: s between the log lines naming the topics still without a type.
WAIT_LOG_PERIOD = 10.0
#: s ``on_exit`` waits for a running recording to be written.
RECORDING_WRITE_TIMEOUT = 30.0

SPECS = (
    Spec("topics", [], "topics recorded whole, e.g. [/joint_states] (types from the ROS "
         "graph: JointState, PoseStamped, PointStamped, WrenchStamped, TFMessage)",
         read_only=True, list_type=STRINGS),
    Spec("required_topics", [], "topics that must have delivered a message before a start "
         "([] = all of topics)", read_only=True, list_type=STRINGS),
    Spec("record_directory", "demonstrations", "folder of the bags, one per demonstration"),
    Spec("trigger_topic", "~/trigger", "std_msgs/Bool: True starts, False stops (repeats "
         "ignored)", read_only=True),
)


def validate(values: dict[str, Any]) -> None:
    """Refuse a configuration without topics, with a topic twice, or with a required topic
    that is not recorded."""
    topics = list(values["topics"])
    if not topics:
        raise ValueError("parameter topics must name at least one topic, e.g. [/joint_states]")
    if len(set(topics)) != len(topics):
        raise ValueError(f"parameter topics lists a topic twice: {topics}")
    missing = [t for t in values["required_topics"] if t not in topics]
    if missing:
        raise ValueError(f"parameter required_topics: {', '.join(missing)} not in topics")
    if not values["trigger_topic"]:
        raise ValueError("parameter trigger_topic must not be empty")


class RecorderNode(Node):
    """Start / stop into bags; see the module docstring.

    Public state: ``recorder`` (the :class:`DemonstrationRecorder`, None until every
    topic's type is known), ``waiting_reason`` (why it is None), ``recorded`` (the paths
    of the bags written, in order).
    """

    #: s the executable's shutdown may take (:mod:`lfd_ros.nodes.runner`).
    shutdown_timeout = RECORDING_WRITE_TIMEOUT + 15.0

    @destroyed_on_failure
    def __init__(self, node_name: str = "recorder", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = declare(self, SPECS, validate)
        self._topics = [self.resolve_topic_name(t) for t in values["topics"]]
        required = values["required_topics"] or values["topics"]
        self._required = {self.resolve_topic_name(t) for t in required}
        self.recorder: DemonstrationRecorder | None = None
        self.recorded: list[Path] = []
        self.waiting_reason = "not ready: the topics' types are not known yet"
        self._problems: dict[str, str] = {}
        self._last_wait_log = -float("inf")
        self._done: queue.SimpleQueue[tuple[Path, dict[str, int], str]] = queue.SimpleQueue()
        self._waiters: dict[Path, Future] = {}
        # Groups of their own: a ~/stop awaiting its bag holds its group (until the bag is
        # written), the guard that answers it must not be in the same one, and the trigger,
        # ~/start and the graph timer go on meanwhile.
        self._wake = self.create_guard_condition(
            self._on_written_here, callback_group=MutuallyExclusiveCallbackGroup())
        self._announce = self.create_publisher(String, "~/recorded", RECORDED_QOS)
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/stop", self._on_stop,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self._trigger_topic = self.resolve_topic_name(values["trigger_topic"])
        self.create_subscription(Bool, self._trigger_topic, self._on_trigger, TRIGGER_QOS)
        self._graph_timer: Any = self.create_timer(GRAPH_PERIOD, self._look_at_graph)
        self.get_logger().info(f"waiting for the types of {', '.join(self._topics)} on the "
                               f"ROS graph; start/stop: ~/start, ~/stop, {self._trigger_topic}")
        self._look_at_graph()

    # ----------------------------------------------------------------- the topics' types

    def _look_at_graph(self) -> None:
        """(Timer.) The topics' types from the graph; the recorder once all are known."""
        if self.recorder is not None:
            return
        graph = dict(self.get_topic_names_and_types())
        found: list[RecordedTopic] = []
        problems: dict[str, str] = {}
        for name in self._topics:
            types = graph.get(name, [])
            supported = [t for t in types if t in SUPPORTED_TYPES]
            if len(supported) == 1:
                message_class, restamp = SUPPORTED_TYPES[supported[0]]
                found.append(RecordedTopic(name, message_class, supported[0],
                                           required=name in self._required, restamp=restamp))
            elif not types:
                problems[name] = "type unknown (no publisher or subscriber on the graph yet)"
            elif supported:
                problems[name] = f"more than one type on the graph: {', '.join(types)}"
            elif TF_MESSAGE in types:
                problems[name] = (f"type {TF_MESSAGE} needs the tf2_msgs package of a ROS 2 "
                                  "installation (not among the PyPI wheels)")
            else:
                problems[name] = (f"type {', '.join(types)} not supported (supported: "
                                  f"{', '.join(SUPPORTED_TYPES)})")
        if problems:
            self.waiting_reason = "not ready: " + "; ".join(
                f"{name}: {problem}" for name, problem in problems.items())
            now = time.monotonic()
            if problems != self._problems or now - self._last_wait_log > WAIT_LOG_PERIOD:
                self._last_wait_log = now
                log = (self.get_logger().error if any("type unknown" not in p
                                                      for p in problems.values())
                       else self.get_logger().warning)
                log(f"cannot record yet: {self.waiting_reason[len('not ready: '):]}")
            self._problems = problems
            return
        self.recorder = _AnnouncingRecorder(self, found, self._written_elsewhere)
        self.destroy_timer(self._graph_timer)
        self._graph_timer = None
        self.waiting_reason = ""
        self.get_logger().info("ready to record " + ", ".join(
            f"{t.name} ({t.msgtype})" for t in found) + " into "
            + str(self._values()["record_directory"]))

    def _values(self) -> dict[str, Any]:
        return current_values(self, SPECS)

    # ----------------------------------------------------------------- start / stop

    def start(self) -> tuple[bool, str]:
        """Begin a recording: ``(True, bag path)`` or ``(False, reason)``."""
        if self.recorder is None:
            return False, self.waiting_reason
        if self.recorder.recording:
            return False, f"already recording into {self.recorder.path}"
        folder = Path(self._values()["record_directory"]).expanduser()
        now = time.time()
        stem = (time.strftime("demo_%Y%m%d_%H%M%S", time.localtime(now))
                + f"_{int(now * 1000) % 1000:03d}")
        name, n = stem, 1
        while (folder / name).exists() or (folder / ".writing" / name).exists():
            n += 1
            name = f"{stem}_{n}"
        try:
            path = self.recorder.start(folder, name)
        except (RuntimeError, OSError) as err:
            reason = str(err).replace("~/record/start", "~/start")
            self.get_logger().warning(f"start refused: {reason}")
            return False, reason
        self.get_logger().info(f"recording into {path}")
        return True, str(path)

    def stop(self) -> tuple[bool, str, Path | None]:
        """End the recording: ``(True, "", bag path)`` (the bag is finished on the writer
        thread, then announced) or ``(False, reason, None)``."""
        if self.recorder is None or not self.recorder.recording:
            return False, "not recording", None
        path, count = self.recorder.stop()
        self.get_logger().info(f"recording stopped: finishing {path} ({count} messages so "
                               "far)")
        return True, "", path

    def _on_start(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        response.success, response.message = self.start()
        return response

    async def _on_stop(self, request: Trigger.Request, response: Trigger.Response
                       ) -> Trigger.Response:
        stopped, reason, path = self.stop()
        if not stopped or path is None:
            response.success, response.message = False, reason
            return response
        future: Future = Future()
        self._waiters[path] = future  # resolved on this thread (_on_written_here)
        counts, error = await future
        response.success = not error
        response.message = error or f"{path}: {_counted(counts)}"
        return response

    def _on_trigger(self, msg: Bool) -> None:
        recording = self.recorder is not None and self.recorder.recording
        if bool(msg.data) == recording:  # a repeat (pedal held, button bouncing)
            return
        if msg.data:
            self.start()  # a refusal is logged
        else:
            self.stop()

    # ----------------------------------------------------------------- bags written

    def _written_elsewhere(self, path: Path, counts: dict[str, int], error: str) -> None:
        """(Writer thread.) A bag is closed: handed to the executor's thread."""
        self._done.put((path, counts, error))
        try:
            self._wake.trigger()
        except Exception:  # the node is being destroyed: on_exit announces it
            pass

    def _on_written_here(self) -> None:
        """(Executor thread.) Announce the bags closed and answer the stops waiting."""
        while True:
            try:
                path, counts, error = self._done.get_nowait()
            except queue.Empty:
                return
            if not error:
                self.recorded.append(path)
                self._announce.publish(String(data=str(path)))
                self.get_logger().info(f"recorded {path}: {_counted(counts)}; announced on "
                                       f"{self._announce.topic_name}")
            waiter = self._waiters.pop(path, None)
            if waiter is not None and not waiter.done():
                waiter.set_result((counts, error))

    # ----------------------------------------------------------------- shutdown

    def on_exit(self) -> None:
        """Finish a running recording and announce it (called by the executable)."""
        recorder = self.recorder
        if recorder is None:
            return
        if recorder.recording:
            path, _ = recorder.stop()
            self.get_logger().info(f"recording stopped by the shutdown: finishing {path}")
        if not recorder.wait(timeout=RECORDING_WRITE_TIMEOUT):
            self.get_logger().error(
                f"recording {recorder.path} not finished in {RECORDING_WRITE_TIMEOUT} s; "
                "what was written so far is in its .writing/ folder")
        self._on_written_here()

    def stop_background(self) -> None:
        """Finish the recording and stop the recorder's thread and node (the harness calls
        it on every node before it destroys any)."""
        recorder = getattr(self, "recorder", None)
        if recorder is not None:
            recorder.close(timeout=RECORDING_WRITE_TIMEOUT)

    def destroy_node(self) -> None:
        """:meth:`stop_background`, then destroy this node."""
        self.stop_background()
        super().destroy_node()


def _counted(counts: dict[str, int]) -> str:
    """``N messages (topic n, …)``."""
    listed = ", ".join(f"{topic} {count}" for topic, count in sorted(counts.items()))
    return f"{sum(counts.values())} messages ({listed})"


class _AnnouncingRecorder(DemonstrationRecorder):
    """The recorder, also telling the node when a bag is closed (its writer thread's end,
    after the recorder's own log line)."""

    def __init__(self, parent: Node, topics: list[RecordedTopic], on_written: Any) -> None:
        self._on_written = on_written
        super().__init__(parent, topics)

    def _written(self, path: Path, counts: dict[str, int], error: str) -> None:
        super()._written(path, counts, error)
        self._on_written(path, counts, error)


def main(args: list[str] | None = None) -> None:
    """Executable ``recorder``."""
    from lfd_ros.nodes.runner import run

    run(RecorderNode, args)
