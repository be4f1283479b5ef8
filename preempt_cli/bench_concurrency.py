"""`preempt bench concurrency`: what the planner's thread-safety lock costs a cycle."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, positive_int


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``concurrency`` benchmark target."""
    parser = targets.add_parser(
        "concurrency",
        help="planner cycle time with its lock, with a detect-and-refuse guard and unguarded, "
        "interleaved cycle by cycle")
    parser.add_argument("--scenario", default="van-near-bi",
                        help="study scenario driven (default van-near-bi)")
    parser.add_argument("--episodes", type=positive_int, default=3, help="closed loops driven (default 3)")
    parser.add_argument("--seconds", type=float, default=12.0,
                        help="length of each closed loop [s] (default 12)")
    parser.add_argument("--generators", default="rule", help="generator set (default rule)")
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from benchmarks.concurrency_timing import format_concurrency_timing, time_concurrency_contract

    result = time_concurrency_contract(args.scenario, args.episodes, args.seconds, args.generators)
    Console(args).table(format_concurrency_timing(result), "bench concurrency", result)
    return 0
