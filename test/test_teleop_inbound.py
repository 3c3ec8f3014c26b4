"""teleop_mapping behind the inbound layer (lfd_ros.inbound): the hostile inputs an
outside user found — model JSON nesting 100 000 arrays or holding a 401-digit integer on
the transient-local model topic (it killed the node, and a restarted node again), a joint
named twice — and a hold logged at its start, once a second and its end, not per tick."""

from __future__ import annotations

import time

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from test_generator_inbound import Rosout
from test_teleop_mapping import (
    COMMAND_TOPIC,
    MASTER,
    MASTER_POSE,
    SLAVE,
    Arrivals,
    ScriptedMaster,
    sim_slave,
    teleop_parameters,
)

from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.nodes.teleop_mapping import TeleopMappingNode

HOSTILE = {
    "deep nesting": "[" * 100_000 + "]" * 100_000,
    "401-digit integer": '{"type": "assistance", "version": 1, "n_phase_nodes": '
                         + "9" * 401 + "}",
}


@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_hostile_model_json_is_refused_and_a_restarted_node_survives_it_again(
    ros: RosHarness, kind: str,
) -> None:
    # A name of its own: rclpy's /rosout routes a logger by node name, and one process
    # has had other nodes called teleop_mapping in other contexts by now.
    name = f"teleop_hostile_{sorted(HOSTILE).index(kind)}"
    log = Rosout(ros, name)
    publisher = ros.node("hostile").create_publisher(String, "/learner/model", MODEL_QOS)
    publisher.publish(String(data=HOSTILE[kind]))  # latched: every new node gets it
    for _ in range(2):  # the node, then a restarted one receiving the same text
        since = time.monotonic()
        teleop = ros.add(TeleopMappingNode, name, parameter_overrides=teleop_parameters(
            mode="assistance", start_enabled=False))
        assert ros.spin_until(lambda since=since: log.matching("rejected a model",
                                                               since), 30)
        assert teleop.assistance_model is None
        answer = ros.call(teleop, Trigger, "~/enable")  # alive: its services answer
        assert answer is not None and answer.success
        ros.remove(teleop)
    refusal = log.matching("rejected a model")[0]
    assert "topic /learner/model" in refusal


def test_a_master_joint_named_twice_holds_the_slave(ros: RosHarness) -> None:
    master = ScriptedMaster(ros)
    sim_slave(ros)
    commands = Arrivals(ros, COMMAND_TOPIC)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters())
    assert ros.spin_until(lambda: teleop.status == "tracking", 60)
    publisher = master.publisher
    master.publishing = False
    twice = JointState(name=[MASTER[1], *MASTER], position=[-2.0, *MASTER_POSE.tolist()])
    assert ros.spin_until(lambda: (publisher.publish(twice), teleop.status == "holding")[1],
                          30)
    assert "'master_j2' is named twice (also at 0)" in teleop.hold_reason
    assert ros.spin_until(lambda: (publisher.publish(twice), commands.last_is_zero())[1], 30)
    master.publishing = True
    assert ros.spin_until(lambda: teleop.status == "tracking", 30)
    assert len(SLAVE) == 6


def test_a_stale_master_is_logged_at_start_once_a_second_and_at_its_end(
    ros: RosHarness,
) -> None:
    log = Rosout(ros, "teleop_mapping")
    master = ScriptedMaster(ros)
    sim_slave(ros)
    teleop = ros.add(TeleopMappingNode, parameter_overrides=teleop_parameters(
        state_timeout=0.05))
    assert ros.spin_until(lambda: teleop.status == "tracking", 60)
    since = time.monotonic()
    master.publishing = False  # ~2.5 s of stale master at 100 Hz: ~250 ticks whose
    ros.spin_for(2.5)          # reason carries a growing age
    master.publishing = True
    assert ros.spin_until(lambda: any("over after" in line for line in
                                      log.matching("the slave holds", since)), 30)
    holds = log.matching("the slave holds", since)
    assert 2 <= len(holds) <= 6, holds
    assert np.isfinite(teleop.last_output.command).all()
