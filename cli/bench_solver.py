"""`preempt bench solver`: MPC cycle time per QP backend, the IPOPT NMPC and setup-every-cycle."""

from __future__ import annotations

import argparse


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``solver`` benchmark target."""
    parser = targets.add_parser(
        "solver", help="MPC cycle time for every QP backend, IPOPT NMPC and setup-every-cycle OSQP")
    parser.add_argument("--horizons", type=int, nargs="+", default=[25, 50, 100, 200],
                        help="horizon lengths N to run (default: 25 50 100 200)")
    parser.add_argument("--variants", nargs="+", default=None,
                        help="backends to run (default: every available backend and the NMPC)")
    parser.add_argument("--steps", type=int, default=200, help="closed-loop cycles per run")
    parser.add_argument("--reference", default="piqp",
                        help="qpsolvers solver for the exact QP check ('none' to skip)")
    parser.add_argument("--out", default="solver_timing_benchmark",
                        help="output directory for solver_timing.csv and solver_timing.png")
    parser.add_argument("--no-plot", action="store_true", help="skip the PNG (needs matplotlib)")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from benchmarks.solver_timing import (
        format_solver_timing,
        run_solver_timing,
        write_solver_timing_csv,
        write_solver_timing_plot,
    )

    reference = None if args.reference == "none" else args.reference
    rows = run_solver_timing(horizons=args.horizons, variants=args.variants, steps=args.steps,
                             reference_solver=reference,
                             progress=lambda text: print(text, file=sys.stderr, flush=True))
    print(format_solver_timing(rows))
    out = Path(args.out)
    print(f"wrote {write_solver_timing_csv(rows, out / 'solver_timing.csv')}")
    if not args.no_plot:
        print(f"wrote {write_solver_timing_plot(rows, out / 'solver_timing.png')}")
    return 0
