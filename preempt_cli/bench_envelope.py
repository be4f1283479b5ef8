"""`preempt bench envelope-eval`, `-loso`, `-timing`, `-invariants`: the learned-envelope benchmarks."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, add_seed, positive_int


def register(targets: argparse._SubParsersAction) -> None:
    """Add the envelope benchmark targets."""
    evaluation = targets.add_parser(
        "envelope-eval",
        help="leave-one-driver-out: share of held-out demonstrations inside the +/-1 std envelope")
    evaluation.add_argument("--data", default=None, metavar="DIR",
                            help="demonstration directory (default: simulate the default study in memory)")
    evaluation.add_argument("--k-sigma", type=float, default=1.0, help="band half-width in std")
    evaluation.add_argument("--folds", type=positive_int, default=None,
                            help="hold out only the first N drivers (default: every driver)")
    add_seed(evaluation, "the simulated study (without --data)")
    add_json(evaluation)
    evaluation.set_defaults(handler=_run_eval)
    loso = targets.add_parser(
        "envelope-loso",
        help="leave one scene out: nearest vs conditioned model against the scene's own model")
    loso.add_argument("--models", default=None, metavar="FILE",
                      help="model file of the study scenes (default: the shipped models)")
    add_json(loso)
    loso.set_defaults(handler=_run_loso)
    timing = targets.add_parser("envelope-timing", help="training time and per-call `generate` time")
    timing.add_argument("--data", default=None, metavar="DIR",
                        help="demonstration directory (default: simulate the default study in memory)")
    timing.add_argument("--calls", type=positive_int, default=2000,
                        help="timed `generate` calls per hazard count")
    add_seed(timing, "the simulated study (without --data)")
    add_json(timing)
    timing.set_defaults(handler=_run_timing)
    invariants = targets.add_parser(
        "envelope-invariants",
        help="check the combined envelope's invariants on random kerb layouts (exit 1 if any fails)",
        description="Draw N random layouts (1-8 parked vehicles at either kerb, one- and two-way "
                    "streets, the ego before, beside or between them) and check the learned "
                    "envelope: it never admits a box, beside each hazard it is at least as offset "
                    "as that hazard's own envelope, no bridge is looser than both neighbours, the "
                    "hand-overs are the paper's and the bounds are finite where a hazard is active.")
    invariants.add_argument("--examples", type=positive_int, default=20000, metavar="N",
                            help="layouts to check")
    add_seed(invariants, "the layouts")
    add_json(invariants)
    invariants.set_defaults(handler=_run_invariants)


def _dataset(data_dir: str | None, seed: int):  # type: ignore[no-untyped-def]
    if data_dir:
        from study import load_demonstrations

        return load_demonstrations(data_dir)
    import sys

    from study import run_study

    print(f"simulating the default study (24 drivers, seed {seed}) in memory ...", file=sys.stderr)
    return [run for run in run_study(None, seed=seed).runs if run.good]


def _run_eval(args: argparse.Namespace) -> int:
    from benchmarks import format_evaluation, leave_one_driver_out

    result = leave_one_driver_out(_dataset(args.data, args.seed), k_sigma=args.k_sigma, max_folds=args.folds)
    Console(args).table(format_evaluation(result), "bench envelope-eval", result)
    return 0


def _run_timing(args: argparse.Namespace) -> int:
    from benchmarks import format_envelope_timing, time_envelope_pipeline

    result = time_envelope_pipeline(_dataset(args.data, args.seed), calls=args.calls)
    Console(args).table(format_envelope_timing(result), "bench envelope-timing", result)
    return 0


def _run_invariants(args: argparse.Namespace) -> int:
    from benchmarks.envelope_invariants import check_random_layouts, format_invariant_report

    console = Console(args)
    result = check_random_layouts(args.examples, args.seed)
    console.table(format_invariant_report(result), "bench envelope-invariants", result)
    return 1 if result.failing else 0


def _run_loso(args: argparse.Namespace) -> int:
    from benchmarks.envelope_loso import format_loso, leave_one_scene_out
    from constraints import ScenarioModelSet, default_models

    models = ScenarioModelSet.load(args.models) if args.models else default_models()
    rows = leave_one_scene_out(models)
    Console(args).table(format_loso(rows), "bench envelope-loso", rows)
    return 0
