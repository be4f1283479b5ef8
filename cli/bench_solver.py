"""`preempt bench solver`: MPC cycle time per QP backend, the IPOPT NMPC, do-mpc and setup-every-cycle,
then every backend on the learned policy's captured hard QPs."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from benchmarks.solver_timing import CapturedQp


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``solver`` benchmark target."""
    parser = targets.add_parser(
        "solver", help="MPC cycle time for every QP backend, IPOPT NMPC, do-mpc and setup-every-cycle OSQP",
        description="Workload 1: every variant drives the same closed loop past a parked hazard, "
                    "cycle by cycle in lockstep. Workload 2: every QP backend solves the hardest QPs "
                    "of the learned policy's closed loop (captured now, or read with --hard-qps).")
    parser.add_argument("--horizons", type=int, nargs="+", default=[25, 50, 100, 200],
                        help="horizon lengths N to run (default: 25 50 100 200)")
    parser.add_argument("--variants", nargs="+", default=None,
                        help="variants to run (default: every available backend, the NMPC and do-mpc)")
    parser.add_argument("--steps", type=int, default=200, help="closed-loop cycles per run")
    parser.add_argument("--reference", default="piqp",
                        help="qpsolvers solver for the exact QP check ('none' to skip)")
    parser.add_argument("--hard-qps", default=None, metavar="FILE",
                        help="QP set (.npz) for workload 2 (default: capture it from the learned policy)")
    parser.add_argument("--hard-qp-count", type=int, default=20,
                        help="hardest QPs kept when capturing (default 20)")
    parser.add_argument("--capture-seeds", type=int, default=3,
                        help="seeds per study scenario when capturing (default 3)")
    parser.add_argument("--capture-hard-qps", default=None, metavar="FILE",
                        help="only capture the hardest QPs and write them to FILE (.npz)")
    parser.add_argument("--no-hard-qps", action="store_true", help="skip workload 2")
    parser.add_argument("--out", default="solver_timing_benchmark",
                        help="output directory for solver_timing.csv and solver_timing.png")
    parser.add_argument("--no-plot", action="store_true", help="skip the PNG (needs matplotlib)")
    parser.set_defaults(handler=_run)


def _hard_qps(args: argparse.Namespace, say: Callable[[str], None]) -> list[CapturedQp]:
    from dataclasses import replace

    from benchmarks.solver_timing import capture_closed_loop_qps, read_qp_set, select_hard_qps
    from planner import PlannerSettings

    if args.hard_qps is not None:
        return read_qp_set(args.hard_qps)
    say(f"capturing the learned policy's QPs (8 study scenarios x {args.capture_seeds} seeds)")
    captured = capture_closed_loop_qps(seeds=range(args.capture_seeds))
    # Hard = most iterations for OSQP alone, without the planner's cap.
    alone = replace(PlannerSettings().mpc, backend="osqp", max_iter=10_000)
    return select_hard_qps(captured, args.hard_qp_count, alone)


def _run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from benchmarks.solver_timing import (
        format_hard_qp_timing,
        format_solver_timing,
        run_hard_qp_timing,
        run_solver_timing,
        write_qp_set,
        write_solver_timing_csv,
        write_solver_timing_plot,
    )
    from planner import PlannerSettings

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    if args.capture_hard_qps is not None:
        print(f"wrote {write_qp_set(_hard_qps(args, say), args.capture_hard_qps)}")
        return 0
    reference = None if args.reference == "none" else args.reference
    rows = run_solver_timing(horizons=args.horizons, variants=args.variants, steps=args.steps,
                             reference_solver=reference, progress=say)
    print(format_solver_timing(rows))
    out = Path(args.out)
    print(f"wrote {write_solver_timing_csv(rows, out / 'solver_timing.csv')}")
    if not args.no_plot:
        print(f"wrote {write_solver_timing_plot(rows, out / 'solver_timing.png')}")
    if not args.no_hard_qps:
        qps = _hard_qps(args, say)
        settings = PlannerSettings().mpc
        say(f"{len(qps)} hard QPs: osqp, osqp-piqp, piqp")
        hard = run_hard_qp_timing(qps, ("osqp", "osqp-piqp", "piqp"), settings,
                                  reference_solver=None if reference is None else "clarabel")
        print()
        print(format_hard_qp_timing(hard, settings.max_iter))
    return 0
