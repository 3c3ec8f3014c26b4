"""Tests of lfd_ros.nodes.deadline, the absolute-deadline loop of the generator executable."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, String
from test_nodes import ARM_GOAL, VELOCITY_TOPIC, Recorder, arm_model_json, arm_setup

from lfd_ros.nodes.deadline import DeadlineLoop, next_deadline
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.qos import MODEL_QOS


def test_next_deadline_keeps_the_grid_and_drops_ticks_only_beyond_the_lag() -> None:
    assert next_deadline(1.0, 1.004, 0.01, 0.1) == pytest.approx(1.01)  # on time
    assert next_deadline(1.0, 1.035, 0.01, 0.1) == pytest.approx(1.01)  # late: catch up
    assert next_deadline(1.0, 1.035, 0.01, 0.03) == pytest.approx(1.01)  # 25 ms ≤ lag
    assert next_deadline(1.0, 1.035, 0.01, 0.01) == pytest.approx(1.04)  # 1.01..1.03 dropped
    assert next_deadline(1.0, 1.04, 0.01, 0.0) == pytest.approx(1.04)  # exactly on the grid


def test_period_guard_and_lag_are_checked(ros: RosHarness) -> None:
    for period in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="period"):
            DeadlineLoop(ros.executor, period, lambda: None)
    for name in ("guard", "max_lag"):
        for value in (-1e-3, float("nan"), float("inf")):
            with pytest.raises(ValueError, match=name):
                DeadlineLoop(ros.executor, 0.01, lambda: None, **{name: value})


def overrunning_tick(stamps: list[float], seconds: float) -> Callable[[], None]:
    """A tick recording its start times whose 5th call takes ``seconds``."""

    def tick() -> None:
        stamps.append(time.perf_counter())
        if len(stamps) == 5:
            time.sleep(seconds)

    return tick


def test_ticks_missed_by_an_overrun_are_caught_up(ros: RosHarness) -> None:
    stamps: list[float] = []
    deadlines: list[float] = []
    overrun = overrunning_tick(stamps, 0.045)

    def tick() -> None:
        deadlines.append(loop.deadline)  # type: ignore[arg-type]
        overrun()

    loop = DeadlineLoop(ros.executor, 0.01, tick, max_lag=10.0)
    assert loop.spin_until(lambda: len(stamps) >= 12, timeout=60)
    assert loop.ticks == 12 and loop.skipped == 0
    # The grid did not move: tick k had the deadline d0 + k T, and none ran before it.
    np.testing.assert_allclose(np.diff(deadlines), 0.01, rtol=0, atol=1e-9)
    assert all(stamp >= deadline for stamp, deadline in zip(stamps, deadlines, strict=True))


def test_a_stall_beyond_the_lag_drops_deadlines_instead_of_bursting(ros: RosHarness) -> None:
    stamps: list[float] = []
    loop = DeadlineLoop(ros.executor, 0.01, overrunning_tick(stamps, 0.045), max_lag=0.015)
    assert loop.spin_until(lambda: len(stamps) >= 12, timeout=60)
    assert loop.ticks == 12 and loop.skipped >= 2
    assert stamps[5] - stamps[4] > 0.045  # the tick after the stall waited for the grid


def test_the_loop_drives_the_generator_and_serves_the_other_callbacks(ros: RosHarness) -> None:
    commands = Recorder(ros, Float64MultiArray, VELOCITY_TOPIC)
    sim, generator = arm_setup(ros, Parameter("max_velocity", value=[1.5]))
    loop = DeadlineLoop(ros.executor, generator.period, generator.detach_control_timer())
    publisher = ros.node("model_source").create_publisher(String, "/learner/model", MODEL_QOS)
    publisher.publish(String(data=arm_model_json()))
    # The executor alone no longer ticks the generator: nothing is sent (and the model,
    # installed by a tick, is not installed either).
    ros.spin_for(3.0)
    assert not commands.messages and generator.mode == "idle" and generator.model is None
    # The loop ticks it; the simulator's timer and the command subscription are served by
    # the executor between the ticks.
    assert loop.spin_until(lambda: generator.mode == "done", 60)
    assert np.abs(sim.state - ARM_GOAL).max() < 5e-3
    assert loop.ticks > 50 and len(commands.messages) > 50
