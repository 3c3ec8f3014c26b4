"""The assistance through the fitting pipeline (issue 11, item 5): a recording with the
slave's state, the reference and the coupling force (the topics teleop_mapping records)
is fitted by ``pipeline.fit``, ``lfd fit --model assistance`` and the learner like any
model type; the channel topics come from the registry (flags, learner parameters); bad
channels are refused naming the topic."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import String
from test_assistance import demonstration, stiffness

from lfd_ros.cli import build_parser, main
from lfd_ros.data import bags
from lfd_ros.data import conversions as conv
from lfd_ros.data.channels import attach_channels, split_channels
from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.errors import DemonstrationError, MissingNameError
from lfd_ros.models.assistance import AssistanceModel
from lfd_ros.models.serialization import load_model, model_from_json
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.learner import SPECS as LEARNER_SPECS
from lfd_ros.nodes.learner import LearnerNode
from lfd_ros.nodes.qos import MODEL_QOS
from lfd_ros.pipeline import FitConfig, fit

P = Parameter

NAMES = ["slave_j1", "slave_j2"]
STATE, REFERENCE, FORCE = ("/slave/joint_states", "/teleop_mapping/reference",
                           "/teleop_mapping/slave_force")
MARKER = "/demonstration_active"


def write_recording(path: Path, n_demos: int = 3, *, force: bool = True,
                    force_width: int = 2) -> Path:
    """A bag like teleop_mapping's: per demonstration a marker pair, the slave state, the
    reference (JointState) and the force on the slave (Float64MultiArray)."""
    start = 100.0
    with bags.BagWriter(path, overwrite=True) as bag:
        types = bag.types
        for seed in range(n_demos):
            times, reference, slave, coupling = demonstration(seed)
            times = times + start
            bag.write(MARKER, conv.BOOL, conv.make_bool(types, True), times[0] - 1e-3)
            for k, t in enumerate(times):
                bag.write(STATE, conv.JOINT_STATE,
                          conv.make_joint_state(types, t, NAMES, slave[k]), t)
                bag.write(REFERENCE, conv.JOINT_STATE,
                          conv.make_joint_state(types, t, NAMES, reference[k]), t)
                if force:
                    values = np.resize(coupling[k], force_width)
                    bag.write(FORCE, conv.FLOAT64_MULTI_ARRAY,
                              conv.make_multi_array(types, values), t)
            bag.write(MARKER, conv.BOOL, conv.make_bool(types, False), times[-1] + 1e-3)
            start = times[-1] + 2.0
    return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_recording(tmp_path_factory.mktemp("assistance") / "teleop")


def config(bag: Path, **changes: object) -> FitConfig:
    return FitConfig(bags=(str(bag),), topic=STATE, joints=tuple(NAMES), split="marker",
                     marker_topic=MARKER, model="assistance", n_components=8, **changes)


def test_the_pipeline_fits_the_assistance_from_a_recording(recording: Path,
                                                          tmp_path: Path) -> None:
    result = fit(config(recording, output=str(tmp_path / "assistance.json")))
    model = result.model
    assert isinstance(model, AssistanceModel)
    assert model.names_ == tuple(NAMES) and model.n_demonstrations_ == 3
    # The recording's real durations are kept (no time normalisation for this type).
    assert model.mean_duration_ == pytest.approx(np.mean([4.0, 4.2, 4.4]), abs=0.02)
    phases = np.linspace(0.15, 0.85, 15)
    learned = model.assistance_batch(phases).stiffness
    truth = np.asarray(stiffness(phases))[:, None]
    assert np.abs(learned / truth - 1.0).max() < 0.25
    summary = result.summary()
    assert summary["model"] == "assistance" and summary["demonstrations"] == 3
    assert 0 < summary["reproduction_error"] < 0.01  # m: the learned reference
    assert not summary["unidentified"]
    loaded = load_model(tmp_path / "assistance.json")
    assert isinstance(loaded, AssistanceModel) and loaded.names_ == tuple(NAMES)
    np.testing.assert_allclose(loaded.assistance_at(0.4).stiffness,
                               model.assistance_at(0.4).stiffness)


def test_lfd_fit_model_assistance(recording: Path, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    output = tmp_path / "model.json"
    assert main(["fit", str(recording), "--topic", STATE, "--joints", *NAMES, "--split",
                 "marker", "--marker-topic", MARKER, "--model", "assistance",
                 "--n-components", "8", "-o", str(output)]) == 0
    out = capsys.readouterr().out
    assert "model: assistance" in out and "stiffness_range" in out
    assert load_model(output).to_dict()["type"] == "assistance"


def test_a_missing_or_mismatched_channel_is_one_clear_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    no_force = write_recording(tmp_path / "no_force", 1, force=False)
    arguments = ["fit", str(no_force), "--topic", STATE, "--split", "marker",
                 "--marker-topic", MARKER, "--model", "assistance"]
    assert main(arguments) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and FORCE in err
    wide = write_recording(tmp_path / "wide", 1, force_width=3)
    assert main(["fit", str(wide), *arguments[2:]]) == 2
    err = capsys.readouterr().err
    assert "channel force" in err and "slave_j1" in err
    # An unknown channel name in a configuration is refused by name.
    with pytest.raises(ValueError, match="no model type reads a channel 'torque'"):
        FitConfig(model="assistance", channel_topics={"torque": "/x"}).validate(
            require_bags=False)


def test_channels_are_attached_by_name_or_position_and_paired_by_count() -> None:
    times = np.linspace(0.0, 1.0, 11)
    state = Demonstration(times=times, positions=np.column_stack([times, -times]),
                          names=("a", "b"))
    named = Demonstration(times=times[::2], positions=np.column_stack([2 * times[::2],
                                                                       times[::2]]),
                          names=("b", "a"))
    unnamed = Demonstration(times=times, positions=np.ones((11, 2)), names=("q0", "q1"))
    attached = attach_channels(DemonstrationSet([state]), {
        "reference": DemonstrationSet([named]), "force": DemonstrationSet([unnamed])})
    names, positions, channels = split_channels(attached[0], ("reference", "force"))
    assert names == ("a", "b")
    np.testing.assert_allclose(positions, state.positions)
    np.testing.assert_allclose(channels["reference"], np.column_stack([times, 2 * times]))
    np.testing.assert_allclose(channels["force"], 1.0)
    with pytest.raises(DemonstrationError, match="channel force: 2 demonstrations"):
        attach_channels(DemonstrationSet([state]),
                        {"force": DemonstrationSet([unnamed, unnamed])})
    three = Demonstration(times=times, positions=np.ones((11, 3)))
    with pytest.raises(MissingNameError, match="channel force has dimensions"):
        attach_channels(DemonstrationSet([state]), {"force": DemonstrationSet([three])})
    later = Demonstration(times=times + 5.0, positions=np.ones((11, 2)))
    with pytest.raises(DemonstrationError, match="misses"):
        attach_channels(DemonstrationSet([state]), {"force": DemonstrationSet([later])})


def test_the_channel_topics_are_derived_from_the_registry() -> None:
    parser = build_parser()
    fit_parser = parser._subparsers._group_actions[0].choices["fit"]  # type: ignore[union-attr]
    flags = {option for action in fit_parser._actions for option in action.option_strings}
    assert {"--reference-topic", "--force-topic"} <= flags
    learner = {spec.name: spec for spec in LEARNER_SPECS}
    assert learner["reference_topic"].default == REFERENCE
    assert learner["force_topic"].default == FORCE


def test_the_learner_fits_and_publishes_an_assistance_model(ros: RosHarness,
                                                           recording: Path) -> None:
    learner = ros.add(LearnerNode, parameter_overrides=[
        P("bag_paths", value=[str(recording)]), P("topic", value=STATE),
        P("joints", value=NAMES), P("split", value="marker"), P("marker_topic", value=MARKER),
        P("model_type", value="assistance"), P("n_components", value=8)])
    received: list[String] = []
    ros.node("model_listener").create_subscription(String, "/learner/model", received.append,
                                                   MODEL_QOS)
    assert ros.spin_until(lambda: bool(received) and not learner.busy, 120)
    assert learner.last_result is not None
    model = model_from_json(received[-1].data)
    assert isinstance(model, AssistanceModel) and list(model.names_) == NAMES
