"""Whether the generator takes a new model, and the control step that runs it.

A model is refused (the previous one kept) when the outputs cannot carry its dimensions,
its goal is outside the workspace bounds (a task-space goal: the ``task_workspace_*``
bounds and the arm's reach), or its dry run (start and a few ticks on a copy,
:func:`lfd_ros.control.model_check.dry_run`) fails. The state does not decide: a newest
state message that does not name the model's joints (another publisher's joints on a
shared ``/joint_states``, a malformed message) is no state for it — the dry run starts
from the model's own start, and the tick holds, saying which joints the state lacks,
until a message names them. (Refusing there lost a latched model for good whenever the
message before it happened to be another publisher's.)
A model with the dimensions of the running one takes over its control step (hot swap:
the command history carries on; the new run starts from zero velocity, so its first
command is within one acceleration step of zero, not of the last command sent).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lfd_ros.control.model_check import check_model_goal, dry_run, model_starts
from lfd_ros.control.safety import SafetyFilter
from lfd_ros.control.step import ControlSettings, ControlStep
from lfd_ros.data import conversions as conv
from lfd_ros.errors import LfdError
from lfd_ros.models.base import MotionModel
from lfd_ros.nodes.command_outputs import CommandOutputs
from lfd_ros.nodes.generator_parameters import control_settings, safety_for, task_bounds
from lfd_ros.nodes.state_input import Extractor, StateInput

FloatArray = NDArray[np.float64]

__all__ = ["StateSnapshot", "control_for", "reconfigure", "vet_goal", "vet_model"]


class StateSnapshot:
    """What :func:`vet_model` asks of the state, answered from one state ``message`` the
    control thread took (None: none yet), never taking a new one: the state reader takes
    from a subscription and belongs to the control thread, the model is vetted on the
    intake's worker (:mod:`lfd_ros.nodes.model_intake`)."""

    def __init__(self, state: StateInput, message: Any) -> None:
        self._state, self._message = state, message

    def names(self) -> tuple[str, ...] | None:
        """Dimension names the state offers (None: no joint state yet)."""
        if self._state.source != "joint_state":
            return conv.POSE_NAMES
        return None if self._message is None else tuple(self._message.name)

    def extractor(self, names: tuple[str, ...]) -> Extractor:
        """:meth:`StateInput.extractor` (builds a new one, takes nothing)."""
        return self._state.extractor(names)

    def read(self, extract: Extractor) -> FloatArray | None:
        """The snapshot through ``extract``; None when there is none or it does not hold
        the model's dimensions."""
        if self._message is None and self._state.source != "tf":
            return None
        try:
            return extract(self._message)
        except LfdError:
            return None


def vet_model(model: MotionModel, state: StateInput | StateSnapshot, outputs: CommandOutputs,
              values: dict[str, Any], period: float) -> tuple[Extractor, SafetyFilter]:
    """Check ``model`` against the state, the outputs, the workspace and a dry run.

    Parameters
    ----------
    model : MotionModel
    state : StateInput or StateSnapshot
        Builds the state extractor and reads the state the dry run starts from (a
        snapshot off the control thread); one without the model's dimensions is none.
    outputs : CommandOutputs
    values : dict
        The generator's parameter values (the limits).
    period : float
        Tick period of the dry run, s (from the newest state, else the model's start).

    Returns
    -------
    extract : callable
        State message → state vector in the model's dimensions.
    safety : SafetyFilter
        The limits for the model's dimensions.

    Raises
    ------
    LfdError or ValueError
        Why the model is refused.
    """
    names = tuple(model.names_)
    outputs.check(names)
    extract = state.extractor(names)
    safety = safety_for(values, names)
    check_model_goal(model, model.goal, safety.lower, safety.upper, *task_bounds(values),
                     what="model goal")
    dry_run(model, model_starts(model, state.read(extract)), period)
    return extract, safety


def control_for(previous: ControlStep | None, model: MotionModel, safety: SafetyFilter,
                settings: ControlSettings) -> ControlStep:
    """The control step for an accepted ``model``: ``previous`` taking it over when the
    dimensions match (its command history kept; ``safety``'s last command is zero, so the
    new run ramps up from zero, :meth:`ControlStep.begin`), else a new one (the caller has
    commanded the old dimensions zero)."""
    names = tuple(model.names_)
    if previous is not None and tuple(previous.model.names_) == names:
        safety.reset()
        previous.swap(model, safety)
        control = previous
    else:
        control = ControlStep(model, safety, settings)
    quaternion = conv.QUATERNION_NAMES
    control.quaternion = ([names.index(q) for q in quaternion]
                          if set(quaternion) <= set(names) else None)
    return control



def reconfigure(control: ControlStep, values: dict[str, Any], period: float) -> None:
    """New parameter ``values`` for a running control step: its limits (continuing from
    the last command) and settings."""
    safety = safety_for(values, tuple(control.model.names_))
    safety.reset(control.safety.last_command)
    control.swap(control.model, safety)
    control.configure(control_settings(values, period))


def vet_goal(goal: Sequence[float], control: ControlStep, values: dict[str, Any],
             what: str = "~/goal") -> FloatArray:
    """A goal for the running model (``~/goal``, a goal point or pose), as an array: one
    value per state dimension inside the workspace bounds, or — for a model with a task
    space (JT-DS) — a tool point inside the ``task_workspace_*`` bounds and the arm's reach
    (:func:`~lfd_ros.control.model_check.check_model_goal`).

    Raises
    ------
    ModelCheckError
        A value is missing or not finite, or the goal is outside the bounds.
    """
    safety = control.safety
    return check_model_goal(control.model, goal, safety.lower, safety.upper,
                            *task_bounds(values), what=what)
