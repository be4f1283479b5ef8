"""`preempt drive`: one closed-loop episode with metrics, full log, plot and GIF."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``drive`` subcommand."""
    parser = sub.add_parser(
        "drive", help="drive one episode through a scenario and write its metrics, log, plot and GIF",
        description="Drive one closed-loop episode. SCENARIO is a study name (e.g. van-near-uni), a "
                    "benchmark family (e.g. three-hazards, random:7, network:3), a TOML/JSON "
                    "scenario file or a CommonRoad XML (then also judged by CommonRoad's checker).")
    parser.add_argument("--scenario", required=True, help="study name, family[:variation] or scenario file")
    from benchmarks.policies import POLICIES

    parser.add_argument("--policy", default="learned", choices=list(POLICIES),
                        help="driving policy (default: learned)")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (pedestrian draw, driver)")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--format", default="csv", choices=["csv", "parquet"], help="episode log format")
    parser.add_argument("--input-delay", type=float, default=0.0, help="actuator dead time [s]")
    parser.add_argument("--perception-latency", type=float, default=0.0,
                        help="age of what the policy sees [s] (the benchmark uses 0.3)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plot and the animated GIF")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from benchmarks.closed_loop import ClosedLoopSettings, run_episode
    from benchmarks.episode_log import write_episode_log
    from benchmarks.metrics import episode_metrics
    from benchmarks.plots import animate_episode, plot_episode
    from benchmarks.policies import make_policy
    from common import InvalidInputError
    from scenarios import resolve_scenario

    if args.seed < 0:
        raise InvalidInputError(f"--seed must be a non-negative integer, got {args.seed}")
    from vehicle import VehicleParams

    spec = resolve_scenario(args.scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # A CommonRoad scenario names its ego (the loader's preset); others drive the default car.
    preset = getattr(spec, "vehicle_preset", None)
    vehicle = VehicleParams.preset(preset) if preset else VehicleParams()
    log = run_episode(spec, make_policy(args.policy, vehicle), args.seed,  # type: ignore[arg-type]
                      ClosedLoopSettings(vehicle=vehicle, input_delay_s=args.input_delay,
                                         perception_latency_s=args.perception_latency))
    metrics = episode_metrics(log)
    metrics.update({"scenario": log.scenario, "policy": log.policy, "seed": log.seed})
    solution = None
    if getattr(spec, "source_path", "").lower().endswith(".xml"):
        from benchmarks.commonroad_check import check_episode, write_solution

        verdict = check_episode(log, spec, vehicle)  # type: ignore[arg-type]
        metrics.update(verdict.as_metrics())
        solution = write_solution(log, spec, out / "solution.xml", vehicle)  # type: ignore[arg-type]
        print(f"CommonRoad: collision {verdict.collision}, road compliant {verdict.road_compliant}, "
              f"KS feasible {verdict.kinematically_feasible}, goal reached {verdict.goal_reached}")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True), encoding="utf-8")
    files = write_episode_log(log, out, args.format)
    if solution is not None:
        files.append(solution)
    if not args.no_plots:
        files.append(plot_episode(log, spec, out / "episode.png"))
        files.append(animate_episode(log, spec, out / "episode.gif"))
    print(f"{log.scenario} / {log.policy} / seed {log.seed}: {log.outcome}"
          + (f" ({log.collision})" if log.collision else "")
          + f" after {log.times_s[-1]:.1f} s; pedestrian "
          + ("walked out" if log.pedestrian_emerged else "stayed"))
    cycle = metrics["cycle_time_median_ms"]
    if cycle == cycle:  # not NaN: a planner policy
        print(f"planner cycle time median {cycle:.2f} ms, p99 {metrics['cycle_time_p99_ms']:.2f} ms")
    print(f"wrote {out / 'metrics.json'} and " + ", ".join(str(f) for f in files))
    return 0
