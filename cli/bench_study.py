"""`preempt bench study`: time the full 24 x 8 study plus its analysis."""

from __future__ import annotations

import argparse


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``study`` benchmark target."""
    parser = targets.add_parser("study", help="time the full simulated study (24 x 8 runs) and its analysis")
    parser.add_argument("--drivers", type=int, default=24, help="population size (default 24)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the population and the runs")
    parser.add_argument("--no-plots", action="store_true", help="leave the PNG plots out of the timing")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from benchmarks import format_study_timing, time_study

    print(format_study_timing(time_study(args.drivers, args.seed, plots=not args.no_plots)))
    return 0
