"""`preempt bench tradeoff`: collision risk against travel time for the learned policy and the baselines."""

from __future__ import annotations

import argparse

from preempt_cli._common import (
    Console,
    add_json,
    add_no_plots,
    add_overwrite,
    add_progress,
    add_seed,
    non_negative_float,
    positive_int,
)


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``tradeoff`` benchmark target.

    Parameters
    ----------
    targets
        The ``bench`` subcommand's targets.
    """
    parser = targets.add_parser(
        "tradeoff",
        help="collision rate against travel time: learned policy, move over, rule grid, lane keeping",
        description="Tune the rule on layouts the evaluation never has, then drive lane keeping (and "
                    "scaled to 0.8/0.9 of the limit), move over (X swept), move over and slow, the "
                    "rule's grid and tuned points, the learned policy and its two-way variants through "
                    "the same episodes (every pedestrian walking out), per trigger, streaming to "
                    "OUT/<trigger>/episodes.jsonl (resumable). Writes OUT/tradeoff.md (points, fronts, "
                    "paired comparisons), tradeoff.csv, tradeoff.json and tradeoff.png.")
    parser.add_argument("--out", default="tradeoff", help="output directory")
    parser.add_argument("--episodes", type=positive_int, default=200,
                        help="evaluation episodes per point and trigger")
    parser.add_argument("--tune-episodes", type=positive_int, default=30, metavar="N",
                        help="tuning episodes per rule grid point and trigger")
    parser.add_argument("--trigger", default="both", choices=["tta", "aimed", "both"],
                        help="pedestrian trigger")
    parser.add_argument("--workers", type=positive_int, default=None,
                        help="local worker processes (default: all cores; 1 runs in this process)")
    parser.add_argument("--perception-latency", type=non_negative_float, default=0.3,
                        help="age of what the planner policies see [s]")
    parser.add_argument("--bootstrap", type=positive_int, default=2000,
                        help="bootstrap resamples of every interval")
    add_seed(parser, "the first evaluation episode (episode i uses SEED + i)")
    add_no_plots(parser, "the figure")
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from benchmarks.sweep import SettingsMismatchError
    from benchmarks.tradeoff import run_tradeoff
    from preempt_base import InvalidInputError
    from preempt_base.atomic import output_lock
    from preempt_cli.bench_closed_loop import check_sweep_folder

    console = Console(args)
    check_sweep_folder(args.out, args.overwrite)
    triggers = ("tta", "aimed") if args.trigger == "both" else (args.trigger,)
    try:
        with output_lock(args.out):
            report = run_tradeoff(args.out, args.episodes, triggers, tune_episodes=args.tune_episodes,
                                  workers=args.workers, progress=console.progress, plots=not args.no_plots,
                                  base_seed=args.seed, n_boot=args.bootstrap,
                                  perception_latency_s=args.perception_latency, overwrite=args.overwrite)
    except SettingsMismatchError as error:
        raise InvalidInputError(
            f"--out {error.folder} holds a sweep run with other settings ({'; '.join(error.differences)}); "
            "resume it with the same settings, choose another --out, or pass --overwrite to discard "
            "its records") from None
    console.say(report.summary_markdown)
    for name, path in report.files.items():
        console.say(f"{name}: {path}")
    console.summary({"command": "bench tradeoff", "out": str(report.out_dir), "episodes": args.episodes,
                     "tuned_rule": {t: {"lowest_risk": a, "matched_time": b}
                                    for t, (a, b) in report.tuned.items()},
                     "points": {t: [{"policy": p.policy, "group": p.group, "collision_rate": p.collision_rate,
                                     "near_miss_rate": p.near_miss_rate,
                                     "travel_time_difference_s": p.time.difference_s} for p in pts]
                                for t, pts in report.points.items()},
                     "files": {k: str(v) for k, v in report.files.items()}})
    return 0
