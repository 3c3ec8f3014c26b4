"""Fuzzing the learner's ``~/fit`` service and its ``/robot_description`` in-process. A
Trigger request has no fields: what a caller controls is the bag the learner is pointed at, so the
generated inputs are bags — the bundled arm bag truncated anywhere, with bytes overwritten
anywhere, random bytes, a garbage ``metadata.yaml`` — behind ``bag_paths``; one node for
the test, one fit per example.

Properties: every ``~/fit`` call is answered (a fit that raises must not leave the caller
waiting forever); a bag it cannot use is answered ``success: false`` with the bag's path in
the message and an ERROR line on /rosout; the node survives; a valid bag afterwards fits
and publishes the model; its services answer.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from fuzz_rig import Rosout, answers
from hypothesis import given, settings
from hypothesis import strategies as st
from node_processes import ROOT
from rclpy.parameter import Parameter
from std_msgs.msg import String
from std_srvs.srv import Trigger
from test_nodes import ARM

from lfd_ros.kinematics import bundled_urdf
from lfd_ros.kinematics.urdf import MAX_URDF_BYTES
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.learner import LearnerNode
from lfd_ros.nodes.qos import MODEL_QOS

P = Parameter
BAG = ROOT / "bags" / "arm_7dof"
MCAP = (BAG / "arm_7dof.mcap").read_bytes()
METADATA = (BAG / "metadata.yaml").read_text()
PANDA_URDF = bundled_urdf("panda")
#: s one fit may take before the call counts as never answered (a broken bag fails in
#: well under 1 s, a full fit takes ~2 s).
ANSWER_TIMEOUT = 20.0


@st.composite
def broken_bags(draw: st.DrawFn) -> tuple[str, bytes, str | None]:
    """``(kind, mcap bytes, metadata.yaml text or None)`` of a bag folder."""
    kind = draw(st.sampled_from(["truncated", "overwritten", "random", "metadata", "empty"]))
    metadata: str | None = METADATA
    if kind == "truncated":
        data = MCAP[:draw(st.integers(0, len(MCAP) - 1))]
    elif kind == "overwritten":
        at = draw(st.integers(0, len(MCAP) - 64))
        data = MCAP[:at] + draw(st.binary(min_size=1, max_size=64)) + MCAP[at + 64:]
    elif kind == "random":
        data = draw(st.binary(max_size=4096))
    elif kind == "metadata":
        data = MCAP
        metadata = draw(st.sampled_from(["", "[", "rosbag2_bagfile_information: 7",
                                         "a: " + "[" * 10000, METADATA[:500],
                                         METADATA.replace("arm_7dof.mcap", "other.mcap")]))
    else:
        data, metadata = b"", None
    return kind, data, metadata


def test_every_fit_call_is_answered_and_a_broken_bag_refused_with_its_path(
        ros: RosHarness, tmp_path: Path) -> None:
    rosout = Rosout(ros, "learner")
    models: list[String] = []
    ros.node("model_listener").create_subscription(String, "/learner/model", models.append,
                                                   MODEL_QOS)
    learner = ros.add(LearnerNode, parameter_overrides=[
        P("joints", value=ARM), P("n_weights", value=10)])
    client = ros.node("fit_client")
    counter = iter(range(10**6))

    @settings(max_examples=15)
    @given(bag=broken_bags())
    def fit(bag: tuple[str, bytes, str | None]) -> None:
        kind, data, metadata = bag
        folder = tmp_path / f"bag_{next(counter)}"
        folder.mkdir()
        (folder / "arm_7dof.mcap").write_bytes(data)
        if metadata is not None:
            (folder / "metadata.yaml").write_text(metadata)
        result, = learner.set_parameters([P("bag_paths", value=[str(folder)])])
        assert result.successful, result.reason
        started = time.monotonic()
        response = ros.call(client, Trigger, "/learner/fit", timeout=ANSWER_TIMEOUT)
        assert response is not None, (
            f"~/fit on a {kind} bag ({len(data)} bytes) was not answered within "
            f"{ANSWER_TIMEOUT} s (the learner is busy: {learner.busy})")
        if response.success:
            return  # the damage missed what the fit reads
        assert str(folder) in response.message or folder.name in response.message, \
            f"~/fit on a {kind} bag: the answer does not name the bag: {response.message!r}"
        assert ros.spin_until(lambda: rosout.count(started) > 0, 10), \
            f"~/fit on a {kind} bag failed without a WARN/ERROR line"
        shutil.rmtree(folder)

    fit()
    learner.set_parameters([P("bag_paths", value=[str(BAG)])])
    count = len(models)
    response = ros.call(client, Trigger, "/learner/fit", timeout=ANSWER_TIMEOUT)
    assert response is not None and response.success, response
    assert ros.spin_until(lambda: len(models) > count, 30)
    assert answers(ros, "/learner")



@st.composite
def descriptions(draw: st.DrawFn) -> str:
    """A ``/robot_description`` text: any text, XML that is no URDF, the Panda's URDF cut
    anywhere or with a joint's origin made non-finite, or too large."""
    kind = draw(st.sampled_from(["text", "xml", "cut", "nan", "huge"]))
    if kind == "text":
        return draw(st.text(max_size=200))
    if kind == "xml":
        return draw(st.sampled_from(["<robot/>", "<robot name='r'><link name='a'/></robot>",
                                     "<" * 1000, "<?xml version='1.0'?><html/>"]))
    if kind == "cut":
        return PANDA_URDF[:draw(st.integers(1, len(PANDA_URDF) - 1))]
    if kind == "nan":
        return PANDA_URDF.replace('xyz="0 0 0.333"', 'xyz="0 0 nan"', 1)
    return "<robot>" + " " * (MAX_URDF_BYTES + 1) + "</robot>"


def test_any_robot_description_is_survived_and_a_bad_one_fails_the_fit_with_a_reason(
        ros: RosHarness) -> None:
    """``robot: robot_description`` with generated descriptions on ``/robot_description``:
    the learner survives each; a fit on one that gives no chain is answered
    ``success: false`` with the reason and logged; the Panda's URDF afterwards fits."""
    rosout = Rosout(ros, "learner")
    learner = ros.add(LearnerNode, parameter_overrides=[
        P("bag_paths", value=[str(BAG)]), P("joints", value=ARM), P("model_type", value="jtds"),
        P("robot", value="robot_description"), P("base_link", value="panda_link0"),
        P("tip_link", value="panda_link8"), P("n_components", value=1),
        P("fit_on_start", value=False)])
    publisher = ros.node("robot_state_publisher").create_publisher(
        String, "/robot_description", MODEL_QOS)
    client = ros.node("fit_client")
    publisher.publish(String(data=PANDA_URDF))
    assert ros.spin_until(lambda: learner._description == PANDA_URDF, 30)

    @settings(max_examples=12)
    @given(text=descriptions())
    def feed(text: str) -> None:
        started = time.monotonic()
        publisher.publish(String(data=text))
        ros.spin_for(0.3)
        taken = learner._description == text
        assert taken or learner._description is not None  # refused: the last good kept
        response = ros.call(client, Trigger, "/learner/fit", timeout=ANSWER_TIMEOUT)
        assert response is not None, "~/fit was not answered"
        if not taken:  # not XML, or too large: refused on arrival, logged
            assert ros.spin_until(lambda: rosout.count(started) > 0, 10)
        elif not response.success:
            assert "robot description" in response.message, response.message
            assert ros.spin_until(lambda: rosout.count(started) > 0, 10)

    feed()
    publisher.publish(String(data=PANDA_URDF))
    assert ros.spin_until(lambda: learner._description == PANDA_URDF, 30)
    response = ros.call(client, Trigger, "/learner/fit", timeout=ANSWER_TIMEOUT)
    assert response is not None and response.success, response
    assert answers(ros, "/learner")
