"""A master and a slave arm publishing numbered JointStates, as a separate process for the
recorder tests: ``python test/sequenced_arms.py LOG RATE_HZ``.

Every period (``RATE_HZ``, absolute deadlines) it publishes one ``sensor_msgs/JointState``
on ``/master/joint_states`` (the 7 Panda joints) and one on ``/slave/joint_states`` (the 6
UR joints), reliably (depth 1000), each with its sequence number as ``header.frame_id``. On
SIGINT / SIGTERM it writes ``LOG``: one line per message, ``topic seq before after`` (the
wall-clock ns just before and just after its ``publish``), and exits 0.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from pathlib import Path

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from lfd_ros.nodes.runner import configure_transport

MASTER = [f"panda_joint{i}" for i in range(1, 8)]
SLAVE = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
         "wrist_2_joint", "wrist_3_joint"]
MASTER_START = [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]
SLAVE_START = [0.1, -1.5, 1.5, -1.57, 1.6, 0.8]
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def main(log: Path, rate_hz: float) -> None:
    """Publish until SIGINT / SIGTERM, then write ``log``."""
    configure_transport()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stopping: list[int] = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, frame: stopping.append(number))
    node = rclpy.create_node("sequenced_arms")
    arms = [(node.create_publisher(JointState, "/master/joint_states", QOS), MASTER,
             MASTER_START),
            (node.create_publisher(JointState, "/slave/joint_states", QOS), SLAVE,
             SLAVE_START)]
    lines: list[str] = []
    period_ns = round(1e9 / rate_hz)
    deadline = time.monotonic_ns()
    seq = 0
    while not stopping:
        wave = 0.05 * math.sin(2 * math.pi * 0.5 * seq / rate_hz)
        for publisher, names, start in arms:
            msg = JointState(name=names, position=[q + wave for q in start],
                             velocity=[0.0] * len(names))
            msg.header.frame_id = str(seq)
            before = time.time_ns()
            publisher.publish(msg)
            lines.append(f"{publisher.topic_name} {seq} {before} {time.time_ns()}\n")
        seq += 1
        deadline += period_ns
        pause = deadline - time.monotonic_ns()
        if pause > 0:
            time.sleep(pause * 1e-9)
    log.write_text("".join(lines))
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main(Path(sys.argv[1]), float(sys.argv[2]))
