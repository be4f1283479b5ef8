"""`preempt bench closed-loop`: the four policies on identical episodes, streamed and resumable."""

from __future__ import annotations

import argparse


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``closed-loop`` and ``closed-loop-timing`` benchmark targets."""
    parser = targets.add_parser(
        "closed-loop", help="compare lane keeping, rule-based, learned and human policies in closed loop",
        description="Run every policy on the same episodes (study scenarios, out-of-training cases, "
                    "network streets, random variations), streaming one record per episode to "
                    "OUT/episodes.jsonl (an interrupted run resumes), then write the Markdown table, "
                    "the CSV of every episode, PNG plots and a GIF.")
    parser.add_argument("--out", default="closed_loop_benchmark", help="output directory")
    parser.add_argument("--episodes", type=int, default=500, help="episodes per policy (default 500)")
    parser.add_argument("--policies", default="lane-keeping,rule,learned,human",
                        help="comma-separated policies (default: all four)")
    parser.add_argument("--executor", default="local", choices=["local", "dask"],
                        help="local process pool (default) or a Dask cluster")
    parser.add_argument("--address", default=None, help="HOST:PORT of the Dask scheduler")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: all cores)")
    parser.add_argument("--perception-latency", type=float, default=0.3,
                        help="age of what every policy sees [s] (default 0.3)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots and the GIF")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(handler=_run)
    timing = targets.add_parser(
        "closed-loop-timing", help="planner cycle time in closed loop (all tiers), in one process",
        description="Time every planner call (perception input, generators, aggregation, MPC) over "
                    "the 8 study scenarios x 3 seeds per planner policy, in this process only.")
    timing.add_argument("--policies", default="lane-keeping,rule,learned", help="comma-separated policies")
    timing.add_argument("--seeds", type=int, default=3, help="seeds per study scenario (default 3)")
    timing.add_argument("--variant", action="append", default=[], metavar="LABEL:KEY=VALUE,...",
                        help="also run the policies with these MpcSettings overrides, interleaved "
                             "episode by episode (repeatable), e.g. 'osqp:backend=osqp,max_iter=4000'; "
                             "the defaults run as 'default'")
    timing.set_defaults(handler=_run_timing)


def _parse_variant(text: str) -> tuple[str, dict[str, object]]:
    """``LABEL:KEY=VALUE,...`` -> (label, overrides); values are read as JSON when they parse."""
    import json

    from common import InvalidInputError

    label, _, body = text.partition(":")
    if not label or not body:
        raise InvalidInputError(f"--variant {text!r}: expected LABEL:KEY=VALUE[,KEY=VALUE...]")
    overrides: dict[str, object] = {}
    for item in body.split(","):
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InvalidInputError(f"--variant {text!r}: {item!r} is not KEY=VALUE")
        try:
            overrides[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            overrides[key.strip()] = value
    return label, overrides


def _run(args: argparse.Namespace) -> int:
    from benchmarks.closed_loop_benchmark import run_closed_loop_benchmark

    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    report = run_closed_loop_benchmark(args.out, args.episodes, policies, executor=args.executor,
                                       address=args.address, workers=args.workers,
                                       progress=not args.no_progress, plots=not args.no_plots,
                                       perception_latency_s=args.perception_latency)
    print(report.table_markdown)
    print(f"\n{report.sweep.n_run} episodes run, {report.sweep.n_skipped} already on disk")
    for name, path in report.files.items():
        print(f"{name}: {path}")
    return 0


def _run_timing(args: argparse.Namespace) -> int:
    from benchmarks.closed_loop_benchmark import format_cycle_timing, time_planner_cycles

    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    variants = None
    if args.variant:
        variants = {"default": {}, **dict(_parse_variant(text) for text in args.variant)}
    print(format_cycle_timing(time_planner_cycles(policies, seeds=range(args.seeds), mpc_variants=variants)))
    return 0
