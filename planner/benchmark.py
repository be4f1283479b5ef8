"""The closed-loop benchmark: scenario families, the episode function, and the report.

Families (an episode is ``(family, variation, policy, seed)``, see :class:`planner.sweep.EpisodeSpec`):

* the 8 study scenarios (``"van-near-uni"`` ...), exactly as in the study (variation 0);
* out-of-training cases the paper shows: ``two-hazards-gap`` (two hazards in sequence whose
  boxes do not overlap), ``two-hazards-overlap`` (boxes overlapping along the road),
  ``three-hazards`` and ``bi-oncoming`` (a two-way road with a stream of oncoming cars);
* ``random``: variation ``i`` draws, from its own seed, the road type, curvature, hazard
  kinds, closeness, side, count and gaps, the speed limit and start speed, and the
  pedestrian's trigger time and walking speed;
* ``network``: variation ``i`` drives street ``i mod n`` of the default road network
  (:func:`planner.route.default_network`) with a pedestrian behind one of its hazards.

The episode's seed decides whether the pedestrian walks out (probability 0.3, as in the
study), so every policy meets identical episodes. The study scenarios keep the study's
pedestrian (walks out when the ego is 2 s away); the out-of-training cases use a later one
(1.2 s), and random and network variations draw the time from [0.6, 2.0] s. Every policy
perceives with :data:`PERCEPTION_LATENCY_S` (0.3 s) of latency.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.closed_loop import ClosedLoopSettings, run_episode
from planner.metrics import episode_metrics, format_summary_table, summarize_by_policy
from planner.policies import POLICY_NAMES, make_policy
from planner.sweep import EpisodeSpec, SweepSummary, read_records, run_sweep
from scenarios import (
    HAZARD_SIZES_M,
    STUDY_SCENARIO_NAMES,
    Hazard,
    OncomingVehicle,
    PathSegment,
    Pedestrian,
    ReferencePath,
    Road,
    ScenarioSpec,
    study_scenario,
)
from vehicle import InvalidInputError

__all__ = [
    "FAMILIES",
    "OOTD_FAMILIES",
    "PERCEPTION_LATENCY_S",
    "BenchmarkEpisodeRunner",
    "BenchmarkReport",
    "CycleTiming",
    "benchmark_episodes",
    "family_scenario",
    "format_cycle_timing",
    "run_benchmark_episode",
    "run_closed_loop_benchmark",
    "time_planner_cycles",
]

OOTD_FAMILIES = ("two-hazards-gap", "two-hazards-overlap", "three-hazards", "bi-oncoming")
"""The out-of-training families."""
FAMILIES = (*STUDY_SCENARIO_NAMES, *OOTD_FAMILIES, "random", "network")
"""Every scenario family."""

_EMERGENCE = 0.3
PERCEPTION_LATENCY_S = 0.3
"""Perception latency of the benchmark's episodes [s]: what a policy sees is 3 control periods
old (detection and tracking), so a pedestrian stepping out is reacted to as a real car would."""
_OOTD_TTA_S = 1.2
_RUN_OUT_M = 35.0
_APPROACH_M = 90.0


def _scenario(name: str, road: Road, hazards: list[Hazard], ped_hazard: int, *, tta_s: float = 2.0,
              walking_mps: float = 1.4, start_speed_mps: float = 10.0,
              oncoming: Sequence[OncomingVehicle] = (), approach_m: float = _APPROACH_M) -> ScenarioSpec:
    first = min(h.rear_s_m for h in hazards)
    last = max(h.front_s_m for h in hazards)
    start = max(first - approach_m, 0.0)
    return ScenarioSpec(
        name=name, road=road, hazards=tuple(hazards),
        pedestrians=(Pedestrian(hazard_index=ped_hazard, emergence_probability=_EMERGENCE,
                                trigger_tta_s=tta_s, walking_speed_mps=walking_mps),),
        oncoming=tuple(oncoming), ego_start_s_m=start, ego_start_speed_mps=start_speed_mps,
        end_s_m=min(last + _RUN_OUT_M, road.reference_path.length_m),
        max_duration_s=60.0,
    )


def _straight_road(traffic: str, length_m: float = 260.0, speed_limit_mps: float = 11.2) -> Road:
    return Road(ReferencePath.straight(length_m), traffic=traffic, speed_limit_mps=speed_limit_mps,
                name=f"straight-{traffic}")


def _ootd(family: str) -> ScenarioSpec:
    if family == "bi-oncoming":
        road = _straight_road("bi")
        hazard = Hazard.parked(road, 110.0, "truck", "near")
        cars = [OncomingVehicle(s_start_m=150.0 + 35.0 * k, lane=1, speed_mps=9.0) for k in range(4)]
        return _scenario(family, road, [hazard], 0, oncoming=cars, tta_s=_OOTD_TTA_S)
    road = _straight_road("uni")
    if family == "two-hazards-gap":
        hazards = [Hazard.parked(road, 110.0, "van", "near"), Hazard.parked(road, 124.0, "truck", "near")]
    elif family == "two-hazards-overlap":
        hazards = [Hazard.parked(road, 110.0, "truck", "far"), Hazard.parked(road, 116.0, "van", "near")]
    elif family == "three-hazards":
        hazards = [Hazard.parked(road, 110.0, "van", "near"), Hazard.parked(road, 122.0, "van", "far"),
                   Hazard.parked(road, 136.0, "truck", "near")]
    else:
        raise InvalidInputError(f"unknown out-of-training family {family!r}; choose one of {OOTD_FAMILIES}")
    return _scenario(family, road, hazards, len(hazards) - 1, tta_s=_OOTD_TTA_S)


def _random(variation: int) -> ScenarioSpec:
    rng = np.random.default_rng([variation, 1234])
    traffic = "bi" if rng.random() < 0.5 else "uni"
    limit = float(rng.uniform(8.5, 13.9))
    curvature = float(rng.choice([0.0, 0.0, rng.uniform(-0.008, 0.008)]))
    # Left: parked at the left curb of a one-way street (the far side from the ego's lane).
    side = "left" if traffic == "uni" and rng.random() < 0.2 else "right"
    path = ReferencePath([PathSegment(60.0, 0.0), PathSegment(60.0, curvature), PathSegment(160.0, 0.0)])
    road = Road(path, n_lanes=2, traffic=traffic, speed_limit_mps=limit, name=f"random-{variation}")
    n_hazards = int(rng.choice([1, 1, 2, 3]))
    hazards, s = [], float(rng.uniform(100.0, 120.0))
    for _ in range(n_hazards):
        kind = str(rng.choice(["van", "truck"]))
        closeness = str(rng.choice(["near", "far"]))
        if side == "right":
            hazard = Hazard.parked(road, s, kind, closeness, side)
        else:
            length, width = HAZARD_SIZES_M[kind]
            outward = (0.4 * width) if closeness == "near" else (0.3 + 0.5 * width)
            hazard = Hazard(s, road.left_edge_d_m + outward, length, width, kind, closeness, "left")  # type: ignore[arg-type]
        hazards.append(hazard)
        s = hazard.front_s_m + float(rng.uniform(0.5, 15.0)) + 0.5 * 9.0
    oncoming = ()
    if road.traffic == "bi":
        oncoming = (OncomingVehicle(s_start_m=hazards[0].s_m + float(rng.uniform(40.0, 120.0)), lane=1,
                                    speed_mps=float(rng.uniform(7.0, 11.0))),)
    return _scenario(f"random-{variation}", road, hazards, int(rng.integers(n_hazards)),
                     tta_s=float(rng.uniform(0.6, 2.0)), walking_mps=float(rng.uniform(1.0, 1.8)),
                     start_speed_mps=float(min(limit, rng.uniform(7.0, 12.0))), oncoming=oncoming)


def _network(variation: int) -> ScenarioSpec:
    from planner.route import default_network

    network = default_network()
    segments = [network.segment(i, forward) for i, street in enumerate(network.streets)
                for forward in ((True, False) if street.traffic == "bi" else (True,))]
    segments = [seg for seg in segments if any(h[1] < 0 for h in seg.hazards)]
    segment = segments[variation % len(segments)]
    road = segment.road()
    hazards = segment.hazard_objects()
    right = [i for i, h in enumerate(hazards) if h.side == "right"]
    rng = np.random.default_rng([variation, 99])
    oncoming = ()
    if road.traffic == "bi":
        oncoming = (OncomingVehicle(s_start_m=segment.length_m, lane=1, speed_mps=9.0),)
    spec = _scenario(f"network-{segment.street.name.replace(' ', '-').lower()}"
                     f"-{'fwd' if segment.forward else 'rev'}", road, hazards, int(rng.choice(right)),
                     tta_s=float(rng.uniform(0.6, 2.0)), start_speed_mps=min(10.0, road.speed_limit_mps),
                     oncoming=oncoming, approach_m=min(hazards[0].rear_s_m, _APPROACH_M))
    return spec


def family_scenario(family: str, variation: int = 0) -> ScenarioSpec:
    """The scenario of one family and variation (see the module docstring)."""
    if family in STUDY_SCENARIO_NAMES:
        return study_scenario(family, emergence_probability=_EMERGENCE)
    if family in OOTD_FAMILIES:
        return _ootd(family)
    if family == "random":
        return _random(int(variation))
    if family == "network":
        return _network(int(variation))
    raise InvalidInputError(f"unknown scenario family {family!r}; choose one of {list(FAMILIES)}")


def benchmark_episodes(n_scenarios: int = 500, policies: Sequence[str] = POLICY_NAMES,
                       base_seed: int = 0) -> list[EpisodeSpec]:
    """The benchmark sweep: ``n_scenarios`` episodes, each run by every policy.

    40 % are study scenarios (cycled, a new seed each), 20 % out-of-training, 10 % network
    streets and 30 % random variations.
    """
    if not isinstance(n_scenarios, int) or n_scenarios < 1:
        raise InvalidInputError(f"n_scenarios must be a positive integer, got {n_scenarios!r}")
    for policy in policies:
        if policy not in POLICY_NAMES:
            raise InvalidInputError(f"unknown policy {policy!r}; choose from {list(POLICY_NAMES)}")
    items: list[tuple[str, int, int]] = []
    for i in range(n_scenarios):
        seed = base_seed + i
        bucket = i % 10
        if bucket < 4:
            items.append((STUDY_SCENARIO_NAMES[(i // 10 * 4 + bucket) % 8], 0, seed))
        elif bucket < 6:
            items.append((OOTD_FAMILIES[(i // 10 * 2 + bucket - 4) % 4], 0, seed))
        elif bucket < 7:
            items.append(("network", i // 10, seed))
        else:
            items.append(("random", i, seed))
    return [EpisodeSpec(family, variation, policy, seed) for family, variation, seed in items
            for policy in policies]


_POLICY_CACHE: dict[tuple[str, str | None], Any] = {}


def _policy(name: str, models_path: str | None) -> Any:
    """One policy object per process (its MPC is built once), keyed by name and model file."""
    key = (name, models_path)
    if key not in _POLICY_CACHE:
        models = None
        if models_path is not None and name == "learned":
            from constraints import ScenarioModelSet

            models = ScenarioModelSet.load(models_path)
        _POLICY_CACHE[key] = make_policy(name, models=models)
    return _POLICY_CACHE[key]


@dataclass(frozen=True)
class BenchmarkEpisodeRunner:
    """Picklable episode function for sweeps, with the learned policy's model file."""

    models_path: str | None = None
    """Scenario-model file of the learned policy; None uses the shipped models."""
    perception_latency_s: float = PERCEPTION_LATENCY_S
    """Perception latency of every policy [s]."""

    def __call__(self, spec: EpisodeSpec) -> dict[str, Any]:
        """Run one episode and return its record."""
        return _run_episode(spec, self.models_path, self.perception_latency_s)


def run_benchmark_episode(spec: EpisodeSpec) -> dict[str, Any]:
    """Run one benchmark episode (shipped models, :data:`PERCEPTION_LATENCY_S`); return its record."""
    return _run_episode(spec, None, PERCEPTION_LATENCY_S)


def _run_episode(spec: EpisodeSpec, models_path: str | None, latency_s: float) -> dict[str, Any]:
    t0 = time.perf_counter()
    policy = _policy(spec.policy, models_path)
    scenario = family_scenario(spec.family, spec.variation)
    log = run_episode(scenario, policy, spec.seed, ClosedLoopSettings(perception_latency_s=latency_s))
    record = episode_metrics(log)
    record["scenario"] = scenario.name
    record["steps"] = log.n_steps
    record["wall_time_s"] = time.perf_counter() - t0
    return record


@dataclass(frozen=True)
class BenchmarkReport:
    """Where a benchmark run put its outputs, and its headline table."""

    out_dir: Path
    """Output directory."""
    table_markdown: str
    """The per-policy table (also in ``summary.md``)."""
    files: dict[str, Path]
    """Named output files (``records``, ``csv``, ``summary``, plots, ``gif``)."""
    sweep: SweepSummary
    """What the sweep ran."""


_CSV_SKIP = ("cycle_time_histogram",)


def write_episode_csv(records: Iterable[dict[str, Any]], path: Path) -> Path:
    """One row per episode with every scalar field of the records."""
    writer = None
    with path.open("w", newline="", encoding="utf-8") as handle:
        for record in records:
            row = {k: v for k, v in record.items() if k not in _CSV_SKIP}
            if writer is None:
                writer = csv.DictWriter(handle, fieldnames=sorted(row), extrasaction="ignore")
                writer.writeheader()
            writer.writerow(row)
    return path


def run_closed_loop_benchmark(out_dir: str | Path, n_scenarios: int = 500,
                              policies: Sequence[str] = POLICY_NAMES, *, executor: str = "local",
                              address: str | None = None, workers: int | None = None,
                              progress: bool = True, plots: bool = True,
                              gif_episode: EpisodeSpec | None = None,
                              models_path: str | Path | None = None,
                              perception_latency_s: float = PERCEPTION_LATENCY_S) -> BenchmarkReport:
    """Run (or resume) the benchmark sweep and write its table, CSV, plots and GIF.

    Parameters
    ----------
    out_dir
        Output directory; ``episodes.jsonl`` in it makes the run resumable.
    n_scenarios
        Episodes per policy.
    policies
        Policies compared.
    executor, address, workers, progress
        See :func:`planner.sweep.run_sweep`.
    plots
        Write the PNG plots and the GIF (needs matplotlib and pillow).
    gif_episode
        Episode animated in the GIF; default: the first study episode of the learned policy in
        which the pedestrian walks out.
    models_path
        Scenario models of the learned policy (a ``preempt train`` file); default: the shipped ones.
        Records of a resumed run must come from the same models.
    perception_latency_s
        Perception latency of every policy [s] (a resumed run must use the same).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    episodes = benchmark_episodes(n_scenarios, policies)
    records_path = out / "episodes.jsonl"
    runner = BenchmarkEpisodeRunner(None if models_path is None else str(models_path),
                                    float(perception_latency_s))
    sweep = run_sweep(episodes, records_path, runner, executor=executor,  # type: ignore[arg-type]
                      address=address, workers=workers, progress=progress)
    wanted = {e.key for e in episodes}
    summaries = summarize_by_policy((r for r in read_records(records_path) if r["key"] in wanted),
                                    order=POLICY_NAMES)
    table = format_summary_table(summaries)
    files = {"records": records_path,
             "csv": write_episode_csv((r for r in read_records(records_path) if r["key"] in wanted),
                                      out / "episodes.csv")}
    lines = [f"# Closed-loop benchmark: {n_scenarios} episodes per policy", "",
             f"Perception latency {perception_latency_s:g} s for every policy.", "",
             "Collision rate: pedestrian collisions per episode in which the pedestrian walked out, "
             "with the 95 % Wilson interval. Means are over episodes where the figure is defined "
             "(travel time: episodes that reached the goal). Cycle time: the whole planner call "
             "(perception input, generators, aggregation, MPC) over every cycle.", "", table, ""]
    summary_path = out / "summary.md"
    summary_path.write_text("\n".join(lines), encoding="utf-8")
    files["summary"] = summary_path
    (out / "summary.json").write_text(json.dumps({
        name: {"episodes": s.episodes, "emerged": s.emerged, "pedestrian_collisions": s.pedestrian_collisions,
               "pedestrian_collision_rate": s.pedestrian_collision_rate,
               "pedestrian_collision_interval": list(s.pedestrian_collision_interval),
               "hazard_collisions": s.hazard_collisions, "boundary_collisions": s.boundary_collisions,
               "oncoming_collisions": s.oncoming_collisions, "timeouts": s.timeouts,
               "travel_time_s": s.mean("travel_time_s"),
               "cycle_time_median_ms": s.cycle_time_ms(0.5), "cycle_time_p99_ms": s.cycle_time_ms(0.99)}
        for name, s in summaries.items()}, indent=2, allow_nan=True), encoding="utf-8")
    files["summary_json"] = out / "summary.json"
    if plots:
        from planner import plots as plotting

        files.update(plotting.benchmark_plots(records_path, wanted, out))
        chosen = gif_episode or _choose_gif_episode(records_path, wanted)
        if chosen is not None:
            files.update(plotting.episode_figures(chosen, out, perception_latency_s=perception_latency_s))
    return BenchmarkReport(out_dir=out, table_markdown=table, files=files, sweep=sweep)


def _choose_gif_episode(records_path: Path, wanted: set[str]) -> EpisodeSpec | None:
    fallback = None
    for record in read_records(records_path):
        if record["key"] not in wanted or record["policy"] != "learned":
            continue
        spec = EpisodeSpec.from_key(record["key"])
        fallback = fallback or spec
        if record.get("pedestrian_emerged") and spec.family in STUDY_SCENARIO_NAMES:
            return spec
    return fallback


@dataclass(frozen=True)
class CycleTiming:
    """Planner cycle times of one policy, measured in a single process."""

    policy: str
    """Policy name."""
    cycles: int
    """Cycles measured."""
    median_ms: float
    """Median wall time of a whole planner call [ms]."""
    p99_ms: float
    """99th percentile [ms]."""
    max_ms: float
    """Largest [ms]."""
    stage_median_ms: dict[str, float]
    """Median per stage: ``perception``, ``generators`` (with aggregation), ``mpc`` [ms]."""


def time_planner_cycles(policies: Sequence[str] = ("lane-keeping", "rule", "learned"),
                        families: Sequence[str] = STUDY_SCENARIO_NAMES, seeds: Sequence[int] = (0, 1, 2),
                        warmup_cycles: int = 20) -> list[CycleTiming]:
    """Time the planner in closed loop, in this process only (no other episodes competing).

    Every planner call of every episode (``families`` x ``seeds``) is timed, except the first
    ``warmup_cycles`` of the whole run (building the QP, first solves).
    """
    out = []
    for name in policies:
        policy = make_policy(name)
        times: list[np.ndarray] = []
        for family in families:
            for seed in seeds:
                log = run_episode(family_scenario(family), policy, seed,
                                  ClosedLoopSettings(keep_details=True))
                times.append(np.array([[r.timings_s[k] for k in ("perception", "generators", "mpc", "total")]
                                       for r in log.extra["steps"]]))
        all_times = np.concatenate(times)[warmup_cycles:] * 1e3
        total = all_times[:, 3]
        out.append(CycleTiming(
            policy=name, cycles=int(total.size), median_ms=float(np.median(total)),
            p99_ms=float(np.percentile(total, 99)), max_ms=float(total.max()),
            stage_median_ms={k: float(np.median(all_times[:, i]))
                             for i, k in enumerate(("perception", "generators", "mpc"))}))
    return out


def format_cycle_timing(timings: Sequence[CycleTiming], horizon_steps: int = 50) -> str:
    """Markdown table of :func:`time_planner_cycles`."""
    lines = [f"| policy (N = {horizon_steps}) | cycles | median [ms] | p99 [ms] | max [ms] | perception | "
             "generators + aggregation | MPC |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for t in timings:
        st = t.stage_median_ms
        lines.append(f"| {t.policy} | {t.cycles} | {t.median_ms:.3f} | {t.p99_ms:.3f} | {t.max_ms:.2f} | "
                     f"{st['perception']:.3f} | {st['generators']:.3f} | {st['mpc']:.3f} |")
    return "\n".join(lines)
