"""Hypothesis strategies for every message type the nodes take, and the inbound contract's
verdict on each (issue 19, item 2): which generated messages a node must refuse.

Messages: ``sensor_msgs/JointState`` (any names — repeated, empty, unicode, thousands —,
any lengths, NaN/inf/huge/denormal values, stamps anywhere in time),
``geometry_msgs/PoseStamped`` / ``TwistStamped`` / ``WrenchStamped``,
``std_msgs/Float64MultiArray`` (goals, commands, forces) and model JSON text for the model
topics and files (deep nesting, huge numbers, wrong types, truncated text, and valid models
from small real fitted models' ``to_dict()`` with fields mutated to extreme values).

The verdicts (:func:`joint_state_problem`, :func:`quaternion_problem`, …) say what the
contract of ``lfd_ros/inbound`` requires: a message that breaks it must be refused. They
return None for a message the contract lets through (the node may still refuse it for a
reason of its own, e.g. a goal outside the workspace).

No ``tf2_msgs/TFMessage``: tf2_msgs is not among the PyPI wheels this package runs on (the
generator's ``state_source tf`` says so at start), so there is nothing to publish it with.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from hypothesis import strategies as st
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

#: Values that break numerics: NaN, ±inf, the largest and smallest doubles, denormals, −0.
HOSTILE_FLOATS = (math.nan, math.inf, -math.inf, 1.7976931348623157e308,
                  -1.7976931348623157e308, 5e-324, -5e-324, 2.2250738585072014e-308, -0.0,
                  1e300, -1e300, 1e19, -1e19)
#: The largest ``int32`` (``builtin_interfaces/Time.sec``) and ``uint32`` (``nanosec``).
INT32_MAX, UINT32_MAX = 2**31 - 1, 2**32 - 1
#: A quaternion this close to zero (norm) cannot be normalised: it must be refused.
QUATERNION_ZERO_NORM = 1e-3

# ---------------------------------------------------------------------------- scalars

#: Any double: hostile constants, any finite value, anything hypothesis draws (NaN, inf).
any_float = st.one_of(st.sampled_from(HOSTILE_FLOATS),
                      st.floats(allow_nan=True, allow_infinity=True, width=64),
                      st.floats(-10.0, 10.0))
#: Finite doubles only (huge and denormal included).
finite_float = st.one_of(st.sampled_from([v for v in HOSTILE_FLOATS if math.isfinite(v)]),
                         st.floats(allow_nan=False, allow_infinity=False, width=64))


def floats_list(min_size: int = 0, max_size: int = 12) -> st.SearchStrategy[list[float]]:
    """Lists of :data:`any_float`."""
    return st.lists(any_float, min_size=min_size, max_size=max_size)


# ---------------------------------------------------------------------------- stamps


@st.composite
def stamps(draw: st.DrawFn) -> Time:
    """A header stamp anywhere in time: zero, the far past, behind the clock by a little
    (0.5 s, the issue's case), now, ahead of it, the far future, ``int32`` max seconds
    and a ``uint32`` max nanosecond field (not normalised)."""
    now = time.time()
    kind = draw(st.sampled_from(["zero", "far_past", "behind", "now", "ahead", "far_future",
                                 "int32_max", "nanosec_overflow"]))
    if kind == "zero":
        seconds = 0.0
    elif kind == "far_past":
        seconds = draw(st.floats(1.0, 1e9))
    elif kind == "behind":
        seconds = now - draw(st.sampled_from([0.05, 0.2, 0.5, 0.9, 1.5, 10.0, 3600.0]))
    elif kind == "now":
        seconds = now
    elif kind == "ahead":
        seconds = now + draw(st.sampled_from([0.05, 0.5, 2.0, 3600.0]))
    elif kind == "far_future":  # (draws never depend on the clock: replays stay equal)
        seconds = min(now + draw(st.floats(86400.0, 1e9)), float(INT32_MAX))
    elif kind == "int32_max":
        return Time(sec=INT32_MAX, nanosec=draw(st.integers(0, 999_999_999)))
    else:
        return Time(sec=int(now), nanosec=UINT32_MAX)
    whole = int(seconds)
    return Time(sec=whole, nanosec=int((seconds - whole) * 1e9) % 1_000_000_000)


def stamp_now() -> Time:
    """The wall clock now, as a stamp."""
    now = time.time()
    return Time(sec=int(now), nanosec=int((now % 1.0) * 1e9))


# ---------------------------------------------------------------------------- names

#: Joint names: empty, ASCII, unicode (no NUL: a ROS string cannot carry one).
name_text = st.one_of(st.just(""), st.text(st.characters(blacklist_characters="\x00",
                                                         blacklist_categories=("Cs",)),
                                           max_size=12),
                      st.sampled_from(["joint", "ü", "关节", "🦾", " ", "\t", "a" * 300]))


@st.composite
def name_lists(draw: st.DrawFn, known: Sequence[str] = ()) -> list[str]:
    """Names: from ``known`` and random text, with repeats; sometimes thousands."""
    if draw(st.integers(0, 9)) == 0:  # thousands of names
        count = draw(st.sampled_from([1000, 5000]))
        names = [f"j{i}" for i in range(count)]
        if known and draw(st.booleans()):
            names += list(known)
        return names
    pool = st.one_of(name_text, st.sampled_from(list(known))) if known else name_text
    return draw(st.lists(pool, max_size=12))


# ---------------------------------------------------------------------------- JointState


@st.composite
def joint_states(draw: st.DrawFn, joints: Sequence[str],
                 valid_position: Callable[[int], list[float]] | None = None) -> JointState:
    """A JointState for a node that reads the joints ``joints``: random names and fields,
    or a near-valid message with one defect (a repeated joint with a bogus value first, a
    joint missing, a length off by one, a NaN, huge values, velocities/efforts of another
    length), with a stamp anywhere in time.

    ``valid_position(n)``: n plausible positions (default zeros) for the near-valid ones.
    """
    joints = list(joints)
    plausible = valid_position or (lambda n: [0.0] * n)
    msg = JointState()
    msg.header.stamp = draw(stamps())
    msg.header.frame_id = draw(st.sampled_from(["", "base_link", "ü" * 50]))
    kind = draw(st.sampled_from(["random", "duplicate", "missing", "short", "long",
                                 "nonfinite", "extreme", "side_fields", "extra_joints"]))
    if kind == "random":
        names = draw(name_lists(joints))
        n_positions = draw(st.sampled_from([len(names), len(names), 0, len(names) + 1,
                                            max(0, len(names) - 1)]))
        if len(names) > 100:
            msg.name = names
            msg.position = [draw(any_float)] * n_positions
        else:
            msg.name = names
            msg.position = draw(st.lists(any_float, min_size=n_positions,
                                         max_size=n_positions))
    else:
        names, positions = list(joints), plausible(len(joints))
        if kind == "duplicate":  # the case: a bogus value first, then the real one
            joint = draw(st.sampled_from(joints))
            at = draw(st.integers(0, len(names)))
            names.insert(0 if draw(st.booleans()) else at, joint)
            positions.insert(0 if names[0] == joint else at, draw(finite_float))
        elif kind == "missing":
            drop = draw(st.integers(0, len(names) - 1))
            del names[drop], positions[drop]
        elif kind == "short":
            positions = positions[:-1]
        elif kind == "long":
            positions = [*positions, 0.0]
        elif kind == "nonfinite":
            at = draw(st.integers(0, len(names) - 1))
            positions[at] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        elif kind == "extreme":
            at = draw(st.integers(0, len(names) - 1))
            positions[at] = draw(finite_float)
        elif kind == "extra_joints":
            extra = draw(st.lists(name_text.filter(lambda n: n not in joints),
                                  min_size=1, max_size=4, unique=True))
            names += extra
            positions += draw(st.lists(any_float, min_size=len(extra), max_size=len(extra)))
        msg.name, msg.position = names, positions
    if kind == "side_fields" or draw(st.booleans()):
        n = len(msg.name)
        msg.velocity = draw(st.lists(any_float, min_size=0, max_size=min(n + 2, 12))
                            if n <= 100 else st.just([]))
        msg.effort = draw(st.lists(any_float, min_size=0, max_size=min(n + 2, 12))
                          if n <= 100 else st.just([]))
    return msg


def joint_state_problem(msg: JointState, joints: Sequence[str]) -> str | None:
    """Why the contract refuses ``msg`` for a node of the joints ``joints`` (None: it may
    be used): repeated names, not one finite position per name, or a joint missing."""
    names = list(msg.name)
    if len(set(names)) != len(names):
        return "a repeated name"
    if len(msg.position) != len(names):
        return "not one position per name"
    if not all(math.isfinite(v) for v in msg.position):
        return "a non-finite position"
    missing = [j for j in joints if j not in names]
    if missing:
        return f"joints {missing} missing"
    return None


def joint_state(names: Sequence[str], positions: Sequence[float],
                velocities: Sequence[float] = ()) -> JointState:
    """A valid JointState stamped now."""
    msg = JointState(name=list(names), position=[float(v) for v in positions],
                     velocity=[float(v) for v in velocities])
    msg.header.stamp = stamp_now()
    return msg


# ---------------------------------------------------------------------------- poses


@st.composite
def quaternions(draw: st.DrawFn) -> tuple[float, float, float, float]:
    """x y z w: unit, close to unit (to be normalised), near zero, zero, non-finite, any."""
    kind = draw(st.sampled_from(["unit", "close", "near_zero", "zero", "nonfinite", "any"]))
    if kind == "unit":
        return (0.0, 0.0, 0.0, 1.0)
    if kind == "close":
        scale = draw(st.floats(0.99, 1.01))
        return (0.0, 0.0, 0.0, scale)
    if kind == "near_zero":
        tiny = draw(st.sampled_from([1e-300, 5e-324, 1e-12, 1e-5]))
        return (tiny, 0.0, 0.0, tiny)
    if kind == "zero":
        return (0.0, 0.0, 0.0, 0.0)
    if kind == "nonfinite":
        bad = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        return (0.0, bad, 0.0, 1.0)
    return tuple(draw(st.lists(any_float, min_size=4, max_size=4)))  # type: ignore[return-value]


def quaternion_problem(q: Sequence[float]) -> str | None:
    """The contract's verdict on a quaternion x y z w: refused when not finite or near zero
    (None: usable, normalised when off unit — or refused by a node's own tolerance)."""
    if not all(math.isfinite(v) for v in q):
        return "a non-finite quaternion"
    norm = math.sqrt(sum(v * v for v in q)) if max(abs(v) for v in q) < 1e150 else math.inf
    if not norm > QUATERNION_ZERO_NORM:
        return "a quaternion near zero"
    return None


def vector_problem(values: Sequence[float]) -> str | None:
    """Refused when a value is not finite."""
    return None if all(math.isfinite(v) for v in values) else "a non-finite value"


@st.composite
def pose_stampeds(draw: st.DrawFn, near: Sequence[float] = (0.0, 0.0, 0.0)) -> PoseStamped:
    """A PoseStamped: position near ``near`` or anywhere (NaN, inf, huge), a quaternion of
    :func:`quaternions`, a stamp anywhere."""
    msg = PoseStamped()
    msg.header.stamp = draw(stamps())
    msg.header.frame_id = draw(st.sampled_from(["", "base_link", "other"]))
    if draw(st.booleans()):
        x, y, z = (float(v) + draw(st.floats(-0.05, 0.05)) for v in near)
    else:
        x, y, z = draw(st.lists(any_float, min_size=3, max_size=3))
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = draw(quaternions())
    return msg


def pose_problem(msg: PoseStamped) -> str | None:
    """The contract's verdict on a PoseStamped (None: usable)."""
    p, o = msg.pose.position, msg.pose.orientation
    return vector_problem([p.x, p.y, p.z]) or quaternion_problem([o.x, o.y, o.z, o.w])


@st.composite
def twist_stampeds(draw: st.DrawFn) -> TwistStamped:
    """A TwistStamped of any six values, a stamp anywhere."""
    msg = TwistStamped()
    msg.header.stamp = draw(stamps())
    v = draw(st.lists(any_float, min_size=6, max_size=6))
    t = msg.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = v
    return msg


def twist_values(msg: TwistStamped) -> list[float]:
    """The six values of a TwistStamped."""
    t = msg.twist
    return [t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z]


@st.composite
def wrench_stampeds(draw: st.DrawFn) -> WrenchStamped:
    """A WrenchStamped of any six values, a stamp anywhere."""
    msg = WrenchStamped()
    msg.header.stamp = draw(stamps())
    v = draw(st.lists(any_float, min_size=6, max_size=6))
    w = msg.wrench
    w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z = v
    return msg


def wrench_values(msg: WrenchStamped) -> list[float]:
    """The six values of a WrenchStamped."""
    w = msg.wrench
    return [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]


# ---------------------------------------------------------------------------- arrays


@st.composite
def float64_arrays(draw: st.DrawFn, size: int) -> Float64MultiArray:
    """A Float64MultiArray for a consumer of ``size`` values: any length (empty, one off,
    thousands), any values, sometimes a nonsense layout."""
    length = draw(st.sampled_from([size, size, size, 0, size - 1, size + 1, 5000]))
    length = max(0, length)
    if length > 100:
        data = [draw(any_float)] * length
    else:
        data = draw(st.lists(any_float, min_size=length, max_size=length))
    msg = Float64MultiArray(data=data)
    if draw(st.booleans()):
        msg.layout.dim = [MultiArrayDimension(label=draw(name_text), size=draw(
            st.integers(0, UINT32_MAX)), stride=draw(st.integers(0, UINT32_MAX)))]
        msg.layout.data_offset = draw(st.integers(0, UINT32_MAX))
    return msg


def array_problem(msg: Float64MultiArray, size: int) -> str | None:
    """Refused when not ``size`` finite values."""
    if len(msg.data) != size:
        return f"{len(msg.data)} values, not {size}"
    return vector_problem(list(msg.data))


# ---------------------------------------------------------------------------- model JSON

#: JSON no parser or model builder should die on, nor the node that gets it.
HOSTILE_JSON = (
    "[" * 100_000 + "]" * 100_000,      # RecursionError in json / a recursive builder
    '{"a":' * 50_000 + "1" + "}" * 50_000,
    "1" * 401,                          # a 401-digit integer: OverflowError on float()
    '{"type": "dmp", "n_weights": ' + "9" * 401 + "}",
    "",
    "null",
    "NaN",
    '"just a string"',
    "[]",
    "{}",
    "\x00\x01\x02",
    "{" + '"k": 1, ' * 10 + "",        # truncated
)


def mutate(value: Any, draw: st.DrawFn) -> Any:
    """One field replaced, somewhere inside ``value`` (dicts and lists): an extreme number,
    a wrong type, a shorter or longer list, a deeply nested list, or the field removed."""
    if isinstance(value, dict) and value:
        key = draw(st.sampled_from(sorted(value)))
        out = dict(value)
        if draw(st.integers(0, 5)) == 0:
            del out[key]
        else:
            out[key] = mutate(value[key], draw)
        return out
    if isinstance(value, list) and value:
        action = draw(st.sampled_from(["element", "shorter", "longer", "empty"]))
        out = list(value)
        if action == "element":
            at = draw(st.integers(0, len(out) - 1))
            out[at] = mutate(out[at], draw)
        elif action == "shorter":
            out = out[:-1]
        elif action == "longer":
            out = out + out[-1:]
        else:
            out = []
        return out
    return draw(st.one_of(
        st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0, -1,
                         10**401, True, None, "", "x", [], {}, [[[[[]]]]]]),
        st.floats(allow_nan=True, allow_infinity=True), st.integers(), st.text(max_size=5)))


def with_huge_integer(data: dict[str, Any]) -> str:
    """``data`` (a valid model's ``to_dict()``) as JSON with its first number (in key
    order) replaced by a 401-digit integer: JSON parses it, the model builder's ``float``
    raises OverflowError (the issue's report)."""

    def replace(value: Any) -> tuple[Any, bool]:
        if isinstance(value, dict):
            out = dict(value)
            for key in sorted(value):
                out[key], done = replace(value[key])
                if done:
                    return out, True
            return out, False
        if isinstance(value, list):
            items = list(value)
            for at, item in enumerate(items):
                items[at], done = replace(item)
                if done:
                    return items, True
            return items, False
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return 10**401, True
        return value, False

    kept = {k: v for k, v in data.items() if k in ("type", "version", "n_dims")}
    rest, _ = replace({k: v for k, v in data.items() if k not in kept})
    return json.dumps({**kept, **rest})


@st.composite
def model_texts(draw: st.DrawFn, valid_dicts: Sequence[dict[str, Any]]) -> str:
    """Model JSON text: hostile JSON, random JSON values, a valid model (from
    ``valid_dicts``, real fitted models' ``to_dict()``) with one to three fields mutated, its
    text truncated, or a 401-digit integer in its first number (:func:`with_huge_integer`)."""
    kind = draw(st.sampled_from(["hostile", "random", "mutated", "mutated", "truncated",
                                 "huge_integer"]))
    if kind == "hostile":
        return draw(st.sampled_from(HOSTILE_JSON))
    if kind == "huge_integer":
        return with_huge_integer(draw(st.sampled_from(list(valid_dicts))))
    if kind == "random":
        leaves = st.one_of(st.none(), st.booleans(), st.integers(), st.text(max_size=8),
                           st.floats(allow_nan=True, allow_infinity=True))
        value = draw(st.recursive(leaves, lambda inner: st.one_of(
            st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner,
                                                          max_size=4)), max_leaves=12))
        return json.dumps(value)
    base = draw(st.sampled_from(list(valid_dicts)))
    if kind == "truncated":
        text = json.dumps(base)
        return text[:draw(st.integers(0, len(text) - 1))]
    data = base
    for _ in range(draw(st.integers(1, 3))):
        data = mutate(data, draw)
    return json.dumps(data)
