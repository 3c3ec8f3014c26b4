"""Fuzzing the learner's ``~/fit`` service in-process (issue 19, item 2). A Trigger request
has no fields: what a caller controls is the bag the learner is pointed at, so the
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

from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.learner import LearnerNode
from lfd_ros.nodes.qos import MODEL_QOS

P = Parameter
BAG = ROOT / "bags" / "arm_7dof"
MCAP = (BAG / "arm_7dof.mcap").read_bytes()
METADATA = (BAG / "metadata.yaml").read_text()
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

