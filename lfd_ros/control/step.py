"""The generator's control step: one tick from the newest state sample to a safe velocity
command, with the delay handling and safety call in one place (ROS-free; the node only
moves messages).

Each tick, at monotonic time ``now`` (s), with ``T`` the nominal period:

1. ``dt = now − t_prev``, measured from the previous tick of *any* kind (stopped, stale
   or moving), so an acceleration allowance never spans a watchdog pause.
2. **Stale or missing state** (older than ``state_timeout``) → zero. The model is not
   stepped, so a DMP's phase holds instead of running away from a robot that is not
   observed. A **stalled loop** (``dt > state_timeout``: the process was not scheduled)
   → zero too: the command that stood meanwhile had no fresh feedback.
3. **Delay** ``d = (now − t_y) + d_a``: the sample's age (from its header stamp where the
   clocks agree, else its arrival; :class:`lfd_ros.inbound.StampCheck`) plus the
   robot's known actuation delay ``d_a``.
4. **Prediction** (``delay_compensation``): ``x̂ = y + ∫_{t_y − d_a}^{now} u dt`` over the
   commands already sent (:class:`lfd_ros.control.prediction.CommandHistory`).
5. **Gain bound and slow-down**: the tracking gain is ``K_eff = min(K, κ / d)`` — the
   loop ``K e^{−sd} / s`` keeps a phase margin of at least ``90° − κ rad`` (61° for
   κ = 0.5) however large the delay, even if the prediction is wrong — and the motion
   runs at speed factor ``σ = min(1, d_full / d)`` (quantised to 1/20), slower the
   later the feedback.
6. **Model step**: the runner of the model (:meth:`MotionModel.runner
   <lfd_ros.models.base.MotionModel.runner>`, the fitted model is never changed) steps at
   ``x̂`` over ``σ · dt_model`` (``dt_model = T`` for ticks within 1.5 T, else the elapsed
   time up to 3 T: a steady step keeps a DMP's transition cached), and the tracking law
   the model declares, chosen once per model (:mod:`lfd_ros.control.tracking`), makes
   the velocity:

   - trajectory models (DMP): ``v = σ ẏ_ref + K_eff (y_ref − x̂)`` (quaternion components
     compared on the near hemisphere);
   - dynamical systems (SEDS, GMR): ``v = σ f(x̂)``.

7. **Safety** (:class:`lfd_ros.control.safety.SafetyFilter`) over ``min(dt, T)`` (a late tick
   gets no larger acceleration allowance than an on-time one). A model that raises or
   returns NaN/inf gives zero, with the reason.

After any gap the command ramps up again from zero, never from the last command sent: a
stale state, a stalled loop, a failed step and a stop command zero (the safety filter's
memory becomes zero), and :meth:`ControlStep.begin` (a start, a restart, a model swap)
starts from zero or from the measured velocity when the state carries one. The first
command after a gap is therefore within one acceleration step of what the robot does.

The result is always a finite command; zero never depends on the state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from lfd_ros.control.prediction import CommandHistory
from lfd_ros.control.safety import SafetyFilter
from lfd_ros.control.tracking import TrackingLaw, tracking_law
from lfd_ros.models.base import MotionModel, MotionRunner

FloatArray = NDArray[np.float64]

__all__ = ["ControlOutput", "ControlSettings", "ControlStep", "StateSample", "speed_factor"]

MOVING, DONE, STALE, STALLED, INVALID, ERROR = (
    "moving", "done", "stale", "stalled", "invalid", "error")


@dataclass(frozen=True)
class ControlSettings:
    """Parameters of :class:`ControlStep`.

    Attributes
    ----------
    period : float
        Nominal tick T, s.
    state_timeout : float
        A state older than this (s) is stale: zero is commanded.
    tracking_gain : float
        K, 1/s: trajectory models track ``v = ẏ_ref + K (y_ref − x̂)``.
    actuation_delay : float
        Known delay from sending a command to the robot moving with it, s (the
        controller's cycle, a network hop); added to the measured state age.
    delay_compensation : bool
        Predict the state over the delay, bound the gain and slow down (True); False
        runs the plain law ``v = ẏ_ref + K (y_ref − y)`` on the newest sample.
    gain_delay_product : float
        κ, rad: ``K_eff · d ≤ κ``.
    full_speed_delay : float
        d_full, s: delays up to it run at full speed; beyond it the speed factor is
        ``d_full / d``.
    """

    period: float
    state_timeout: float
    tracking_gain: float = 5.0
    actuation_delay: float = 0.0
    delay_compensation: bool = True
    gain_delay_product: float = 0.5
    full_speed_delay: float = 0.1

    def __post_init__(self) -> None:
        positive = ("period", "state_timeout", "gain_delay_product", "full_speed_delay")
        for name in (*positive, "tracking_gain", "actuation_delay"):
            value = getattr(self, name)
            low_ok = value > 0 if name in positive else value >= 0
            if not (low_ok and math.isfinite(value)):
                bound = "> 0" if name in positive else ">= 0"
                raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")


class StateSample(NamedTuple):
    """One measured state: ``position`` (D,) in model units, measured at ``time`` (s, the
    control step's monotonic clock)."""

    position: FloatArray
    time: float


class ControlOutput(NamedTuple):
    """What one tick decided.

    Attributes
    ----------
    command : ndarray, shape (D,)
        Velocity to send, units/s; always finite (zero unless ``status`` is moving).
    reference : ndarray, shape (D,) or None
        Position reference for position-type outputs: the model's reference while moving,
        the last good state while stopped (None before any).
    state : ndarray, shape (D,) or None
        The predicted state ``x̂`` used (None when there was none).
    status : str
        ``moving``, ``done`` (goal reached), ``stale`` (no fresh state), ``stalled`` (the
        loop itself was late by more than the timeout), ``invalid`` (NaN/inf state) or
        ``error`` (the model raised or produced NaN/inf).
    reason : str
        Why the command is zero ("" while moving).
    delay : float
        Feedback delay d, s (0 when there was no sample).
    gain : float
        Effective tracking gain K_eff, 1/s.
    speed : float
        Speed factor σ in (0, 1].
    """

    command: FloatArray
    reference: FloatArray | None
    state: FloatArray | None
    status: str
    reason: str
    delay: float
    gain: float
    speed: float


def speed_factor(delay: float, full_speed_delay: float) -> float:
    """``σ = min(1, d_full / d)`` rounded down to a multiple of 1/20 (at least 1/20), so a
    slowly varying delay keeps the model step, and a DMP's cached transition, steady."""
    if delay <= full_speed_delay:
        return 1.0
    return max(0.05, math.floor(20.0 * full_speed_delay / delay) / 20.0)


class ControlStep:
    """One model and its run, one safety filter, one command history; see the module
    docstring.

    Parameters
    ----------
    model : MotionModel
        Fitted model (read only); the control step runs it through its own
        :attr:`runner`, which :meth:`begin` starts.
    safety : SafetyFilter
        Limits for this model's dimensions.
    settings : ControlSettings
    quaternion : list of int, optional
        Indices of ``qx, qy, qz, qw`` in the state (q and −q are one orientation).

    Attributes
    ----------
    model : MotionModel
        The fitted model.
    runner : MotionRunner
        The run of ``model`` the ticks step (a new one on :meth:`swap` to another model).
    law : TrackingLaw
        How a step becomes a velocity, as ``model`` declares it (chosen once per model).
    """

    def __init__(self, model: MotionModel, safety: SafetyFilter, settings: ControlSettings,
                 quaternion: list[int] | None = None) -> None:
        self.model = model
        self.runner: MotionRunner = model.runner()
        self.safety = safety
        self.settings = settings
        self._quaternion = quaternion
        self.law: TrackingLaw = tracking_law(model, quaternion)
        self.history = CommandHistory(model.n_dims, self._horizon(settings))
        self.last_tick: float | None = None
        #: Last good (finite) state, held as the position reference while stopped.
        self.last_state: FloatArray | None = None

    @staticmethod
    def _horizon(settings: ControlSettings) -> float:
        """How far back the prediction may reach, s: the oldest usable sample plus the
        actuation delay, with a few periods to spare."""
        return settings.state_timeout + settings.actuation_delay + 4 * settings.period

    def configure(self, settings: ControlSettings) -> None:
        """New settings mid-run (gain, delays, timeout); the history is kept."""
        self.settings = settings
        self.history.horizon = self._horizon(settings)

    @property
    def quaternion(self) -> list[int] | None:
        """Indices of ``qx, qy, qz, qw`` in the state, or None (setting it rebuilds the
        tracking law)."""
        return self._quaternion

    @quaternion.setter
    def quaternion(self, indices: list[int] | None) -> None:
        self._quaternion = indices
        self.law = tracking_law(self.model, indices)

    @property
    def goal(self) -> FloatArray:
        """The goal the run converges to, shape (D,): the one given to :meth:`set_goal`,
        else the model's fitted goal."""
        return self.runner.goal

    def set_goal(self, goal: FloatArray) -> None:
        """A new goal (D,) for the run (the generator's ``~/goal``): before :meth:`begin` it
        is used from the start, mid-motion the runner moves to it without a velocity jump;
        it stays for later :meth:`begin` calls until another model is swapped in.

        The caller checks it against the workspace bounds
        (:func:`lfd_ros.control.model_check.check_goal`).

        Raises
        ------
        ValueError
            Wrong shape, or a NaN/inf value (the run is unchanged).
        """
        self.runner.set_goal(goal)

    def swap(self, model: MotionModel, safety: SafetyFilter) -> None:
        """A model (same dimensions) and its safety filter take over: the command history
        (the prediction's record of what was sent) carries on; the caller starts the new
        run with :meth:`begin`, from zero (or the measured velocity), not from the last
        command.

        The same model (new limits or settings only) keeps its run — phase, reference and
        a goal from :meth:`set_goal` — unchanged. Another model gets a fresh, not yet
        started runner and tracking law, and the :meth:`set_goal` goal is dropped: the new
        model brings its own demonstrated goal, the one it was checked with before it was
        accepted (:mod:`lfd_ros.control.model_check`), and a goal meant for the old one is
        not silently carried onto it; call :meth:`set_goal` again to keep it.
        """
        if model.n_dims != self.model.n_dims:
            raise ValueError(f"the new model has {model.n_dims} dimensions, not "
                             f"{self.model.n_dims}")
        if model is not self.model:
            self.runner = model.runner()
            self.law = tracking_law(model, self._quaternion)
        self.model, self.safety = model, safety

    def begin(self, sample: StateSample, now: float, velocity: FloatArray | None = None
              ) -> None:
        """Start the run from the (predicted) state at ``now`` (towards the :attr:`goal`),
        from zero velocity — or from ``velocity`` (D,), units/s, when the state carries a
        measured one — never from the last command sent: a start follows a gap (a stop, a
        model swap, a stalled loop), and the command that stood before it says nothing
        about how the robot moves now. The acceleration limit ramps up from there, so the
        first command is within one acceleration step of it."""
        state = self.predict(sample, now)
        measured = None if velocity is None else np.asarray(velocity, dtype=np.float64)
        if measured is not None and not (measured.shape == (self.model.n_dims,)
                                         and np.isfinite(measured).all()):
            measured = None  # no usable measurement: from rest
        self.safety.reset(measured)
        self.runner.start(state, self.safety.last_command)
        self.last_state = state
        self.last_tick = now - self.settings.period  # the first tick is one period on

    def delay(self, sample: StateSample, now: float) -> float:
        """Feedback delay d = sample age + actuation delay, s."""
        return max(0.0, now - sample.time) + self.settings.actuation_delay

    def predict(self, sample: StateSample, now: float) -> FloatArray:
        """``x̂ = y + ∫_{t_y − d_a}^{now} u dt`` (just ``y`` without delay compensation)."""
        position = np.asarray(sample.position, dtype=np.float64)
        if not self.settings.delay_compensation:
            return position
        since = sample.time - self.settings.actuation_delay
        return position + self.history.displacement(since, now)

    def stop(self, now: float | None = None) -> FloatArray:
        """A zero command (recorded in the history and as the last command)."""
        zero = self.safety.stop()
        if now is not None:
            self.history.add(now, zero)
            self.last_tick = now
        return zero

    def _zero(self, now: float, status: str, reason: str, delay: float = 0.0) -> ControlOutput:
        zero = self.stop(now)
        return ControlOutput(zero, self.last_state, None, status, reason, delay,
                             self.settings.tracking_gain, 1.0)

    def tick(self, sample: StateSample | None, now: float) -> ControlOutput:
        """One control tick at ``now`` (s) from the newest ``sample`` (None: no state)."""
        settings = self.settings
        elapsed = settings.period if self.last_tick is None else now - self.last_tick
        if sample is None:
            return self._zero(now, STALE, "no robot state")
        age = now - sample.time
        if age > settings.state_timeout:
            return self._zero(now, STALE, f"robot state is {age:.3f} s old (state_timeout "
                              f"{settings.state_timeout} s)")
        if elapsed > settings.state_timeout:
            return self._zero(now, STALLED, f"the control loop stalled for {elapsed:.3f} s "
                              f"(state_timeout {settings.state_timeout} s)")
        self.last_tick = now
        position = sample.position
        if not math.isfinite(float(position.dot(position))):
            return self._zero(now, INVALID, "robot state has NaN/inf")
        delay = self.delay(sample, now)
        state = self.predict(sample, now)
        gain, speed = settings.tracking_gain, 1.0
        if settings.delay_compensation and delay > 0.0:
            gain = min(gain, settings.gain_delay_product / delay)
            speed = speed_factor(delay, settings.full_speed_delay)
        period = settings.period
        model_dt = period if elapsed < 1.5 * period else min(elapsed, 3.0 * period)
        try:
            result = self.runner.step(state, model_dt * speed)
            velocity = self.law.velocity(result, state, speed, gain)
            reference = result.position
        except Exception as err:  # a model must never kill the loop
            return self._zero(now, ERROR, f"the model failed: {type(err).__name__}: {err}",
                              delay)
        command = self.safety.filter(state, velocity, min(elapsed, period))
        if self.safety.rejected_nonfinite or not math.isfinite(float(reference.dot(reference))):
            return self._zero(now, ERROR, "the model produced NaN/inf", delay)
        self.last_state = state
        if result.done:
            zero = self.stop(now)
            return ControlOutput(zero, state, state, DONE, "goal reached", delay, gain, speed)
        self.history.add(now, command)
        return ControlOutput(command, reference, state, MOVING, "", delay, gain, speed)
