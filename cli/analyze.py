"""`preempt analyze`: the paper's analysis of a demonstration dataset, written as a report."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``analyze`` subcommand."""
    parser = sub.add_parser(
        "analyze",
        help="analyse a demonstration dataset the way the paper does (Table 1, tests, plots)",
        description="Non-collision runs, hazard-centric frame, 0.5 m bins after D_thresh, paired t-test "
        "and Wilcoxon per user; writes table1.md/.csv, tests.csv and PNG plots.",
    )
    parser.add_argument("dataset", help="dataset directory written by `preempt study` or an import")
    parser.add_argument("--out", required=True, help="report directory")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from scenarios import analyze_demonstrations, load_demonstrations, write_report

    data = load_demonstrations(args.dataset)
    analysis = analyze_demonstrations(data)
    note = data.manifest.get("note") or f"{data.manifest.get('source', 'unknown')} data"
    written = write_report(
        analysis, args.out, source_note=note, dataset=str(args.dataset), plots=not args.no_plots
    )
    print(note)
    for g in analysis.groups:
        print(
            f"{g.traffic:>3} {g.independent_variable:<5} D_thresh {g.d_thresh_m:6.2f} m   "
            f"max curvature at {g.max_curvature_point_m:7.2f} m   ({g.n_runs} runs)"
        )
    for t in analysis.tests:
        print(
            f"{t.traffic:>3} {t.factor:<9} {t.dependent_variable:<8} t-test p={t.ttest_p:.2g} "
            f"Wilcoxon p={t.wilcoxon_p:.2g}"
        )
    print("report: " + ", ".join(str(p) for p in written.values()))
    return 0
