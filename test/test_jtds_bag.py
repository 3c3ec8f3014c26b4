"""The bundled ``reach_7dof`` bag (the JT-DS bag): what it holds, and JT-DS fitted on it
(the issue's acceptance test: a 60/40 split by demonstration, rollouts to the Cartesian
target from the held-out starts and from random starts)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from lfd_ros.data import bags, example_bags, synthetic
from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.data.preprocessing import Preprocessing, preprocess
from lfd_ros.kinematics import load_chain
from lfd_ros.models.jtds import JTDS

BUNDLED = Path(__file__).resolve().parents[1] / "bags"
EXAMPLE = next(e for e in example_bags.EXAMPLES if e.name == "reach_7dof")
PANDA = load_chain("panda")
TARGET = np.asarray(synthetic.REACH_7DOF_TARGET)
N_TRAIN = 6  # of 10: the first 6 train, the last 4 test
DT = 0.01  # s
HORIZON = 60.0  # s, from the test starts
#: s from the random starts: the certificate gives convergence, not its rate; in the odd
#: postures random starts reach, the smallest gain along the error is 0.05-0.09 /s (a
#: 12-22 s time constant), and the slowest reaches 1 mm after ~140 s (measured).
RANDOM_HORIZON = 180.0
REACHED = 1e-3  # m
N_RANDOM = 20


@pytest.fixture(scope="module")
def demos() -> DemonstrationSet:
    return EXAMPLE.read(BUNDLED)


@pytest.fixture(scope="module")
def model(demos: DemonstrationSet) -> JTDS:
    """JT-DS (K by held-out reproduction) on the first 6 demonstrations, preprocessed as
    ``lfd fit`` does."""
    train = DemonstrationSet(list(demos)[:N_TRAIN])
    return JTDS(n_components=0, robot="panda").fit(preprocess(train, Preprocessing()))


def random_starts() -> np.ndarray:
    """20 postures drawn uniformly inside the joint limits (seeded), (20, 7) rad."""
    return np.random.default_rng(0).uniform(PANDA.lower, PANDA.upper, (N_RANDOM, 7))


# -- the bag ------------------------------------------------------------------------------

def test_the_bag_holds_ten_panda_reaches_of_seven_joints(demos: DemonstrationSet) -> None:
    assert len(demos) == 10
    assert demos.names == synthetic.PANDA_ARM_JOINTS == PANDA.names
    for demo in demos:
        assert demo.velocities is not None
        assert demo.mean_rate == pytest.approx(100.0, rel=1e-3)
        assert 2.0 < demo.duration < 4.5
    everything = bags.read_demonstrations(BUNDLED / EXAMPLE.name)  # the Panda's /joint_states
    assert everything.names == synthetic.PANDA_ARM_JOINTS + synthetic.PANDA_FINGER_JOINTS
    size = sum(f.stat().st_size for f in (BUNDLED / EXAMPLE.name).rglob("*") if f.is_file())
    assert size < 1e6


def test_every_demonstration_ends_with_the_flange_at_one_target(
        demos: DemonstrationSet) -> None:
    ends = PANDA.position(np.array([demo.goal for demo in demos]))
    assert np.linalg.norm(ends - TARGET, axis=1).max() < 1e-4
    assert pdist(ends).max() < 1e-4
    starts = PANDA.position(np.array([demo.start for demo in demos]))
    assert np.linalg.norm(starts - TARGET, axis=1).min() > 0.2  # real reaches
    assert pdist(starts).min() > 0.02  # from different places


def test_the_end_postures_differ_in_the_null_space(demos: DemonstrationSet) -> None:
    ends = np.array([demo.goal for demo in demos])
    assert pdist(ends).max() >= 0.3
    assert np.ptp(ends[:, 2]) >= 0.3  # the elbow (joint 3) among them
    assert pdist(np.array([demo.start for demo in demos])).min() > 0.1


def test_the_joints_stay_inside_their_limits(demos: DemonstrationSet) -> None:
    for demo in demos:
        assert np.all(PANDA.within_limits(demo.positions))
        assert np.all(np.abs(demo.velocities) < np.asarray(synthetic.PANDA_VELOCITY_LIMITS))


def test_the_generator_ground_truth_ends_exactly_at_the_target() -> None:
    kwargs = {"n_demos": 3, "rng": 5, "with_gripper": False}
    noisy = synthetic.reach_7dof(**kwargs)
    clean = synthetic.reach_7dof(**kwargs, position_noise=0.0, velocity_noise=0.0)
    for a, b in zip(noisy, clean):
        assert np.linalg.norm(PANDA.position(b.goal) - TARGET) < 1e-8
        assert np.abs(a.positions - b.positions).max() < 1e-4  # the same motion, plus noise
        # the recorded velocities are the motion's: their integral follows the positions
        integral = b.positions[0] + np.concatenate(
            [np.zeros((1, 7)), np.cumsum(0.5 * (b.velocities[1:] + b.velocities[:-1])
                                         * np.diff(b.times)[:, None], axis=0)])
        assert np.abs(integral - b.positions).max() < 1e-3


# -- JT-DS on it --------------------------------------------------------------------------

def test_the_fit_is_certified_and_the_task_error_never_grows(model: JTDS) -> None:
    assert model.min_eigenvalue_ >= model.epsilon * (1 - 1e-9)  # ε up to rounding
    q = np.vstack([random_starts(),
                   np.random.default_rng(1).uniform(PANDA.lower, PANDA.upper, (2000, 7))])
    position, jacobian = PANDA.position_and_jacobian(q)
    v_dot = np.einsum("ni,nij,nj->n", position - TARGET, jacobian, model.velocity(q, TARGET))
    assert np.all(v_dot <= 1e-12), v_dot.max()


def test_rollouts_from_the_held_out_starts_reach_the_target(
        model: JTDS, demos: DemonstrationSet) -> None:
    for demo in list(demos)[N_TRAIN:]:
        runner = model.runner()
        runner.set_goal(TARGET)
        q = demo.start
        for _ in range(round(HORIZON / DT)):
            if runner.distance(q) <= REACHED:
                break
            q = runner.step(q, DT).position
        assert runner.distance(q) <= REACHED, demo.label


@pytest.fixture(scope="module")
def random_rollouts(model: JTDS) -> tuple[np.ndarray, np.ndarray]:
    """The task error (ticks + 1, 20), m, of closed-loop rollouts from the random starts,
    and their final postures: every tick ``q ← q + dt · q̇(q)`` for all 20 at once with the
    model's (batched) field, the update ``runner.step`` makes for one."""
    runner = model.runner()
    runner.set_goal(TARGET)
    q = random_starts()
    one = runner.step(q[0], DT).position
    errors = [np.linalg.norm(PANDA.position(q) - TARGET, axis=1)]
    for _ in range(round(RANDOM_HORIZON / DT)):
        q = q + DT * model.velocity(q, TARGET)
        if len(errors) == 1:
            np.testing.assert_allclose(q[0], one, rtol=0, atol=1e-12)  # = runner.step
        errors.append(np.linalg.norm(PANDA.position(q) - TARGET, axis=1))
        if errors[-1].max() <= 0.5 * REACHED:  # all there: the rest would be more of it
            break
    return np.array(errors), q


def test_rollouts_from_random_starts_approach_the_target_at_every_tick(
        random_rollouts: tuple[np.ndarray, np.ndarray]) -> None:
    """What the certificate gives every fit: V̇ ≤ 0, so with 10 ms Euler steps the task
    error does not grow (beyond the step's second-order term) and ends below where it
    started, from every posture."""
    errors, _ = random_rollouts
    growth = np.diff(errors, axis=0)
    assert np.all(growth <= 1e-6 * errors[:-1] + 1e-9), growth.max()
    assert np.all(errors[-1] < 0.5 * errors[0])


def test_rollouts_from_random_starts_reach_the_target_within_1_mm(
        random_rollouts: tuple[np.ndarray, np.ndarray]) -> None:
    """The issue's acceptance criterion for unseen starts: all 20 within 1 mm (within
    :data:`RANDOM_HORIZON`). JT-DS knows no joint limits: most of these rollouts leave
    them on the way (the generator's workspace bounds would stop them there)."""
    errors, _ = random_rollouts
    assert np.all(errors[-1] <= REACHED), np.sort(errors[-1])
