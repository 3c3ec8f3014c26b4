"""A node whose construction fails is destroyed before the error leaves it
(lfd_ros.nodes.construction). Before, a teleop_mapping refused at start (a bad parameter)
stayed half-built in the process, and every later teleop_mapping of the process — in
other contexts, as each test's harness has — logged into the dead one's /rosout
registration: its lines never reached /rosout (the fuzz tests' refusal checks then saw no
log at all when they ran after tests/test_teleop_mapping.py's refusals)."""

from __future__ import annotations

import pytest
from test_generator_inbound import Rosout
from test_teleop_mapping import teleop_parameters

from lfd_ros.nodes.harness import RosHarness, unique_domain_id
from lfd_ros.nodes.teleop_mapping import TeleopMappingNode


def test_a_node_refused_at_start_leaves_the_next_one_of_its_name_its_log() -> None:
    with unique_domain_id() as domain:
        for _ in range(2):  # the refused node's harness goes away between the two
            with RosHarness(domain_id=domain) as ros:
                with pytest.raises(ValueError, match="sign has 3 values"):
                    ros.add(TeleopMappingNode, "construction_probe",
                            parameter_overrides=teleop_parameters(sign=[1.0, -1.0, 1.0]))
        with RosHarness(domain_id=domain) as ros:
            log = Rosout(ros, "construction_probe")
            node = ros.add(TeleopMappingNode, "construction_probe",
                           parameter_overrides=teleop_parameters())
            node.get_logger().warning("a line of the node built after the refused ones")
            assert ros.spin_until(lambda: log.matching("built after the refused"), 60), \
                log.lines
