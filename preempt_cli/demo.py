"""`preempt demo`: the whole pipeline on the embedded defaults, in a few minutes.

simulated study -> analysis (Table 1, tests, plots) -> training (scenario models) -> a reduced
closed-loop benchmark of the four policies with the freshly trained models -> headline table.
Every figure printed is computed by this run. An existing, non-empty ``--out`` is refused
before anything runs unless ``--overwrite`` is given: the demo never deletes a user's files
without being told to.
"""

from __future__ import annotations

import argparse

from preempt_cli._common import (
    Console,
    add_json,
    add_no_plots,
    add_overwrite,
    add_progress,
    add_seed,
    positive_int,
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = sub.add_parser("demo", help="run the whole pipeline on the embedded defaults",
                            description="Simulated study -> analysis -> training -> reduced closed-loop "
                                        "benchmark, with the defaults shipped in the package.")
    parser.add_argument("--out", default="preempt_demo",
                        help="output directory (relative to the current folder)")
    parser.add_argument("--episodes", type=positive_int, default=40,
                        help="closed-loop episodes per policy (the full benchmark uses 500)")
    parser.add_argument("--drivers", type=positive_int, default=24, help="simulated drivers in the study")
    parser.add_argument("--workers", type=positive_int, default=None,
                        help="worker processes (default: all cores)")
    add_seed(parser, "the study's population and runs and of the benchmark's episodes")
    add_no_plots(parser, "the analysis plots, the benchmark plots and the GIF")
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from preempt_base.atomic import check_output, output_lock

    console = Console(args)
    out = check_output(args.out, overwrite=args.overwrite, kind="dir")
    from benchmarks.closed_loop_benchmark import run_closed_loop_benchmark
    from constraints import train_models
    from study import analyze_demonstrations, load_demonstrations, run_study, write_report

    study_dir, report_dir, bench_dir = out / "study", out / "analysis", out / "closed_loop"
    models_path = out / "models.json"
    started = time.perf_counter()
    steps: dict[str, float] = {}
    written: list[Path] = []

    def took(step: str, since: float) -> str:
        steps[step] = time.perf_counter() - since
        return f"({steps[step]:.0f} s)"

    with output_lock(out):
        # Compiled once here, so the benchmark's workers load the MPC's code from the cache
        # instead of each compiling it (and the first demo of a machine leaves it filled).
        from preempt_cli.cache import build_default_functions

        console.say(f"      compiled MPC code ready in {build_default_functions():.1f} s (kept in the "
                    "per-machine cache: `preempt cache info`)")
        console.say(f"[1/4] simulated study: {args.drivers} drivers x 8 scenarios (simulated drivers "
                    "calibrated to the paper's Table 1, not recorded people)")
        t = time.perf_counter()
        study = run_study(study_dir, n_drivers=args.drivers, seed=args.seed, progress=console.progress,
                          overwrite=args.overwrite)
        written += sorted(study_dir.iterdir())
        console.say(f"      {len(study.runs)} runs, {study.drivers_hitting_pedestrian()} of "
                    f"{len(study.drivers)} drivers hit an emerging pedestrian at least once  "
                    f"{took('study', t)}")

        console.say("[2/4] analysis")
        t = time.perf_counter()
        data = load_demonstrations(study_dir)
        analysis = analyze_demonstrations(data)
        report_files = write_report(analysis, report_dir, source_note="simulated study (preempt demo)",
                                    dataset=str(study_dir), plots=not args.no_plots)
        written += list(report_files.values())
        for group in analysis.groups:
            console.say(f"      {group.traffic:>3} {group.independent_variable:<5} "
                        f"D_thresh {group.d_thresh_m:6.2f} m")
        console.say(f"      {took('analysis', t)}")

        console.say("[3/4] training scenario models")
        t = time.perf_counter()
        models = train_models(data)
        written.append(models.save(models_path))
        console.say(f"      {len(models)} models -> {models_path}  {took('training', t)}")

        console.say(f"[4/4] closed-loop benchmark, {args.episodes} episodes per policy")
        t = time.perf_counter()
        report = run_closed_loop_benchmark(bench_dir, args.episodes, executor="local", workers=args.workers,
                                           progress=console.progress, plots=not args.no_plots,
                                           models_path=models_path, base_seed=args.seed,
                                           overwrite=args.overwrite)
        # The report names the first trigger's files twice (with and without the trigger prefix).
        written += [f for f in dict.fromkeys(report.files.values()) if f not in written]
        console.say(f"      {took('benchmark', t)}")
    console.say()
    console.say(report.table_markdown)
    console.say()
    console.say(f"Reduced sweep of {args.episodes} episodes per policy: the intervals are wide; run "
                "`preempt bench closed-loop --episodes 500` for the full benchmark.")
    console.say("files written:")
    for path in written:
        console.say(f"  {path}")
    total = time.perf_counter() - started
    console.say("time per step: " + ", ".join(f"{k} {v:.0f} s" for k, v in steps.items())
                + f"; total {total:.0f} s")
    console.summary({"command": "demo", "out": str(out), "seed": args.seed, "drivers": args.drivers,
                     "episodes": args.episodes, "step_seconds": steps, "total_seconds": total,
                     "files": [str(p) for p in written]})
    return 0
