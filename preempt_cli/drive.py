"""`preempt drive`: one closed-loop episode with metrics, full log, plot and GIF."""

from __future__ import annotations

import argparse
from pathlib import Path

from preempt_cli._common import (
    Console,
    add_json,
    add_no_plots,
    add_overwrite,
    add_progress,
    add_seed,
    as_flag,
    non_negative_float,
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``drive`` subcommand."""
    parser = sub.add_parser(
        "drive", help="drive one episode through a scenario and write its metrics, log, plot and GIF",
        description="Drive one closed-loop episode. SCENARIO is a study name (e.g. van-near-uni), a "
                    "benchmark family (e.g. three-hazards, random:7, network:3), a TOML/JSON "
                    "scenario file or a CommonRoad XML (then also judged by CommonRoad's checker).")
    parser.add_argument("--scenario", required=True, help="study name, family[:variation] or scenario file")
    # Checked when the command runs against the policy registry (benchmarks.policies): importing
    # it here would load CasADi for every `preempt --help`.
    parser.add_argument("--policy", default="learned",
                        help="driving policy: a name in the policy registry (benchmarks.policies); "
                             "an unknown name lists the registered ones")
    add_seed(parser, "the episode (pedestrian draw, driver)")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--format", default="csv", choices=["csv", "parquet", "mcap"],
                        help="episode log format: ego.csv + objects.csv, the same as Parquet (extra "
                             "'parquet'), or episode.mcap for Foxglove with each cycle's plan, envelope "
                             "and visible area (extra 'mcap'; docs/logs.md)")
    parser.add_argument("--input-delay", type=non_negative_float, default=0.0, help="actuator dead time [s]")
    parser.add_argument("--perception-latency", type=non_negative_float, default=0.0,
                        help="age of what the policy sees [s] (the benchmark uses 0.3)")
    parser.add_argument("--prediction", default="constant-velocity", choices=["constant-velocity", "file"],
                        help="what the policy is told of other road users' future: nothing beyond what it "
                             "sees now (it predicts constant velocity), or a CommonRoad file's own future "
                             "trajectories")
    add_no_plots(parser, "the PNG plot and the animated GIF")
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


class _Ticking:
    """A policy wrapper that advances a progress bar once per control cycle."""

    def __init__(self, policy: object, bar: object) -> None:
        self._policy = policy
        self._bar = bar

    def __getattr__(self, name: str) -> object:
        return getattr(self._policy, name)

    def reset(self, spec: object, seed: int) -> None:
        self._policy.reset(spec, seed)  # type: ignore[attr-defined]

    def act(self, ego_state: object, visible_objects: object, t_s: float) -> object:
        self._bar.update(1)  # type: ignore[attr-defined]
        return self._policy.act(ego_state, visible_objects, t_s)  # type: ignore[attr-defined]


OUTPUTS = frozenset({"metrics.json", "ego.csv", "objects.csv", "ego.parquet", "objects.parquet",
                     "episode.mcap", "episode.json", "episode.png", "episode.gif", "solution.xml"})
"""Every name `preempt drive` writes into its --out folder. --overwrite replaces the folder whole
(an earlier run's figures do not stay beside a new run without them), so a folder holding any
other name is refused instead: its files are not the command's to delete."""


def _run(args: argparse.Namespace) -> int:

    from preempt_base import OutputError
    from preempt_base.atomic import (
        atomic_directory,
        check_output,
        output_lock,
        refuse_foreign_entries,
    )

    console = Console(args)
    out = check_output(args.out, overwrite=args.overwrite, kind="dir")
    refuse_foreign_entries(out, OUTPUTS, "preempt drive")
    if args.format == "mcap":
        from benchmarks.episode_mcap import require_mcap

        require_mcap()  # the install hint now, not after the episode
    from benchmarks.closed_loop import ClosedLoopSettings, file_input_hold_s, run_episode
    from benchmarks.metrics import episode_metrics
    from benchmarks.policies import make_policy
    from scenarios import resolve_scenario
    from vehicle import VehicleParams

    spec = resolve_scenario(args.scenario)
    # A CommonRoad scenario names its ego (the loader's preset); others drive the default car.
    preset = getattr(spec, "vehicle_preset", None)
    vehicle = VehicleParams.preset(preset) if preset else VehicleParams()
    policy = make_policy(args.policy, vehicle)
    with as_flag("--input-delay / --perception-latency"):
        settings = ClosedLoopSettings(vehicle=vehicle, input_delay_s=args.input_delay,
                                      perception_latency_s=args.perception_latency,
                                      file_predictions=args.prediction == "file",
                                      input_hold_s=file_input_hold_s(spec),
                                      # The MCAP file shows every cycle's plan, envelope and view.
                                      keep_details=args.format == "mcap")
    with console.bar(None, f"drive {spec.name}", unit="cycle") as bar:
        log = run_episode(spec, _Ticking(policy, bar), args.seed, settings)  # type: ignore[arg-type]
    metrics = episode_metrics(log)
    metrics.update({"scenario": log.scenario, "policy": log.policy, "seed": log.seed,
                    "prediction": args.prediction})
    # The run is written into a new folder that replaces --out whole when complete: an
    # overwritten folder holds only this run, and an interrupted one the previous run.
    with output_lock(out), atomic_directory(out, replace=True, owned=OUTPUTS, what="preempt drive") as tmp:
        try:
            written = _write_outputs(args, console, log, spec, vehicle, metrics, tmp)
        except OutputError as error:
            # The writers saw the temporary folder; the user asked for --out.
            raise OutputError(str(error).replace(str(tmp), str(out))) from None
    files = [out / path.name for path in written]
    # A CommonRoad goal is reached at a grid time, and the run goes on after it.
    early_goal = log.outcome == "goal" and log.goal_time_s < log.times_s[-1]
    console.say(f"{log.scenario} / {log.policy} / seed {log.seed}: {log.outcome}"
                + (f" ({log.collision})" if log.collision else "")
                + (f" at {log.goal_time_s:.1f} s" if early_goal else "")
                + f" after {log.times_s[-1]:.1f} s"
                # Only the study's hidden pedestrians walk out on a trigger; replayed ones just walk.
                + (f"; pedestrian {'walked out' if log.pedestrian_emerged else 'stayed'}"
                   if spec.pedestrians else ""))
    cycle = metrics["cycle_time_median_ms"]
    if cycle == cycle:  # not NaN: a planner policy
        console.say(f"planner cycle time median {cycle:.2f} ms, p99 {metrics['cycle_time_p99_ms']:.2f} ms")
    console.say("wrote " + ", ".join(str(f) for f in files))
    scalars = {k: v for k, v in metrics.items() if not isinstance(v, list | dict)}
    console.summary({"command": "drive", **scalars,
                     "outcome": log.outcome, "collision": log.collision,
                     "files": [str(f) for f in files]})
    return 0


def _write_outputs(args: argparse.Namespace, console: Console, log: object, spec: object, vehicle: object,
                   metrics: dict, folder: Path) -> list[Path]:
    """Write the episode's files into ``folder``; returns them (the CommonRoad verdict joins the metrics)."""
    from benchmarks.episode_log import write_episode_log
    from preempt_base.atomic import atomic_write_text
    from preempt_base.json_output import to_json

    solution = None
    if getattr(spec, "source_path", "").lower().endswith(".xml"):
        from benchmarks.commonroad_check import check_episode

        solution = folder / "solution.xml"  # written and checked by check_episode
        verdict = check_episode(log, spec, vehicle, solution_path=solution)  # type: ignore[arg-type]
        metrics.update(verdict.as_metrics())
        console.say(f"CommonRoad: collision {verdict.collision}, road compliant {verdict.road_compliant}, "
                    f"KS feasible {verdict.kinematically_feasible}, goal reached {verdict.goal_reached}, "
                    f"solution valid {verdict.solution.valid}"
                    + "".join(f"; {a}" for a in verdict.attributions)
                    + "".join(f"; {e}" for e in verdict.checker_errors))
    files = [atomic_write_text(folder / "metrics.json", to_json(metrics, indent=2))]
    files += write_episode_log(log, folder, args.format, road=spec.road)  # type: ignore[arg-type, attr-defined]
    if solution is not None:
        files.append(solution)
    if not args.no_plots:
        from benchmarks.plots import animate_episode, plot_episode

        files.append(plot_episode(log, spec, folder / "episode.png"))  # type: ignore[arg-type]
        with console.bar(None, "GIF", unit="frame") as bar:

            def tick(_frame: int, n_frames: int) -> None:
                bar.total = n_frames
                bar.update(1)

            files.append(animate_episode(log, spec, folder / "episode.gif", progress=tick))  # type: ignore[arg-type]
    return files
