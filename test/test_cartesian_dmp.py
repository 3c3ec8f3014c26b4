"""Cartesian DMP: pose reproduction, unit quaternions, goal reaching, serialization."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lfd_ros.data import quaternion
from lfd_ros.data.demonstration import Demonstration
from lfd_ros.models.cartesian_dmp import CartesianDMP, angular_velocity, rotation_vector

DT = 1e-3
NAMES = ("x", "y", "z", "qx", "qy", "qz", "qw")


def pose_demo(n: int = 1001, angle: float = 1.2) -> Demonstration:
    t = np.arange(n) * DT
    s = t / t[-1]
    m = 10 * s**3 - 15 * s**4 + 6 * s**5
    p = np.column_stack([0.3 * m, 0.1 * np.sin(np.pi * m), 0.2 - 0.1 * m])
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    rv = (angle * m)[:, None] * axis + 0.2 * np.sin(np.pi * m)[:, None] * np.array([1, 0, 0])
    q = quaternion.multiply(quaternion.exp(rv / 2), quaternion.normalize([0.1, 0.2, 0.3, 0.9]))
    q[::7] *= -1.0  # sign flips (same rotations) are handled
    return Demonstration(t, np.column_stack([p, q]), names=NAMES)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return 2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0))


@pytest.fixture(scope="module")
def demo() -> Demonstration:
    return pose_demo()


@pytest.fixture(scope="module")
def model(demo: Demonstration) -> CartesianDMP:
    return CartesianDMP(50).fit(demo)


def test_reproduces_position_and_orientation(model: CartesianDMP, demo: Demonstration) -> None:
    run = model.rollout(times=demo.times)
    assert run.names == NAMES
    assert np.abs(run.positions[:, :3] - demo.positions[:, :3]).max() < 1e-4
    assert angle_between(run.positions[:, 3:], demo.positions[:, 3:]).max() < 1e-4
    np.testing.assert_allclose(np.linalg.norm(run.positions[:, 3:], axis=1), 1.0, atol=1e-14)
    # reported q̇ is the derivative of the reported q
    q_dot = np.gradient(run.positions[:, 3:], run.times, axis=0)
    assert np.abs(q_dot[5:-5] - run.velocities[5:-5, 3:]).max() < 1e-3


def test_online_new_goal_is_reached_with_unit_quaternions(
    model: CartesianDMP, demo: Demonstration
) -> None:
    goal = demo.positions[-1].copy()
    goal[:3] += [0.1, -0.05, 0.02]
    goal[3:] = quaternion.multiply(quaternion.exp([0.0, 0.0, 0.3]), goal[3:])
    runner = model.runner()
    runner.start(demo.positions[0])
    state, norms = demo.positions[0], []
    for k in range(4000):
        if k == 300:
            runner.set_goal(goal)
        result = runner.step(state, DT)
        state = result.position
        norms.append(np.linalg.norm(state[3:]))
        if result.done:
            break
    assert result.done
    np.testing.assert_allclose(norms, 1.0, atol=1e-12)
    np.testing.assert_allclose(state[:3], goal[:3], atol=1e-3)
    assert angle_between(state[3:], goal[3:]) < 2e-3
    twist = runner.twist
    assert twist.shape == (6,) and np.abs(twist).max() < 0.1
    np.testing.assert_array_equal(model.goal, model.goal_)  # the run's goal, not the model's


def test_generalises_to_a_new_orientation_goal(model: CartesianDMP, demo: Demonstration) -> None:
    goal = demo.positions[-1].copy()
    goal[3:] = quaternion.multiply(quaternion.exp([0.4, -0.2, 0.1]), goal[3:])
    run = model.rollout(dt=5e-3, duration=3.0, goal=goal)
    assert angle_between(run.positions[-1, 3:], goal[3:]) < 1e-6
    np.testing.assert_allclose(np.linalg.norm(run.positions[:, 3:], axis=1), 1.0, atol=1e-14)


def test_angular_velocity_matches_finite_differences() -> None:
    rng = np.random.default_rng(3)
    reference = quaternion.normalize(rng.normal(size=4))
    xi, xi_dot = rng.normal(size=3), rng.normal(size=3)
    h = 1e-6

    def q(x: np.ndarray) -> np.ndarray:
        return quaternion.multiply(quaternion.exp(-x / 2), reference)

    q_dot = (q(xi + h * xi_dot) - q(xi - h * xi_dot)) / (2 * h)
    omega = 2 * quaternion.multiply(q_dot, quaternion.conjugate(q(xi)))[:3]
    np.testing.assert_allclose(angular_velocity(xi, xi_dot), omega, atol=1e-7)
    np.testing.assert_allclose(rotation_vector(reference, q(xi)), xi, atol=1e-12)


def test_serialization_round_trip(model: CartesianDMP) -> None:
    data = json.loads(json.dumps(model.to_dict(), allow_nan=False))
    assert data["type"] == "cartesian_dmp" and data["names"] == list(NAMES)
    copy = CartesianDMP.from_dict(data)
    np.testing.assert_array_equal(copy.rollout().positions, model.rollout().positions)
    with pytest.raises(ValueError, match="dmp"):
        CartesianDMP.from_dict({**data, "dmp": {**data["dmp"], "weights": [[0.0]]}})


def test_bad_input(demo: Demonstration) -> None:
    with pytest.raises(ValueError, match="7 dimensions"):
        CartesianDMP().fit(demo.times, demo.positions[:, :6])
    bad = demo.positions.copy()
    bad[5, 3:] *= 3.0
    with pytest.raises(ValueError, match="norm"):
        CartesianDMP().fit(demo.times, bad)
    with pytest.raises(ValueError, match="180"):
        CartesianDMP().fit(pose_demo(angle=3.5))
    model = CartesianDMP(10).fit(demo)
    with pytest.raises(ValueError, match="goal"):
        model.runner().set_goal([0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(RuntimeError, match="start"):
        model.runner().step(demo.positions[0], DT)
    with pytest.raises(ValueError, match="not fitted"):
        CartesianDMP().runner()
    with pytest.raises(ValueError, match="n_weights"):
        CartesianDMP(0).fit(demo)


def test_runners_are_independent_and_leave_the_model_unchanged(
    model: CartesianDMP, demo: Demonstration
) -> None:
    before = json.dumps(model.to_dict())
    goal = demo.positions[-1].copy()
    goal[3:] = quaternion.multiply(quaternion.exp([0.2, 0.0, -0.1]), goal[3:])
    moved, plain = model.runner(), model.runner()
    moved.set_goal(goal)
    moved.start(demo.positions[0], np.zeros(6), tau=1.5 * model.tau_)
    plain.start(demo.positions[0])
    state = demo.positions[0]
    for _ in range(1500):
        moved.step(state, DT)
        state = plain.step(state, DT).position
    assert json.dumps(model.to_dict()) == before
    np.testing.assert_array_equal(plain.goal, model.goal_)
    np.testing.assert_allclose(moved.goal, goal, atol=1e-15)  # renormalised
    assert moved.tau == 1.5 * model.tau_ and plain.tau == model.tau_
    # the undisturbed run is the offline rollout
    reference = model.rollout(dt=DT, duration=1500 * DT)
    np.testing.assert_allclose(state, reference.positions[-1], atol=1e-9)
