"""The ``teleop_mapping`` node's parameters (one :class:`~lfd_ros.nodes.parameters.Spec`
table, see ``config/teleop_mapping.yaml``) and the core settings built from them.

Every per-joint list takes one value (for every joint) or one per joint, in the order of
``slave_joints`` (``max_master_effort``: of ``master_joints``; ``mapping_space: pose``:
one per axis x, y, z); ``[]`` means none / the default. The whole configuration is
checked by building the core objects (:class:`~lfd_ros.control.teleoperation.
TeleopSettings` or :class:`~lfd_ros.control.pose_teleoperation.PoseTeleopSettings`): their
``ValueError`` naming the field is the refusal's reason, at start and at set time.
"""

from __future__ import annotations

import math
from typing import Any

from rclpy.parameter import Parameter

from lfd_ros.control.assistance_control import AssistanceSettings, check_model
from lfd_ros.control.coupling import CouplingSettings, ForceCoupling
from lfd_ros.control.mapping import ORIENTATION_MODES, JointMapping, PoseMapping
from lfd_ros.control.pid import PIDGains
from lfd_ros.control.pose_teleoperation import PoseTeleoperation, PoseTeleopSettings
from lfd_ros.control.teleoperation import COMMAND_INTERFACES, JointTeleoperation, TeleopSettings
from lfd_ros.inbound import MAX_MODEL_BYTES, read_model_file
from lfd_ros.inbound.model_json import check_model_file
from lfd_ros.models.assistance import AssistanceModel
from lfd_ros.models.inputs import check_limit
from lfd_ros.nodes.parameters import Spec, in_range, one_of

__all__ = ["MAPPING_SPACES", "MODES", "SPECS", "assistance_settings_from", "load_assistance",
           "settings_from", "validate"]

MAPPING_SPACES = ("joint", "pose")
MODES = ("teleoperation", "assistance")

STRINGS = Parameter.Type.STRING_ARRAY
DOUBLES = Parameter.Type.DOUBLE_ARRAY
INTEGERS = Parameter.Type.INTEGER_ARRAY

SPECS = (
    Spec("rate_hz", 200.0, "control rate, Hz", read_only=True,
         check=in_range(0.0, 2000.0, low_open=True)),
    Spec("mapping_space", "joint", "joint (JointState in, joint commands and efforts out) | "
         "pose (PoseStamped in, TwistStamped or PoseStamped out, WrenchStamped to the "
         "master)", read_only=True, check=one_of(*MAPPING_SPACES)),
    Spec("master_joints", ["joint1"], "master joints, in the order master_index counts",
         read_only=True, list_type=STRINGS),
    Spec("slave_joints", ["joint1"], "slave joints, in command order", read_only=True,
         list_type=STRINGS),
    Spec("master_index", [0], "per slave joint: the master joint (0-based index into "
         "master_joints) it follows, -1 = none (holds its offset)",
         list_type=INTEGERS),
    Spec("sign", [1.0], "per slave joint: +1 or -1", list_type=DOUBLES),
    Spec("scale", [1.0], "per slave joint: slave rad per master rad, > 0",
         list_type=DOUBLES),
    Spec("offset", [0.0], "per slave joint: rad added after the scaling",
         list_type=DOUBLES),
    Spec("slave_lower", [], "per slave joint: lower limit of the reference, rad ([] = none)",
         list_type=DOUBLES),
    Spec("slave_upper", [], "per slave joint: upper limit of the reference, rad ([] = none)",
         list_type=DOUBLES),
    Spec("position_scale", [1.0], "pose: slave m per master m (1 or 3 values, > 0)",
         list_type=DOUBLES),
    Spec("base_rotation", [0.0, 0.0, 0.0, 1.0], "pose: the master base's orientation in the "
         "slave base, quaternion x y z w", list_type=DOUBLES),
    Spec("base_translation", [0.0, 0.0, 0.0], "pose: where the master origin lands in the "
         "slave base, m", list_type=DOUBLES),
    Spec("workspace_lower", [], "pose: lower corner of the slave target box, m ([] = free)",
         list_type=DOUBLES),
    Spec("workspace_upper", [], "pose: upper corner of the slave target box, m ([] = free)",
         list_type=DOUBLES),
    Spec("orientation", "pass", "pose: pass | fixed | ignore", check=one_of(*ORIENTATION_MODES)),
    Spec("fixed_orientation", [0.0, 0.0, 0.0, 1.0], "pose, orientation fixed: the slave "
         "orientation, x y z w", list_type=DOUBLES),
    Spec("tool_rotation", [0.0, 0.0, 0.0, 1.0], "pose, orientation pass: the slave tool "
         "frame seen from the master's, x y z w", list_type=DOUBLES),
    Spec("orientation_gain", 2.0, "pose, velocity: angular velocity per rad of orientation "
         "error, 1/s", check=in_range(0.0, 1e3)),
    Spec("max_angular_velocity", 1.0, "pose, velocity: limit on the angular speed, rad/s",
         check=in_range(0.0, 1e3, low_open=True)),
    Spec("slave_frame", "base_link", "pose: frame_id of the slave command", read_only=True),
    Spec("master_frame", "base_link", "pose: frame_id of the master wrench", read_only=True),
    Spec("master_state_topic", "/master/joint_states", "master sensor_msgs/JointState (pose: "
         "geometry_msgs/PoseStamped)", read_only=True),
    Spec("slave_state_topic", "/slave/joint_states", "slave sensor_msgs/JointState (pose: "
         "geometry_msgs/PoseStamped)", read_only=True),
    Spec("contact_wrench_topic", "", "slave contact geometry_msgs/WrenchStamped ('' = none)",
         read_only=True),
    Spec("contact_effort_matrix", [], "slave joint efforts per wrench component: N x 6, row "
         "major (fx fy fz tx ty tz), the transposed Jacobian near the working pose "
         "([] = the wrench is watched and recorded, not reflected)",
         list_type=DOUBLES),
    Spec("command_interface", "velocity", " | ".join(COMMAND_INTERFACES), read_only=True,
         check=one_of(*COMMAND_INTERFACES)),
    Spec("command_topic", "/slave/forward_velocity_controller/commands",
         "slave command: joint, std_msgs/Float64MultiArray; pose, TwistStamped (velocity) "
         "or PoseStamped (position)", read_only=True),
    Spec("master_effort_topic", "/master/forward_effort_controller/commands",
         "joint: force feedback, master joint efforts, std_msgs/Float64MultiArray",
         read_only=True),
    Spec("master_wrench_topic", "/master/wrench_command", "pose: force feedback, "
         "geometry_msgs/WrenchStamped (the Geomagic Touch / Phantom force command)",
         read_only=True),
    Spec("kp", [5.0], "PID proportional gain per slave joint, >= 0",
         list_type=DOUBLES),
    Spec("ki", [0.0], "PID integral gain per slave joint, >= 0",
         list_type=DOUBLES),
    Spec("kd", [0.0], "PID derivative gain (on the measurement) per slave joint, >= 0",
         list_type=DOUBLES),
    Spec("derivative_time_constant", 0.0, "PID derivative filter, s",
         check=in_range(0.0, 10.0)),
    Spec("anti_windup", True, "PID conditional integration"),
    Spec("max_velocity", [1.0], "velocity and position interfaces: |command| limit per "
         "slave joint, rad/s ([] = none)", list_type=DOUBLES),
    Spec("max_effort", [10.0], "effort interface: |command| limit per slave joint, N m "
         "([] = none)", list_type=DOUBLES),
    Spec("coupling_stiffness", [2.0], "force feedback K per slave joint, N m/rad, >= 0",
         list_type=DOUBLES),
    Spec("coupling_damping", [0.0], "force feedback D per slave joint, N m s/rad, >= 0",
         list_type=DOUBLES),
    Spec("contact_force_scale", 1.0, "how much of the reflected contact the master feels",
         check=in_range(0.0, 100.0)),
    Spec("max_force", 0.0, "limit on the norm of the coupling (slave joint space), N m "
         "(0 = none)", check=in_range(0.0, math.inf)),
    Spec("max_master_effort", [2.0], "limit per master joint of the force feedback, N m "
         "([] = none)", list_type=DOUBLES),
    Spec("state_timeout", 0.1, "watchdog: an input older than this (s) -> slave holds, "
         "force zero", check=in_range(0.0, 60.0, low_open=True)),
    Spec("start_enabled", False, "enabled at start (else ~/enable is needed: a dead-man)",
         read_only=True),
    Spec("record_directory", "demonstrations", "folder of the bags ~/record/start writes"),
    Spec("mode", "teleoperation", "teleoperation (the slave follows the master) | assistance "
         "(the slave alone gives the learned assistance; joint space)",
         check=one_of(*MODES)),
    Spec("assistance_model_file", "", "assistance model JSON loaded at start and when set "
         "(read and checked off the control thread; a model that does not fit is logged and "
         "the running one stays; '' = none)"),
    Spec("assistance_model_topic", "/learner/model", "std_msgs/String model JSON (the "
         "learner's ~/model); other model types are refused ('' = none)", read_only=True),
    Spec("max_model_bytes", MAX_MODEL_BYTES, "largest assistance model JSON taken from the "
         "topic or the file, bytes (a larger one is refused unread)",
         read_only=True, check=in_range(1, 2**62)),
    Spec("assistance_gain", 1.0, "assistance: g in [0, 1], the share of the learned help "
         "(0 = none; fade it as the user improves)", check=in_range(0.0, 1.0)),
    Spec("admittance_damping", [20.0], "assistance, velocity and position interfaces: the "
         "damper the slave yields like, N m s/rad per slave joint, > 0", list_type=DOUBLES),
)


def _per_joint(values: dict[str, Any], name: str, default: float) -> float | list[float]:
    """A per-joint list parameter as the core takes it: one value → a scalar; [] → the
    ``default``."""
    entries = [float(v) for v in values[name]]
    if not entries:
        return default
    return entries[0] if len(entries) == 1 else entries


def _limit(values: dict[str, Any], name: str) -> float | list[float] | None:
    """An optional limit list: [] → None (no limit)."""
    return _per_joint(values, name, math.nan) if values[name] else None


def _names(values: dict[str, Any], name: str) -> list[str]:
    names = list(values[name])
    if not names:
        raise ValueError(f"{name} is empty: name at least one joint")
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"{name} names {', '.join(duplicates)} more than once")
    return names


def _sized(values: dict[str, Any], name: str, size: int, of: str) -> None:
    count = len(values[name])
    if count not in (0, 1, size):
        raise ValueError(f"{name} has {count} values; needs 1 or {size} (one per joint of "
                         f"{of})")


def settings_from(values: dict[str, Any], period: float
                  ) -> TeleopSettings | PoseTeleopSettings:
    """The core settings of the parameter ``values`` at tick ``period`` s (joint or pose,
    by ``mapping_space``).

    Raises
    ------
    ValueError
        Naming the parameter.
    """
    if values["mapping_space"] == "pose":
        return pose_settings_from(values, period)
    return joint_settings_from(values, period)


def _gains(values: dict[str, Any], limit: float | list[float] | None) -> PIDGains:
    """The PID of the parameter ``values``, its output limited to ±``limit``."""
    if limit is None:
        lower: float | list[float] = -math.inf
        upper: float | list[float] = math.inf
    else:
        upper = limit
        lower = [-v for v in limit] if isinstance(limit, list) else -limit
    return PIDGains(kp=_per_joint(values, "kp", 0.0), ki=_per_joint(values, "ki", 0.0),
                    kd=_per_joint(values, "kd", 0.0),
                    derivative_time_constant=float(values["derivative_time_constant"]),
                    output_lower=lower, output_upper=upper,
                    anti_windup=bool(values["anti_windup"]))


def _coupling(values: dict[str, Any], n_axes: int) -> CouplingSettings:
    max_force = float(values["max_force"])
    try:
        coupling = CouplingSettings(
            stiffness=_per_joint(values, "coupling_stiffness", 0.0),
            damping=_per_joint(values, "coupling_damping", 0.0),
            contact_force_scale=float(values["contact_force_scale"]),
            max_force=max_force if max_force > 0 else None)
        ForceCoupling(coupling, n_axes)  # the gains' sizes and signs
    except ValueError as err:
        raise ValueError(f"coupling_{err}") from err
    return coupling


def pose_settings_from(values: dict[str, Any], period: float) -> PoseTeleopSettings:
    """The task-space core settings (``mapping_space: pose``); ValueError naming the
    parameter."""
    if values["command_interface"] == "effort":
        raise ValueError("command_interface effort needs mapping_space joint (a pose "
                         "mapping commands a twist or a pose target)")
    for name in ("position_scale", "kp", "ki", "kd", "max_velocity", "coupling_stiffness",
                 "coupling_damping"):
        _sized(values, name, 3, "x, y, z")
    lower, upper = values["workspace_lower"], values["workspace_upper"]
    for name, bound in (("workspace_lower", lower), ("workspace_upper", upper)):
        if len(bound) not in (0, 3):
            raise ValueError(f"{name} has {len(bound)} values; needs 3 (x, y, z) or none")
    try:
        mapping = PoseMapping(
            position_scale=_per_joint(values, "position_scale", 1.0),
            rotation=list(values["base_rotation"]), translation=list(values["base_translation"]),
            workspace_lower=list(lower) or (-math.inf,) * 3,
            workspace_upper=list(upper) or (math.inf,) * 3,
            orientation=values["orientation"],
            fixed_orientation=list(values["fixed_orientation"]),
            tool_rotation=list(values["tool_rotation"]))
    except ValueError as err:
        raise ValueError(f"pose mapping: {err}") from err
    limit = _limit(values, "max_velocity")
    if limit is not None:
        check_limit("max_velocity", limit)
    if values["contact_effort_matrix"]:
        raise ValueError("contact_effort_matrix is for mapping_space joint (a pose mapping "
                         "reflects the wrench's force directly)")
    settings = PoseTeleopSettings(
        mapping=mapping, gains=_gains(values, limit), coupling=_coupling(values, 3),
        command_interface=values["command_interface"], period=period,
        state_timeout=float(values["state_timeout"]),
        orientation_gain=float(values["orientation_gain"]),
        max_angular_velocity=float(values["max_angular_velocity"]))
    PoseTeleoperation(settings)
    return settings


def joint_settings_from(values: dict[str, Any], period: float) -> TeleopSettings:
    """The joint-space core settings (``mapping_space: joint``).

    Raises
    ------
    ValueError
        Naming the parameter: mismatched sizes, an index of no master joint, a negative
        gain, crossed limits, a sign other than ±1, …
    """
    master, slave = _names(values, "master_joints"), _names(values, "slave_joints")
    indices = [int(i) for i in values["master_index"]]
    if len(indices) != len(slave):
        raise ValueError(f"master_index has {len(indices)} entries; needs one per slave "
                         f"joint ({len(slave)}: {', '.join(slave)})")
    for i, index in enumerate(indices):
        if not -1 <= index < len(master):
            raise ValueError(f"master_index[{i}] = {index} (slave joint {slave[i]}): no such "
                             f"master joint (0..{len(master) - 1} of {', '.join(master)}, "
                             "or -1 for none)")
    for name in ("sign", "scale", "offset", "slave_lower", "slave_upper", "kp", "ki", "kd",
                 "max_velocity", "max_effort", "coupling_stiffness", "coupling_damping"):
        _sized(values, name, len(slave), "slave_joints")
    _sized(values, "max_master_effort", len(master), "master_joints")
    try:
        mapping = JointMapping(
            len(master), [None if i < 0 else i for i in indices],
            sign=_per_joint(values, "sign", 1.0), scale=_per_joint(values, "scale", 1.0),
            offset=_per_joint(values, "offset", 0.0),
            lower=_per_joint(values, "slave_lower", -math.inf),
            upper=_per_joint(values, "slave_upper", math.inf))
    except ValueError as err:
        raise ValueError(f"mapping: {err}") from err
    limit = _limit(values, "max_effort" if values["command_interface"] == "effort"
                   else "max_velocity")
    if limit is not None:
        check_limit("max_effort" if values["command_interface"] == "effort"
                    else "max_velocity", limit)
    gains = _gains(values, limit)
    coupling = _coupling(values, len(slave))
    matrix = [float(v) for v in values["contact_effort_matrix"]]
    if matrix and not values["contact_wrench_topic"]:
        raise ValueError("contact_effort_matrix needs a contact_wrench_topic to reflect")
    if matrix and len(matrix) != 6 * len(slave):
        raise ValueError(f"contact_effort_matrix has {len(matrix)} values; needs 6 per slave "
                         f"joint ({6 * len(slave)})")
    settings = TeleopSettings(
        mapping=mapping, gains=gains, coupling=coupling,
        command_interface=values["command_interface"], period=period,
        state_timeout=float(values["state_timeout"]),
        max_master_effort=_limit(values, "max_master_effort"),
        contact_effort_matrix=([matrix[6 * i:6 * i + 6] for i in range(len(slave))]
                               if matrix else None))
    JointTeleoperation(settings)  # per-axis sizes of the gains and limits checked here
    return settings


def assistance_settings_from(values: dict[str, Any], period: float) -> AssistanceSettings:
    """The assistance mode's settings: ``assistance_gain``, the command interface and its
    limit (``max_effort`` or ``max_velocity``), ``admittance_damping``, the slave limits;
    ValueError naming the parameter."""
    slave = _names(values, "slave_joints")
    for name in ("admittance_damping", "max_velocity", "max_effort", "slave_lower",
                 "slave_upper"):
        _sized(values, name, len(slave), "slave_joints")
    lower, upper = values["slave_lower"], values["slave_upper"]
    return AssistanceSettings(
        command_interface=values["command_interface"],
        assistance_gain=float(values["assistance_gain"]),
        max_force=_limit(values, "max_effort"),
        admittance_damping=_per_joint(values, "admittance_damping", 20.0),
        max_velocity=_limit(values, "max_velocity"),
        lower=None if not lower else _broadcast(lower, len(slave)),
        upper=None if not upper else _broadcast(upper, len(slave)),
        period=period, state_timeout=float(values["state_timeout"]))


def _broadcast(entries: list[float], size: int) -> list[float]:
    return [float(v) for v in entries] * (size if len(entries) == 1 else 1)


def load_assistance(path: str, slave_joints: list[str], max_bytes: int = MAX_MODEL_BYTES
                    ) -> AssistanceModel:
    """The assistance model in the JSON file ``path``, checked against the slave's joints;
    ValueError naming the file and what is wrong."""
    try:
        return check_model(read_model_file(path, max_bytes), slave_joints)
    except ValueError as err:  # ModelFormatError included
        raise ValueError(f"assistance_model_file: {err}") from err


def validate(values: dict[str, Any]) -> None:
    """Refuse a configuration the core would not build (the reason names the field)."""
    period = 1.0 / float(values["rate_hz"])
    settings_from(values, period)
    if values["mode"] == "assistance":
        if values["mapping_space"] != "joint":
            raise ValueError("mode assistance needs mapping_space joint")
        assistance_settings_from(values, period)
    if values["assistance_model_file"]:  # readable and not too large; read elsewhere
        try:
            check_model_file(values["assistance_model_file"], int(values["max_model_bytes"]))
        except ValueError as err:
            raise ValueError(f"assistance_model_file: {err}") from err
