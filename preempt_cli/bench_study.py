"""`preempt bench study`: time the full 24 x 8 study plus its analysis."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, add_no_plots, add_seed, positive_int


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``study`` benchmark target."""
    parser = targets.add_parser("study", help="time the full simulated study (24 x 8 runs) and its analysis")
    parser.add_argument("--drivers", type=positive_int, default=24, help="population size")
    add_seed(parser, "the population and the runs")
    add_no_plots(parser, "the PNG plots (left out of the timing)")
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from benchmarks import format_study_timing, time_study

    result = time_study(args.drivers, args.seed, plots=not args.no_plots)
    Console(args).table(format_study_timing(result), "bench study", result)
    return 0
