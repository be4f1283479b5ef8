"""`preempt bench closed-loop`: the four policies on identical episodes, streamed and resumable."""

from __future__ import annotations

import argparse


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``closed-loop`` and ``closed-loop-timing`` benchmark targets."""
    parser = targets.add_parser(
        "closed-loop", help="compare lane keeping, rule-based, learned and human policies in closed loop",
        description="Run every policy on the same jittered episodes (study scenarios, out-of-training "
                    "cases, network streets, random variations), per pedestrian trigger, streaming "
                    "one record per episode to OUT/<trigger>/episodes.jsonl (an interrupted run "
                    "resumes), then write OUT/summary.md (collision and near-miss rates, paired "
                    "McNemar tests, cluster-bootstrap ratios, ablations, the tuned rule's Pareto "
                    "front), the CSV of every episode, PNG plots and a GIF.")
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
    parser.add_argument("--trigger", default="tta", choices=["tta", "aimed", "both"],
                        help="pedestrian trigger: fixed time to arrival (tta), timed at the car's "
                             "footprint as in Euro NCAP (aimed), or both, each in OUT/<trigger> "
                             "(default tta)")
    parser.add_argument("--emergence", type=float, default=0.3, metavar="P",
                        help="probability that the pedestrian walks out (default 0.3, the study's; "
                             "1.0 for efficient paired runs)")
    parser.add_argument("--ablations", action="store_true",
                        help="add the ablation rows: learned lateral/speed only, no emergency "
                             "generator, k-sigma 0.5/1/2, driver clearance 1.0-2.5 m (re-runs the "
                             "study and retrains per clearance)")
    parser.add_argument("--tune-rule", type=int, default=0, metavar="N",
                        help="tune the rule over its parameter grid on N separate episodes per "
                             "trigger and use the best point as the rule row (default 0: untuned)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    parser.add_argument("--models", default=None, help="scenario-model file of the learned policy "
                                                       "(default: the shipped models)")
    parser.add_argument("--bootstrap", type=int, default=4000,
                        help="bootstrap resamples of the ratio intervals (default 4000)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots and the GIF")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(handler=_run)
    timing = targets.add_parser(
        "closed-loop-timing", help="planner cycle time in closed loop (all tiers), in one process",
        description="Time every planner call (perception input, generators, aggregation, MPC) over "
                    "the 8 study scenarios x 3 seeds per planner policy, in this process only.")
    timing.add_argument("--policies", default="lane-keeping,rule,learned", help="comma-separated policies")
    timing.add_argument("--seeds", type=int, default=3, help="seeds per study scenario (default 3)")
    timing.set_defaults(handler=_run_timing)


def _run(args: argparse.Namespace) -> int:
    from benchmarks.closed_loop_benchmark import run_closed_loop_benchmark

    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    triggers = ("tta", "aimed") if args.trigger == "both" else (args.trigger,)
    report = run_closed_loop_benchmark(args.out, args.episodes, policies, executor=args.executor,
                                       address=args.address, workers=args.workers,
                                       progress=not args.no_progress, plots=not args.no_plots,
                                       perception_latency_s=args.perception_latency,
                                       triggers=triggers, emergence=args.emergence,
                                       ablations=args.ablations, tune_rule=args.tune_rule,
                                       base_seed=args.seed, models_path=args.models,
                                       n_boot=args.bootstrap)
    print(report.table_markdown)
    print(f"\n{report.sweep.n_run} episodes run, {report.sweep.n_skipped} already on disk")
    for name, path in report.files.items():
        print(f"{name}: {path}")
    return 0


def _run_timing(args: argparse.Namespace) -> int:
    from benchmarks.closed_loop_benchmark import format_cycle_timing, time_planner_cycles

    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    print(format_cycle_timing(time_planner_cycles(policies, seeds=range(args.seeds))))
    return 0
