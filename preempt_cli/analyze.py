"""`preempt analyze`: the paper's analysis of a demonstration dataset, written as a report."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, add_no_plots, add_overwrite, add_progress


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
    add_no_plots(parser)
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from preempt_base.atomic import check_output

    console = Console(args)
    out = check_output(args.out, overwrite=args.overwrite, kind="dir")
    from study import analyze_demonstrations, load_demonstrations, write_report

    with console.bar(3, "analyze") as bar:
        bar.set_postfix_str("loading")
        data = load_demonstrations(args.dataset)
        bar.update(1)
        bar.set_postfix_str("analysing")
        analysis = analyze_demonstrations(data)
        bar.update(1)
        bar.set_postfix_str("writing the report")
        note = data.manifest.get("note") or f"{data.manifest.get('source', 'unknown')} data"
        written = write_report(analysis, out, source_note=note, dataset=str(args.dataset),
                               plots=not args.no_plots)
        bar.update(1)
    console.say(note)
    for g in analysis.groups:
        console.say(
            f"{g.traffic:>3} {g.independent_variable:<5} D_thresh {g.d_thresh_m:6.2f} m   "
            f"max curvature at {g.max_curvature_point_m:7.2f} m   ({g.n_runs} runs)"
        )
    for t in analysis.tests:
        console.say(
            f"{t.traffic:>3} {t.factor:<9} {t.dependent_variable:<8} t-test p={t.ttest_p:.2g} "
            f"Wilcoxon p={t.wilcoxon_p:.2g}"
        )
    console.say("report: " + ", ".join(str(p) for p in written.values()))
    console.summary({
        "command": "analyze", "dataset": str(args.dataset), "report": str(out),
        "files": {k: str(v) for k, v in written.items()},
        "groups": [{"traffic": g.traffic, "independent_variable": g.independent_variable,
                    "d_thresh_m": g.d_thresh_m, "max_curvature_point_m": g.max_curvature_point_m,
                    "runs": g.n_runs} for g in analysis.groups],
        "tests": [{"traffic": t.traffic, "factor": t.factor, "dependent_variable": t.dependent_variable,
                   "ttest_p": t.ttest_p, "wilcoxon_p": t.wilcoxon_p} for t in analysis.tests],
    })
    return 0
