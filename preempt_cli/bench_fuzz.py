"""`preempt bench fuzz`: mutated copies of the project's own files through every reader."""

from __future__ import annotations

import argparse

from preempt_cli._common import (
    Console,
    add_json,
    add_overwrite,
    add_progress,
    add_seed,
    comma_list,
    non_negative_int,
)


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``fuzz`` benchmark target."""
    parser = targets.add_parser(
        "fuzz",
        help="load mutated scenario, network, calibration, script, dataset and model files: each "
        "must load or raise the project's error within the time bound; crashes are kept in --out")
    parser.add_argument("--examples", type=non_negative_int, default=500,
                        help="mutated files per reader (default 500)")
    parser.add_argument("--readers", type=comma_list(), default=None,
                        help="comma-separated readers (default: all; see benchmarks.fuzz_readers)")
    parser.add_argument("--time-bound", type=float, default=10.0,
                        help="longest load of one file before it counts as a finding [s] (default 10)")
    parser.add_argument("--out", default=None,
                        help="folder for report.json and each finding's input (default: none written)")
    add_seed(parser, "the mutations")
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from preempt_base.atomic import atomic_directory, check_output
    from preempt_base.json_output import to_json
    from preempt_base.scratch import scratch_directory

    out = check_output(args.out, overwrite=args.overwrite, kind="dir") if args.out else None
    from benchmarks.fuzz_readers import available_targets, format_fuzz_report, run_fuzz

    console = Console(args)
    targets, _ = available_targets(args.readers)
    # A scratch folder a killed run does not leave behind: the next run removes it.
    with scratch_directory("preempt-fuzz-") as scratch, \
            console.bar(len(targets) * args.examples, "fuzz", unit="file") as bar:
        report = run_fuzz(scratch, args.examples, args.seed, args.readers, args.time_bound,
                          progress=bar.update)
    summary = {
        "readers": list(report.readers), "files_tried": report.files_tried, "loaded": report.loaded,
        "slowest_s": report.slowest_s, "crashes": report.crashes, "skipped": list(report.skipped),
        "findings": [{"reader": f.reader, "kind": f.kind, "error": f.error, "where": f.where,
                      "input": f"finding-{i}-{f.reader}.bin"} for i, f in enumerate(report.findings)],
        "examples": args.examples, "seed": args.seed,
    }
    if out is not None:
        with atomic_directory(out, replace=True) as tmp:
            for i, finding in enumerate(report.findings):
                (tmp / f"finding-{i}-{finding.reader}.bin").write_bytes(finding.data)
            (tmp / "report.json").write_text(to_json(summary, indent=2) + "\n", encoding="utf-8")
    console.say(format_fuzz_report(report))
    console.summary({"command": "bench fuzz", **summary, "out": str(out) if out else None})
    return 1 if report.findings else 0
