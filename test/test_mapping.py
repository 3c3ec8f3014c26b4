"""Master → slave mapping between two different arms: joint space (different joint counts,
sign, scale, offset, limits, the transpose back for force feedback) and task space
(scaling, base rotation and offset, workspace box, orientation modes, wrench back)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_ros.control.mapping import (
    JointMapping,
    PoseMapping,
    quaternion_multiply,
    rotation_matrix,
)

# A 7-joint master onto a 6-joint slave: master joints 2 and 5 drive nothing, slave
# joint 5 is held at its offset.
SEVEN_TO_SIX = {
    "n_master_joints": 7,
    "master_index": (0, 1, 3, 4, 6, None),
    "sign": (1, -1, 1, 1, -1, 1),
    "scale": (1.0, 1.0, 0.5, 2.0, 1.0, 1.0),
    "offset": (0.0, 0.1, 0.0, -0.2, 0.0, 0.7),
    "lower": (-2.0, -1.0, -1.0, -1.5, -3.0, -0.5),
    "upper": (2.0, 1.0, 1.0, 1.5, 3.0, 0.5),
}


def quaternion_about(axis: list[float], angle: float) -> np.ndarray:
    unit = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.array([*(unit * math.sin(angle / 2)), math.cos(angle / 2)])


def test_seven_joint_master_onto_six_joint_slave() -> None:
    mapping = JointMapping(**SEVEN_TO_SIX)
    assert mapping.n_slave_joints == 6
    master = np.array([0.3, 0.4, 9.0, 0.6, 0.2, 9.0, -0.5])
    expected = [0.3, -0.4 + 0.1, 0.5 * 0.6, 2.0 * 0.2 - 0.2, 0.5, 0.5]  # last: 0.7 → 0.5
    np.testing.assert_allclose(mapping.map(master), expected)


def test_the_slave_reference_is_clipped_to_the_slave_limits() -> None:
    mapping = JointMapping(**SEVEN_TO_SIX)
    far = np.array([5.0, -5.0, 0.0, 5.0, -5.0, 0.0, -5.0])
    lower, upper = mapping.limits
    reference = mapping.map(far)
    np.testing.assert_allclose(reference, [2.0, 1.0, 1.0, -1.5, 3.0, 0.5])
    assert ((reference >= lower) & (reference <= upper)).all()
    assert mapping.at_limit(reference).tolist() == [True, True, True, True, True, True]
    assert not mapping.at_limit(np.zeros(6)).any()


def test_velocity_mapping_is_the_linear_part() -> None:
    mapping = JointMapping(**SEVEN_TO_SIX)
    velocity = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    np.testing.assert_allclose(mapping.map_velocity(velocity), [1, -1, 0.5, 2, -1, 0])


def test_force_feedback_goes_back_by_the_transpose_and_keeps_power() -> None:
    mapping = JointMapping(**SEVEN_TO_SIX)
    rng = np.random.default_rng(3)
    slave_effort = rng.normal(size=6)
    master_velocity = rng.normal(size=7)
    master_effort = mapping.to_master(slave_effort)
    np.testing.assert_allclose(master_effort, mapping.matrix.T @ slave_effort)
    assert master_effort[2] == 0.0 and master_effort[5] == 0.0  # no slave joint follows
    assert master_effort.dot(master_velocity) == pytest.approx(
        slave_effort.dot(mapping.map_velocity(master_velocity)))


def test_force_feedback_direction_follows_the_sign() -> None:
    mapping = JointMapping(**SEVEN_TO_SIX)
    # The slave's joint 1 (mirrored master joint 1) is pushed positive: the master feels
    # it negative, in the direction that moves the slave joint the same way.
    push = np.zeros(6)
    push[1] = 2.0
    master_effort = mapping.to_master(push)
    assert master_effort[1] == -2.0
    assert np.count_nonzero(master_effort) == 1
    # A scaled joint (slave 3 = 2 × master 4): the master feels twice the slave's effort.
    push = np.zeros(6)
    push[3] = 1.0
    assert mapping.to_master(push)[4] == 2.0


def test_from_names() -> None:
    master = [f"m{i}" for i in range(7)]
    slave = [f"s{i}" for i in range(6)]
    sources: dict[str, str | None] = {f"s{i}": f"m{j}" for i, j in enumerate((0, 1, 3, 4, 6))}
    sources["s5"] = None
    mapping = JointMapping.from_names(master, slave, sources, sign=SEVEN_TO_SIX["sign"])
    assert mapping.master_index == (0, 1, 3, 4, 6, None)
    with pytest.raises(ValueError, match="'m9', which is not a master joint"):
        JointMapping.from_names(master, slave, {**sources, "s2": "m9"})
    with pytest.raises(ValueError, match="slave joint 's4' has no source"):
        JointMapping.from_names(master, slave, {k: v for k, v in sources.items()
                                                if k != "s4"})
    with pytest.raises(ValueError, match="'elbow' is not a slave joint"):
        JointMapping.from_names(master, slave, {**sources, "elbow": "m0"})


@pytest.mark.parametrize(("change", "message"), [
    ({"n_master_joints": 6, "master_index": (0, 1, 2, 9, 4, 5)},
     r"master_index\[3\] = 9: the master has 6 joints"),
    ({"master_index": (0, 1, -1, 4, 6, None)}, r"master_index\[2\] = -1"),
    ({"master_index": (0, 1, 2.5, 4, 6, None)}, r"master_index\[2\] = 2.5"),
    ({"sign": (1, 1, 0.5, 1, 1, 1)}, r"sign\[2\] = 0.5: must be \+1 or -1"),
    ({"scale": (1, 1, 1, 1, -2, 1)}, r"scale\[4\] = -2.0: must be a finite number > 0"),
    ({"scale": (1, 1, 1, 1, 1, 0)}, r"scale\[5\]"),
    ({"offset": (0, 0, math.nan, 0, 0, 0)}, r"offset\[2\] = nan"),
    ({"lower": 1.0, "upper": (2, 2, 0.5, 2, 2, 2)}, r"lower\[2\] = 1.0 > upper\[2\] = 0.5"),
    ({"sign": (1, 1, 1)}, r"sign must be a number or 6 numbers, got shape \(3,\)"),
    ({"master_index": ()}, "one entry per slave joint"),
    ({"n_master_joints": 0}, "n_master_joints"),
])
def test_bad_joint_mappings_are_refused_naming_the_field(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        JointMapping(**{**SEVEN_TO_SIX, **change})


def test_bad_joint_inputs_raise_naming_the_argument() -> None:
    mapping = JointMapping(**SEVEN_TO_SIX)
    with pytest.raises(ValueError, match=r"master_positions must have shape \(7,\)"):
        mapping.map(np.zeros(6))
    with pytest.raises(ValueError, match=r"master_positions\[4\] = nan"):
        mapping.map([0, 0, 0, 0, math.nan, 0, 0])
    with pytest.raises(ValueError, match="master_velocities"):
        mapping.map_velocity([0, 0, 0, 0, 0, 0, math.inf])
    with pytest.raises(ValueError, match="slave_values"):
        mapping.to_master(np.zeros(7))


# --- task space -------------------------------------------------------------------------

QUARTER_TURN_Z = quaternion_about([0, 0, 1], math.pi / 2)


def pose_mapping(**change: object) -> PoseMapping:
    settings: dict = {"position_scale": 0.5, "rotation": QUARTER_TURN_Z,
                      "translation": (0.4, 0.0, 0.2)}
    return PoseMapping(**{**settings, **change})


def test_position_is_scaled_rotated_and_offset() -> None:
    mapping = pose_mapping()
    target = mapping.map([0.2, 0.0, 0.1], QUARTER_TURN_Z)
    # S p = (0.1, 0, 0.05); a quarter turn about z takes x to y.
    np.testing.assert_allclose(target.position, [0.4, 0.1, 0.25], atol=1e-12)
    assert not target.clipped
    np.testing.assert_allclose(mapping.to_master_position(target.position), [0.2, 0.0, 0.1],
                               atol=1e-12)


def test_per_axis_scale_applies_in_the_master_base() -> None:
    mapping = pose_mapping(position_scale=(1.0, 2.0, 3.0))
    target = mapping.map([0.1, 0.1, 0.1], QUARTER_TURN_Z)
    np.testing.assert_allclose(target.position, [0.4 - 0.2, 0.1, 0.2 + 0.3], atol=1e-12)


def test_workspace_box_clips_the_target() -> None:
    mapping = pose_mapping(workspace_lower=(0.3, -0.1, 0.1), workspace_upper=(0.6, 0.1, 0.4))
    target = mapping.map([2.0, -1.0, -5.0], QUARTER_TURN_Z)
    np.testing.assert_allclose(target.position, [0.6, 0.1, 0.1])
    assert target.clipped


def test_orientation_pass_composes_base_rotation_master_and_tool() -> None:
    tool = quaternion_about([1, 0, 0], math.pi)
    mapping = pose_mapping(tool_rotation=tool)
    master = quaternion_about([0, 1, 0], 0.3)
    target = mapping.map([0, 0, 0], 2.0 * master)  # not normalised on input
    assert target.orientation is not None
    np.testing.assert_allclose(np.linalg.norm(target.orientation), 1.0)
    np.testing.assert_allclose(
        rotation_matrix(target.orientation),
        rotation_matrix(QUARTER_TURN_Z) @ rotation_matrix(master) @ rotation_matrix(tool),
        atol=1e-12)


def test_orientation_fixed_and_ignore() -> None:
    fixed = quaternion_about([1, 1, 0], 0.7)
    target = pose_mapping(orientation="fixed", fixed_orientation=fixed).map([0, 0, 0])
    np.testing.assert_allclose(target.orientation, fixed)
    assert pose_mapping(orientation="ignore").map([0, 0, 0]).orientation is None
    with pytest.raises(ValueError, match="orientation is required"):
        pose_mapping().map([0, 0, 0])


def test_quaternion_product_matches_rotation_matrices() -> None:
    a, b = quaternion_about([1, 2, 3], 0.9), quaternion_about([-1, 0, 2], -1.3)
    np.testing.assert_allclose(rotation_matrix(quaternion_multiply(a, b)),
                               rotation_matrix(a) @ rotation_matrix(b), atol=1e-12)


def test_wrench_goes_back_by_the_transpose_and_keeps_power() -> None:
    mapping = pose_mapping(position_scale=(0.5, 1.0, 2.0))
    rng = np.random.default_rng(7)
    force, torque = rng.normal(size=3), rng.normal(size=3)
    linear, angular = rng.normal(size=3), rng.normal(size=3)
    f_master, tau_master = mapping.to_master_wrench(force, torque)
    v_slave, w_slave = mapping.map_velocity(linear, angular)
    assert f_master.dot(linear) + tau_master.dot(angular) == pytest.approx(
        force.dot(v_slave) + torque.dot(w_slave))
    # A slave pushed along its +y (the master's +x, a quarter turn back) is felt along +x.
    f_master, _ = pose_mapping().to_master_wrench([0.0, 4.0, 0.0])
    np.testing.assert_allclose(f_master, [2.0, 0.0, 0.0], atol=1e-12)


def test_torque_and_angular_velocity_are_not_coupled_unless_passed() -> None:
    mapping = pose_mapping(orientation="fixed")
    _, torque = mapping.to_master_wrench([1, 2, 3], [1, 1, 1])
    _, angular = mapping.map_velocity([1, 2, 3], [1, 1, 1])
    assert not torque.any() and not angular.any()


@pytest.mark.parametrize(("change", "message"), [
    ({"position_scale": 0.0}, "position_scale = 0.0: must be a finite number > 0"),
    ({"position_scale": (1.0, -1.0, 1.0)}, r"position_scale\[1\] = -1.0"),
    ({"rotation": (0, 0, 0, 0)}, r"rotation = .*a zero quaternion"),
    ({"rotation": (0, 0, math.nan, 1)}, r"rotation\[2\] = nan"),
    ({"translation": (0, 0)}, r"translation must have shape \(3,\)"),
    ({"orientation": "mirror"}, "orientation = 'mirror': must be one of pass, fixed, ignore"),
    ({"workspace_lower": (0, 0, 1), "workspace_upper": (1, 1, 0.5)},
     r"workspace_lower\[2\] = 1.0 > workspace_upper\[2\] = 0.5"),
    ({"fixed_orientation": (0, 0, 0, 0)}, "fixed_orientation"),
])
def test_bad_pose_mappings_are_refused_naming_the_field(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        pose_mapping(**change)


def test_bad_pose_inputs_raise_naming_the_argument() -> None:
    mapping = pose_mapping()
    with pytest.raises(ValueError, match=r"position\[1\] = nan"):
        mapping.map([0, math.nan, 0], QUARTER_TURN_Z)
    with pytest.raises(ValueError, match=r"orientation = .*zero quaternion"):
        mapping.map([0, 0, 0], [0, 0, 0, 0])
    with pytest.raises(ValueError, match="force"):
        mapping.to_master_wrench([0, 0, math.inf])


def test_huge_inputs_that_overflow_raise_instead_of_returning_inf() -> None:
    with np.errstate(over="ignore", invalid="ignore"):
        with pytest.raises(ValueError, match="the slave reference overflowed"):
            JointMapping(1, (0,), scale=2.0).map([1e308])
        with pytest.raises(ValueError, match="the slave position overflowed"):
            pose_mapping(position_scale=2.0).map([1e308, 0.0, 0.0], QUARTER_TURN_Z)
