"""The generator's parameters (one :class:`~lfd_ros.nodes.parameters.Spec` table, see
``config/generator.yaml``) and what the node builds from them: the safety limits of a
model's dimensions and the control step's settings."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from rclpy.parameter import Parameter

from lfd_ros.control.safety import SafetyFilter, SafetyLimits
from lfd_ros.control.step import ControlSettings
from lfd_ros.data import conversions as conv
from lfd_ros.inbound import MAX_MODEL_BYTES, check_per_dimension
from lfd_ros.nodes.parameters import Spec, in_range, one_of, subset_of

__all__ = ["OUTPUTS", "PER_DIMENSION", "SPECS", "STATE_SOURCES", "control_settings", "limits",
           "norm_groups", "safety_for", "task_bounds", "validate"]

OUTPUTS = ("velocity_commands", "position_commands", "twist", "pose", "joint_state",
           "trajectory")
STATE_SOURCES = ("joint_state", "pose", "tf")
FloatArray = NDArray[np.float64]
STRINGS = Parameter.Type.STRING_ARRAY
DOUBLES = Parameter.Type.DOUBLE_ARRAY

SPECS = (
    Spec("rate_hz", 100.0, "control rate, Hz", read_only=True,
         check=in_range(0.0, 1000.0, low_open=True)),
    Spec("model_topic", "/learner/model", "std_msgs/String topic carrying the model JSON",
         read_only=True),
    Spec("model_file", "", "model JSON file to load at start ('' = wait for model_topic)",
         read_only=True),
    Spec("max_model_bytes", MAX_MODEL_BYTES, "largest model JSON taken from model_topic or "
         "model_file, bytes (a larger one is refused unread)",
         read_only=True, check=in_range(1, 2**62)),
    Spec("state_source", "joint_state", "joint_state | pose | tf", read_only=True,
         check=one_of(*STATE_SOURCES)),
    Spec("state_topic", "/joint_states", "JointState or PoseStamped topic of the robot state",
         read_only=True),
    Spec("base_frame", "base_link", "state_source tf: frame the pose is expressed in",
         read_only=True),
    Spec("tip_frame", "tool0", "state_source tf: frame whose pose is the state",
         read_only=True),
    Spec("outputs", ["velocity_commands"], "one or more of " + ", ".join(OUTPUTS),
         read_only=True, check=subset_of(*OUTPUTS), list_type=STRINGS),
    Spec("command_topic", "/forward_velocity_controller/commands",
         "velocity_commands: Float64MultiArray topic", read_only=True),
    Spec("position_command_topic", "/forward_position_controller/commands",
         "position_commands: Float64MultiArray topic", read_only=True),
    Spec("controller_joints", [], "joint order of the controller ([] = the model's order)",
         read_only=True, list_type=STRINGS),
    Spec("twist_topic", "/servo_node/delta_twist_cmds", "twist: TwistStamped topic",
         read_only=True),
    Spec("twist_frame", "base_link", "twist: frame_id of the twist", read_only=True),
    Spec("pose_topic", "~/target_pose", "pose: PoseStamped topic of the reference pose",
         read_only=True),
    Spec("pose_frame", "base_link", "pose: frame_id of the reference pose", read_only=True),
    Spec("joint_state_topic", "~/desired_joint_states", "joint_state: desired-state topic",
         read_only=True),
    Spec("trajectory_topic", "/joint_trajectory_controller/joint_trajectory",
         "trajectory: trajectory_msgs/JointTrajectory topic (joint_trajectory_controller)",
         read_only=True),
    Spec("trajectory_horizon", 0.5, "trajectory: how far ahead each trajectory reaches, s",
         read_only=True, check=in_range(0.0, 60.0, low_open=True)),
    Spec("trajectory_points", 10, "trajectory: points per trajectory (every "
         "trajectory_horizon / trajectory_points s)", read_only=True,
         check=in_range(1, 1000)),
    Spec("trajectory_rate_hz", 20.0, "trajectory: how often the horizon is re-sent, Hz "
         "(apart from the control rate)", read_only=True,
         check=in_range(0.0, 1000.0, low_open=True)),
    Spec("trajectory_joint_names", [], "trajectory: joint order of the controller ([] = the "
         "model's; every model joint, others held at their measured position)",
         read_only=True, list_type=STRINGS),
    Spec("marker_frame", "", "~/markers: frame_id of the markers ('' = pose_frame)",
         read_only=True),
    Spec("demonstration_bags", [], "~/markers: bags whose demonstrations are drawn (read "
         "as the learner reads them; [] = none drawn)", read_only=True, list_type=STRINGS),
    Spec("demonstration_topic", "", "~/markers: topic of the demonstrations in "
         "demonstration_bags ('' = the bag's pose or point topic)", read_only=True),
    Spec("marker_arrows_per_axis", 9, "~/markers: velocity-field arrows per axis for 2-D/3-D "
         "dynamical systems (0 = none)", read_only=True, check=in_range(0, 50)),
    Spec("autostart", True, "start moving as soon as a model and a state are there"),
    Spec("state_timeout", 0.1, "watchdog: command zero when the state is older, s",
         check=in_range(0.0, 60.0, low_open=True)),
    Spec("max_velocity", [0.5], "speed limit, units/s (one value for all dimensions or one "
         "per dimension; x, y, z limited as a norm; [] = none)", list_type=DOUBLES),
    Spec("max_acceleration", [2.0], "command change limit, units/s² (one value or one per "
         "dimension; [] = none)", list_type=DOUBLES),
    Spec("workspace_lower", [], "lower workspace bound per dimension ([] = none)",
         list_type=DOUBLES),
    Spec("workspace_upper", [], "upper workspace bound per dimension ([] = none)",
         list_type=DOUBLES),
    Spec("task_workspace_lower", [], "lower bound of a task-space goal (x, y, z in the "
         "model's base frame, m) for a model whose goal is a tool point (JT-DS) ([] = the "
         "arm's reach only; one value for all three)", list_type=DOUBLES),
    Spec("task_workspace_upper", [], "upper bound of a task-space goal (x, y, z, m; [] = the "
         "arm's reach only; one value for all three)", list_type=DOUBLES),
    Spec("speed_scaling", 1.0, "speed override in [0, 1]", check=in_range(0.0, 1.0)),
    Spec("tracking_gain", 5.0, "trajectory models (DMP): v = v_ref + gain (y_ref - y), 1/s",
         check=in_range(0.0, 1e4)),
    Spec("actuation_delay", 0.0, "known delay from a command to the robot moving with it, "
         "s (added to the measured state age)", check=in_range(0.0, 10.0)),
    Spec("delay_compensation", True, "predict the state over its delay, bound the gain by "
         "the delay and slow down as it grows (false: the plain law on the newest state)"),
)


def limits(values: dict[str, Any], groups: tuple[tuple[int, ...], ...] = ()) -> SafetyLimits:
    """The safety limits of the parameter ``values`` (``groups``: indices limited as a
    norm, :func:`norm_groups`)."""

    def vector(name: str) -> list[float] | None:
        return list(values[name]) or None

    return SafetyLimits(
        max_velocity=vector("max_velocity"),
        max_acceleration=vector("max_acceleration"),
        workspace_lower=vector("workspace_lower"),
        workspace_upper=vector("workspace_upper"),
        speed_scale=float(values["speed_scaling"]),
        norm_groups=groups,
    )


def norm_groups(names: tuple[str, ...]) -> tuple[tuple[int, ...], ...]:
    """Index groups limited as a norm: the Cartesian position x, y, z (two or more of
    them) and the quaternion rates of a pose model."""
    groups = []
    for members in (("x", "y", "z"), conv.QUATERNION_NAMES):
        group = tuple(names.index(n) for n in members if n in names)
        if len(group) > 1:
            groups.append(group)
    return tuple(groups)


def validate(values: dict[str, Any]) -> None:
    """Refuse limits that cannot hold for any model (non-positive, crossed bounds)."""
    sizes = [len(values[name]) for name in
             ("max_velocity", "max_acceleration", "workspace_lower", "workspace_upper")]
    SafetyFilter(limits(values), max([1, *sizes]))
    lower, upper = values["workspace_lower"], values["workspace_upper"]
    if lower and upper and len(lower) != len(upper):
        raise ValueError("workspace_lower and workspace_upper need the same length")
    for name in ("task_workspace_lower", "task_workspace_upper"):
        check_per_dimension(name, values[name], conv.POINT_NAMES)  # x, y, z
    task_lower, task_upper = task_bounds(values)
    if task_lower is not None and task_upper is not None and (task_lower > task_upper).any():
        raise ValueError(f"task_workspace_lower {task_lower.tolist()} is above "
                         f"task_workspace_upper {task_upper.tolist()}")


def task_bounds(values: dict[str, Any]) -> tuple[FloatArray | None, FloatArray | None]:
    """The task-space goal bounds (3,) each of the parameter ``values``, m (None: none)."""
    def bound(name: str) -> FloatArray | None:
        given = values[name]
        return np.broadcast_to(np.asarray(given, dtype=np.float64), (3,)).copy() \
            if len(given) else None

    return bound("task_workspace_lower"), bound("task_workspace_upper")


#: The parameters that hold one value for all dimensions or one per model dimension.
PER_DIMENSION = ("max_velocity", "max_acceleration", "workspace_lower", "workspace_upper")


def safety_for(values: dict[str, Any], names: tuple[str, ...]) -> SafetyFilter:
    """A safety filter with the limits of ``values`` for a model of dimensions ``names``.

    Raises
    ------
    InputError
        A limit or bound list whose length does not fit ``names``
        (:func:`lfd_ros.inbound.check_per_dimension`, naming the parameter).
    """
    for name in PER_DIMENSION:
        check_per_dimension(name, values[name], names)
    return SafetyFilter(limits(values, norm_groups(names)), len(names))


def control_settings(values: dict[str, Any], period: float) -> ControlSettings:
    """The control step's settings from the parameter ``values`` at tick ``period`` s."""
    return ControlSettings(
        period=period, state_timeout=float(values["state_timeout"]),
        tracking_gain=float(values["tracking_gain"]),
        actuation_delay=float(values["actuation_delay"]),
        delay_compensation=bool(values["delay_compensation"]))
