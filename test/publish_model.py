"""A separate process that publishes one model file, latched, on a model topic until it is
stopped (SIGTERM, SIGINT): ``publish_model.py DOMAIN TOPIC FILE``. It prints ``published`` once the
message is out. A large model's publishing (the string's conversion) then holds this
process's GIL, not that of the node under test."""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from lfd_ros.nodes.qos import MODEL_QOS


def main() -> None:
    domain, topic, path = sys.argv[1:4]
    text = open(path).read()
    rclpy.init(domain_id=int(domain), signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("model_file_publisher")
    publisher = node.create_publisher(String, topic, MODEL_QOS)
    while publisher.get_subscription_count() == 0:
        time.sleep(0.05)
    publisher.publish(String(data=text))
    print("published", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
