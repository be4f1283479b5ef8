"""`preempt demo`: the whole pipeline on the embedded defaults, in a few minutes.

simulated study -> analysis (Table 1, tests, plots) -> training (scenario models) -> a reduced
closed-loop benchmark of the four policies with the freshly trained models -> headline table.
Every figure printed is computed by this run.
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = sub.add_parser("demo", help="run the whole pipeline on the embedded defaults",
                            description="Simulated study -> analysis -> training -> reduced closed-loop "
                                        "benchmark, with the defaults shipped in the package.")
    parser.add_argument("--out", default="preempt_demo", help="output directory (default ./preempt_demo)")
    parser.add_argument("--episodes", type=int, default=40,
                        help="closed-loop episodes per policy (default 40; the full benchmark uses 500)")
    parser.add_argument("--drivers", type=int, default=24, help="simulated drivers in the study (default 24)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    import shutil
    import time
    from pathlib import Path

    from benchmarks.closed_loop_benchmark import run_closed_loop_benchmark
    from common import InvalidInputError
    from constraints import train_models
    from scenarios import analyze_demonstrations, load_demonstrations, run_study, write_report

    if args.episodes < 1 or args.drivers < 1:
        raise InvalidInputError("--episodes and --drivers must be positive integers")
    out = Path(args.out)
    study_dir, report_dir, bench_dir = out / "study", out / "analysis", out / "closed_loop"
    models_path = out / "models.json"
    started = time.perf_counter()

    print(f"[1/4] simulated study: {args.drivers} drivers x 8 scenarios (simulated drivers calibrated "
          "to the paper's Table 1, not recorded people)")
    if study_dir.exists():
        shutil.rmtree(study_dir)
    study = run_study(study_dir, n_drivers=args.drivers, seed=0, progress=False)
    print(f"      {len(study.runs)} runs, {study.drivers_hitting_pedestrian()} of {len(study.drivers)} "
          f"drivers hit an emerging pedestrian at least once  ({time.perf_counter() - started:.0f} s)")

    print("[2/4] analysis")
    data = load_demonstrations(study_dir)
    analysis = analyze_demonstrations(data)
    report_files = write_report(analysis, report_dir, source_note="simulated study (preempt demo)",
                                dataset=str(study_dir), plots=True)
    for group in analysis.groups:
        print(f"      {group.traffic:>3} {group.independent_variable:<5} D_thresh {group.d_thresh_m:6.2f} m")
    print(f"      ({time.perf_counter() - started:.0f} s)")

    print("[3/4] training scenario models")
    models = train_models(data)
    models.save(models_path)
    print(f"      {len(models)} models -> {models_path}  ({time.perf_counter() - started:.0f} s)")

    print(f"[4/4] closed-loop benchmark, {args.episodes} episodes per policy")
    if bench_dir.exists():
        shutil.rmtree(bench_dir)
    report = run_closed_loop_benchmark(bench_dir, args.episodes, executor="local", workers=args.workers,
                                       progress=True, plots=True, models_path=models_path)
    print()
    print(report.table_markdown)
    print()
    print(f"Reduced sweep of {args.episodes} episodes per policy: the intervals are wide; run "
          "`preempt bench closed-loop --episodes 500` for the full benchmark.")
    print(f"analysis report: {report_files.get('table1.md', report_dir)}")
    print(f"benchmark summary: {report.files['summary']}")
    print(f"episode CSV: {report.files['csv']}")
    for key in ("metrics_plot", "trajectories_plot"):
        if key in report.files:
            print(f"plot: {report.files[key]}")
    if "gif" in report.files:
        print(f"GIF: {report.files['gif']}")
    print(f"done in {time.perf_counter() - started:.0f} s")
    return 0
