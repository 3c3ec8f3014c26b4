"""``lfd demo``: the end-to-end main job on the bundled bags, with no robot.

Two scenarios, each in one process on one executor: the learner fits a model from a
bundled bag and publishes it, the generator runs it at a fixed rate, and sim_robot plays
the robot, started away from every demonstration. The run is recorded to a bag, a summary
is printed (fit time, time to converge, final error, achieved rate, tick time p50/p99), and
a PNG shows demonstrations, the robot's path and the SEDS vector field.

1. ``planar_seds``: SEDS on the C-shaped strokes, a pose robot driven by TwistStamped
   commands (as MoveIt Servo would be).
2. ``arm_dmp``: a DMP on the 7-joint arm motions, a joint robot driven by a ros2_control
   style Float64MultiArray velocity command.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from lfd_ros import bags, synthetic
from lfd_ros import conversions as conv
from lfd_ros.example_bags import bundled_bags_dir
from lfd_ros.nodes.deadline import DeadlineLoop
from lfd_ros.nodes.generator import GeneratorNode
from lfd_ros.nodes.harness import RosHarness
from lfd_ros.nodes.learner import LearnerNode
from lfd_ros.nodes.sim_robot import SimRobotNode
from lfd_ros.plotting import plot_planar

P = Parameter
PLANAR_START = [-0.13, 0.11, 0.0, 0.0, 0.0, 0.0, 1.0]  # above and left of every C stroke
ARM_START = [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]


@dataclass(frozen=True)
class Scenario:
    """One learner + generator + sim_robot run."""

    name: str
    description: str
    learner: list[Parameter]
    generator: list[Parameter]
    sim: list[Parameter]
    state: tuple[str, Any]  # topic, message type of the robot state
    command: tuple[str, Any]  # topic, message type of the command


def scenarios(bag_folder: Path) -> list[Scenario]:
    """The two scenarios of the demo, reading bags from ``bag_folder``."""
    arm = list(synthetic.PANDA_ARM_JOINTS)
    return [
        Scenario(
            "planar_seds",
            "SEDS on the C strokes, pose robot, TwistStamped commands",
            learner=[P("bag_paths", value=[str(bag_folder / "planar_c_shape")]),
                     P("topic", value="/stylus/point"), P("dims", value=["x", "y"]),
                     P("model_type", value="seds"), P("n_components", value=5)],
            generator=[P("rate_hz", value=200.0), P("state_source", value="pose"),
                       P("state_topic", value="/end_effector/pose"),
                       P("outputs", value=["twist"]), P("max_velocity", value=[0.5])],
            sim=[P("mode", value="pose"), P("command_topic", value="/servo_node/delta_twist_cmds"),
                 P("state_topic", value="/end_effector/pose"),
                 P("initial_positions", value=PLANAR_START)],
            state=("/end_effector/pose", PoseStamped),
            command=("/servo_node/delta_twist_cmds", TwistStamped),
        ),
        Scenario(
            "arm_dmp",
            "DMP on the 7-joint arm motions, joint robot, velocity controller commands",
            learner=[P("bag_paths", value=[str(bag_folder / "arm_7dof")]),
                     P("joints", value=arm), P("model_type", value="dmp")],
            generator=[P("rate_hz", value=200.0), P("max_velocity", value=[2.0])],
            sim=[P("joint_names", value=arm), P("initial_positions", value=ARM_START)],
            state=("/joint_states", JointState),
            command=("/forward_velocity_controller/commands", Float64MultiArray),
        ),
    ]


@dataclass
class Outcome:
    """What one scenario measured."""

    name: str
    model: str
    fit_time_s: float
    converge_time_s: float
    final_error: float
    reached: bool
    statistics: dict[str, float]
    states: np.ndarray
    learner_result: Any = None
    recorded: dict[str, list[tuple[float, Any]]] = field(default_factory=dict)


def _record(ros: RosHarness, scenario: Scenario) -> dict[str, list[tuple[float, Any]]]:
    recorded: dict[str, list[tuple[float, Any]]] = {}
    node = ros.node(f"recorder_{scenario.name}")
    for topic, kind in (scenario.state, scenario.command):
        samples: list[tuple[float, Any]] = []
        recorded[topic] = samples
        node.create_subscription(kind, topic, lambda m, s=samples: s.append((time.time(), m)), 50)
    return recorded


def run_scenario(scenario: Scenario, timeout: float = 60.0) -> Outcome:
    """Run one scenario to convergence (or ``timeout`` s)."""
    with RosHarness() as ros:
        recorded = _record(ros, scenario)
        sim = ros.add(SimRobotNode, parameter_overrides=scenario.sim)
        generator = ros.add(GeneratorNode, parameter_overrides=scenario.generator)
        learner = ros.add(LearnerNode, parameter_overrides=scenario.learner)
        if not ros.spin_until(lambda: learner.last_result is not None or not learner.busy, 120):
            raise RuntimeError(f"{scenario.name}: the learner did not finish fitting")
        if learner.last_result is None:
            raise RuntimeError(f"{scenario.name}: the fit failed (see the learner's log)")
        # The generator ticks at absolute deadlines, as its executable does; the executor
        # serves the simulator, the learner and the recorder between the ticks.
        loop = DeadlineLoop(ros.executor, generator.period, generator.detach_control_timer())
        loop.spin_until(lambda: generator.mode == "running", 30)
        started = time.monotonic()
        reached = loop.spin_until(lambda: generator.mode == "done", timeout)
        converge_time = time.monotonic() - started
        statistics = generator.statistics()
        ros.spin_for(0.2)  # let the final zero command and state arrive
        result = learner.last_result
        target = np.asarray(result.model.goal)
        index = (conv.pose_index(result.model.names_) if sim.mode == "pose"
                 else list(range(len(target))))
        final_error = float(np.linalg.norm(sim.state[index] - target))
        states = np.array([_state_vector(m) for _, m in recorded[scenario.state[0]]])
        return Outcome(scenario.name, type(result.model).__name__, result.fit_time_s,
                       converge_time, final_error, reached, statistics, states, result, recorded)


def _state_vector(msg: Any) -> np.ndarray:
    if isinstance(msg, PoseStamped):
        return conv.pose_to_array(msg.pose)
    return np.asarray(msg.position, dtype=np.float64)


def write_recording(path: Path, outcomes: list[Outcome]) -> Path:
    """All recorded states and commands of the scenarios into one rosbag2 (mcap) bag."""
    with bags.BagWriter(path, overwrite=True) as bag:
        for outcome in outcomes:
            prefix = f"/{outcome.name}"
            for topic, samples in outcome.recorded.items():
                for seconds, msg in samples:
                    header = getattr(msg, "header", None)
                    stamp = seconds if header is None else conv.stamp_to_seconds(header.stamp)
                    if isinstance(msg, PoseStamped):
                        out = conv.make_pose_stamped(bag.types, stamp, msg.header.frame_id,
                                                     conv.pose_to_array(msg.pose))
                        bag.write(prefix + topic, conv.POSE_STAMPED, out, seconds)
                    elif isinstance(msg, TwistStamped):
                        twist = np.concatenate([conv.point_to_array(msg.twist.linear),
                                                conv.point_to_array(msg.twist.angular)])
                        out = conv.make_twist_stamped(bag.types, stamp, msg.header.frame_id, twist)
                        bag.write(prefix + topic, conv.TWIST_STAMPED, out, seconds)
                    elif isinstance(msg, JointState):
                        out = conv.make_joint_state(bag.types, stamp, msg.name, msg.position,
                                                    msg.velocity)
                        bag.write(prefix + topic, conv.JOINT_STATE, out, seconds)
                    else:
                        out = conv.make_multi_array(bag.types, msg.data)
                        bag.write(prefix + topic, conv.FLOAT64_MULTI_ARRAY, out, seconds)
    return path


def format_summary(outcomes: list[Outcome]) -> str:
    """The summary table the demo prints."""
    header = (f"{'scenario':<12} {'model':<8} {'fit [s]':>8} {'converge [s]':>13} "
              f"{'final error':>12} {'rate [Hz]':>10} {'tick p50 [us]':>14} {'tick p99 [us]':>14}")
    lines = [header, "-" * len(header)]
    for o in outcomes:
        lines.append(
            f"{o.name:<12} {o.model:<8} {o.fit_time_s:>8.3f} "
            f"{(f'{o.converge_time_s:.2f}' if o.reached else 'not reached'):>13} "
            f"{o.final_error:>12.2e} {o.statistics['achieved_rate_hz']:>10.1f} "
            f"{o.statistics['tick_p50_s'] * 1e6:>14.1f} {o.statistics['tick_p99_s'] * 1e6:>14.1f}"
        )
    return "\n".join(lines)


def run_demo(output: Path) -> list[Outcome]:
    """Run every scenario, write ``output/demo_run`` (bag) and ``output/demo_planar.png``,
    print the summary; returns the outcomes."""
    folder = bundled_bags_dir()
    outcomes = []
    for scenario in scenarios(folder):
        print(f"running {scenario.name}: {scenario.description} ...", flush=True)
        outcomes.append(run_scenario(scenario))
    bag = write_recording(output / "demo_run", outcomes)
    planar = outcomes[0]
    png = plot_planar(
        output / "demo_planar.png",
        planar.learner_result.demonstrations,
        planar.states[:, :2],
        planar.learner_result.model,
        title=f"{planar.model} on the C strokes: robot from an unseen start",
    )
    print()
    print(format_summary(outcomes))
    print("\nfinal error: m for planar_seds, rad (Euclidean over 7 joints) for arm_dmp")
    print(f"recorded run: {bag}\nfigure: {png}")
    return outcomes
