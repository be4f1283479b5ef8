"""`preempt bench TARGET`: timing and closed-loop benchmarks.

Each target is registered by its own module (``bench_<target>.py`` in this package).
"""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, add_seed, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``bench`` subcommand and every target."""
    from preempt_cli import (
        bench_closed_loop,
        bench_commonroad,
        bench_concurrency,
        bench_cycle_instructions,
        bench_envelope,
        bench_episode_hash,
        bench_fuzz,
        bench_record,
        bench_solver,
        bench_startup,
        bench_study,
        bench_tradeoff,
    )

    parser = sub.add_parser("bench", help="run a benchmark and print its table")
    targets = parser.add_subparsers(dest="target", metavar="TARGET", required=True)
    vehicle = targets.add_parser("vehicle", help="per-call cost of the vehicle model's hot paths")
    vehicle.add_argument("--calls", type=positive_int, default=5000, help="calls timed per figure")
    add_seed(vehicle, "the random states and inputs timed")
    add_json(vehicle)
    vehicle.set_defaults(handler=_run_vehicle)
    for module in (bench_study, bench_envelope, bench_solver, bench_closed_loop, bench_commonroad,
                   bench_record, bench_startup, bench_concurrency, bench_fuzz,
                   bench_episode_hash, bench_tradeoff, bench_cycle_instructions):
        module.register(targets)


def _run_vehicle(args: argparse.Namespace) -> int:
    from benchmarks import format_vehicle_timing, time_vehicle_model

    result = time_vehicle_model(calls=args.calls, seed=args.seed)
    Console(args).table(format_vehicle_timing(result), "bench vehicle", result)
    return 0
