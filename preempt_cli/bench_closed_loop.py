"""`preempt bench closed-loop`: the four policies on identical episodes, streamed and resumable."""

from __future__ import annotations

import argparse

from preempt_cli._common import (
    Console,
    add_json,
    add_no_plots,
    add_overwrite,
    add_progress,
    add_seed,
    as_flag,
    comma_list,
    non_negative_float,
    non_negative_int,
    positive_int,
)


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``closed-loop`` and ``closed-loop-timing`` benchmark targets."""
    parser = targets.add_parser(
        "closed-loop", help="compare lane keeping, rule-based, learned and human policies in closed loop",
        description="Run every policy on the same jittered episodes (study scenarios, out-of-training "
                    "cases, network streets, random variations), per pedestrian trigger, streaming "
                    "one record per episode to OUT/<trigger>/episodes.jsonl (an interrupted run "
                    "resumes; a run with other settings is refused), then write OUT/summary.md "
                    "(collision and near-miss rates, paired "
                    "McNemar tests, cluster-bootstrap ratios, ablations, the tuned rule's Pareto "
                    "front), the CSV of every episode, PNG plots and a GIF.")
    parser.add_argument("--out", default="closed_loop_benchmark", help="output directory")
    parser.add_argument("--episodes", type=positive_int, default=500, help="episodes per policy")
    parser.add_argument("--families", type=comma_list(), default=None, metavar="F1,F2",
                        help="only these scenario families, cycled (e.g. parked-row; default: the "
                             "standard mix of study, out-of-training, network and random scenes)")
    parser.add_argument("--policies", type=comma_list(), default=None,
                        help="comma-separated policies (default: those registered for the default "
                             "benchmark, benchmarks.policies.default_benchmark_policies())")
    parser.add_argument("--executor", default="local", choices=["local", "dask"],
                        help="local process pool or a Dask cluster")
    parser.add_argument("--address", default=None, help="HOST:PORT of the Dask scheduler")
    parser.add_argument("--workers", type=positive_int, default=None,
                        help="local worker processes (default: all cores)")
    parser.add_argument("--perception-latency", type=non_negative_float, default=0.3,
                        help="age of what the planner policies see [s]")
    parser.add_argument("--trigger", default="tta", choices=["tta", "aimed", "both"],
                        help="pedestrian trigger: fixed time to arrival (tta), timed at the car's "
                             "footprint as in Euro NCAP (aimed), or both, each in OUT/<trigger>")
    parser.add_argument("--emergence", type=non_negative_float, default=0.3, metavar="P",
                        help="probability that the pedestrian walks out (the study's 0.3; 1.0 for "
                             "efficient paired runs)")
    parser.add_argument("--ablations", action="store_true",
                        help="add the ablation rows: learned lateral/speed only, no emergency "
                             "generator, k-sigma 0.5/1/2, driver clearance 1.0-2.5 m (re-runs the "
                             "study and retrains per clearance)")
    parser.add_argument("--tune-rule", type=non_negative_int, default=0, metavar="N",
                        help="tune the rule over its parameter grid on N separate episodes per "
                             "trigger and use the best point as the rule row (0: untuned)")
    parser.add_argument("--models", default=None, help="scenario-model file of the learned policy "
                                                       "(default: the shipped models)")
    parser.add_argument("--bootstrap", type=positive_int, default=4000,
                        help="bootstrap resamples of the ratio intervals")
    add_seed(parser, "the first episode (episode i uses SEED + i)")
    add_no_plots(parser, "the PNG plots and the GIF")
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)
    timing = targets.add_parser(
        "closed-loop-timing", help="planner cycle time in closed loop (all tiers), in one process",
        description="Time every planner call (perception input, generators, aggregation, MPC) over "
                    "the 8 study scenarios x 3 seeds per planner policy, in this process only.")
    timing.add_argument("--policies", type=comma_list(), default="lane-keeping,rule,learned",
                        help="comma-separated policies")
    timing.add_argument("--seeds", type=positive_int, default=3, help="seeds per scenario")
    timing.add_argument("--families", type=comma_list(), default=None, metavar="F1,F2",
                        help="these scenario families instead of the 8 study scenarios (to confirm a "
                             "choice on scenes it was not made on; the study scenes' seeds mostly "
                             "repeat the same few episodes)")
    timing.add_argument("--crowd", type=positive_int, default=None, metavar="N",
                        help="instead, time POLICIES[0] on the study episodes side by side with the same "
                             "episodes with N more road users in view (oncoming cars, cyclists, "
                             "pedestrians, parked cars), interleaved episode by episode")
    timing.add_argument("--variant", action="append", default=[], metavar="LABEL:KEY=VALUE,...",
                        help="also run the policies with these MpcSettings overrides, interleaved "
                             "episode by episode (repeatable), e.g. 'osqp:backend=osqp,max_iter=4000'; "
                             "the defaults run as 'default'")
    timing.add_argument("--load", choices=("none", "busy"), default="none",
                        help="'busy': run a busy-loop process pinned to another CPU for the whole run, "
                             "this one pinned to the first (a defined load on the other core)")
    timing.add_argument("--baseline", default=None, metavar="DIR",
                        help="also time a checkout of older code (run through PYTHONPATH), side by side: "
                             "each version in a fresh process, taking turns, under the same --load, "
                             "with the ratios now / before")
    timing.add_argument("--rounds", type=positive_int, default=1,
                        help="with --baseline: runs per version, the order swapped every round")
    add_json(timing)
    timing.set_defaults(handler=_run_timing)


def check_families(families: list[str] | None) -> None:
    """``--families``: every name registered."""
    if families is not None:
        from preempt_base import InvalidInputError
        from scenarios.families import FAMILIES

        unknown = [f for f in families if f not in FAMILIES]
        if unknown:
            raise InvalidInputError(f"--families: unknown {unknown}; registered: {','.join(FAMILIES)}")


def check_sweep_folder(out: str, overwrite: bool) -> None:
    """A folder that holds something other than a sweep is refused unless ``--overwrite``.

    (the benchmark would write its summary files over the user's); a sweep folder resumes.
    """
    from benchmarks.closed_loop_benchmark import holds_benchmark_records
    from preempt_base.atomic import check_output

    check_output(out, overwrite=overwrite or holds_benchmark_records(out), kind="dir")


def check_policies(names: list[str] | None) -> list[str]:
    """The named policies, checked; without ``--policies``, the registry's default benchmark set."""
    from benchmarks.policies import POLICIES, default_benchmark_policies
    from preempt_base import InvalidInputError

    if names is None:
        return list(default_benchmark_policies())
    unknown = [n for n in names if n not in POLICIES]
    if unknown:
        raise InvalidInputError(f"--policies: unknown {unknown}; registered: {','.join(POLICIES)}")
    return names


def _parse_variant(text: str) -> tuple[str, dict[str, object]]:
    """``LABEL:KEY=VALUE,...`` -> (label, overrides); values are read as JSON when they parse."""
    import json

    from preempt_base import InvalidInputError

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
    from benchmarks.sweep import SettingsMismatchError
    from preempt_base import InvalidInputError
    from preempt_base.atomic import output_lock

    console = Console(args)
    check_sweep_folder(args.out, args.overwrite)
    from benchmarks.closed_loop_benchmark import run_closed_loop_benchmark

    args.policies = check_policies(args.policies)
    check_families(args.families)
    triggers = ("tta", "aimed") if args.trigger == "both" else (args.trigger,)
    names = {"perception_latency_s": "--perception-latency", "base_seed": "--seed",
             "emergence": "--emergence", "models_sha256": "the model file (--models)",
             "families": "--families"}
    try:
        with output_lock(args.out):
            report = run_closed_loop_benchmark(
                args.out, args.episodes, args.policies, executor=args.executor,
                address=args.address, workers=args.workers, progress=console.progress,
                plots=not args.no_plots, perception_latency_s=args.perception_latency,
                triggers=triggers, emergence=args.emergence, ablations=args.ablations,
                tune_rule=args.tune_rule, base_seed=args.seed, models_path=args.models,
                n_boot=args.bootstrap, overwrite=args.overwrite, families=args.families)
    except SettingsMismatchError as error:
        differences = []
        for text in error.differences:
            key, _, rest = text.partition(": ")
            differences.append(f"{names.get(key, key)}: {rest}")
        raise InvalidInputError(
            f"--out {error.folder} holds a sweep run with other settings ({'; '.join(differences)}); "
            "resume it with the same settings, choose another --out, or pass --overwrite to discard "
            "its records") from None
    sweep = report.sweep
    console.say(report.table_markdown)
    console.say(f"\n{sweep.n_run} episodes run, {sweep.n_skipped} already on disk")
    if sweep.n_quarantined:
        console.note(f"warning: {sweep.n_quarantined} corrupt record line(s) moved to {sweep.quarantine}; "
                     "their episodes were run again")
    for name, path in report.files.items():
        console.say(f"{name}: {path}")
    console.summary({"command": "bench closed-loop", "out": str(report.out_dir), "episodes": args.episodes,
                     "policies": args.policies, "perception_latency_s": args.perception_latency,
                     "seed": args.seed, "run": sweep.n_run, "on_disk": sweep.n_skipped,
                     "quarantined_lines": sweep.n_quarantined,
                     "files": {k: str(v) for k, v in report.files.items()}})
    return 0


def _run_timing(args: argparse.Namespace) -> int:
    from preempt_base import InvalidInputError

    console = Console(args)
    from benchmarks.closed_loop_benchmark import format_cycle_timing, time_planner_cycles

    check_policies(args.policies)
    check_families(args.families)
    if args.crowd is not None and args.families is not None:
        raise InvalidInputError("--crowd times the study scenarios: leave out --families")
    if args.crowd is not None:
        from dataclasses import asdict

        from benchmarks.crowd_timing import format_crowd_timing, time_crowded_cycles

        crowd = time_crowded_cycles(args.policies[0], args.crowd, seeds=range(args.seeds))
        console.say(format_crowd_timing(crowd))
        console.summary({"command": "bench closed-loop-timing", "crowd": asdict(crowd),
                         "median_ratio": crowd.median_ratio})
        return 0
    from benchmarks.cycle_side_by_side import busy_load, format_side_by_side, pinned, time_side_by_side

    if args.baseline is not None:
        if args.variant or args.families is not None:
            raise InvalidInputError("--baseline runs each version's defaults on the study scenarios: "
                                    "leave out --variant and --families")
        with as_flag("--baseline"):
            side = time_side_by_side(args.policies, seeds=args.seeds, baseline=args.baseline,
                                     load=args.load, rounds=args.rounds)
        console.say(format_side_by_side(side))
        from dataclasses import asdict

        console.summary({"command": "bench closed-loop-timing", **asdict(side),
                         "ratios": {p: {f: side.ratio(p, f) for f in ("median_ms", "p99_over_median")}
                                    for p in args.policies}})
        return 0
    variants = None
    if args.variant:
        with as_flag("--variant"):
            variants = {"default": {}, **dict(_parse_variant(text) for text in args.variant)}
    with busy_load(args.load) as load, pinned(load.cpu):
        timings = time_planner_cycles(args.policies, seeds=range(args.seeds), mpc_variants=variants,
                                      **({} if args.families is None else {"families": args.families}))
    console.say(format_cycle_timing(timings))
    from dataclasses import asdict

    console.summary({"command": "bench closed-loop-timing", "timings": [asdict(t) for t in timings]})
    return 0
