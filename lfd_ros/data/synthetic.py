"""Synthetic, human-like point-to-point demonstrations with known ground truth.

Clean-room generators of the three kinds of motion the package learns from:

- :func:`planar_shape`: 2-D handwriting-like curves on a table ("c_shape", "s_shape"), in
  the spirit of the LASA benchmark: every demonstration converges to the common target
  :data:`PLANAR_TARGET` ``(0, 0)`` from starts a few centimetres apart;
- :func:`reach_3d`: an end-effector reach with orientation (position + unit quaternion);
- :func:`joint_motion_7dof`: a Franka-Panda-like 7-joint arm motion with joint velocities
  and, optionally, the two gripper finger joints;
- :func:`reach_7dof`: Panda reaches that all bring the flange to one Cartesian target,
  each from its own start posture and into its own null-space (elbow) posture.

Every generator is a deterministic function of its ``rng`` (a
:class:`numpy.random.Generator` or a seed), so the same seed gives the same arrays.

Human-likeness
--------------
Each demonstration is ``[still | move | still]``: it rests for ``still_s`` seconds
(drawn per demonstration, default 0.2–0.4 s), moves for a duration ``T`` drawn as
``duration_s * (1 + U(-duration_jitter, duration_jitter))`` (default 2.5 s ± 15 %), and
rests again. During the move, progress along the path follows the minimum-jerk profile

.. math:: s(\\tau) = 10\\tau^3 - 15\\tau^4 + 6\\tau^5, \\qquad \\tau = (t - t_s) / T \\in [0, 1],

so the speed ``ds/dt = (30\\tau^2 - 60\\tau^3 + 30\\tau^4) / T`` is bell-shaped and the
velocity and acceleration are zero at both ends. Paths also carry small, smooth
(low-frequency, ``sin(k pi s)``, ``k = 1..3``) deviations that vanish at the goal, and
white Gaussian sensor noise is added to the samples last.

Ground truth
------------
The noise is always drawn (with the same number of draws) and then scaled by the noise
arguments, so calling a generator again with the same seed and the noise arguments set to
``0.0`` returns the exact noise-free ground truth of the noisy demonstrations.

Time
----
Samples are on a regular grid ``times = t0 + k / rate_hz``. By default every
demonstration starts at ``t0``; :func:`lay_out` (or the generators' ``gap_s`` argument)
puts them one after another, with a gap, so that they can be recorded into one bag.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd_ros.data import quaternion
from lfd_ros.data.demonstration import Demonstration, Source
from lfd_ros.kinematics import SerialChain, load_chain

FloatArray = NDArray[np.float64]
RngLike = np.random.Generator | int | None

#: Shapes :func:`planar_shape` can draw.
PLANAR_SHAPES: tuple[str, ...] = ("c_shape", "s_shape")
#: Common target of every planar demonstration, metres in the ``table`` frame.
PLANAR_TARGET: tuple[float, float] = (0.0, 0.0)
#: Dimension names of planar demonstrations.
PLANAR_NAMES: tuple[str, str] = ("x", "y")
#: Frame of planar demonstrations.
PLANAR_FRAME = "table"

#: Dimension names of :func:`reach_3d` demonstrations (ROS quaternion order x, y, z, w).
REACH_NAMES: tuple[str, ...] = ("x", "y", "z", "qx", "qy", "qz", "qw")
#: Frame of :func:`reach_3d` demonstrations.
REACH_FRAME = "base_link"
#: Common goal position of :func:`reach_3d`, metres in ``base_link``.
REACH_GOAL_POSITION: tuple[float, float, float] = (0.50, 0.0, 0.20)
#: Common goal orientation of :func:`reach_3d`, unit quaternion (qx, qy, qz, qw).
REACH_GOAL_ORIENTATION: tuple[float, float, float, float] = (
    0.0, 0.14712121, 0.24520201, 0.95824388,
)  # 33 deg about (0, 0.51, 0.86)

#: The seven Franka Panda arm joints, in order.
PANDA_ARM_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
#: The two Franka Hand finger joints (metres, 0 closed to 0.04 open each).
PANDA_FINGER_JOINTS: tuple[str, str] = ("panda_finger_joint1", "panda_finger_joint2")
#: Lower position limits of the arm joints, rad (Franka Panda datasheet).
PANDA_LOWER_LIMITS: tuple[float, ...] = (
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
)
#: Upper position limits of the arm joints, rad.
PANDA_UPPER_LIMITS: tuple[float, ...] = (
    2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973,
)
#: Velocity limits of the arm joints, rad/s.
PANDA_VELOCITY_LIMITS: tuple[float, ...] = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
#: The usual "ready" configuration; starts are drawn around it, rad.
PANDA_READY_CONFIGURATION: tuple[float, ...] = (
    0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4,
)
#: Common goal configuration of :func:`joint_motion_7dof`, rad.
PANDA_GOAL_CONFIGURATION: tuple[float, ...] = (0.45, 0.30, -0.20, -1.95, 0.10, 2.30, 1.10)
#: Finger opening at the start and at the end of :func:`joint_motion_7dof`, metres.
FINGER_OPEN = 0.0399
FINGER_CLOSED = 0.01
#: Common target of :func:`reach_7dof`: the flange (panda_link8) in panda_link0, m.
REACH_7DOF_TARGET: tuple[float, float, float] = (0.45, 0.10, 0.30)
#: Start and end postures of :func:`reach_7dof` keep this far inside the joint limits, rad
#: (the motion in between at least a third of it).
REACH_7DOF_MARGIN = 0.15
#: Half-width of the uniform spread of :func:`reach_7dof` starts around
#: :data:`PANDA_READY_CONFIGURATION`, per joint, rad.
REACH_7DOF_START_SPREAD: tuple[float, ...] = (0.5, 0.3, 0.5, 0.3, 0.5, 0.3, 0.5)

#: Low-frequency deviation modes ``sin(k pi s)`` used for smooth spatial variability.
_MODES = np.arange(1, 4)


# --------------------------------------------------------------------------- profile


def minimum_jerk(tau: ArrayLike, derivative: int = 0) -> FloatArray:
    """Minimum-jerk progress ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` or a derivative.

    Parameters
    ----------
    tau : array_like, shape (...)
        Normalised time, unitless; clipped to ``[0, 1]`` (rest before and after).
    derivative : {0, 1, 2}
        0 for ``s``, 1 for ``ds/dtau = 30 tau^2 - 60 tau^3 + 30 tau^4``,
        2 for ``d2s/dtau2 = 60 tau - 180 tau^2 + 120 tau^3``.

    Returns
    -------
    ndarray, shape (...)
        ``s`` rises from 0 to 1; its first and second derivatives vanish at both ends.
        Divide the first derivative by the duration ``T`` (the second by ``T**2``) to get
        per-second rates.
    """
    t = np.clip(np.asarray(tau, dtype=np.float64), 0.0, 1.0)
    if derivative == 0:
        return t**3 * (10.0 - 15.0 * t + 6.0 * t**2)
    if derivative == 1:
        return 30.0 * t**2 * (1.0 - t) ** 2
    if derivative == 2:
        return 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)
    raise ValueError(f"derivative must be 0, 1 or 2, got {derivative}")


# --------------------------------------------------------------------------- helpers


def _generator(rng: RngLike) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(rng)


def _check_common(n_demos: int, rate_hz: float, duration_s: float, duration_jitter: float,
                  still_s: tuple[float, float]) -> None:
    if int(n_demos) != n_demos or n_demos < 1:
        raise ValueError(f"n_demos must be a positive integer, got {n_demos}")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    if not duration_s > 0 or not 0 <= duration_jitter < 1:
        raise ValueError(
            f"duration_s must be positive and duration_jitter in [0, 1), got {duration_s} "
            f"and {duration_jitter}"
        )
    low, high = still_s
    if not 0 <= low <= high:
        raise ValueError(f"still_s must be (low, high) with 0 <= low <= high, got {still_s}")


@dataclasses.dataclass(frozen=True)
class _Timing:
    """Regular time grid of one demonstration and its minimum-jerk phase."""

    times: FloatArray  # (T,) s, absolute
    relative: FloatArray  # (T,) s after t0
    tau: FloatArray  # (T,) normalised time of the move, clipped to [0, 1]
    duration: float  # T of the move, s
    start: float  # start of the move, s after t0

    @property
    def s(self) -> FloatArray:
        return minimum_jerk(self.tau)

    @property
    def s_dot(self) -> FloatArray:
        """ds/dt, 1/s."""
        return minimum_jerk(self.tau, 1) / self.duration


def _timing(rng: np.random.Generator, rate_hz: float, t0: float, duration_s: float,
            duration_jitter: float, still_s: tuple[float, float]) -> _Timing:
    duration = duration_s * (1.0 + rng.uniform(-duration_jitter, duration_jitter))
    still_start, still_end = rng.uniform(still_s[0], still_s[1], size=2)
    total = still_start + duration + still_end
    n_samples = int(np.ceil(total * rate_hz - 1e-9)) + 1
    relative = np.arange(n_samples) / rate_hz
    tau = np.clip((relative - still_start) / duration, 0.0, 1.0)
    return _Timing(t0 + relative, relative, tau, float(duration), float(still_start))


def _deviation(s: FloatArray, amplitudes: FloatArray) -> FloatArray:
    """Smooth deviation ``sum_k a_k sin(k pi s)``: shape (T, D) from amplitudes (K, D)."""
    return np.sin(np.pi * s[:, None] * _MODES[None, :]) @ amplitudes


def _deviation_ds(s: FloatArray, amplitudes: FloatArray) -> FloatArray:
    """Derivative of :func:`_deviation` with respect to ``s``, shape (T, D)."""
    return (np.pi * _MODES[None, :] * np.cos(np.pi * s[:, None] * _MODES[None, :])) @ amplitudes


def _source(times: FloatArray) -> Source:
    return Source(path="synthetic", topic="", start_time=float(times[0]),
                  end_time=float(times[-1]))


def _finish(demos: list[Demonstration], gap_s: float | None, t0: float) -> list[Demonstration]:
    return demos if gap_s is None else lay_out(demos, gap_s=gap_s, t0=t0)


def lay_out(demos: Sequence[Demonstration], gap_s: float = 1.0,
            t0: float | None = None) -> list[Demonstration]:
    """Shift the demonstrations in time so that they follow each other with a gap.

    Parameters
    ----------
    demos : sequence of Demonstration
        In the order they should follow each other.
    gap_s : float
        Seconds between the last sample of one demonstration and the first of the next;
        must be positive.
    t0 : float, optional
        Absolute time of the first sample of the first demonstration, s. Defaults to the
        first demonstration's current start time.

    Returns
    -------
    list of Demonstration
        Copies with ``times`` shifted by a constant each (spacing, samples and everything
        else unchanged) and ``source.start_time`` / ``source.end_time`` updated.
    """
    if not gap_s > 0:
        raise ValueError(f"gap_s must be positive, got {gap_s}")
    if not demos:
        return []
    start = float(demos[0].times[0]) if t0 is None else float(t0)
    laid: list[Demonstration] = []
    for demo in demos:
        times = demo.times - demo.times[0] + start
        laid.append(demo.replace(times=times, source=dataclasses.replace(
            demo.source, start_time=float(times[0]), end_time=float(times[-1]))))
        start = float(times[-1]) + gap_s
    return laid


# --------------------------------------------------------------------------- quaternions


def _quat_from_rotvec(rotvec: FloatArray) -> FloatArray:
    """Unit quaternions (..., 4) (x, y, z, w) from rotation vectors (..., 3), rad."""
    return quaternion.exp(0.5 * rotvec)


def _quat_to_rotvec(q: FloatArray) -> FloatArray:
    """Rotation vectors (..., 3) of unit quaternions (..., 4), shortest rotation."""
    return 2.0 * quaternion.log(np.where(q[..., 3:] < 0, -q, q))


# --------------------------------------------------------------------------- planar


def _planar_path(shape: str, rng: np.random.Generator, n_grid: int = 4001) -> FloatArray:
    """Noise-free arc-length-parameterised path of one demonstration, shape (n_grid, 2).

    Built from a turning function: the heading ``theta(u)`` over the arc-length fraction
    ``u`` in [0, 1] is integrated to the path, which is then translated to end at the
    target. A C turns one way throughout (about 260 deg counter-clockwise); an S turns
    counter-clockwise, then clockwise (about 215 deg each), with a smooth reversal.
    """
    u = np.linspace(0.0, 1.0, n_grid)
    du = u[1] - u[0]
    if shape == "c_shape":
        length = 0.30 * (1.0 + rng.uniform(-0.08, 0.08))
        heading0 = np.deg2rad(140.0 + rng.uniform(-8.0, 8.0))
        turning = np.deg2rad(260.0) * (1.0 + rng.uniform(-0.06, 0.06))
        # a little tighter in the middle of the C than at its tips
        rate = 1.0 + 0.25 * np.sin(np.pi * u)
        theta_dot = turning * rate / (rate.sum() * du)
    else:
        length = 0.33 * (1.0 + rng.uniform(-0.08, 0.08))
        heading0 = np.deg2rad(125.0 + rng.uniform(-8.0, 8.0))
        turn_up, turn_down = np.deg2rad(215.0) * (1.0 + rng.uniform(-0.06, 0.06, size=2))
        middle = 0.5 + rng.uniform(-0.03, 0.03)
        bend = np.tanh((middle - u) / 0.06)
        upper, lower = np.clip(bend, 0.0, None), np.clip(-bend, 0.0, None)
        theta_dot = (turn_up * upper / (upper.sum() * du)
                     - turn_down * lower / (lower.sum() * du))
    heading = heading0 + np.concatenate(
        [[0.0], np.cumsum(0.5 * (theta_dot[1:] + theta_dot[:-1]) * du)])
    # low-frequency wobble of the heading: smooth spatial deviations of a few mm
    heading = heading + _deviation(u, rng.normal(0.0, 0.03, size=(_MODES.size, 1)))[:, 0]
    step = np.stack([np.cos(heading), np.sin(heading)], axis=1) * length
    path = np.concatenate([np.zeros((1, 2)), np.cumsum(0.5 * (step[1:] + step[:-1]) * du, 0)])
    return path - path[-1] + np.asarray(PLANAR_TARGET)


def planar_shape(
    shape: Literal["c_shape", "s_shape"],
    n_demos: int = 7,
    rate_hz: float = 100.0,
    rng: RngLike = None,
    *,
    t0: float = 0.0,
    gap_s: float | None = None,
    duration_s: float = 2.5,
    duration_jitter: float = 0.15,
    still_s: tuple[float, float] = (0.2, 0.4),
    position_noise: float = 2e-4,
) -> list[Demonstration]:
    """Planar handwriting-like demonstrations of a C or an S, converging to ``(0, 0)``.

    Each demonstration traces a smooth C (one turning direction, opening towards +x) or S
    (top lobe counter-clockwise, bottom lobe clockwise), about 0.13 m (C) / 0.16 m (S)
    tall, drawn from the top and ending at :data:`PLANAR_TARGET`. Per demonstration the
    size (±8 %), orientation (±8 deg), amount of turning (±6 %) and a low-frequency heading
    wobble vary, so the starts differ by a few cm. Progress along the path's arc length is
    ``L * s(tau)`` with the minimum-jerk ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``, giving
    a bell-shaped speed ``L * s'(tau) / T`` (peak ``1.875 L / T``, ~0.2 m/s).

    Parameters
    ----------
    shape : {"c_shape", "s_shape"}
        Letter to draw.
    n_demos : int
        Number of demonstrations.
    rate_hz : float
        Sample rate, Hz.
    rng : numpy.random.Generator or int or None
        Random source or seed (None: fresh OS entropy, not reproducible).
    t0 : float
        Absolute time of the first sample, s (of every demonstration, or of the first one
        when ``gap_s`` is given).
    gap_s : float, optional
        If given, demonstrations are laid out one after another with this gap, s
        (see :func:`lay_out`).
    duration_s, duration_jitter : float
        Nominal duration of the move, s, and its relative uniform variation.
    still_s : (float, float)
        Range of the rest time before and after the move, s (drawn separately for each).
    position_noise : float
        Standard deviation of the white sensor noise on x and y, m. 0 for ground truth.

    Returns
    -------
    list of Demonstration
        ``n_demos`` demonstrations, ``positions`` shape (T_i, 2) in m, names ``("x", "y")``,
        frame ``"table"``, no velocities; ``T_i`` differs between demonstrations.
    """
    if shape not in PLANAR_SHAPES:
        raise ValueError(f"unknown shape {shape!r}; choose one of {', '.join(PLANAR_SHAPES)}")
    _check_common(n_demos, rate_hz, duration_s, duration_jitter, still_s)
    gen = _generator(rng)
    demos = []
    for i in range(n_demos):
        timing = _timing(gen, rate_hz, t0, duration_s, duration_jitter, still_s)
        path = _planar_path(shape, gen)
        grid = np.linspace(0.0, 1.0, path.shape[0])
        s = timing.s
        clean = np.stack([np.interp(s, grid, path[:, 0]), np.interp(s, grid, path[:, 1])], 1)
        noisy = clean + position_noise * gen.standard_normal(clean.shape)
        demos.append(Demonstration(
            timing.times, noisy, names=PLANAR_NAMES, frame_id=PLANAR_FRAME,
            source=_source(timing.times), label=f"synthetic {shape} {i + 1}/{n_demos}",
        ))
    return _finish(demos, gap_s, t0)


# --------------------------------------------------------------------------- 3-D reach


def reach_3d(
    n_demos: int = 5,
    rate_hz: float = 100.0,
    rng: RngLike = None,
    *,
    t0: float = 0.0,
    gap_s: float | None = None,
    duration_s: float = 2.5,
    duration_jitter: float = 0.15,
    still_s: tuple[float, float] = (0.2, 0.4),
    position_noise: float = 5e-4,
    quaternion_noise: float = 1e-3,
) -> list[Demonstration]:
    """End-effector reaches with orientation, from varied starts to a common goal pose.

    Position: the start lies 0.3–0.5 m from :data:`REACH_GOAL_POSITION`, in a direction
    varied around "behind, to the left and slightly above" the goal. The path is the
    straight line ``p0 + s (g - p0)`` plus an arc ``h * 4 s (1 - s)`` upwards
    (``h`` = 3–7 cm: the hand lifts, then lowers onto the goal) plus smooth deviations
    ``sum_k a_k sin(k pi s)`` of a few mm, with the minimum-jerk progress
    ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``.

    Orientation: the start orientation is the goal orientation
    :data:`REACH_GOAL_ORIENTATION` rotated by 30–60 deg about a random axis; the motion is
    the slerp ``q0 * exp(s * log(q0^-1 * g))`` (same phase ``s``) with a small (about 1 deg)
    smooth wobble. Quaternion noise is added per component, then each sample is
    renormalised; all samples have ``qw > 0`` (the motion stays within ~95 deg of the
    identity), so the sign is continuous.

    Parameters
    ----------
    n_demos : int
        Number of demonstrations.
    rate_hz : float
        Sample rate, Hz.
    rng : numpy.random.Generator or int or None
        Random source or seed (None: fresh OS entropy, not reproducible).
    t0, gap_s, duration_s, duration_jitter, still_s
        As in :func:`planar_shape`.
    position_noise : float
        Standard deviation of the white noise on x, y, z, m.
    quaternion_noise : float
        Standard deviation of the white noise on each quaternion component before
        renormalisation, unitless.

    Returns
    -------
    list of Demonstration
        Positions shape (T_i, 7): x, y, z in m and qx, qy, qz, qw (unit norm), names
        :data:`REACH_NAMES`, frame ``"base_link"``, no velocities.
    """
    _check_common(n_demos, rate_hz, duration_s, duration_jitter, still_s)
    gen = _generator(rng)
    goal = np.asarray(REACH_GOAL_POSITION)
    goal_q = np.asarray(REACH_GOAL_ORIENTATION)
    goal_q = goal_q / np.linalg.norm(goal_q)
    nominal_direction = np.array([-0.55, 0.80, 0.10])
    nominal_direction /= np.linalg.norm(nominal_direction)
    demos = []
    for i in range(n_demos):
        timing = _timing(gen, rate_hz, t0, duration_s, duration_jitter, still_s)
        s = timing.s
        direction = nominal_direction + gen.normal(0.0, 0.15, size=3)
        direction /= np.linalg.norm(direction)
        start = goal + gen.uniform(0.3, 0.5) * direction
        lift = gen.uniform(0.03, 0.07)
        wobble = gen.normal(0.0, 0.003, size=(_MODES.size, 3))
        position = (start + s[:, None] * (goal - start) + _deviation(s, wobble)
                    + lift * 4.0 * (s * (1.0 - s))[:, None] * np.array([0.0, 0.0, 1.0]))

        axis = gen.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = np.deg2rad(gen.uniform(30.0, 60.0))
        start_q = quaternion.multiply(_quat_from_rotvec(angle * axis), goal_q)
        relative = _quat_to_rotvec(quaternion.multiply(quaternion.conjugate(start_q), goal_q))
        twist = gen.normal(0.0, 0.005, size=(_MODES.size, 3))
        orientation = quaternion.multiply(
            quaternion.multiply(start_q, _quat_from_rotvec(s[:, None] * relative)),
            _quat_from_rotvec(_deviation(s, twist)),
        )

        position = position + position_noise * gen.standard_normal(position.shape)
        orientation = orientation + quaternion_noise * gen.standard_normal(orientation.shape)
        orientation /= np.linalg.norm(orientation, axis=1, keepdims=True)
        orientation = np.where(orientation[:, 3:] < 0, -orientation, orientation)
        demos.append(Demonstration(
            timing.times, np.concatenate([position, orientation], axis=1), names=REACH_NAMES,
            frame_id=REACH_FRAME, source=_source(timing.times),
            label=f"synthetic reach_3d {i + 1}/{n_demos}",
        ))
    return _finish(demos, gap_s, t0)


# --------------------------------------------------------------------------- joints


def joint_motion_7dof(
    n_demos: int = 5,
    rate_hz: float = 500.0,
    rng: RngLike = None,
    *,
    with_gripper: bool = True,
    t0: float = 0.0,
    gap_s: float | None = None,
    duration_s: float = 2.5,
    duration_jitter: float = 0.15,
    still_s: tuple[float, float] = (0.2, 0.4),
    position_noise: float = 1e-4,
    velocity_noise: float = 1e-3,
    finger_noise: float = 1e-5,
) -> list[Demonstration]:
    """Franka-Panda-like joint-space motions with velocities, and optionally the gripper.

    Arm: from a start drawn uniformly within ±0.25 rad of
    :data:`PANDA_READY_CONFIGURATION` to the common :data:`PANDA_GOAL_CONFIGURATION`,

    ``q(t) = q0 + s (g - q0) + b * 4 s (1 - s) + sum_k a_k sin(k pi s)``,

    with the minimum-jerk ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``, a via-point-like
    bump ``b`` on joints 2, 4 (-0.1 to -0.25 rad: the arm lifts) and 6 (+0.1 to +0.2 rad),
    and smooth deviations ``a_k`` of ~0.01 rad on every joint. The velocities are the exact
    time derivative ``dq/dt = (dq/ds) s'(tau) / T`` plus white noise, so they agree with
    the positions (their integral tracks the positions within the noise). Positions stay
    inside :data:`PANDA_LOWER_LIMITS` / :data:`PANDA_UPPER_LIMITS` and speeds well below
    :data:`PANDA_VELOCITY_LIMITS`.

    Gripper (``with_gripper=True``, the default): both fingers are at
    :data:`FINGER_OPEN` (~0.04 m) and close to :data:`FINGER_CLOSED` (0.01 m) with a
    minimum-jerk profile of 0.3–0.5 s that starts 50–70 % into the arm's move, so the
    hand has closed before the demonstration ends. The demonstration then has 9 names,
    :data:`PANDA_ARM_JOINTS` followed by :data:`PANDA_FINGER_JOINTS` (what a Panda's
    ``/joint_states`` holds); select the arm with
    ``demo.select(PANDA_ARM_JOINTS)``.

    Parameters
    ----------
    n_demos : int
        Number of demonstrations.
    rate_hz : float
        Sample rate, Hz (500 Hz by default, like a joint-state stream).
    rng : numpy.random.Generator or int or None
        Random source or seed (None: fresh OS entropy, not reproducible).
    with_gripper : bool
        Append the two finger joints (positions in m, velocities in m/s).
    t0, gap_s, duration_s, duration_jitter, still_s
        As in :func:`planar_shape`.
    position_noise : float
        Standard deviation of the encoder-like noise on the arm joints, rad.
    velocity_noise : float
        Standard deviation of the noise on the arm joint velocities, rad/s (the finger
        velocities get ``velocity_noise / 10`` m/s).
    finger_noise : float
        Standard deviation of the noise on the finger positions, m.

    Returns
    -------
    list of Demonstration
        Positions and velocities shape (T_i, 7), or (T_i, 9) with the gripper, rad and
        rad/s (m and m/s for the fingers); frame ``""`` (joint space).
    """
    _check_common(n_demos, rate_hz, duration_s, duration_jitter, still_s)
    gen = _generator(rng)
    ready = np.asarray(PANDA_READY_CONFIGURATION)
    goal = np.asarray(PANDA_GOAL_CONFIGURATION)
    lower, upper = np.asarray(PANDA_LOWER_LIMITS), np.asarray(PANDA_UPPER_LIMITS)
    names = PANDA_ARM_JOINTS + (PANDA_FINGER_JOINTS if with_gripper else ())
    demos = []
    for i in range(n_demos):
        timing = _timing(gen, rate_hz, t0, duration_s, duration_jitter, still_s)
        s, s_dot = timing.s, timing.s_dot
        start = np.clip(ready + gen.uniform(-0.25, 0.25, size=7), lower + 0.1, upper - 0.1)
        bump = np.zeros(7)
        bump[[1, 3]] = gen.uniform(-0.25, -0.10, size=2)
        bump[5] = gen.uniform(0.10, 0.20)
        wobble = gen.normal(0.0, 0.01, size=(_MODES.size, 7))
        arc = 4.0 * s * (1.0 - s)
        arc_ds = 4.0 * (1.0 - 2.0 * s)
        position = (start + s[:, None] * (goal - start) + arc[:, None] * bump
                    + _deviation(s, wobble))
        velocity = ((goal - start) + arc_ds[:, None] * bump + _deviation_ds(s, wobble)) \
            * s_dot[:, None]

        close_start = timing.start + gen.uniform(0.5, 0.7) * timing.duration
        close_duration = gen.uniform(0.3, 0.5)
        grip_tau = (timing.relative - close_start) / close_duration
        travel = FINGER_CLOSED - FINGER_OPEN
        finger = FINGER_OPEN + travel * minimum_jerk(grip_tau)
        finger_velocity = travel * minimum_jerk(grip_tau, 1) / close_duration
        finger_position = np.repeat(finger[:, None], 2, axis=1)
        finger_velocity = np.repeat(finger_velocity[:, None], 2, axis=1)

        position = position + position_noise * gen.standard_normal(position.shape)
        velocity = velocity + velocity_noise * gen.standard_normal(velocity.shape)
        finger_position = finger_position + finger_noise * gen.standard_normal((s.size, 2))
        finger_velocity = finger_velocity + 0.1 * velocity_noise * gen.standard_normal(
            (s.size, 2))
        if with_gripper:
            position = np.concatenate([position, finger_position], axis=1)
            velocity = np.concatenate([velocity, finger_velocity], axis=1)
        demos.append(Demonstration(
            timing.times, position, names=names, velocities=velocity, frame_id="",
            source=_source(timing.times), label=f"synthetic joint_motion_7dof {i + 1}/{n_demos}",
        ))
    return _finish(demos, gap_s, t0)


# --------------------------------------------------------------------------- 7-joint reach

#: Differential IK of :func:`reach_7dof`: feedback gains of the tool point and of the
#: null-space posture (1/s), damping of the least squares (m), and the smallest singular
#: value of the position Jacobian a demonstration may pass through (m/rad).
_TASK_GAIN = 30.0
_POSTURE_GAIN = 6.0
_DAMPING = 0.01
_MIN_SINGULAR_VALUE = 0.05
_MAX_ATTEMPTS = 100


def _damped_inverse(jacobian: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Damped least-squares inverse ``Jᵀ (J Jᵀ + λ² I)⁻¹`` (n, 3) of a position Jacobian
    (3, n), the projector ``I − J⁺ J`` (n, n) onto its null space (undamped, so the posture
    term never moves the tool point), and its smallest singular value."""
    u, sigma, vt = np.linalg.svd(jacobian)
    rows = vt[: sigma.size]
    damped = rows.T @ ((sigma / (sigma**2 + _DAMPING**2))[:, None] * u.T)
    null = np.eye(jacobian.shape[1]) - rows.T @ rows
    return damped, null, float(sigma[-1])


def _posture_at(chain: SerialChain, target: FloatArray, preferred: FloatArray,
                iterations: int = 200) -> tuple[FloatArray, float]:
    """A posture with the tool point at ``target`` near ``preferred`` (Newton steps on the
    tool point, a pull to ``preferred`` in the null space); and its tool-point error, m."""
    q = preferred.copy()
    for _ in range(iterations):
        position, jacobian = chain.position_and_jacobian(q)
        damped, null, _ = _damped_inverse(jacobian)
        step = damped @ (target - position) + null @ (0.5 * (preferred - q))
        q = q + step
        if np.linalg.norm(step) < 1e-12:
            break
    error = chain.position(q) - target
    return q, float(np.linalg.norm(error))


def reach_7dof(
    n_demos: int = 10,
    rate_hz: float = 100.0,
    rng: RngLike = None,
    *,
    target: ArrayLike = REACH_7DOF_TARGET,
    swivel: float = 0.5,
    with_gripper: bool = True,
    t0: float = 0.0,
    gap_s: float | None = None,
    duration_s: float = 3.0,
    duration_jitter: float = 0.15,
    still_s: tuple[float, float] = (0.2, 0.4),
    position_noise: float = 1e-5,
    velocity_noise: float = 1e-3,
    finger_noise: float = 1e-5,
) -> list[Demonstration]:
    """Kinesthetic-like Panda reaches: one Cartesian target, many joint postures.

    Every demonstration brings the flange (``panda_link8`` of the bundled Panda,
    :func:`~lfd_ros.kinematics.load_chain`) to the same point ``target`` in
    ``panda_link0``, from its own start posture and into its own null-space posture, the
    redundancy a joint-space model to a task-space target (JT-DS) is learned from.

    Postures: the start is drawn uniformly within :data:`REACH_7DOF_START_SPREAD` of
    :data:`PANDA_READY_CONFIGURATION` (kept :data:`REACH_7DOF_MARGIN` inside the joint
    limits, with the flange 0.25–0.6 m from the target and at least 0.1 m above the base).
    The end posture is the posture at the target nearest (by a null-space pull) to the start
    with the elbow turned: joint 3 offset by ``swivel`` × a value in (−1, 1), stratified
    over the demonstrations (demonstration m draws from the m-th of ``n_demos`` equal bins,
    in a random order) so their elbows differ, and joint 7 by up to ±0.3 rad.

    Motion, during the move of duration ``T`` with the minimum-jerk progress
    ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``: the flange follows

    ``p(s) = p0 + s (x* - p0) + h 4 s (1 - s) n + sum_k a_k sin(k pi s)``,

    a straight line bowed by ``h`` (2–6 cm per 0.4 m of reach) towards ``n`` (upwards,
    perpendicular to the line, randomly tilted) plus smooth deviations ``a_k`` of ~3 mm;
    the posture reference ``r(s) = q0 + s (q_end - q0) + sum_k b_k sin(k pi s)``
    (``b_k`` ~0.03 rad) moves the arm through the null space. The joints follow by
    differential inverse kinematics,

    ``q' = J⁺_λ (p' + K_p (p - H(q))) + (I - J⁺ J) (r' + K_n (r - q))``,

    with J the flange's position Jacobian, ``J⁺_λ`` its damped least-squares inverse
    (λ = 0.01 m), ``I - J⁺ J`` the projector onto its null space, ``K_p`` = 30 /s and
    ``K_n`` = 6 /s, integrated by fourth-order Runge–Kutta at the sample rate. The recorded
    velocities are ``q'`` at the samples (plus noise). At rest, before and after the move,
    the flange holds still; at the last sample it is within ~1e-8 m of ``target`` before
    noise. A draw whose motion comes closer to a joint limit than a third of the margin
    (0.05 rad), passes near a singularity (smallest singular value of J below 0.05 m/rad)
    or exceeds half a velocity limit is drawn again.

    Gripper (``with_gripper=True``): both fingers stay open at :data:`FINGER_OPEN` (a reach
    to a pre-grasp point), with noise; the names are then :data:`PANDA_ARM_JOINTS` followed
    by :data:`PANDA_FINGER_JOINTS`, as a Panda's ``/joint_states``.

    Parameters
    ----------
    n_demos : int
        Number of demonstrations.
    rate_hz : float
        Sample rate, Hz.
    rng : numpy.random.Generator or int or None
        Random source or seed (None: fresh OS entropy, not reproducible).
    target : array_like, shape (3,)
        The common flange target in ``panda_link0``, m.
    swivel : float
        Largest elbow (joint 3) offset of the end posture from the start's, rad (>= 0).
    with_gripper : bool
        Append the two finger joints (positions in m, velocities in m/s).
    t0, gap_s, duration_s, duration_jitter, still_s
        As in :func:`planar_shape`.
    position_noise : float
        Standard deviation of the encoder-like noise on the arm joints, rad (the default,
        1e-5 rad, moves the flange by ~0.01 mm, so the ends stay within 0.1 mm of
        ``target``).
    velocity_noise : float
        Standard deviation of the noise on the arm joint velocities, rad/s (the finger
        velocities get ``velocity_noise / 10`` m/s).
    finger_noise : float
        Standard deviation of the noise on the finger positions, m.

    Returns
    -------
    list of Demonstration
        Positions and velocities shape (T_i, 7), or (T_i, 9) with the gripper, rad and
        rad/s (m and m/s for the fingers); frame ``""`` (joint space).

    Raises
    ------
    ValueError
        A bad argument.
    RuntimeError
        No admissible demonstration in 100 draws (``target`` out of comfortable reach).
    """
    _check_common(n_demos, rate_hz, duration_s, duration_jitter, still_s)
    goal = np.asarray(target, dtype=np.float64)
    if goal.shape != (3,) or not np.all(np.isfinite(goal)):
        raise ValueError(f"target must be a finite point (x, y, z), got {target!r}")
    if not swivel >= 0:
        raise ValueError(f"swivel must be >= 0 rad, got {swivel}")
    gen = _generator(rng)
    chain = load_chain("panda")
    lower = np.asarray(PANDA_LOWER_LIMITS) + REACH_7DOF_MARGIN
    upper = np.asarray(PANDA_UPPER_LIMITS) - REACH_7DOF_MARGIN
    ready = np.asarray(PANDA_READY_CONFIGURATION)
    speed_limit = 0.5 * np.asarray(PANDA_VELOCITY_LIMITS)
    elbows = 2.0 * (gen.permutation(n_demos) + gen.uniform(0.2, 0.8, n_demos)) / n_demos - 1.0
    names = PANDA_ARM_JOINTS + (PANDA_FINGER_JOINTS if with_gripper else ())
    demos = []
    for i in range(n_demos):
        for _ in range(_MAX_ATTEMPTS):
            timing = _timing(gen, rate_hz, t0, duration_s, duration_jitter, still_s)
            spread = np.asarray(REACH_7DOF_START_SPREAD)
            start = np.clip(ready + gen.uniform(-spread, spread), lower, upper)
            preferred = start.copy()
            preferred[2] += swivel * elbows[i]
            preferred[6] += gen.uniform(-0.3, 0.3)
            end, miss = _posture_at(chain, goal, np.clip(preferred, lower, upper))
            p0 = chain.position(start)
            chord = goal - p0
            distance = float(np.linalg.norm(chord))
            along = chord / max(distance, 1e-12)
            lift = np.array([0.0, 0.0, 1.0]) + gen.normal(0.0, 0.3, 3)
            side = lift - lift.dot(along) * along
            side /= np.linalg.norm(side)
            bow = gen.uniform(0.02, 0.06) * distance / 0.4
            wobble = gen.normal(0.0, 0.003, (_MODES.size, 3))
            twist = gen.normal(0.0, 0.03, (_MODES.size, 7))
            if (miss > 1e-9 or not np.all((end > lower) & (end < upper))
                    or not 0.25 < distance < 0.6 or p0[2] < 0.1):
                continue
            clean, velocity, smallest = _follow(
                chain, timing, start, end, p0, chord, bow * side, wobble, twist, rate_hz)
            inside = np.all((clean > lower - 2 * REACH_7DOF_MARGIN / 3)
                            & (clean < upper + 2 * REACH_7DOF_MARGIN / 3))
            final = float(np.linalg.norm(chain.position(clean[-1]) - goal))
            if (inside and smallest >= _MIN_SINGULAR_VALUE and final < 1e-6
                    and np.all(np.abs(velocity) <= speed_limit)):
                break
        else:
            raise RuntimeError(f"reach_7dof: no admissible demonstration to {goal.tolist()} "
                               f"in {_MAX_ATTEMPTS} draws")
        position = clean + position_noise * gen.standard_normal(clean.shape)
        velocity = velocity + velocity_noise * gen.standard_normal(clean.shape)
        fingers = FINGER_OPEN + finger_noise * gen.standard_normal((clean.shape[0], 2))
        finger_velocity = 0.1 * velocity_noise * gen.standard_normal(fingers.shape)
        if with_gripper:
            position = np.concatenate([position, fingers], axis=1)
            velocity = np.concatenate([velocity, finger_velocity], axis=1)
        demos.append(Demonstration(
            timing.times, position, names=names, velocities=velocity, frame_id="",
            source=_source(timing.times), label=f"synthetic reach_7dof {i + 1}/{n_demos}",
        ))
    return _finish(demos, gap_s, t0)


def _follow(chain: SerialChain, timing: _Timing, start: FloatArray, end: FloatArray,
            p0: FloatArray, chord: FloatArray, bow: FloatArray, wobble: FloatArray,
            twist: FloatArray, rate_hz: float) -> tuple[FloatArray, FloatArray, float]:
    """The joints of one :func:`reach_7dof` demonstration (T, 7), rad, their velocities
    (T, 7), rad/s, and the smallest singular value of J met, m/rad: the differential
    inverse kinematics of the flange path and posture reference, by RK4 on the samples."""
    duration, begin = timing.duration, timing.start

    def reference(t: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        tau = np.array([min(max((t - begin) / duration, 0.0), 1.0)])
        s, rate = minimum_jerk(tau), minimum_jerk(tau, 1) / duration
        path = (p0 + s * chord + 4.0 * s * (1.0 - s) * bow + _deviation(s, wobble))[0]
        path_dot = (chord + 4.0 * (1.0 - 2.0 * s) * bow + _deviation_ds(s, wobble))[0] * rate
        posture = (start + s * (end - start) + _deviation(s, twist))[0]
        posture_dot = ((end - start) + _deviation_ds(s, twist))[0] * rate
        return path, path_dot, posture, posture_dot

    def joint_velocity(t: float, q: FloatArray) -> tuple[FloatArray, float]:
        path, path_dot, posture, posture_dot = reference(t)
        position, jacobian = chain.position_and_jacobian(q)
        damped, null, smallest = _damped_inverse(jacobian)
        return (damped @ (path_dot + _TASK_GAIN * (path - position))
                + null @ (posture_dot + _POSTURE_GAIN * (posture - q))), smallest

    h = 1.0 / rate_hz
    q = start.copy()
    positions = np.empty((timing.relative.size, start.size))
    velocities = np.empty_like(positions)
    smallest = np.inf
    for k, t in enumerate(timing.relative):
        k1, singular = joint_velocity(float(t), q)
        positions[k], velocities[k] = q, k1
        smallest = min(smallest, singular)
        k2, _ = joint_velocity(float(t) + h / 2, q + h / 2 * k1)
        k3, _ = joint_velocity(float(t) + h / 2, q + h / 2 * k2)
        k4, _ = joint_velocity(float(t) + h, q + h * k3)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return positions, velocities, smallest


__all__ = [
    "FINGER_CLOSED",
    "FINGER_OPEN",
    "PANDA_ARM_JOINTS",
    "PANDA_FINGER_JOINTS",
    "PANDA_GOAL_CONFIGURATION",
    "PANDA_LOWER_LIMITS",
    "PANDA_READY_CONFIGURATION",
    "PANDA_UPPER_LIMITS",
    "PANDA_VELOCITY_LIMITS",
    "PLANAR_FRAME",
    "PLANAR_NAMES",
    "PLANAR_SHAPES",
    "PLANAR_TARGET",
    "REACH_7DOF_MARGIN",
    "REACH_7DOF_START_SPREAD",
    "REACH_7DOF_TARGET",
    "REACH_FRAME",
    "REACH_GOAL_ORIENTATION",
    "REACH_GOAL_POSITION",
    "REACH_NAMES",
    "joint_motion_7dof",
    "lay_out",
    "minimum_jerk",
    "planar_shape",
    "reach_3d",
    "reach_7dof",
]
