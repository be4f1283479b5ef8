"""The closed-loop benchmark: the episode list, the episode function, and the report.

An episode is ``(family, variation, policy, seed)`` (:class:`benchmarks.sweep.EpisodeSpec`); the
families are :mod:`scenarios.families`. The episode's seed decides whether the pedestrian walks
out, so every policy meets identical episodes. Every policy perceives with
:data:`PERCEPTION_LATENCY_S` (0.3 s) of latency.
"""

from __future__ import annotations

import csv
import hashlib
import json
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.closed_loop import ClosedLoopSettings, run_episode
from benchmarks.metrics import episode_metrics, format_summary_table, summarize_by_policy
from benchmarks.policies import POLICIES, make_policy
from benchmarks.sweep import EpisodeSpec, SweepSummary, read_records, run_sweep, settings_path
from common import InvalidInputError
from common.atomic import atomic_open, atomic_write_text
from scenarios import OOTD_FAMILIES, STUDY_SCENARIO_NAMES, family_scenario

__all__ = [
    "PERCEPTION_LATENCY_S",
    "BenchmarkEpisodeRunner",
    "BenchmarkReport",
    "CycleTiming",
    "benchmark_episodes",
    "format_cycle_timing",
    "run_benchmark_episode",
    "run_closed_loop_benchmark",
    "time_planner_cycles",
]

PERCEPTION_LATENCY_S = 0.3
"""Perception latency of the benchmark's episodes [s]: what a policy sees is 3 control periods
old (detection and tracking), so a pedestrian stepping out is reacted to as a real car would."""


def benchmark_episodes(n_scenarios: int = 500, policies: Sequence[str] | None = None,
                       base_seed: int = 0) -> list[EpisodeSpec]:
    """The benchmark sweep: ``n_scenarios`` episodes, each run by every policy.

    40 % are study scenarios (cycled, a new seed each), 20 % out-of-training, 10 % network
    streets and 30 % random variations.
    """
    if not isinstance(n_scenarios, int) or n_scenarios < 1:
        raise InvalidInputError(f"n_scenarios must be a positive integer, got {n_scenarios!r}")
    policies = tuple(POLICIES) if policies is None else tuple(policies)
    for policy in policies:
        if policy not in POLICIES:
            raise InvalidInputError(f"unknown policy {policy!r}; choose from {list(POLICIES)}")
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
        if models_path is not None and POLICIES[name].uses_learned_models:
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
    with atomic_open(path, "w", newline="") as handle:
        for record in records:
            row = {k: v for k, v in record.items() if k not in _CSV_SKIP}
            if writer is None:
                writer = csv.DictWriter(handle, fieldnames=sorted(row), extrasaction="ignore")
                writer.writeheader()
            writer.writerow(row)
    return path


def run_closed_loop_benchmark(out_dir: str | Path, n_scenarios: int = 500,
                              policies: Sequence[str] | None = None, *, executor: str = "local",
                              address: str | None = None, workers: int | None = None,
                              progress: bool = True, plots: bool = True,
                              gif_episode: EpisodeSpec | None = None,
                              models_path: str | Path | None = None,
                              perception_latency_s: float = PERCEPTION_LATENCY_S,
                              base_seed: int = 0, overwrite: bool = False) -> BenchmarkReport:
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
        See :func:`benchmarks.sweep.run_sweep`.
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
    base_seed
        Seed of the first episode; episode ``i`` uses ``base_seed + i``.
    overwrite
        Discard the records of an earlier run in ``out_dir`` and start again. Without it, a run
        whose recorded settings (perception latency, model file contents, seed) differ is refused.
    """
    out = Path(out_dir)
    episodes = benchmark_episodes(n_scenarios, policies, base_seed=base_seed)
    records_path = out / "episodes.jsonl"
    runner = BenchmarkEpisodeRunner(None if models_path is None else str(models_path),
                                    float(perception_latency_s))
    # What the records depend on besides their keys. The model file counts by its contents, so
    # retraining into the same path is a different experiment.
    settings = {"perception_latency_s": float(perception_latency_s), "base_seed": int(base_seed),
                "models_sha256": _file_sha256(models_path) if models_path is not None else "shipped"}
    sweep = run_sweep(episodes, records_path, runner, executor=executor,  # type: ignore[arg-type]
                      address=address, workers=workers, progress=progress, settings=settings,
                      overwrite=overwrite)
    wanted = {e.key for e in episodes}
    summaries = summarize_by_policy((r for r in read_records(records_path) if r["key"] in wanted),
                                    order=tuple(POLICIES))
    table = format_summary_table(summaries)
    files = {"records": records_path, "settings": settings_path(records_path),
             "csv": write_episode_csv((r for r in read_records(records_path) if r["key"] in wanted),
                                      out / "episodes.csv")}
    lines = [f"# Closed-loop benchmark: {n_scenarios} episodes per policy", "",
             f"Perception latency {perception_latency_s:g} s for every policy.", "",
             "Collision rate: pedestrian collisions per episode in which the pedestrian walked out, "
             "with the 95 % Wilson interval. Means are over episodes where the figure is defined "
             "(travel time: episodes that reached the goal). Cycle time: the whole planner call "
             "(perception input, generators, aggregation, MPC) over every cycle.", "", table, ""]
    summary_path = out / "summary.md"
    atomic_write_text(summary_path, "\n".join(lines))
    files["summary"] = summary_path
    atomic_write_text(out / "summary.json", json.dumps({
        name: {"episodes": s.episodes, "emerged": s.emerged, "pedestrian_collisions": s.pedestrian_collisions,
               "pedestrian_collision_rate": s.pedestrian_collision_rate,
               "pedestrian_collision_interval": list(s.pedestrian_collision_interval),
               "hazard_collisions": s.hazard_collisions, "boundary_collisions": s.boundary_collisions,
               "oncoming_collisions": s.oncoming_collisions, "timeouts": s.timeouts,
               "travel_time_s": s.mean("travel_time_s"),
               "cycle_time_median_ms": s.cycle_time_ms(0.5), "cycle_time_p99_ms": s.cycle_time_ms(0.99)}
        for name, s in summaries.items()}, indent=2, allow_nan=True))
    files["summary_json"] = out / "summary.json"
    if plots:
        from benchmarks import plots as plotting

        files.update(plotting.benchmark_plots(
            records_path, wanted, out, title=f"Closed-loop benchmark: {n_scenarios} episodes per policy, "
                                             f"perception latency {perception_latency_s:g} s"))
        chosen = gif_episode or _choose_gif_episode(records_path, wanted)
        if chosen is not None:
            files.update(plotting.episode_figures(chosen, out, perception_latency_s=perception_latency_s))
    return BenchmarkReport(out_dir=out, table_markdown=table, files=files, sweep=sweep)


def _file_sha256(path: str | Path) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as error:
        raise InvalidInputError(f"cannot read the model file {path}: {error.strerror or error}") from None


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
