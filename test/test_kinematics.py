"""Tests of lfd_ros.kinematics: forward kinematics and the geometric Jacobian of serial
chains from URDF and DH tables, checked against the robots' published values, against
each other, and against finite differences."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd_ros.errors import RobotDescriptionError
from lfd_ros.kinematics import (
    BUNDLED_ROBOTS,
    SerialChain,
    bundled_chain,
    bundled_urdf,
    chain_from_dh,
    chain_from_urdf,
)
from lfd_ros.kinematics.urdf import rpy_matrix

HALF_PI = math.pi / 2
#: Franka's published modified DH parameters of the Panda (FCI documentation).
PANDA_DH = {
    "convention": "modified", "base_link": "panda_link0", "tip_link": "panda_link8",
    "joints": [{"a": 0.0, "d": 0.333, "alpha": 0.0}, {"a": 0.0, "d": 0.0, "alpha": -HALF_PI},
               {"a": 0.0, "d": 0.316, "alpha": HALF_PI}, {"a": 0.0825, "d": 0.0, "alpha": HALF_PI},
               {"a": -0.0825, "d": 0.384, "alpha": -HALF_PI},
               {"a": 0.0, "d": 0.0, "alpha": HALF_PI}, {"a": 0.088, "d": 0.0, "alpha": HALF_PI}],
    "tip": {"xyz": [0.0, 0.0, 0.107]},
}
#: The KUKA LBR iiwa 14 R820's standard DH parameters.
IIWA_DH = {
    "convention": "standard",
    "joints": [{"d": 0.36, "alpha": -HALF_PI}, {"alpha": HALF_PI}, {"d": 0.42, "alpha": HALF_PI},
               {"alpha": -HALF_PI}, {"d": 0.40, "alpha": -HALF_PI}, {"alpha": HALF_PI},
               {"d": 0.126}],
}
#: A chain with what the arms lack: fixed joints between moving ones, a continuous and a
#: prismatic joint, tilted axes and origins with every rpy angle.
MIXED_URDF = """<robot name="mixed">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
  <link name="e"/><link name="tool"/><link name="elsewhere"/>
  <joint name="mount" type="fixed"><parent link="base"/><child link="a"/>
    <origin xyz="0.1 0.0 0.2" rpy="0.3 -0.2 0.5"/></joint>
  <joint name="spin" type="continuous"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="slide" type="prismatic"><parent link="b"/><child link="c"/>
    <origin xyz="0.2 0 0" rpy="0 0.4 0"/><axis xyz="1 1 0"/>
    <limit lower="-0.1" upper="0.3" velocity="0.5" effort="10"/></joint>
  <joint name="spacer" type="fixed"><parent link="c"/><child link="d"/>
    <origin xyz="0 0.05 0" rpy="0.1 0.2 0.3"/></joint>
  <joint name="bend" type="revolute"><parent link="d"/><child link="e"/>
    <origin xyz="0 0 0.3" rpy="-0.7 0 0.2"/><axis xyz="0.2 -1 0.3"/>
    <limit lower="-2" upper="2" velocity="1" effort="5"/></joint>
  <joint name="tcp" type="fixed"><parent link="e"/><child link="tool"/>
    <origin xyz="0.05 0 0.12"/></joint>
  <joint name="side" type="fixed"><parent link="a"/><child link="elsewhere"/></joint>
</robot>"""


def random_configurations(chain: SerialChain, count: int, seed: int = 0) -> np.ndarray:
    lower = np.where(np.isfinite(chain.lower), chain.lower, -math.pi)
    upper = np.where(np.isfinite(chain.upper), chain.upper, math.pi)
    return np.random.default_rng(seed).uniform(lower, upper, (count, chain.n_joints))


def numeric_jacobian(chain: SerialChain, q: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """Central differences: linear rows from the position, angular rows from the rotation
    (ω× ≈ Ṙ Rᵀ)."""
    columns = []
    rotation = chain.forward(q)[:3, :3]
    for i in range(chain.n_joints):
        dq = np.zeros_like(q)
        dq[i] = step
        plus, minus = chain.forward(q + dq), chain.forward(q - dq)
        linear = (plus[:3, 3] - minus[:3, 3]) / (2 * step)
        skew = (plus[:3, :3] - minus[:3, :3]) / (2 * step) @ rotation.T
        angular = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        columns.append(np.concatenate([linear, angular]))
    return np.array(columns).T


def test_the_panda_flange_is_where_franka_documents_it() -> None:
    panda = bundled_chain("panda")
    np.testing.assert_allclose(panda.position(np.zeros(7)), [0.088, 0.0, 0.926], atol=1e-12)
    # Franka's "ready" configuration: the flange 0.307 m ahead at 0.590 m, pointing down,
    # turned 45° about the vertical.
    ready = panda.forward([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2,
                           math.pi / 4])
    np.testing.assert_allclose(ready[:3, 3], [0.3069, 0.0, 0.5903], atol=1e-4)
    s = math.sqrt(0.5)
    np.testing.assert_allclose(ready[:3, :3], [[s, -s, 0], [-s, -s, 0], [0, 0, -1]],
                               atol=1e-12)


def test_the_panda_urdf_and_frankas_dh_table_agree_everywhere() -> None:
    urdf, dh = bundled_chain("panda"), chain_from_dh(PANDA_DH)
    q = random_configurations(urdf, 300)
    np.testing.assert_allclose(dh.forward(q), urdf.forward(q), atol=1e-12)
    np.testing.assert_allclose(dh.jacobian(q), urdf.jacobian(q), atol=1e-12)


def test_the_iiwa_urdf_and_its_standard_dh_table_agree_everywhere() -> None:
    urdf, dh = bundled_chain("iiwa14"), chain_from_dh(IIWA_DH)
    np.testing.assert_allclose(urdf.position(np.zeros(7)), [0.0, 0.0, 1.306], atol=1e-12)
    q = random_configurations(urdf, 300)
    np.testing.assert_allclose(dh.forward(q), urdf.forward(q), atol=1e-12)


def test_the_bundled_robots_have_their_real_joint_limits() -> None:
    panda = bundled_chain("panda")
    assert panda.names == tuple(f"panda_joint{i}" for i in range(1, 8))
    np.testing.assert_allclose(panda.lower, [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973,
                                             -0.0175, -2.8973])
    np.testing.assert_allclose(panda.upper, [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525,
                                             2.8973])
    np.testing.assert_allclose(panda.velocity, [2.175] * 4 + [2.61] * 3)
    iiwa = bundled_chain("iiwa14")
    np.testing.assert_allclose(np.degrees(iiwa.upper), [170, 120, 170, 120, 170, 120, 175],
                               atol=0.01)
    assert set(BUNDLED_ROBOTS) == {"panda", "iiwa14"}


@pytest.mark.parametrize("name", ["panda", "iiwa14", "mixed"])
def test_the_jacobian_is_the_derivative_of_the_pose(name: str) -> None:
    chain = chain_from_urdf(MIXED_URDF, "base", "tool") if name == "mixed" \
        else bundled_chain(name)
    for q in random_configurations(chain, 20, seed=1):
        np.testing.assert_allclose(chain.jacobian(q), numeric_jacobian(chain, q), atol=1e-7)


def test_fixed_continuous_and_prismatic_joints_of_a_urdf() -> None:
    chain = chain_from_urdf(MIXED_URDF, "base", "tool", source="mixed.urdf")
    assert chain.names == ("spin", "slide", "bend")
    assert [k.value for k in chain.kinds] == ["revolute", "prismatic", "revolute"]
    assert chain.lower[0] == -math.inf and chain.upper[0] == math.inf  # continuous
    np.testing.assert_allclose(chain.axes[1], [math.sqrt(0.5), math.sqrt(0.5), 0.0])
    # By hand: the same product of transforms written out.
    def transform(xyz: tuple[float, ...], rpy: tuple[float, ...]) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3], out[:3, 3] = rpy_matrix(*rpy), xyz
        return out

    def about(axis: np.ndarray, angle: float) -> np.ndarray:
        axis = axis / np.linalg.norm(axis)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        out = np.eye(4)
        out[:3, :3] = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
        return out

    def shift(axis: np.ndarray, distance: float) -> np.ndarray:
        out = np.eye(4)
        out[:3, 3] = distance * axis / np.linalg.norm(axis)
        return out

    q = np.array([0.7, 0.12, -1.1])
    expected = (transform((0.1, 0, 0.2), (0.3, -0.2, 0.5)) @ transform((0, 0, 0.1), (0, 0, 0))
                @ about(np.array([0, 0, 1.0]), q[0]) @ transform((0.2, 0, 0), (0, 0.4, 0))
                @ shift(np.array([1, 1, 0.0]), q[1]) @ transform((0, 0.05, 0), (0.1, 0.2, 0.3))
                @ transform((0, 0, 0.3), (-0.7, 0, 0.2)) @ about(np.array([0.2, -1, 0.3]), q[2])
                @ transform((0.05, 0, 0.12), (0, 0, 0)))
    np.testing.assert_allclose(chain.forward(q), expected, atol=1e-12)


def test_rpy_is_about_the_fixed_axes_x_then_y_then_z() -> None:
    def r(axis: int, angle: float) -> np.ndarray:
        c, s = math.cos(angle), math.sin(angle)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        out = np.eye(3)
        out[i, i], out[i, j], out[j, i], out[j, j] = c, -s, s, c
        return out

    np.testing.assert_allclose(rpy_matrix(0.3, -0.4, 1.2), r(2, 1.2) @ r(1, -0.4) @ r(0, 0.3),
                               atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=7, max_size=7))
def test_batches_give_what_single_configurations_give(values: list[float]) -> None:
    panda = bundled_chain("panda")
    q = np.array(values)
    batch = np.stack([q, -q, q * 0.5]).reshape(1, 3, 7)
    assert panda.position(batch).shape == (1, 3, 3)
    assert panda.jacobian(batch).shape == (1, 3, 6, 7)
    np.testing.assert_allclose(panda.position(batch)[0, 1], panda.position(-q), atol=1e-14)
    np.testing.assert_allclose(panda.position_jacobian(batch)[0, 2],
                               panda.position_jacobian(q * 0.5), atol=1e-14)


def test_a_chain_round_trips_through_json() -> None:
    chain = chain_from_urdf(MIXED_URDF, "base", "tool")
    again = SerialChain.from_dict(json.loads(json.dumps(chain.to_dict())))
    q = random_configurations(chain, 10)
    np.testing.assert_allclose(again.forward(q), chain.forward(q), atol=0)
    assert again.names == chain.names and np.array_equal(again.upper, chain.upper)


def test_a_wrong_number_of_joint_positions_names_the_chain() -> None:
    with pytest.raises(ValueError, match="has 7 joints"):
        bundled_chain("panda").position(np.zeros(6))


def urdf_with(joint: str) -> str:
    return (f'<robot name="r"><link name="base"/><link name="tip"/>{joint}</robot>')


@pytest.mark.parametrize(("text", "base", "tip", "message"), [
    ("<robot", "base", "tip", "mine.urdf: not valid XML"),
    ("<model/>", "base", "tip", "the root element is <model>, not <robot>"),
    (urdf_with(""), "base", "nowhere", "tip_link 'nowhere' is not a link"),
    (urdf_with(""), "tip", "base", "'base' is not below 'tip'"),
    (urdf_with('<joint name="j" type="floating"><parent link="base"/><child link="tip"/>'
               '</joint>'), "base", "tip", "joint 'j' is 'floating'"),
    (urdf_with('<joint name="j" type="revolute"><parent link="base"/><child link="tip"/>'
               '</joint>'), "base", "tip", "joint 'j': a revolute joint needs <limit>"),
    (urdf_with('<joint name="j" type="continuous"><parent link="base"/><child link="tip"/>'
               '<origin xyz="0 nan 0"/></joint>'), "base", "tip",
     "joint 'j': origin xyz: '0 nan 0' is not 3 finite numbers"),
    (urdf_with('<joint name="j" type="continuous"><parent link="base"/><child link="tip"/>'
               '<axis xyz="0 0 0"/></joint>'), "base", "tip", "joint 'j' has a zero axis"),
    (urdf_with('<joint name="j" type="continuous"><parent link="base"/><child link="tip"/>'
               '<mimic joint="k"/></joint>'), "base", "tip", "joint 'j' mimics another"),
    (urdf_with('<joint name="j" type="fixed"><parent link="base"/><child link="tip"/></joint>'),
     "base", "tip", "no moving joint between 'base' and 'tip'"),
    (urdf_with('<joint name="j" type="continuous"><child link="tip"/></joint>'), "base", "tip",
     "joint 'j': no <parent link=…>"),
])
def test_a_urdf_the_chain_cannot_use_is_refused_naming_what(text: str, base: str, tip: str,
                                                             message: str) -> None:
    with pytest.raises(RobotDescriptionError, match=r"^mine\.urdf: ") as info:
        chain_from_urdf(text, base, tip, source="mine.urdf")
    assert message in str(info.value)


def test_a_huge_urdf_is_refused_before_it_is_parsed() -> None:
    with pytest.raises(RobotDescriptionError, match="more than the"):
        chain_from_urdf(b" " * (16 * 1024 * 1024 + 1), "a", "b")


@pytest.mark.parametrize(("table", "message"), [
    ([], "a DH table is a mapping"),
    ({"convention": "craig", "joints": [{}]}, "convention 'craig'"),
    ({"joints": []}, "joints: a list of at least one row"),
    ({"joints": [{"a": "far"}]}, r"joints\[0\]: a 'far' is not a number"),
    ({"joints": [{"d": float("nan")}]}, r"joints\[0\]: d is nan"),
    ({"joints": [{"type": "spherical"}]}, r"joints\[0\]: type 'spherical'"),
    ({"joints": [{}], "tip": {"xyz": [1, 2]}}, "tip: xyz and rpy are 3 numbers"),
])
def test_a_dh_table_the_chain_cannot_use_is_refused(table: object, message: str) -> None:
    with pytest.raises(RobotDescriptionError, match=message):
        chain_from_dh(table, source="arm.yaml")  # type: ignore[arg-type]


def test_an_unknown_bundled_robot_lists_the_bundled_ones() -> None:
    with pytest.raises(RobotDescriptionError, match="bundled: panda, iiwa14"):
        bundled_urdf("ur5")


@pytest.mark.parametrize("name", ["panda", "mixed"])
def test_one_pass_position_and_jacobian_equal_the_separate_ones(name: str) -> None:
    chain = chain_from_urdf(MIXED_URDF, "base", "tool") if name == "mixed" \
        else bundled_chain(name)
    q = random_configurations(chain, 30, seed=2)
    for single in q:  # the one-configuration path
        position, jacobian = chain.position_and_jacobian(single)
        np.testing.assert_allclose(position, chain.position(single), atol=1e-14)
        np.testing.assert_allclose(jacobian, chain.jacobian(single)[:3], atol=1e-14)
    position, jacobian = chain.position_and_jacobian(q)  # the batch path
    np.testing.assert_allclose(position, chain.position(q), atol=1e-14)
    np.testing.assert_allclose(jacobian, chain.jacobian(q)[:, :3], atol=1e-14)
