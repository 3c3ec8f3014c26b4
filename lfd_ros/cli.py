"""The ``lfd`` command line: ``lfd inspect``, ``lfd fit``, ``lfd evaluate``,
``lfd generate-bags``, ``lfd demo``.

Bad input prints one line ``lfd: error: …`` naming the file, topic or parameter, and
exits with status 2; no traceback. A bag read only in part (cut off while being written:
:class:`lfd_ros.data.bags.TruncatedBagWarning`) prints ``lfd: warning: …`` saying what
was recovered, and the command goes on with it.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lfd_ros.data import bags
from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.errors import LfdError
from lfd_ros.models import registry

if TYPE_CHECKING:
    from lfd_ros.evaluation.sweep import SweepSpec
    from lfd_ros.pipeline import FitConfig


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


def _add_input_options(parser: argparse.ArgumentParser) -> None:
    """The reading and preprocessing flags of ``lfd fit`` and ``lfd evaluate`` (one set,
    turned into a :class:`~lfd_ros.pipeline.FitConfig` by :func:`_fit_config`)."""
    _add_reading_options(parser)
    group = parser.add_argument_group("preprocessing")
    group.add_argument("--resample-hz", type=float, default=100.0,
                       help="resample to this rate, 0 = keep (default: 100)")
    group.add_argument("--smooth-window", type=float, default=0.1,
                       help="Savitzky-Golay window in s, 0 = none (default: 0.1)")
    group.add_argument("--trim-threshold", type=float, default=0.01,
                       help="trim still ends below this speed, 0 = keep (default: 0.01)")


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


def _fit_config(args: argparse.Namespace, *, model: str,
                hyperparameters: dict[str, object], output: str = "") -> FitConfig:
    """The :class:`~lfd_ros.pipeline.FitConfig` of the reading and preprocessing flags
    (:func:`_add_input_options`), shared by ``lfd fit`` and ``lfd evaluate``."""
    from lfd_ros.data.preprocessing import Preprocessing
    from lfd_ros.pipeline import FitConfig

    return FitConfig(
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
        model=model,
        hyperparameters=hyperparameters,
        preprocessing=Preprocessing(
            resample_hz=args.resample_hz or None,
            smooth_window_s=args.smooth_window or None,
            trim_threshold=args.trim_threshold or None,
        ),
        output=output,
    )


def _command_fit(args: argparse.Namespace) -> int:
    from lfd_ros.pipeline import fit

    config = _fit_config(args, model=args.model, hyperparameters=_hyperparameters(args),
                         output=args.output)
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
    _add_hyperparameter_flags(group)


def _add_hyperparameter_flags(group: argparse._ArgumentGroup,
                              exclude: Sequence[str] = ()) -> None:
    """One flag per shared registry hyperparameter (but ``exclude``), absent by default."""
    for hyperparameter in registry.shared_hyperparameters():
        if hyperparameter.name in exclude:
            continue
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


def _command_evaluate(args: argparse.Namespace) -> int:
    """``lfd evaluate MODEL BAG...``: the hyperparameter sweep of
    :mod:`lfd_ros.evaluation.sweep`, its CSV, JSON and figures in ``--output``."""
    from lfd_ros.evaluation import sweep
    from lfd_ros.pipeline import read

    spec = sweep.spec(args.model)
    flags = {"--n-weights": args.n_weights, "--k": args.k}
    for flag, given in flags.items():
        if given is not None and flag != spec.flag:
            others = ", ".join(m for m, s in sweep.SWEEPS.items() if s.flag == flag)
            raise ValueError(f"{flag}: applies to {others}, not {args.model} (use {spec.flag})")
    if args.init and not spec.init_choices:
        raise ValueError(f"--init: {args.model} has no initialisation to sweep")
    variance_flag = "--by-variance" if args.by_variance else "--no-by-variance"
    for flag, given in (("--embedding-dimension", args.embedding_dimension_range),
                        (variance_flag, args.by_variance)):
        if given is not None and not spec.grid_parameter:
            others = ", ".join(m for m, s in sweep.SWEEPS.items() if s.grid_parameter)
            raise ValueError(f"{flag}: applies to {others}, not {args.model}")
    low, high = sweep.parse_range(spec.flag, flags[spec.flag] or
                                  f"{spec.default_range[0]}:{spec.default_range[1]}",
                                  spec.bounds())
    points = sweep.parse_int("--points", args.points)
    jobs = sweep.parse_int("--jobs", args.jobs) if args.jobs is not None else None
    dtw_samples = sweep.parse_int("--dtw-samples", args.dtw_samples, minimum=2)
    radius = sweep.parse_int("--fast-dtw-radius", args.fast_dtw_radius, minimum=0)
    values = sweep.sweep_values(spec, low, high, points)
    hyperparameters = {name: value for name, value in _hyperparameters(args).items()
                       if name not in ("n_weights", "n_components", "embedding_dimension")}
    grid = _grid_values(spec, args, hyperparameters)
    settings = sweep.settings(values, args.init or spec.inits, grid)
    config = _fit_config(args, model=args.model, hyperparameters=hyperparameters)
    config.validate()
    demos = read(config)
    sweep_config = sweep.SweepConfig(
        model=args.model, settings=settings, hyperparameters=hyperparameters,
        random_state=config.random_state, dtw_samples=dtw_samples, fast_dtw_radius=radius,
        automatic=args.automatic)
    swept = f"{spec.parameter} {values[0]}…{values[-1]}"
    if grid:
        swept += f" × {spec.grid_parameter} " + ", ".join(
            str(g) if g else f"0 ({spec.grid_zero})" for g in grid)
    if spec.test_fraction:
        train, test = sweep.split_demonstrations(len(demos), spec.test_fraction)
        swept += (f"; fitted on demonstrations {list(train)}, scored on {list(test)} "
                  f"({round(100 * (1 - spec.test_fraction))}/"
                  f"{round(100 * spec.test_fraction)})")
    print(f"lfd evaluate {args.model}: {len(settings)} settings × {len(demos)} "
          f"demonstrations ({', '.join(demos.names)}), {swept}")
    result = sweep.run_sweep(sweep_config, demos, jobs=jobs, progress=not args.quiet)
    output = Path(args.output or f"output/evaluate_{args.model}")
    written = list(result.write(output))
    from lfd_ros.evaluation.sweep_plots import plot_sweep

    written += plot_sweep(result, output)
    print(result.summary_text())
    if spec.dynamical_system and demos.n_dims != 2:
        print(f"vector fields: not drawn ({demos.n_dims}-D state; they need 2-D, e.g. "
              "--dims x y)")
    print(f"{len(result.succeeded())}/{len(settings)} settings succeeded in "
          f"{result.wall_time_s:.1f} s with {result.jobs} job(s); peak memory "
          f"{result.max_rss_mb['main']:.0f} MB (main), {result.max_rss_mb['workers']:.0f} MB "
          "(largest worker)")
    print("wrote " + ", ".join(str(path) for path in written))
    if not result.succeeded():
        print(f"lfd: error: every setting failed; see {written[0]}", file=sys.stderr)
        return 1
    return 0


def _grid_values(spec: SweepSpec, args: argparse.Namespace,
                 hyperparameters: dict[str, object]) -> tuple[int, ...]:
    """The values of a grid sweep's second hyperparameter (``--embedding-dimension``
    LOW:HIGH, every integer, then 0 = by the variance fraction unless ``--no-by-variance``);
    ``()`` for the other sweeps."""
    from lfd_ros.evaluation import sweep

    if not spec.grid_parameter:
        return ()
    given = args.embedding_dimension_range
    zero = (0,) if spec.grid_zero and args.by_variance is not False else ()
    resolved = registry.get(spec.model).resolve(hyperparameters)
    if resolved.get("embedding") == "none":  # φ(q) = q: one dimension, every joint
        if given is not None:
            raise ValueError(f"{spec.grid_flag}: embedding none keeps every joint, so there "
                             "is no dimension to sweep (use --embedding pca or kpca)")
        return (0,)
    default = f"{spec.grid_default_range[0]}:{spec.grid_default_range[1]}"
    try:
        low, high = sweep.parse_range(spec.grid_flag, given or default,
                                      spec.bounds(spec.grid_parameter))
    except ValueError as err:
        if zero and given is not None and given.split(":")[0].strip() in ("0", "-0"):
            raise ValueError(f"{err} (0, {spec.grid_zero}, is swept besides the range "
                             "unless --no-by-variance)") from None
        raise
    return (*range(low, high + 1), *zero)


def _command_demo(args: argparse.Namespace) -> int:
    from lfd_ros.nodes.demo import run_demo

    try:
        outcomes = run_demo(Path(args.output))
    except KeyboardInterrupt:
        print("\nlfd demo: interrupted; every node stopped", file=sys.stderr, flush=True)
        return 130
    return 0 if outcomes and all(outcome.reached for outcome in outcomes) else 1


def _sweeps() -> dict[str, object]:
    from lfd_ros.evaluation.sweep import SWEEPS

    return dict(SWEEPS)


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
    _add_input_options(fit)
    _add_model_options(fit)
    fit.add_argument("-o", "--output", default="", help="model JSON file to write")
    fit.set_defaults(run=_command_fit)

    evaluate = commands.add_parser(
        "evaluate", help="sweep a hyperparameter (the reference paper's Figs. 1-4): "
        "sweep.csv, sweep.json and plots",
        description="Sweep the number of RBFs of a DMP or the number of Gaussians K of a "
        "SEDS/GMR/LPV-DS model (LPV-DS: its em mixture): for each setting, fit on all "
        "demonstrations, reproduce from each demonstration's start, and record DTW "
        "distance, fit and rollout time (and, for dynamical systems, velocity RMSE, e-dot, "
        "swept error area, BIC, certificate). "
        "JT-DS: K x the embedding dimension, fitted on 60% of the demonstrations and "
        "scored on the other 40% (joint-velocity RMSE, DTW, task-space target error). "
        "Writes sweep.csv, sweep.json and PNG plots to --output. Exits 0 when at least one "
        "setting succeeded, 1 when all failed, 2 on bad input.")
    evaluate.add_argument("model", choices=tuple(_sweeps()),
                          help="model type to sweep")
    evaluate.add_argument("bags", nargs="+", help="bags (rosbag2 folders, .mcap, .db3, .bag)")
    _add_input_options(evaluate)
    group = evaluate.add_argument_group("sweep")
    group.add_argument("--n-weights", metavar="LOW:HIGH",
                       help="dmp, cartesian_dmp: range of the number of RBFs, log-spaced "
                       "(default: 1:100000)")
    group.add_argument("--points", default="25", metavar="N",
                       help="number of log-spaced RBF counts (duplicates removed) "
                       "(default: 25)")
    group.add_argument("--k", metavar="LOW:HIGH",
                       help="seds, gmr, lpvds, jtds: range of K, every integer (default: "
                       "1:12; jtds 1:6)")
    group.add_argument("--embedding-dimension", dest="embedding_dimension_range",
                       metavar="LOW:HIGH",
                       help="jtds: range of the embedding dimension (coordinates kept), every "
                       "integer, swept with --k (default: 1:4)")
    group.add_argument("--by-variance", dest="by_variance", default=None,
                       action=argparse.BooleanOptionalAction,
                       help="jtds: also sweep embedding_dimension=0, as many coordinates as "
                       "--embedding-variance needs (default: yes)")
    group.add_argument("--init", nargs="+", choices=("kmeans", "dbscan"),
                       help="seds, gmr: EM initialisations (default: seds kmeans dbscan, "
                       "gmr kmeans)")
    group.add_argument("--jobs", "-j", metavar="N",
                       help="worker processes (default: all cores; 1 = in this process)")
    group.add_argument("--dtw-samples", default="200", metavar="N",
                       help="thin both paths to at most N samples for the exact DTW "
                       "(default: 200)")
    group.add_argument("--fast-dtw-radius", default="1", metavar="R",
                       help="radius of the FastDTW column dtw_fast (default: 1)")
    group.add_argument("--no-automatic", dest="automatic", action="store_false",
                       help="do not compute what the automatic choice (n_weights=0 / "
                       "n_components=0) picks")
    group.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    group = evaluate.add_argument_group("other hyperparameters (fixed during the sweep)")
    _add_hyperparameter_flags(group, exclude=("n_weights", "n_components",
                                              "embedding_dimension"))
    evaluate.add_argument("-o", "--output", default="",
                          help="folder of the outputs (default: output/evaluate_<model>)")
    evaluate.set_defaults(run=_command_evaluate)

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


_SHOWN: set[str] = set()


def _show_warning(message: Warning | str, category: type[Warning], filename: str,
                  lineno: int, file: object = None, line: str | None = None) -> None:
    """``warnings.showwarning`` of the CLI: a truncated bag as one ``lfd: warning:`` line."""
    if issubclass(category, bags.TruncatedBagWarning):
        if str(message) not in _SHOWN:  # each bag is opened more than once
            _SHOWN.add(str(message))
            print(f"lfd: warning: {message}", file=sys.stderr)
    else:
        warnings._showwarning_orig(message, category, filename, lineno,  # type: ignore[attr-defined]
                                   file, line)  # type: ignore[arg-type]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``lfd``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _SHOWN.clear()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default", bags.TruncatedBagWarning)
            warnings.showwarning = _show_warning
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
