"""`preempt bench cycle-instructions`: the planner cycle's instructions, counted by callgrind."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, comma_list, positive_int


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``cycle-instructions`` benchmark target."""
    parser = targets.add_parser(
        "cycle-instructions", help="instructions per planner cycle, counted by valgrind's callgrind "
                                   "(a figure the machine's load does not move)",
        description="Run the closed loop under valgrind --tool=callgrind and count the instructions "
                    "inside Planner.plan only, per policy, for this code and optionally an older "
                    "checkout (--baseline), with the ratios now / before. About 50 times slower than "
                    "the loop itself: a few minutes per policy and version at one seed.")
    parser.add_argument("--policies", type=comma_list(), default="learned", help="comma-separated policies")
    parser.add_argument("--families", type=comma_list(), default=None, metavar="F1,F2",
                        help="scenario families (default: the 8 study scenarios)")
    parser.add_argument("--seeds", type=positive_int, default=1, help="seeds 0..N-1 per family")
    parser.add_argument("--baseline", default=None, metavar="DIR",
                        help="also count a checkout of older code (run through PYTHONPATH)")
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from benchmarks.cycle_instructions import count_cycle_instructions, format_cycle_instructions
    from preempt_cli.bench_closed_loop import check_families, check_policies

    check_policies(args.policies)
    check_families(args.families)
    extra = {} if args.families is None else {"families": args.families}
    counts = count_cycle_instructions(args.policies, seeds=args.seeds, baseline=args.baseline, **extra)
    result = [{**asdict(c), "per_cycle": c.per_cycle} for c in counts]
    Console(args).table(format_cycle_instructions(counts), "bench cycle-instructions", result)
    return 0
