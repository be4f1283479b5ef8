"""`preempt bench solver`: MPC cycle time per QP backend, the IPOPT NMPC, do-mpc and setup-every-cycle.

Then every backend on the learned policy's captured hard QPs.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from preempt_cli._common import (
    Console,
    add_json,
    add_no_plots,
    add_overwrite,
    add_progress,
    comma_list,
    positive_int,
)

AUTO = "auto"
"""``--reference`` value that picks the first installed exact QP solver of :data:`_PREFERRED`."""
_PREFERRED = ("piqp", "clarabel", "proxqp", "cvxopt", "quadprog")
"""Interior-point / active-set solvers that solve the QP to tight tolerance, in order of choice."""
_CROSSCHECK = 'pip install "preemptive-planner[crosscheck]"'

if TYPE_CHECKING:
    from benchmarks.solver_timing import CapturedQp


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``solver`` benchmark target."""
    parser = targets.add_parser(
        "solver", help="MPC cycle time for every QP backend, IPOPT NMPC, do-mpc and setup-every-cycle OSQP",
        description="Workload 1: every variant drives the same closed loop past a parked hazard, "
                    "the variants interleaved (cycle by cycle in lockstep, or in blocks of "
                    "--block-cycles). Workload 2: every QP backend solves the hardest QPs of the "
                    "learned policy's closed loop (captured now, or read with --hard-qps).")
    parser.add_argument("--horizons", type=comma_list(positive_int), default="25,50,100,200",
                        help="comma-separated horizon lengths N")
    parser.add_argument("--variants", type=comma_list(), default=None,
                        help="comma-separated variants (default: every available backend, the NMPC and "
                             "do-mpc)")
    parser.add_argument("--steps", type=positive_int, default=200, help="closed-loop cycles per run")
    parser.add_argument("--block-cycles", type=positive_int, default=1,
                        help="consecutive cycles of one variant before the next one's turn; 1 (the "
                             "default) runs them in lockstep, where each cycle starts with the caches "
                             "full of the other variants' data")
    parser.add_argument("--reference", default=AUTO,
                        help="qpsolvers solver for the exact QP check; 'auto' takes the first installed "
                             f"of {','.join(_PREFERRED)} (skipping the check, with a note, when none is), "
                             "'none' skips it")
    parser.add_argument("--hard-qps", default=None, metavar="FILE",
                        help="QP set (.npz) for workload 2 (default: capture it from the learned policy)")
    parser.add_argument("--hard-qp-count", type=positive_int, default=20,
                        help="hardest QPs kept when capturing")
    parser.add_argument("--capture-seeds", type=positive_int, default=3,
                        help="seeds per study scenario when capturing")
    parser.add_argument("--capture-hard-qps", default=None, metavar="FILE",
                        help="only capture the hardest QPs and write them to FILE (.npz)")
    parser.add_argument("--no-hard-qps", action="store_true", help="skip workload 2")
    parser.add_argument("--out", default="solver_timing_benchmark",
                        help="output directory for solver_timing.csv and solver_timing.png")
    add_no_plots(parser, "the PNG (needs matplotlib)")
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def choose_reference(requested: str, console: Console) -> str | None:
    """The exact solver to use, following ``--reference`` (see its help)."""
    from preempt_base import InvalidInputError

    if requested == "none":
        return None
    import qpsolvers

    installed = list(qpsolvers.available_solvers)
    if requested == AUTO:
        for name in _PREFERRED:
            if name in installed:
                return name
        console.note(f"note: no exact QP solver ({','.join(_PREFERRED)}) is installed, so the exact-QP "
                     f"check is skipped ('exact cm' is nan); {_CROSSCHECK} adds PIQP and Clarabel")
        return None
    if requested not in installed:
        raise InvalidInputError(f"--reference {requested}: not installed (installed qpsolvers solvers: "
                                f"{','.join(installed)}); {_CROSSCHECK}, or use --reference auto or none")
    return requested


def _hard_qps(args: argparse.Namespace, console: Console) -> list[CapturedQp]:
    from dataclasses import replace

    from benchmarks.solver_timing import capture_closed_loop_qps, read_qp_set, select_hard_qps
    from planner import PlannerSettings

    if args.hard_qps is not None:
        return read_qp_set(args.hard_qps)
    console.note(f"capturing the learned policy's QPs (8 study scenarios x {args.capture_seeds} seeds)")
    captured = capture_closed_loop_qps(seeds=range(args.capture_seeds))
    # Hard = most iterations for OSQP alone, without the planner's cap.
    alone = replace(PlannerSettings().mpc, backend="osqp", max_iter=10_000)
    return select_hard_qps(captured, args.hard_qp_count, alone)


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from preempt_base.atomic import check_output

    console = Console(args)
    if args.capture_hard_qps is not None:
        from benchmarks.solver_timing import write_qp_set

        target = check_output(args.capture_hard_qps, overwrite=args.overwrite, kind="file")
        console.say(f"wrote {write_qp_set(_hard_qps(args, console), target)}")
        return 0
    out = Path(args.out)
    check_output(out, overwrite=True, kind="dir")
    targets = [out / "solver_timing.csv"] + ([] if args.no_plots else [out / "solver_timing.png"])
    for target in targets:
        check_output(target, overwrite=args.overwrite, kind="file")
    from benchmarks.solver_timing import (
        format_hard_qp_timing,
        format_solver_timing,
        run_hard_qp_timing,
        run_solver_timing,
        write_solver_timing_csv,
        write_solver_timing_plot,
    )
    from planner import PlannerSettings

    reference = choose_reference(args.reference, console)
    rows = []
    with console.bar(len(args.horizons), "horizons", unit="N") as bar:
        for horizon in args.horizons:
            bar.set_postfix_str(f"N={horizon}")
            # The settings the planner runs (no polishing, OSQP capped at 200 iterations with
            # PIQP behind it), so the figures are those of the default stack.
            rows += run_solver_timing(horizons=[horizon], variants=args.variants, steps=args.steps,
                                      reference_solver=reference, settings=PlannerSettings().mpc,
                                      block_cycles=args.block_cycles)
            bar.update(1)
    console.say(format_solver_timing(rows))
    written = [write_solver_timing_csv(rows, out / "solver_timing.csv")]
    if not args.no_plots:
        written.append(write_solver_timing_plot(rows, out / "solver_timing.png", steps=args.steps))
    for path in written:
        console.say(f"wrote {path}")
    hard = []
    if not args.no_hard_qps:
        qps = _hard_qps(args, console)
        settings = PlannerSettings().mpc
        console.note(f"{len(qps)} hard QPs: osqp, osqp-piqp, piqp")
        # PIQP is one of the backends timed here, so the exact solve is Clarabel's when it is there.
        import qpsolvers

        has_clarabel = "clarabel" in qpsolvers.available_solvers
        exact = "clarabel" if reference is not None and has_clarabel else reference
        hard = run_hard_qp_timing(qps, ("osqp", "osqp-piqp", "piqp"), settings, reference_solver=exact)
        console.say("")
        console.say(format_hard_qp_timing(hard, settings.max_iter))
    from dataclasses import asdict

    console.summary({"command": "bench solver", "reference": reference, "rows": [asdict(r) for r in rows],
                     "hard_qps": [asdict(r) for r in hard], "files": [str(p) for p in written]})
    return 0
