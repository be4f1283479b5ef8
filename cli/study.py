"""`preempt study`: run the simulated hazard study and write the demonstration dataset."""

from __future__ import annotations

import argparse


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
    parser.add_argument("--drivers", type=int, default=24, help="population size (default 24)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the population and the runs")
    parser.add_argument(
        "--config", default=None, help="population config TOML (default: the shipped calibration)"
    )
    parser.add_argument(
        "--from-bags",
        default=None,
        metavar="INDEX",
        help="import recorded ROS 1/2 bags listed in an index TOML instead of simulating "
        "(see scenarios.rosbag_import.import_rosbag_index)",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from common import InvalidInputError
    from scenarios import run_study

    if args.from_bags is not None:
        from scenarios import import_rosbag_index, load_demonstrations

        if args.config is not None:
            raise InvalidInputError(
                "--config describes simulated drivers; it cannot be used with --from-bags"
            )
        path = import_rosbag_index(args.from_bags, args.out, overwrite=args.overwrite)
        print(f"imported {len(load_demonstrations(path).runs)} recorded runs to {path}")
        return 0
    if args.drivers < 1:
        raise InvalidInputError(f"--drivers must be a positive integer, got {args.drivers}")
    result = run_study(
        args.out,
        n_drivers=args.drivers,
        seed=args.seed,
        config=args.config,
        progress=not args.no_progress,
        overwrite=args.overwrite,
    )
    good = sum(r.good for r in result.runs)
    emerged = sum(r.pedestrian_emerged for r in result.runs)
    print(
        f"wrote {len(result.runs)} runs ({good} without collision) of {len(result.drivers)} simulated "
        f"drivers to {result.path}"
    )
    print(
        f"pedestrian walked out in {emerged} runs; {result.drivers_hitting_pedestrian()} of "
        f"{len(result.drivers)} drivers hit it at least once (pilot runs not recorded)"
    )
    return 0
