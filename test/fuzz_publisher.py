"""The garbage publisher of the process-level fuzz tests (``test/test_fuzz_processes.py``):
a separate process that publishes generated messages (``test/message_strategies.py``, the
derandomised examples) on one topic, or latches one model text and holds it.

    python test/fuzz_publisher.py '{"mode": "garbage", "topic": "/joint_states",
                                    "type": "joint_state", "joints": ["a", "b"],
                                    "examples": 40}'
    python test/fuzz_publisher.py '{"mode": "latched", "topic": "/learner/model",
                                    "hostile": 0}'

``garbage``: every example three times, 10 ms apart (reliable, depth 10; model texts with
the model QoS), then exit 0.
``latched``: :data:`message_strategies.HOSTILE_JSON` [``hostile``] on the topic with the
model QoS (transient local, like the learner's ``~/model``), held until SIGINT/SIGTERM.
The ROS domain comes from ``ROS_DOMAIN_ID``.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from typing import Any

import message_strategies as ms
import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from lfd_ros.nodes.qos import MODEL_QOS


def strategy(spec: dict[str, Any]) -> tuple[Any, st.SearchStrategy[Any]]:
    """The message type and the strategy of ``spec["type"]``."""
    kind = spec["type"]
    if kind == "joint_state":
        return JointState, ms.joint_states(spec["joints"])
    if kind == "float64_array":
        return Float64MultiArray, ms.float64_arrays(int(spec["size"]))
    if kind == "twist":
        return TwistStamped, ms.twist_stampeds()
    if kind == "pose":
        return PoseStamped, ms.pose_stampeds()
    if kind == "wrench":
        return WrenchStamped, ms.wrench_stampeds()
    if kind == "model":
        texts = st.one_of(st.sampled_from(ms.HOSTILE_JSON), ms.model_texts(spec["valid"]))
        return String, texts.map(lambda text: String(data=text))
    raise ValueError(f"type {kind!r} unknown")


def main(argv: list[str]) -> int:
    spec = json.loads(argv[1])
    rclpy.init()
    node = rclpy.create_node("fuzz_publisher")
    stop = {"now": False}
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.update(now=True))
    try:
        if spec["mode"] == "latched":
            publisher = node.create_publisher(String, spec["topic"], MODEL_QOS)
            publisher.publish(String(data=ms.HOSTILE_JSON[int(spec["hostile"])]))
            while not stop["now"]:
                rclpy.spin_once(node, timeout_sec=0.1)
            return 0
        kind, messages = strategy(spec)
        # model texts go out as the learner's do (a volatile writer does not match the
        # nodes' transient-local model readers, and nothing would arrive)
        qos = MODEL_QOS if spec["type"] == "model" else 10
        publisher = node.create_publisher(kind, spec["topic"], qos)
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)

        @settings(max_examples=int(spec["examples"]), derandomize=True, database=None,
                  deadline=None, phases=(Phase.explicit, Phase.generate),
                  suppress_health_check=list(HealthCheck))
        @given(msg=messages)
        def send(msg: Any) -> None:
            for _ in range(3):
                publisher.publish(msg)
                rclpy.spin_once(node, timeout_sec=0.01)

        send()
        time.sleep(0.5)  # reliable: let the last ones out before the participant goes
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv))
