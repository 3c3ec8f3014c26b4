"""The control step, without ROS: delay measurement and prediction, and closed loops
against a simulated robot with delay, pauses and noise (simulated time: no timing
assumptions about this machine).

Every closed-loop run must converge or stop safely, never exceed the velocity and
acceleration limits, and never move farther from the goal than its start plus a margin.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lfd_ros.control.model_check import (
    ModelCheckError,
    check_model_goal,
    dry_run,
    model_starts,
)
from lfd_ros.control.plant import ClosedLoopRun, DelayedRobot, run_closed_loop
from lfd_ros.control.prediction import CommandHistory
from lfd_ros.control.safety import SafetyFilter, SafetyLimits
from lfd_ros.control.step import ControlSettings, ControlStep, StateSample, speed_factor
from lfd_ros.control.tracking import ReferenceTracking, StateFeedback
from lfd_ros.data.synthetic import PANDA_ARM_JOINTS
from lfd_ros.evaluation.rollout import reproduce
from lfd_ros.models.base import MotionModel, MotionRunner, StepResult
from lfd_ros.models.serialization import model_from_json, model_to_json
from lfd_ros.pipeline import FitConfig, fit

ARM_START = np.array([0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8])  # in no demonstration
PLANAR_START = np.array([-0.13, 0.11])
PERIOD = 0.005  # 200 Hz
ARM_LIMITS = {"max_velocity": [1.0], "max_acceleration": [2.0]}
PLANAR_LIMITS = {"max_velocity": [0.3], "max_acceleration": [1.0], "norm_groups": ((0, 1),)}
#: How much farther from the goal than at the start a run may get (fraction of the start
#: distance): the demonstrations themselves move away before they come back a little.
MARGIN = 0.25


#: The planar SEDS of the bundled C strokes, fitted once (test/fixtures/README.md): a
#: fresh fit stops at L-BFGS-B's iteration limit and so differs from CPU to CPU, and how
#: fast the field crawls near the goal (which the closed loops' durations assume) differs
#: with it.
PLANAR_SEDS = Path(__file__).parent / "fixtures" / "planar_c_shape_seds.json"


@cache
def _fitted(kind: str) -> str:
    if kind == "planar":
        return PLANAR_SEDS.read_text()
    # A DMP fit is linear least squares, no optimiser: one model on every machine up to
    # rounding.
    config = FitConfig(bags=("bags/arm_7dof",), joints=tuple(PANDA_ARM_JOINTS), model="dmp")
    return model_to_json(fit(config).model)


def model(kind: str) -> MotionModel:
    """A fresh copy of the arm DMP fitted on the bundled bag or of the planar SEDS fixture."""
    return model_from_json(_fitted(kind), str(PLANAR_SEDS) if kind == "planar" else kind)


def controller(kind: str, **settings: Any) -> ControlStep:
    fitted = model(kind)
    limits = ARM_LIMITS if kind == "arm" else PLANAR_LIMITS
    safety = SafetyFilter(SafetyLimits(**limits), fitted.n_dims)  # type: ignore[arg-type]
    options = {"period": PERIOD, "state_timeout": 0.15, **settings}
    return ControlStep(fitted, safety, ControlSettings(**options))


def closed_loop(kind: str, *, actuation_delay: float = 0.0, state_delay: float = 0.0,
                noise_std: float = 0.0, duration: float = 60.0, known_delay: bool = True,
                **options: Any) -> tuple[ControlStep, ClosedLoopRun]:
    pauses = {k: options.pop(k) for k in ("state_pauses", "control_pauses") if k in options}
    control = controller(kind, actuation_delay=actuation_delay if known_delay else 0.0,
                         **options)
    start = ARM_START if kind == "arm" else PLANAR_START
    robot = DelayedRobot(start, actuation_delay=actuation_delay, state_delay=state_delay,
                         noise_std=noise_std, seed=3)
    return control, run_closed_loop(control, robot, duration, **pauses)


def assert_safe(kind: str, control: ControlStep, run: ClosedLoopRun) -> None:
    """Limits held on every tick; never farther from the goal than the start + margin."""
    commands = run.array("commands")
    limits = ARM_LIMITS if kind == "arm" else PLANAR_LIMITS
    v_max, a_max = limits["max_velocity"][0], limits["max_acceleration"][0]
    speeds = (np.abs(commands).max(axis=1) if kind == "arm"
              else np.linalg.norm(commands, axis=1))
    assert speeds.max() <= v_max + 1e-9
    changes = np.diff(np.vstack([np.zeros(commands.shape[1]), commands]), axis=0)
    stopping = ~commands.any(axis=1)  # a stop to zero is immediate, by design
    change_size = (np.abs(changes).max(axis=1) if kind == "arm"
                   else np.linalg.norm(changes, axis=1))
    assert (change_size[~stopping] <= a_max * PERIOD + 1e-9).all()
    goal = control.model.goal
    distances = np.linalg.norm(run.array("positions") - goal, axis=1)
    start = ARM_START if kind == "arm" else PLANAR_START
    assert distances.max() <= (1.0 + MARGIN) * np.linalg.norm(start - goal)
    assert np.isfinite(commands).all()


def converged(control: ControlStep, run: ClosedLoopRun, tolerance: float) -> bool:
    final = run.array("positions")[-1]
    return run.done_at is not None and float(np.linalg.norm(final - control.model.goal)) < tolerance


# --------------------------------------------------------------------- delay pieces


def test_command_history_integrates_the_held_commands() -> None:
    history = CommandHistory(2, horizon=1.0)
    history.add(0.0, [1.0, 0.0])
    history.add(0.1, [0.0, 2.0])
    history.add(0.3, [-1.0, -1.0])
    np.testing.assert_allclose(history.displacement(0.0, 0.1), [0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(history.displacement(0.05, 0.2), [0.05, 0.2], atol=1e-12)
    np.testing.assert_allclose(history.displacement(0.2, 0.5), [-0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(history.displacement(-1.0, 0.05), [0.05, 0.0], atol=1e-12)
    np.testing.assert_array_equal(history.displacement(0.4, 0.4), [0.0, 0.0])
    history.add(5.0, [0.0, 0.0])  # old entries go, the window start stays covered
    assert len(history) <= 2
    np.testing.assert_allclose(history.displacement(4.5, 5.0), [-0.5, -0.5], atol=1e-12)
    with pytest.raises(ValueError, match="horizon"):
        CommandHistory(2, horizon=0.0)


def test_speed_factor_falls_with_the_delay_beyond_full_speed() -> None:
    assert speed_factor(0.0, 0.1) == 1.0
    assert speed_factor(0.1, 0.1) == 1.0
    assert speed_factor(0.2, 0.1) == 0.5
    assert speed_factor(0.3, 0.1) == pytest.approx(0.3)  # 0.333 rounded down to 1/20
    assert speed_factor(100.0, 0.1) == 0.05


def test_settings_refuse_bad_values() -> None:
    for bad in ({"period": 0.0}, {"state_timeout": -1.0}, {"tracking_gain": math.nan},
                {"actuation_delay": -0.1}, {"gain_delay_product": math.inf}):
        options = {"period": 0.01, "state_timeout": 0.1, **bad}
        with pytest.raises(ValueError, match=next(iter(bad))):
            ControlSettings(**options)


def test_prediction_adds_the_commands_sent_since_the_measurement() -> None:
    control = controller("planar", actuation_delay=0.05)
    control.history.add(0.0, [0.1, 0.0])
    control.history.add(0.2, [0.0, 0.1])
    sample = StateSample(np.array([1.0, 1.0]), time=0.15)
    # From 0.15 − 0.05 = 0.1 to now = 0.3: 0.1 s at (0.1, 0) and 0.1 s at (0, 0.1).
    np.testing.assert_allclose(control.predict(sample, 0.3), [1.01, 1.01])
    assert control.delay(sample, 0.3) == pytest.approx(0.2)
    plain = controller("planar", delay_compensation=False)
    plain.history.add(0.0, [0.1, 0.0])
    np.testing.assert_array_equal(plain.predict(sample, 0.3), [1.0, 1.0])


def test_gain_is_bounded_by_the_delay() -> None:
    control = controller("arm", tracking_gain=10.0)
    start = StateSample(ARM_START, 0.0)
    control.begin(start, 0.0)
    output = control.tick(StateSample(ARM_START, 0.0), 0.1)  # 0.1 s old
    assert output.status == "moving"
    assert output.gain == pytest.approx(0.5 / 0.1)
    assert output.speed == 1.0
    plain = controller("arm", tracking_gain=10.0, delay_compensation=False)
    plain.begin(start, 0.0)
    assert plain.tick(StateSample(ARM_START, 0.0), 0.1).gain == 10.0


# --------------------------------------------------------------------- closed loops


@pytest.mark.parametrize("kind", ["arm", "planar"])
@pytest.mark.parametrize("delay", [0.0, 0.02, 0.05, 0.1])
def test_converges_with_a_measured_state_delay(kind: str, delay: float) -> None:
    control, run = closed_loop(kind, state_delay=delay)
    assert converged(control, run, 5e-3), run.statuses[-1]
    assert_safe(kind, control, run)


@pytest.mark.parametrize("kind", ["arm", "planar"])
@pytest.mark.parametrize("delay", [0.05, 0.1, 0.2])
def test_converges_with_a_known_actuation_delay(kind: str, delay: float) -> None:
    control, run = closed_loop(kind, actuation_delay=delay)
    assert converged(control, run, 5e-3)
    assert_safe(kind, control, run)


@pytest.mark.parametrize("kind", ["arm", "planar"])
def test_a_state_older_than_the_timeout_stops_safely(kind: str) -> None:
    _control, run = closed_loop(kind, state_delay=0.2, duration=10.0)
    assert set(run.statuses) == {"stale"}
    assert not run.array("commands").any()  # nothing moves on feedback that old
    start = ARM_START if kind == "arm" else PLANAR_START
    np.testing.assert_array_equal(run.array("positions")[-1], start)


def test_arm_unknown_actuation_delay_stays_stable_with_the_default_gain() -> None:
    # Not told about the 0.2 s: K = 5 keeps a phase margin of 90° − 57°, so it settles.
    control, run = closed_loop("arm", actuation_delay=0.2, known_delay=False)
    assert converged(control, run, 5e-3)
    assert_safe("arm", control, run)


def rebound(control: ControlStep, run: ClosedLoopRun) -> float:
    """How far a run moved away from the goal in total: the sum of the increases of
    ‖x − x*‖ from tick to tick (m). The SEDS field makes ‖x − x*‖ decrease everywhere
    (its certificate), so a follower without delay never moves away: any rebound is
    overshoot."""
    distances = np.linalg.norm(run.array("positions") - control.model.goal, axis=1)
    return float(np.clip(np.diff(distances), 0.0, None).sum())


def test_planar_prediction_prevents_the_overshoot_of_the_plain_law() -> None:
    # Whether the plain law still reaches the goal after its overshoot depends on the
    # model (on the fixture it does, in 4.2 s; on other fits it ends in the flat field).
    # What every fit shows is the overshoot itself: about 30 mm of rebound on the plain
    # law, 0.02 mm with prediction (fits from random_state 0 to 5).
    plain, plain_run = closed_loop("planar", actuation_delay=0.15, delay_compensation=False,
                                   duration=30.0)
    predicted, predicted_run = closed_loop("planar", actuation_delay=0.15, duration=30.0)
    assert converged(predicted, predicted_run, 5e-3)
    start_distance = float(np.linalg.norm(PLANAR_START - predicted.model.goal))
    assert rebound(predicted, predicted_run) < 0.01 * start_distance
    assert rebound(predicted, predicted_run) <= 0.5 * rebound(plain, plain_run)


@pytest.mark.parametrize("kind", ["arm", "planar"])
def test_state_paused_and_resumed(kind: str) -> None:
    control, run = closed_loop(kind, state_pauses=[(1.0, 2.0)])
    times, commands = run.array("times"), run.array("commands")
    statuses = np.array(run.statuses)
    paused = (times > 1.0 + 0.15 + 2 * PERIOD) & (times < 2.0)
    assert (statuses[paused] == "stale").all() and not commands[paused].any()
    assert converged(control, run, 5e-3)
    assert_safe(kind, control, run)  # the resume ramps within the acceleration limit


def test_dmp_phase_holds_while_the_state_is_stale() -> None:
    control = controller("arm")
    control.begin(StateSample(ARM_START, 0.0), 0.0)
    for k in range(1, 21):
        control.tick(StateSample(ARM_START, k * PERIOD), k * PERIOD)
    phase = control.runner.phase  # type: ignore[attr-defined]
    for k in range(21, 200):  # the last sample ages past the timeout and stays old
        output = control.tick(StateSample(ARM_START, 20 * PERIOD), k * PERIOD)
    assert output.status == "stale"
    age_at_timeout = 0.15 / PERIOD
    assert control.runner.phase >= phase * 0.99 ** age_at_timeout  # type: ignore[attr-defined]
    resumed = control.tick(StateSample(ARM_START, 200 * PERIOD), 200 * PERIOD)
    assert resumed.status == "moving"
    # The first command after the pause: one acceleration step from zero.
    assert np.abs(resumed.command).max() <= 2.0 * PERIOD + 1e-12


@pytest.mark.parametrize("kind", ["arm", "planar"])
def test_controller_paused_and_resumed(kind: str) -> None:
    # A starved process: no tick for 0.45 s of every 0.55 s, for 3 s.
    pauses = [(0.5 + 0.55 * k, 0.95 + 0.55 * k) for k in range(6)]
    control, run = closed_loop(kind, control_pauses=pauses)
    statuses = run.statuses
    assert statuses.count("stalled") == len(pauses)  # the first tick after each pause
    for index in np.flatnonzero(np.array(statuses) == "stalled"):
        assert not run.commands[index].any()
    assert converged(control, run, 5e-3)
    assert_safe(kind, control, run)


@pytest.mark.parametrize("kind", ["arm", "planar"])
def test_converges_with_measurement_noise(kind: str) -> None:
    noise = 1e-3 if kind == "arm" else 2e-4
    control, run = closed_loop(kind, state_delay=0.02, noise_std=noise, duration=60.0)
    final = run.array("positions")[-1]
    assert np.linalg.norm(final - control.model.goal) < 1e-2
    assert_safe(kind, control, run)


class _FailingRunner(MotionRunner):
    """A run that raises, or returns NaN, from its 4th step on."""

    def __init__(self, model: _Failing) -> None:
        self.model = model
        self.steps = 0

    @property
    def goal(self) -> np.ndarray:
        return np.zeros(2)

    def set_goal(self, goal: np.ndarray) -> None:
        pass

    @property
    def started(self) -> bool:
        return True

    def start(self, state: np.ndarray, velocity: np.ndarray | None = None) -> None:
        self.steps = 0

    def step(self, state: np.ndarray, dt: float) -> StepResult:
        self.steps += 1
        if self.steps > 3 and self.model.mode == "raise":
            raise ZeroDivisionError("float division by zero")
        bad = math.nan if self.steps > 3 else 0.1
        return StepResult(state + bad * dt, np.array([bad, bad]), False)

    def velocity_at(self, state: np.ndarray) -> np.ndarray:
        return np.zeros(2)


class _Failing(MotionModel):
    """A model whose runs raise, or return NaN, from their 4th step on."""

    state_feedback = True

    def __init__(self, mode: str) -> None:
        self.names_ = ("x", "y")
        self.mode = mode

    @property
    def goal(self) -> np.ndarray:
        return np.zeros(2)

    def runner(self) -> _FailingRunner:
        return _FailingRunner(self)

    def to_dict(self) -> dict[str, Any]:
        return {}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> _Failing:
        return cls("raise")


@pytest.mark.parametrize(("mode", "reason"), [("raise", "ZeroDivisionError"),
                                              ("nan", "NaN/inf")])
def test_a_failing_model_gives_zero_with_the_reason(mode: str, reason: str) -> None:
    control = ControlStep(_Failing(mode), SafetyFilter(SafetyLimits(), 2),
                          ControlSettings(period=PERIOD, state_timeout=0.1))
    control.begin(StateSample(np.ones(2), 0.0), 0.0)
    outputs = [control.tick(StateSample(np.ones(2), k * PERIOD), k * PERIOD)
               for k in range(1, 6)]
    assert outputs[0].status == "moving" and outputs[0].command.any()
    assert outputs[-1].status == "error" and reason in outputs[-1].reason
    assert not outputs[-1].command.any()
    np.testing.assert_array_equal(outputs[-1].reference, np.ones(2))  # holds the last good


def test_nan_state_gives_zero() -> None:
    control = controller("planar")
    control.begin(StateSample(PLANAR_START, 0.0), 0.0)
    output = control.tick(StateSample(np.array([np.nan, 0.0]), PERIOD), PERIOD)
    assert output.status == "invalid" and not output.command.any()
    assert output.reference is not None and np.isfinite(output.reference).all()


# --------------------------------------------------------------------- runner and law


def test_the_tracking_law_is_chosen_per_model() -> None:
    arm, planar = controller("arm"), controller("planar")
    assert isinstance(arm.law, ReferenceTracking) and isinstance(planar.law, StateFeedback)
    arm.quaternion = [0, 1, 2, 3]  # the law follows the state's quaternion indices
    assert isinstance(arm.law, ReferenceTracking) and arm.law.quaternion == [0, 1, 2, 3]
    safety = SafetyFilter(SafetyLimits(**PLANAR_LIMITS), 2)  # type: ignore[arg-type]
    planar.swap(_Failing("nan"), safety)  # another model: its own law and runner
    assert isinstance(planar.law, StateFeedback)
    assert isinstance(planar.runner, _FailingRunner)


def test_reference_tracking_closes_the_loop_and_state_feedback_passes_the_field() -> None:
    result = StepResult(np.array([1.0, 2.0]), np.array([0.5, -0.5]), False)
    state = np.array([0.5, 2.5])
    np.testing.assert_allclose(ReferenceTracking().velocity(result, state, 0.5, 2.0),
                               0.5 * result.velocity + 2.0 * (result.position - state))
    np.testing.assert_allclose(StateFeedback().velocity(result, state, 0.5, 2.0),
                               0.5 * result.velocity)
    q = np.array([0.0, 0.0, 0.0, 1.0])  # q and −q: the error is taken on the near side
    near = ReferenceTracking([0, 1, 2, 3]).velocity(StepResult(q, np.zeros(4), False), -q,
                                                    1.0, 1.0)
    np.testing.assert_allclose(near, np.zeros(4))


def test_a_closed_loop_leaves_the_fitted_model_unchanged() -> None:
    control, run = closed_loop("arm", state_delay=0.02, duration=3.0)
    assert run.times and control.runner.started
    assert control.model.to_dict() == model("arm").to_dict()


def test_set_goal_steers_the_run_and_is_dropped_for_another_model() -> None:
    control = controller("planar")
    goal = control.model.goal + np.array([0.02, -0.01])
    control.set_goal(goal)
    np.testing.assert_array_equal(control.goal, goal)
    np.testing.assert_array_equal(control.model.goal, model("planar").goal)  # not the model
    robot = DelayedRobot(PLANAR_START, seed=3)
    run = run_closed_loop(control, robot, 60.0)
    assert run.done_at is not None
    assert np.linalg.norm(run.array("positions")[-1] - goal) < 5e-3
    with pytest.raises(ValueError, match="goal"):
        control.set_goal(np.array([np.nan, 0.0]))
    same = control.runner
    control.swap(control.model, control.safety)  # new limits only: the run carries on
    assert control.runner is same
    np.testing.assert_array_equal(control.goal, goal)
    control.swap(model("planar"), control.safety)  # another model: its own goal
    assert control.runner is not same and not control.runner.started
    np.testing.assert_array_equal(control.goal, control.model.goal)


def test_a_goal_no_robot_reaches_is_refused_even_without_workspace_bounds() -> None:
    """Finite but huge (1e300 m: the fuzz found it; the DMP run towards it overflowed to
    NaN every tick): refused with the coordinate, like a non-finite one."""
    planar = model("planar")
    free = np.full(2, np.inf)
    goal = check_model_goal(planar, planar.goal + 0.01, -free, free)
    np.testing.assert_array_equal(goal, planar.goal + 0.01)
    with pytest.raises(ModelCheckError, match=r"~/goal: x = 1e\+300 is beyond 10000"):
        check_model_goal(planar, np.array([1e300, 0.0]), -free, free, what="~/goal")
    with pytest.raises(ModelCheckError, match="needs 2 finite values"):
        check_model_goal(planar, np.array([np.inf, 0.0]), -free, free)


def test_reproduce_and_dry_run_use_fresh_runners() -> None:
    control = controller("arm")
    control.begin(StateSample(ARM_START, 0.0), 0.0)
    for k in range(1, 51):
        control.tick(StateSample(ARM_START, k * PERIOD), k * PERIOD)
    phase, before = control.runner.phase, control.model.to_dict()  # type: ignore[attr-defined]
    goal = control.model.goal + 0.05
    _, path, done = reproduce(control.model, ARM_START, 0.01, goal=goal)
    assert done and np.abs(path[-1] - goal).max() < 2e-3
    _, plain, _ = reproduce(control.model, ARM_START, 0.01)
    assert np.abs(plain[-1] - control.model.goal).max() < 2e-3
    dry_run(control.model, model_starts(control.model, ARM_START), PERIOD)
    # the running control step and the fitted model are untouched
    assert control.runner.phase == phase  # type: ignore[attr-defined]
    assert control.model.to_dict() == before
    with pytest.raises(ModelCheckError, match="NaN/inf at tick 4"):
        dry_run(_Failing("nan"), [np.ones(2)], PERIOD)
    with pytest.raises(ModelCheckError, match="ZeroDivisionError"):
        dry_run(_Failing("raise"), [np.ones(2)], PERIOD)


def _moving_arm(ticks: int = 200) -> tuple[ControlStep, float]:
    """The arm's control step after ``ticks`` moving ticks from ARM_START (the command then
    far from zero), and the time of the last tick."""
    control = controller("arm")
    control.begin(StateSample(ARM_START, 0.0), 0.0)
    for k in range(1, ticks + 1):
        output = control.tick(StateSample(ARM_START, k * PERIOD), k * PERIOD)
    assert output.status == "moving"
    return control, ticks * PERIOD


def test_begin_restarts_from_zero_not_from_the_last_command() -> None:
    control, now = _moving_arm()
    step = ARM_LIMITS["max_acceleration"][0] * PERIOD
    assert np.abs(control.safety.last_command).max() > 5 * step  # well under way
    # A gap (a stop/start, a stalled loop resumed by a start): the run begins again.
    later = now + 0.5
    control.begin(StateSample(ARM_START, later), later)
    first = control.tick(StateSample(ARM_START, later + PERIOD), later + PERIOD)
    assert first.status == "moving" and first.command.any()
    assert np.abs(first.command).max() <= step + 1e-12  # one acceleration step from zero


def test_begin_starts_from_a_measured_velocity() -> None:
    control, now = _moving_arm()
    step = ARM_LIMITS["max_acceleration"][0] * PERIOD
    measured = np.full(7, 0.05)
    control.begin(StateSample(ARM_START, now), now, velocity=measured)
    first = control.tick(StateSample(ARM_START, now + PERIOD), now + PERIOD)
    assert np.abs(first.command - measured).max() <= step + 1e-12
    # A velocity that cannot be used (NaN, wrong length) is no measurement: from rest.
    for unusable in (np.array([np.nan] * 7), np.zeros(3)):
        control.begin(StateSample(ARM_START, now), now, velocity=unusable)
        np.testing.assert_array_equal(control.safety.last_command, np.zeros(7))


def test_hot_swap_then_begin_ramps_from_zero() -> None:
    control, now = _moving_arm()
    step = ARM_LIMITS["max_acceleration"][0] * PERIOD
    # Another model of the same dimensions, the filter still remembering the last command.
    control.swap(model("arm"), control.safety)
    control.begin(StateSample(ARM_START, now), now)
    first = control.tick(StateSample(ARM_START, now + PERIOD), now + PERIOD)
    assert first.status == "moving"
    assert np.abs(first.command).max() <= step + 1e-12


def test_the_command_ramps_from_zero_after_a_stalled_loop() -> None:
    control, now = _moving_arm()
    step = ARM_LIMITS["max_acceleration"][0] * PERIOD
    stalled_at = now + 1.0  # no tick for 1 s (> state_timeout): the loop stalled
    stalled = control.tick(StateSample(ARM_START, stalled_at), stalled_at)
    assert stalled.status == "stalled" and not stalled.command.any()
    resumed = control.tick(StateSample(ARM_START, stalled_at + PERIOD), stalled_at + PERIOD)
    assert resumed.status == "moving"
    assert np.abs(resumed.command).max() <= step + 1e-12
