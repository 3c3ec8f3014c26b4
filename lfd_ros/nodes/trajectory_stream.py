"""The generator's ``trajectory`` output streamed: a ``trajectory_msgs/JointTrajectory`` for
joint_trajectory_controller (:class:`~lfd_ros.nodes.command_outputs.TrajectoryOutput`),
joint-space models only.

While the generator moves on a fresh, finite state, every 1 / ``trajectory_rate_hz`` s (a
timer of its own, apart from the control tick) it sends the first ``trajectory_horizon`` s
of the model's open-loop rollout from the measured state in ``trajectory_points`` points —
a fresh run for a dynamical system, a copy of the running one for a DMP, which continues
its phase (:mod:`lfd_ros.control.horizon`). Whenever the generator holds — stale state,
stop, goal reached, a failed tick, shutdown — it sends, once per hold, a single point
holding the measured position (the last good state when there is none) with zero
velocity, since the controller would otherwise play the last trajectory to its end. The
controller's joints the model lacks (``trajectory_joint_names``) are held at their measured
positions.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rclpy.node import Node

from lfd_ros.control.horizon import continuation, hold, rollout_horizon
from lfd_ros.control.step import ControlStep, StateSample
from lfd_ros.errors import LfdError
from lfd_ros.models.base import MotionModel
from lfd_ros.nodes.command_outputs import TrajectoryOutput
from lfd_ros.nodes.state_input import Extractor, StateInput

__all__ = ["TrajectoryStream"]

FloatArray = NDArray[np.float64]


class TrajectoryStream:
    """Sends ``output``'s horizons and holding points for ``node`` (nothing when ``output``
    is None); see the module docstring.

    ``sample`` gives the newest state, ``model`` and ``control`` the current model and
    control step, ``moving`` whether the generator runs without holding, ``state_timeout``
    the age (s) up to which a state is fresh; ``values`` holds the (read-only) trajectory
    parameters.

    Public state: ``state`` (``""`` before any, ``moving``: the last trajectory sent was a
    horizon, ``held``: a holding point); ``costs`` (s to compute and send each of the last
    200 horizons).
    """

    def __init__(self, node: Node, output: TrajectoryOutput | None, state: StateInput,
                 values: Mapping[str, Any], sample: Callable[[], StateSample | None],
                 model: Callable[[], MotionModel | None],
                 control: Callable[[], ControlStep | None], moving: Callable[[], bool],
                 state_timeout: Callable[[], float]) -> None:
        self._node, self._output, self._state = node, output, state
        self._sample, self._model, self._control = sample, model, control
        self._moving, self._state_timeout = moving, state_timeout
        self.state = ""
        self.costs: collections.deque[float] = collections.deque(maxlen=200)
        self._dt = float(values["trajectory_horizon"]) / int(values["trajectory_points"])
        self._points = int(values["trajectory_points"])
        self._extra_extract: Extractor | None = None
        if output is not None:
            node.create_timer(1.0 / float(values["trajectory_rate_hz"]), self.tick)

    def check(self, model: MotionModel, state_names: tuple[str, ...] | None) -> None:
        """Refuse (LfdError) a model the output cannot send (joints the model lacks: in
        ``state_names``, the state's joints when known?); nothing without the output.
        Takes no state: it runs on the model intake's worker."""
        if self._output is not None:
            self._output.check(tuple(model.names_), state_names)

    def bind(self) -> None:
        """Read the positions of the joints the newly bound model lacks from the state."""
        output = self._output
        self._extra_extract = (self._state.extractor(output.extra_joints)
                               if output is not None and output.extra_joints else None)

    def hold_once(self) -> None:
        """The holding trajectory, unless one was the last sent (the controller then stays
        there)."""
        if self._output is not None and self.state != "held":
            self.hold()

    def _extra_positions(self) -> FloatArray | None:
        """Measured positions of the trajectory joints the model lacks (None: none)."""
        if self._extra_extract is None or self._state.message is None:
            return None
        try:  # the newest message, as the state was read (its problem stays the model's)
            return self._extra_extract(self._state.message)
        except LfdError:
            return None

    def hold(self) -> None:
        """A trajectory holding the measured position (the last good state when there is
        none) with zero velocity. Never raises."""
        output, control = self._output, self._control()
        if output is None or self._model() is None:
            return
        try:
            sample = self._sample()
            position = None if sample is None else sample.position
            if position is None or not np.isfinite(position).all():
                position = None if control is None else control.last_state
            if position is None:
                return  # no position to hold yet
            output.publish(hold(position, self._dt), self._extra_positions())
            self.state = "held"
        except Exception as err:
            self._node.get_logger().error(f"could not send the holding trajectory: "
                                          f"{type(err).__name__}: {err}",
                                          throttle_duration_sec=1.0)

    def tick(self) -> None:
        """Every 1 / ``trajectory_rate_hz`` s: while moving on a fresh state, the horizon
        from the measured state; else, after a horizon, the holding trajectory."""
        output, control, model = self._output, self._control(), self._model()
        if output is None or control is None or model is None:
            return
        try:
            started = time.perf_counter()
            sample = self._sample()
            fresh = (sample is not None
                     and time.monotonic() - sample.time <= self._state_timeout()
                     and np.isfinite(sample.position).all())
            if self._moving() and fresh:
                assert sample is not None
                horizon = rollout_horizon(model, sample.position, self._dt, self._points,
                                          goal=control.goal,
                                          runner=continuation(control.runner))
                output.publish(horizon, self._extra_positions())
                self.state = "moving"
                self.costs.append(time.perf_counter() - started)
            elif self.state == "moving":
                self.hold()
        except Exception as err:  # e.g. the model failed: hold
            self._node.get_logger().error(f"trajectory failed ({type(err).__name__}: {err}): "
                                          f"holding", throttle_duration_sec=1.0)
            self.hold()
