"""`preempt bench startup`: how long a new process takes to plan, side by side with older code."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, positive_int


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``startup`` benchmark target."""
    parser = targets.add_parser(
        "startup",
        help="import times, first Planner (cold and warm compiled-code cache), first cycle, one drive",
        description="Every figure from fresh processes: the import time of each package, the first "
                    "Planner(...) with an empty and with a filled compiled-code cache, its first cycle, "
                    "and a whole `preempt drive --scenario van-near-uni --no-plots`. With --baseline, "
                    "the same for a checkout of older code (run through PYTHONPATH), side by side.")
    parser.add_argument("--baseline", default=None,
                        help="source folder of the code to compare with (a checkout of the project)")
    parser.add_argument("--repeats", type=positive_int, default=3, help="fresh processes per figure (median)")
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from benchmarks import format_startup_timing, time_startup
    from preempt_cli._common import as_flag

    with as_flag("--baseline"):
        result = time_startup(args.baseline, repeats=args.repeats)
    Console(args).table(format_startup_timing(result), "bench startup", result)
    return 0
