"""`preempt study`: run the simulated hazard study and write the demonstration dataset."""

from __future__ import annotations

import argparse

from preempt_cli._common import (
    Console,
    add_json,
    add_overwrite,
    add_progress,
    add_seed,
    comma_list,
    non_negative_int,
    positive_int,
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``study`` subcommand."""
    parser = sub.add_parser(
        "study",
        help="run the hazard study with simulated drivers and write the demonstrations",
        description="Drive a population of simulated drivers (calibrated to the paper's Table 1, not "
        "recorded people) through a pilot run and the 8 study scenarios, and write the "
        "10 Hz demonstrations atomically to --out.",
    )
    parser.add_argument("--out", required=True, help="dataset directory to create")
    parser.add_argument("--drivers", type=positive_int, default=24, help="population size")
    add_seed(parser, "the population and the runs")
    parser.add_argument(
        "--config", default=None, help="population config TOML (default: the shipped calibration)"
    )
    parser.add_argument(
        "--parked-rows",
        type=comma_list(non_negative_int),
        default=None,
        metavar="N,M,...",
        help="also drive these variations of the parked-row family (rows of 4-12 parked cars) after "
        "the 8 scenes; they are recorded but kept out of Table 1 (default: none, the paper's study)",
    )
    parser.add_argument(
        "--from-bags",
        default=None,
        metavar="INDEX",
        help="import recorded ROS 1/2 bags listed in an index TOML instead of simulating "
        "(see study.rosbag_import.import_rosbag_index)",
    )
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from preempt_base import InvalidInputError
    from preempt_base.atomic import check_output, output_lock

    console = Console(args)
    if args.from_bags is not None and args.config is not None:
        raise InvalidInputError("--config describes simulated drivers; it cannot be used with --from-bags")
    if args.from_bags is not None and args.parked_rows is not None:
        raise InvalidInputError("--parked-rows adds simulated runs; it cannot be used with --from-bags")
    from study import StudyProtocol

    protocol = StudyProtocol(parked_row_variations=tuple(args.parked_rows or ()))
    out = check_output(args.out, overwrite=args.overwrite, kind="dir")
    # Held for the whole run: a second `preempt study` into the same --out fails at once
    # instead of simulating for minutes and then replacing this one's dataset.
    with output_lock(out):
        if args.from_bags is not None:
            from study import import_rosbag_index, load_demonstrations

            path = import_rosbag_index(args.from_bags, out, overwrite=args.overwrite)
            n_runs = len(load_demonstrations(path).runs)
            console.say(f"imported {n_runs} recorded runs to {path}")
            console.summary({"command": "study", "path": str(path), "runs": n_runs, "source": "recorded"})
            return 0
        from study import run_study

        result = run_study(out, n_drivers=args.drivers, seed=args.seed, config=args.config,
                           protocol=protocol, progress=console.progress, overwrite=args.overwrite)
    good = sum(r.good for r in result.runs)
    emerged = sum(r.pedestrian_emerged for r in result.runs)
    console.say(
        f"wrote {len(result.runs)} runs ({good} without collision) of {len(result.drivers)} simulated "
        f"drivers to {result.path}"
    )
    console.say(
        f"pedestrian walked out in {emerged} runs; {result.drivers_hitting_pedestrian()} of "
        f"{len(result.drivers)} drivers hit it at least once (pilot runs not recorded)"
    )
    console.summary({"command": "study", "path": str(result.path), "runs": len(result.runs),
                     "good_runs": good, "drivers": len(result.drivers), "seed": args.seed,
                     "pedestrian_emerged_runs": emerged,
                     "drivers_hitting_pedestrian": result.drivers_hitting_pedestrian(),
                     "source": "simulated"})
    return 0
