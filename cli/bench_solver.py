"""`preempt bench solver`: MPC cycle time per QP backend, the IPOPT NMPC and setup-every-cycle."""

from __future__ import annotations

import argparse

from cli._common import Console, add_json, add_no_plots, add_overwrite, add_progress, comma_list, positive_int

AUTO = "auto"
"""``--reference`` value that picks the first installed exact QP solver of :data:`_PREFERRED`."""
_PREFERRED = ("piqp", "clarabel", "proxqp", "cvxopt", "quadprog")
"""Interior-point / active-set solvers that solve the QP to tight tolerance, in order of choice."""
_CROSSCHECK = 'pip install "preemptive-planner[crosscheck]"'


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``solver`` benchmark target."""
    parser = targets.add_parser(
        "solver", help="MPC cycle time for every QP backend, IPOPT NMPC and setup-every-cycle OSQP")
    parser.add_argument("--horizons", type=comma_list(positive_int), default="25,50,100,200",
                        help="comma-separated horizon lengths N")
    parser.add_argument("--variants", type=comma_list(), default=None,
                        help="comma-separated backends (default: every available backend and the NMPC)")
    parser.add_argument("--steps", type=positive_int, default=200, help="closed-loop cycles per run")
    parser.add_argument("--reference", default=AUTO,
                        help="qpsolvers solver for the exact QP check; 'auto' takes the first installed "
                             f"of {','.join(_PREFERRED)} (skipping the check, with a note, when none is), "
                             "'none' skips it")
    parser.add_argument("--out", default="solver_timing_benchmark",
                        help="output directory for solver_timing.csv and solver_timing.png")
    add_no_plots(parser, "the PNG (needs matplotlib)")
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def choose_reference(requested: str, console: Console) -> str | None:
    """The exact solver to use, following ``--reference`` (see its help)."""
    from common import InvalidInputError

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


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from common.atomic import check_output

    console = Console(args)
    out = Path(args.out)
    check_output(out, overwrite=True, kind="dir")
    targets = [out / "solver_timing.csv"] + ([] if args.no_plots else [out / "solver_timing.png"])
    for target in targets:
        check_output(target, overwrite=args.overwrite, kind="file")
    from benchmarks.solver_timing import (
        format_solver_timing,
        run_solver_timing,
        write_solver_timing_csv,
        write_solver_timing_plot,
    )

    reference = choose_reference(args.reference, console)
    rows = []
    with console.bar(len(args.horizons), "horizons", unit="N") as bar:
        for horizon in args.horizons:
            bar.set_postfix_str(f"N={horizon}")
            rows += run_solver_timing(horizons=[horizon], variants=args.variants, steps=args.steps,
                                      reference_solver=reference)
            bar.update(1)
    console.say(format_solver_timing(rows))
    written = [write_solver_timing_csv(rows, out / "solver_timing.csv")]
    if not args.no_plots:
        written.append(write_solver_timing_plot(rows, out / "solver_timing.png", steps=args.steps))
    for path in written:
        console.say(f"wrote {path}")
    from dataclasses import asdict

    console.summary({"command": "bench solver", "reference": reference, "rows": [asdict(r) for r in rows],
                     "files": [str(p) for p in written]})
    return 0
