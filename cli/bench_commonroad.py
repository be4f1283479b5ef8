"""`preempt bench commonroad DIR`: every CommonRoad XML in DIR with each policy, judged by CommonRoad."""

from __future__ import annotations

import argparse


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``commonroad`` benchmark target."""
    parser = targets.add_parser(
        "commonroad", help="drive every CommonRoad XML of a folder with each policy; CommonRoad's verdicts",
        description="Drive every *.xml in DIR with each policy (one episode, seed 0, CommonRoad's BMW "
                    "320i as the ego) and judge it with commonroad-drivability-checker: its collision "
                    "checker (obstacles, road boundary obstacle) and its solution checker on the "
                    "written solution file (start, KS feasibility, collision, goal). Writes "
                    "OUT/commonroad.csv, OUT/commonroad.md and a solution file per episode in "
                    "OUT/solutions/. Needs the 'commonroad' extra (commonroad-io 2024.x).")
    parser.add_argument("directory", metavar="DIR", help="folder of CommonRoad .xml files")
    parser.add_argument("--out", default="commonroad_benchmark", help="output directory")
    parser.add_argument("--policies", default="lane-keeping,rule,learned,human",
                        help="comma-separated policies (default: all four)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from benchmarks.commonroad_benchmark import run_commonroad_benchmark

    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    report = run_commonroad_benchmark(args.directory, args.out, policies, progress=not args.no_progress)
    print(report.table_markdown)
    failed = sum(1 for r in report.rows if r.error)
    if failed:
        print(f"{failed} of {len(report.rows)} episodes failed (see the error column)")
    for name, path in report.files.items():
        print(f"{name}: {path}")
    return 0
