"""The inbound layer (lfd_ros.inbound): every refusal names the source, field and index;
what is accepted is finite and means one thing. ROS-free: messages are plain objects."""

from __future__ import annotations

import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lfd_ros.control.conditions import ConditionLog
from lfd_ros.data.conversions import POSE_NAMES
from lfd_ros.data.demonstration import Demonstration, DemonstrationSet
from lfd_ros.errors import InputError, MissingNameError
from lfd_ros.inbound import (
    JointSelector,
    StampCheck,
    check_multi_array,
    check_per_dimension,
    check_pose,
    check_twist,
    check_vector,
    check_wrench,
    parse_model_json,
    point_coordinates,
    pose_coordinates,
    read_model_file,
    stamped_goal,
)
from lfd_ros.inbound.stamps import AHEAD, BEHIND, STAMPED, UNSTAMPED
from lfd_ros.models.dmp import DMP
from lfd_ros.models.serialization import ModelFormatError, model_to_json


def joint_state(names, position, velocity=(), effort=()):
    return SimpleNamespace(name=list(names), position=list(position),
                           velocity=list(velocity), effort=list(effort))


def xyz(x, y, z):
    return SimpleNamespace(x=x, y=y, z=z)


# ------------------------------------------------------------------ JointState


def test_a_repeated_joint_name_is_refused_whatever_order_the_values_come_in() -> None:
    select = JointSelector(["j1", "j2"], "/joint_states")
    with pytest.raises(InputError) as refused:
        select(joint_state(["j1", "j2", "j1"], [-3.0, 0.2, 0.1]))
    err = refused.value
    assert (err.source, err.field, err.index) == ("/joint_states", "name", 2)
    assert "'j1' is named twice (also at 0)" in str(err)


def test_joints_are_picked_by_name_in_the_wanted_order() -> None:
    select = JointSelector(["b", "a"], "/js")
    reading = select(joint_state(["a", "finger", "b"], [1.0, 0.0, 2.0], [0.1, 0.0, 0.2]))
    assert reading.position.tolist() == [2.0, 1.0]
    assert reading.velocity.tolist() == [0.2, 0.1]
    assert reading.effort is None
    with pytest.raises(InputError, match=r"/js: position\[1\]: 'finger' is nan"):
        select(joint_state(["a", "finger", "b"], [1.0, math.nan, 2.0]))  # unused, still bad


def test_velocities_not_one_per_name_or_not_finite_are_ignored() -> None:
    select = JointSelector(["a"], "/js")
    assert select(joint_state(["a", "b"], [1.0, 2.0], [0.5])).velocity is None
    assert select(joint_state(["a", "b"], [1.0, 2.0], [math.inf, 0.0])).velocity is None
    assert select(joint_state(["a", "b"], [1.0, 2.0], [], [3.0, 4.0])).effort.tolist() == [3.0]


def test_position_count_missing_joint_and_nan_are_refused_with_where() -> None:
    select = JointSelector(["a", "b"], "/js")
    with pytest.raises(InputError, match=r"/js: position: 1 values for 2 names"):
        select(joint_state(["a", "b"], [1.0]))
    with pytest.raises(MissingNameError, match="no joint named b; joints: a, c"):
        select(joint_state(["a", "c"], [1.0, 2.0]))
    with pytest.raises(InputError, match=r"/js: position\[3\]: 'b' is nan"):
        select(joint_state(["x", "y", "a", "b"], [0, 0, 1.0, math.nan]))


def test_a_good_message_after_a_refused_one_is_used() -> None:
    select = JointSelector(["a"], "/js")
    with pytest.raises(InputError):
        select(joint_state(["a", "a"], [1.0, 2.0]))
    assert select(joint_state(["a", "b"], [1.5, 2.0])).position.tolist() == [1.5]


@given(st.lists(st.sampled_from(["a", "b", "c", "ä", ""]), max_size=8),
       st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8))
def test_any_joint_state_is_refused_with_input_error_or_read_finite(names, values) -> None:
    select = JointSelector(["a", "b"], "/js")
    try:
        reading = select(joint_state(names, values))
    except (InputError, MissingNameError):
        return
    assert len(set(names)) == len(names) and np.isfinite(values).all()
    assert reading.position.shape == (2,)


# ------------------------------------------------------------------ geometry


def test_a_pose_near_unit_is_normalised_far_from_unit_refused() -> None:
    pose = check_pose([1, 2, 3, 0, 0, 0, 1.02], "/pose")
    assert np.linalg.norm(pose[3:]) == pytest.approx(1.0)
    with pytest.raises(InputError, match=r"/pose: pose.orientation: not a unit quaternion "
                                         r"\(norm 0"):
        check_pose([1, 2, 3, 0, 0, 0, 0], "/pose")
    with pytest.raises(InputError, match=r"pose.position.y: is nan"):
        check_pose([1, math.nan, 3, 0, 0, 0, 1], "/pose")
    with pytest.raises(InputError, match=r"pose.orientation.w: is inf"):
        check_pose([1, 2, 3, 0, 0, 0, math.inf], "/pose")


def test_twists_and_wrenches_name_the_non_finite_axis() -> None:
    twist = SimpleNamespace(linear=xyz(0, 0, 0), angular=xyz(0, math.nan, 0))
    with pytest.raises(InputError, match=r"/cmd: twist.angular.y: is nan"):
        check_twist(twist, "/cmd")
    wrench = SimpleNamespace(force=xyz(1, 2, 3), torque=xyz(4, 5, 6))
    assert check_wrench(wrench, "/w").tolist() == [1, 2, 3, 4, 5, 6]


# ------------------------------------------------------------------ vectors


def test_vectors_need_one_finite_value_per_dimension() -> None:
    names = ("x", "y")
    assert check_vector([1, 2], "~/goal", names).tolist() == [1.0, 2.0]
    with pytest.raises(InputError, match=r"~/goal: data: 3 values; needs 2 \(x, y\)"):
        check_vector([1, 2, 3], "~/goal", names)
    with pytest.raises(InputError, match=r"~/goal: data\[1\]: y is -inf"):
        check_vector([1, -math.inf], "~/goal", names)
    msg = SimpleNamespace(data=[9.0, 1.0, 2.0], layout=SimpleNamespace(data_offset=1))
    assert check_multi_array(msg, "/c", names).tolist() == [1.0, 2.0]
    msg.layout.data_offset = 7
    with pytest.raises(InputError, match=r"layout\.data_offset: 7 is beyond the 3 values"):
        check_multi_array(msg, "/c", names)


def test_a_parameter_list_that_does_not_fit_the_model_names_its_length_and_the_need() -> None:
    check_per_dimension("max_velocity", [0.5], ("x", "y"))
    check_per_dimension("max_velocity", [], ("x", "y"))
    with pytest.raises(InputError) as refused:
        check_per_dimension("workspace_lower", [0.0] * 7, ("x", "y"))
    assert str(refused.value) == (
        "parameter workspace_lower: length: has 7 values; the model has 2 dimensions (x, y): "
        "give 1 value for all, 2 (one per dimension) or [] for none")


# ------------------------------------------------------------------ model JSON


def _small_model_json() -> str:
    t = np.linspace(0.0, 1.0, 50)
    demo = Demonstration(times=t, positions=np.stack([t, t**2], axis=1), names=["a", "b"])
    return model_to_json(DMP(n_weights=5).fit(DemonstrationSet([demo])))


@pytest.mark.parametrize("text, cause", [
    ("[" * 100_000 + "]" * 100_000, "nests too deeply"),
    ("not json", "not valid JSON"),
    ("[1, 2]", None),
    ('{"type": "dmp", "n_weights": ' + "9" * 401 + "}", None),
    ('{"type": "dmp", "weights": "many"}', None),
    ('{"type": "no such model"}', "unknown model type"),
])
def test_hostile_model_text_is_one_model_format_error(text: str, cause: str | None) -> None:
    with pytest.raises(ModelFormatError, match=cause) as refused:
        parse_model_json(text, "topic /learner/model")
    assert str(refused.value).startswith("topic /learner/model: ")


def test_a_valid_model_with_extreme_numbers_is_a_model_or_a_model_format_error() -> None:
    data = json.loads(_small_model_json())
    for key in data:
        for extreme in (10**400, -(10**30), 1e308, 5e-324, "NaN", [], {}):
            hostile = json.dumps({**data, key: extreme})
            try:
                model = parse_model_json(hostile, "m")
            except ModelFormatError as err:
                assert str(err).startswith("m: ")
            else:
                assert model.n_dims == 2


def test_model_text_over_the_limit_is_refused_before_parsing(tmp_path) -> None:
    text = _small_model_json()
    assert parse_model_json(text, "m").names_
    with pytest.raises(ModelFormatError, match=r"over the limit of 100 bytes \(max_model_bytes\)"):
        parse_model_json(text, "m", max_bytes=100)
    path = tmp_path / "model.json"
    path.write_text(text)
    with pytest.raises(ModelFormatError, match=str(path)):
        read_model_file(path, max_bytes=100)
    assert read_model_file(path).names_
    with pytest.raises(ModelFormatError, match="cannot read the model file"):
        read_model_file(tmp_path / "missing.json")


# ------------------------------------------------------------------ stamps


def test_stamp_decisions_and_when_they_change() -> None:
    check = StampCheck("/js")
    assert check.measured_at(10.0, 1000.0, 999.5) == pytest.approx(9.5)
    assert (check.verdict, check.changed) == (STAMPED, True)
    assert "0.500 s before arrival" in check.describe()
    check.measured_at(10.01, 1000.01, 999.51)
    assert not check.changed
    assert check.measured_at(11.0, 1001.0, 5.0) == 11.0
    assert (check.verdict, check.changed) == (BEHIND, True)
    assert "another clock" in check.describe()
    assert check.measured_at(11.0, 1001.0, 1002.0) == 11.0 and check.verdict == AHEAD
    assert check.measured_at(11.0, 1001.0, 0.0) == 11.0 and check.verdict == UNSTAMPED
    assert check.measured_at(11.0, 1001.0, math.nan) == 11.0 and check.verdict == UNSTAMPED
    # within the clocks' granularity a stamp just after its arrival is the same clock
    assert check.measured_at(11.0, 1001.0, 1001.001) == 11.0 and check.verdict == STAMPED


# ------------------------------------------------------------------ condition log


def test_a_condition_is_logged_at_its_start_at_most_once_a_second_and_at_its_end() -> None:
    log = ConditionLog(interval=1.0)
    lines = [log.update("hold", f"state {0.1 + k * 0.005:.3f} s old", k * 0.005)
             for k in range(400)]  # 2 s of ticks at 200 Hz
    logged = [line for line in lines if line is not None]
    assert logged[0].text == "state 0.100 s old" and not logged[0].end
    assert len(logged) == 2 and "(for 1.0 s)" in logged[1].text
    end = log.update("hold", None, 2.5)
    assert end.end and end.text == "state 2.095 s old: over after 2.5 s"
    assert log.update("hold", None, 2.6) is None
    assert log.update("hold", "again", 3.0).text == "again"


def test_an_update_too_soon_for_a_line_is_said_once_the_interval_has_passed() -> None:
    log = ConditionLog(interval=1.0)
    assert log.update("/cmd", "refused: 2 values", 0.0).text == "refused: 2 values"
    assert log.update("/cmd", "refused: nan", 0.3) is None  # too soon: kept for later
    assert log.due(0.9) == []
    (line,) = log.due(1.0)
    assert line.text == "refused: nan (for 1.0 s)" and line.key == "/cmd"
    assert log.due(2.5) == []  # nothing new since: no more reminders


# --------------------------------------------------------------------------- point / pose goals


def test_a_point_or_pose_goal_gives_the_models_coordinates_in_its_frame() -> None:
    point = stamped_goal(point_coordinates(0.4, -0.1, 0.3), "", ("x", "y", "z"),
                         "panda_link0", "/g")
    np.testing.assert_array_equal(point, [0.4, -0.1, 0.3])
    pose = pose_coordinates([0.4, -0.1, 0.3, 0.0, 0.0, 0.0, 1.02], "/g")  # normalised
    np.testing.assert_allclose(
        stamped_goal(pose, "/panda_link0", POSE_NAMES, "panda_link0", "/g"),
        [0.4, -0.1, 0.3, 0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(  # a tool-point goal from a pose: its position
        stamped_goal(pose, "panda_link0", ("x", "y", "z"), "panda_link0", "/g"),
        [0.4, -0.1, 0.3])


@pytest.mark.parametrize(("coordinates", "frame_id", "names", "reason"), [
    ({"x": 0.1, "y": 0.2, "z": 0.3}, "world", ("x", "y", "z"),
     "/g: header.frame_id: is 'world'; goals are taken in 'base'"),
    ({"x": 0.1, "y": 0.2, "z": 0.3}, "", ("x", "y", "z", "qx", "qy", "qz", "qw"),
     "/g: goal: gives x, y, z; the model's goal needs x, y, z, qx"),
    ({"x": 0.1, "y": 0.2, "z": 0.3}, "", ("j1", "j2"), "needs j1, j2"),
    ({"x": 0.1, "y": float("inf"), "z": 0.3}, "", ("x", "y", "z"), "/g: goal[1]: y is inf"),
])
def test_a_point_goal_in_another_frame_or_without_the_coordinates_is_refused(
        coordinates: dict[str, float], frame_id: str, names: tuple[str, ...],
        reason: str) -> None:
    with pytest.raises(InputError, match=re.escape(reason)):
        stamped_goal(coordinates, frame_id, names, "base", "/g")


def test_a_pose_goal_with_a_zero_quaternion_is_refused() -> None:
    with pytest.raises(InputError, match="orientation"):
        pose_coordinates([0.4, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0], "/g")
