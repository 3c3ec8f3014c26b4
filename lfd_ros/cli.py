"""The ``lfd`` command line: ``lfd inspect``, ``lfd fit``, ``lfd generate-bags``, ``lfd demo``.

Bad input prints one line ``lfd: error: …`` naming the file, topic or parameter, and
exits with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lfd_ros.data import bags
from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.errors import LfdError
from lfd_ros.models import registry


def _format_vector(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in values) + "]"


def format_demonstrations(demos: DemonstrationSet, indent: str = "  ") -> str:
    """A table of demonstrations: samples, duration, rate, start and goal."""
    lines = [f"{indent}{'#':>3}  {'samples':>7}  {'duration':>9}  {'rate':>9}  start -> goal"]
    for number, demo in enumerate(demos):
        lines.append(
            f"{indent}{number:>3}  {demo.n_samples:>7}  {demo.duration:>7.3f} s  "
            f"{demo.mean_rate:>6.1f} Hz  {_format_vector(demo.start)} -> "
            f"{_format_vector(demo.goal)}"
        )
    return "\n".join(lines)


def format_bag_info(info: bags.BagInfo) -> str:
    """A table of a bag's topics with types, counts and rates."""
    width = max([len(t.name) for t in info.topics] + [5])
    type_width = max([len(t.msgtype) for t in info.topics] + [4])
    lines = [
        f"{info.path}  ({info.storage}, {info.duration:.3f} s, {info.message_count} messages)",
        f"  {'topic':<{width}}  {'type':<{type_width}}  {'count':>7}  {'rate':>10}",
    ]
    for topic in info.topics:
        lines.append(
            f"  {topic.name:<{width}}  {topic.msgtype:<{type_width}}  {topic.count:>7}  "
            f"{topic.rate_hz:>7.1f} Hz"
        )
    return "\n".join(lines)


def _add_reading_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("reading demonstrations")
    group.add_argument("--topic", help="topic to read (default: /joint_states, else the first "
                       "readable topic)")
    group.add_argument("--joints", nargs="+", help="JointState joints to keep, in order")
    group.add_argument("--dims", nargs="+", help="dimensions to keep by name, e.g. x y")
    group.add_argument("--parent-frame", help="/tf: parent frame of the pose")
    group.add_argument("--child-frame", help="/tf: child frame whose pose is read")
    group.add_argument("--split", choices=["gap", "marker", "none"], default="gap",
                       help="how one bag is cut into demonstrations (default: gap)")
    group.add_argument("--max-gap", type=float, default=bags.DEFAULT_MAX_GAP,
                       help="pause in s that starts a new demonstration (default: %(default)s)")
    group.add_argument("--marker-topic", help="std_msgs/Bool start/stop topic for --split marker")
    for channel in registry.shared_channels():
        models = ", ".join(m.name for m in registry.model_types() if channel in m.channels)
        group.add_argument(f"--{channel.parameter.replace('_', '-')}", dest=channel.parameter,
                           default=channel.default_topic,
                           help=_escape(f"{channel.description} [{models}] (default: "
                                        f"{channel.default_topic})"))


def _reading_kwargs(args: argparse.Namespace) -> dict[str, object]:
    return {
        "topic": args.topic,
        "joints": args.joints,
        "dims": args.dims,
        "parent_frame": args.parent_frame,
        "child_frame": args.child_frame,
        "split": args.split,
        "max_gap": args.max_gap,
        "marker_topic": args.marker_topic,
    }


def _command_inspect(args: argparse.Namespace) -> int:
    for path in args.bags:
        for bag in bags.find_bags(path):
            info = bags.bag_info(bag)
            print(format_bag_info(info))
            tf_topics = [t.name for t in info.topics if t.name in bags.TF_TOPICS]
            if tf_topics:
                tree = bags.read_tf_tree(bag)
                print("  transforms: " + ", ".join(
                    f"{e.parent}->{e.child}{' (static)' if e.static else ''}" for e in tree.edges
                ))
            kwargs = _reading_kwargs(args)
            demos = bags.read_demonstrations(bag, **kwargs)  # type: ignore[arg-type]
            topic = demos[0].source.topic
            how = {"gap": f"split on gaps > {args.max_gap} s",
                   "marker": f"split on markers {args.marker_topic}",
                   "none": "one per bag"}[args.split]
            print(f"  demonstrations on {topic} ({how}): {len(demos)}, "
                  f"dimensions {', '.join(demos.names)}")
            print(format_demonstrations(demos, indent="  "))
            print()
    return 0


def _command_generate_bags(args: argparse.Namespace) -> int:
    from lfd_ros.data import example_bags

    for path in example_bags.generate_example_bags(Path(args.output), seed=args.seed):
        size = sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
        print(f"wrote {path} ({size / 1e6:.2f} MB)")
    return 0


def _command_fit(args: argparse.Namespace) -> int:
    from lfd_ros.data.preprocessing import Preprocessing
    from lfd_ros.pipeline import FitConfig, fit

    config = FitConfig(
        bags=tuple(args.bags),
        topic=args.topic,
        joints=tuple(args.joints) if args.joints else None,
        dims=tuple(args.dims) if args.dims else None,
        parent_frame=args.parent_frame,
        child_frame=args.child_frame,
        split=args.split,
        max_gap=args.max_gap,
        marker_topic=args.marker_topic,
        channel_topics={c.name: getattr(args, c.parameter) for c in registry.shared_channels()},
        model=args.model,
        hyperparameters=_hyperparameters(args),
        preprocessing=Preprocessing(
            resample_hz=args.resample_hz or None,
            smooth_window_s=args.smooth_window or None,
            trim_threshold=args.trim_threshold or None,
        ),
        output=args.output,
    )
    result = fit(config)
    print(result.summary_text())
    if args.output:
        print(f"model written to {args.output}")
    return 0


#: Placeholder of a hyperparameter flag's value in ``lfd fit --help``, by type.
_METAVARS: dict[type, str] = {int: "N", float: "X", str: "TEXT"}


def _add_model_options(parser: argparse.ArgumentParser) -> None:
    """``--model`` and one flag per hyperparameter of :mod:`lfd_ros.models.registry`.

    The hyperparameter flags default to absent, so a fit uses the chosen model's registry
    default for every flag not given (the help shows it).
    """
    group = parser.add_argument_group("model")
    kinds = "; ".join(f"{m.name}: {m.description}" for m in registry.model_types())
    group.add_argument("--model", choices=registry.model_names(), default=registry.DEFAULT_MODEL,
                       help=_escape(f"model type ({kinds}) (default: {registry.DEFAULT_MODEL})"))
    for hyperparameter in registry.shared_hyperparameters():
        flag = "--" + hyperparameter.name.replace("_", "-")
        help_text = _escape(f"{hyperparameter.help} (default: {hyperparameter.default})")
        if hyperparameter.kind is bool:
            group.add_argument(flag, dest=hyperparameter.name, default=argparse.SUPPRESS,
                               action=argparse.BooleanOptionalAction, help=help_text)
        else:
            metavar = None if hyperparameter.choices else _METAVARS.get(hyperparameter.kind)
            group.add_argument(flag, dest=hyperparameter.name, default=argparse.SUPPRESS,
                               type=hyperparameter.kind, choices=hyperparameter.choices or None,
                               metavar=metavar, help=help_text)


def _escape(help_text: str) -> str:
    """``help_text`` with ``%`` doubled (argparse %-formats help strings)."""
    return help_text.replace("%", "%%")


def _hyperparameters(args: argparse.Namespace) -> dict[str, object]:
    """The hyperparameter flags given on the command line, by registry name."""
    return {h.name: getattr(args, h.name) for h in registry.shared_hyperparameters()
            if hasattr(args, h.name)}


def _command_demo(args: argparse.Namespace) -> int:
    from lfd_ros.nodes.demo import run_demo

    try:
        outcomes = run_demo(Path(args.output))
    except KeyboardInterrupt:
        print("\nlfd demo: interrupted; every node stopped", file=sys.stderr, flush=True)
        return 130
    return 0 if outcomes and all(outcome.reached for outcome in outcomes) else 1


def build_parser() -> argparse.ArgumentParser:
    """The ``lfd`` argument parser with its subcommands."""
    parser = argparse.ArgumentParser(
        prog="lfd", description="Learning robot motions from demonstration (ROS 2 Jazzy)."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    inspect = commands.add_parser(
        "inspect", help="topics, types, counts and rates of bags, and the demonstrations found"
    )
    inspect.add_argument("bags", nargs="+", help="bags (rosbag2 folders, .mcap, .db3, .bag)")
    _add_reading_options(inspect)
    inspect.set_defaults(run=_command_inspect)

    generate = commands.add_parser(
        "generate-bags", help="(re)generate the bundled example demonstration bags"
    )
    generate.add_argument("--output", "-o", default="bags", help="folder (default: bags)")
    generate.add_argument("--seed", type=int, default=7, help="random seed (default: 7)")
    generate.set_defaults(run=_command_generate_bags)

    fit = commands.add_parser("fit", help="fit a model from bags and write it as JSON")
    fit.add_argument("bags", nargs="+", help="bags (rosbag2 folders, .mcap, .db3, .bag)")
    _add_reading_options(fit)
    _add_model_options(fit)
    group = fit.add_argument_group("preprocessing")
    group.add_argument("--resample-hz", type=float, default=100.0,
                       help="resample to this rate, 0 = keep (default: 100)")
    group.add_argument("--smooth-window", type=float, default=0.1,
                       help="Savitzky-Golay window in s, 0 = none (default: 0.1)")
    group.add_argument("--trim-threshold", type=float, default=0.01,
                       help="trim still ends below this speed, 0 = keep (default: 0.01)")
    fit.add_argument("-o", "--output", default="", help="model JSON file to write")
    fit.set_defaults(run=_command_fit)

    demo = commands.add_parser(
        "demo", help="the main job: learner, generator and sim_robot on the bundled bags",
        description="The main job: for each scenario, run the learner, the generator and "
        "sim_robot as separate processes on the bundled bags, follow the fit and the motion, "
        "print a summary, record the run to a bag and draw the planar run. Exits 0 when "
        "every scenario reached its goal, 1 otherwise, 130 on Ctrl-C."
    )
    demo.add_argument("--output", default="output",
                      help="folder for the recorded bag, the figure and the node logs "
                      "(default: output)")
    demo.set_defaults(run=_command_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``lfd``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except (LfdError, ValueError) as err:
        print(f"lfd: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # e.g. `lfd inspect … | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
