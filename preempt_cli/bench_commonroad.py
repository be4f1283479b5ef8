"""`preempt bench commonroad DIR`: every CommonRoad XML in DIR with each policy, judged by CommonRoad."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, add_overwrite, add_progress, comma_list, positive_float


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``commonroad`` benchmark target."""
    parser = targets.add_parser(
        "commonroad", help="drive every CommonRoad XML of a folder with each policy; CommonRoad's verdicts",
        description="Drive every *.xml in DIR with each policy (one episode, seed 0, CommonRoad's BMW "
                    "320i as the ego) and judge it with commonroad-drivability-checker: its collision "
                    "checker (obstacles, with who drove into whom; road boundary obstacle) and its "
                    "solution checker on the written solution file (start, KS feasibility, collision, "
                    "goal). Writes OUT/commonroad.csv, OUT/commonroad.md and a solution file per episode "
                    "in OUT/solutions/, all at once when the run is complete. A file that fails gets an "
                    "error row and the others run; the exit code is then 2 (a file refused as bad "
                    "input) or 1 (an episode failed). Needs the 'commonroad' extra (commonroad-io 2024.x).")
    parser.add_argument("directory", metavar="DIR", help="folder of CommonRoad .xml files")
    parser.add_argument("--out", default="commonroad_benchmark", help="output directory")
    parser.add_argument("--policies", type=comma_list(), default=None,
                        help="comma-separated policies (default: those registered for the default "
                             "benchmark, benchmarks.policies.default_benchmark_policies())")
    parser.add_argument("--peers", type=comma_list(), default=[],
                        help="also drive each file with these planners of the field, in the peers' own "
                             "environment (reactive-planner); needs `preempt peers install`")
    parser.add_argument("--peers-venv", default=None,
                        help="the peers' environment (default: the one `preempt peers install` made, "
                             "in the user's data folder)")
    parser.add_argument("--peer-timeout", type=positive_float, default=900.0,
                        help="seconds allowed to one run of a peer or of CriMe")
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from preempt_base.atomic import check_output
    from preempt_cli.exit_codes import EXIT_FAILURE, EXIT_OK, EXIT_USAGE

    console = Console(args)
    check_output(args.out, overwrite=args.overwrite, kind="dir")  # before the heavy imports
    if args.peers:
        # The install hint before any work (exit 2); the environment module is light.
        from benchmarks.peers.environment import PEERS, require_peers

        unknown = [p for p in args.peers if p not in PEERS]
        if unknown:
            from preempt_base import InvalidInputError

            raise InvalidInputError(f"--peers: unknown {unknown}; registered: {', '.join(PEERS)}")
        require_peers(args.peers_venv)
    from benchmarks.commonroad_benchmark import run_commonroad_benchmark

    report = run_commonroad_benchmark(args.directory, args.out, args.policies, progress=console.progress,
                                      overwrite=args.overwrite, peers=args.peers, peers_venv=args.peers_venv,
                                      peer_timeout_s=args.peer_timeout)
    console.say(report.table_markdown)
    failed = report.failed
    if failed:
        console.note(f"{len(failed)} of {len(report.rows)} episodes failed (see the error column): "
                     + ", ".join(sorted({f"{r.scenario} ({r.error_kind})" for r in failed})))
    for name, path in report.files.items():
        console.say(f"{name}: {path}")
    console.summary({"command": "bench commonroad", "rows": list(report.rows), "failed": len(failed),
                     "files": {k: str(v) for k, v in report.files.items()}})
    # A file refused as bad input is a usage error (2), an episode that failed a run-time one (1).
    if any(r.error_kind == "input" for r in failed):
        return EXIT_USAGE
    return EXIT_FAILURE if failed else EXIT_OK
