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
from collections.abc import Iterable, Mapping, Sequence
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
from constraints import LEARNED_HAZARDS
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
    """Planner cycle times of one policy (and MPC variant), measured in a single process."""

    policy: str
    """Policy name, with the MPC variant's label in brackets when one was given."""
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
    solver_median_ms: float = float("nan")
    """Median time of the QP solver itself per cycle (handing over the values and solving) [ms]."""
    overhead: float = float("nan")
    """Median cycle / median solver time: how much of the cycle is not the solver's."""
    mpc_outside_solver_share: float = float("nan")
    """Median share of the MPC step (``mpc`` stage) spent outside the solver's update and solve."""
    iterations_p99: float = float("nan")
    """99th percentile of the QP iterations per cycle."""
    qps_over_1000_iterations: int = 0
    """Cycles whose QPs took 1,000 iterations or more."""
    fallbacks: int = 0
    """Cycles that returned the fallback plan."""
    handovers: int = 0
    """Cycles whose QP was handed from OSQP to PIQP (``osqp-piqp`` backend)."""
    episodes: int = 0
    """Episodes run."""
    emergency_episodes: int = 0
    """Episodes in which the emergency generator applied (a pedestrian stepped out)."""
    body_outside_median_cm: float = float("nan")
    """Median over the episodes without an emergency of the largest distance by which the body
    (next sampled state) left the envelope the MPC was given [cm]."""
    body_outside_p99_cm: float = float("nan")
    """99th percentile of the same [cm]."""
    learned_outside_median_cm: float = float("nan")
    """As :attr:`body_outside_median_cm`, against the learned envelope alone [cm] (NaN without one)."""
    learned_outside_p99_cm: float = float("nan")
    """99th percentile of the same [cm]."""
    min_clearance_cm: float = float("nan")
    """Smallest body-to-hazard distance over the episodes without an emergency [cm]."""
    min_clearance_all_cm: float = float("nan")
    """Smallest body-to-hazard distance over all episodes [cm]."""


def _episode_figures(spec: Any, log: Any, params: Any) -> dict[str, Any]:
    """Per-episode figures of a planner episode run with ``keep_details``."""
    import shapely

    from planner.mpc import envelope_violation
    from scenarios import World, ego_footprint

    steps = log.extra["steps"]
    emergency = any(r.envelopes.get("emergency") is not None for r in steps)
    aggregate, learned = [0.0], [np.nan]
    for k, r in enumerate(steps[:-1] if len(steps) == len(log.ego_frenet) else steps):
        if k + 1 >= len(log.ego_frenet):
            break
        after = log.ego_frenet[k + 1][None]
        aggregate.append(float(envelope_violation(after, r.aggregate, params)[0][0]))
        envelope = r.envelopes.get(LEARNED_HAZARDS)
        if envelope is not None:
            learned.append(float(envelope_violation(after, envelope, params)[0][0]))
    polygons = World(spec, seed=0, vehicle_params=params).hazard_polygons
    clearance = min((float(shapely.distance(ego_footprint(state, params), polygon))
                     for state in log.ego_states for polygon in polygons), default=np.nan)
    return {"emergency": emergency, "aggregate": max(aggregate), "learned": np.nanmax(learned)
            if np.isfinite(learned).any() else np.nan, "clearance": clearance}


def time_planner_cycles(policies: Sequence[str] = ("lane-keeping", "rule", "learned"),
                        families: Sequence[str] = STUDY_SCENARIO_NAMES, seeds: Sequence[int] = (0, 1, 2),
                        warmup_cycles: int = 20,
                        mpc_variants: Mapping[str, Mapping[str, Any]] | None = None) -> list[CycleTiming]:
    """Time the planner in closed loop, in this process only (no other episodes competing).

    Every planner call of every episode (``families`` x ``seeds``) is timed, except the first
    ``warmup_cycles`` of each policy (building the QP, first solves). The policies (and MPC
    variants) run interleaved, episode by episode, so a busy machine slows all of them alike.

    Parameters
    ----------
    policies
        Registered planner policies.
    families, seeds
        The episodes.
    warmup_cycles
        Cycles left out at the start of each policy's run.
    mpc_variants
        Optional ``label -> MpcSettings overrides`` (e.g. ``{"osqp": {"backend": "osqp",
        "max_iter": 4000}}``): each policy runs once per variant; None runs the defaults.
    """
    from dataclasses import replace as _replace

    from benchmarks.policies import PlannerPolicy

    variants = dict(mpc_variants) if mpc_variants else {"": {}}
    runners: list[tuple[str, Any]] = []
    for name in policies:
        for label, overrides in variants.items():
            policy = make_policy(name)
            if not isinstance(policy, PlannerPolicy):
                raise InvalidInputError(f"policy {name!r} has no planner to time")
            if overrides:
                base = policy.settings
                policy.settings = _replace(base, mpc=_replace(base.mpc, **overrides))
            runners.append((f"{name} [{label}]" if label else name, policy))
    records: dict[str, list[dict[str, Any]]] = {label: [] for label, _ in runners}
    for family in families:
        spec = family_scenario(family)
        for seed in seeds:
            for label, policy in runners:
                log = run_episode(spec, policy, seed, ClosedLoopSettings(keep_details=True))
                steps = log.extra["steps"]
                record = _episode_figures(spec, log, policy.params)
                stages = ("perception", "generators", "mpc", "total")
                record["times"] = np.array([[r.timings_s[k] for k in stages]
                                            + [r.plan.solve_time_s + r.plan.update_time_s]
                                            for r in steps])
                record["iterations"] = np.array([r.plan.iterations for r in steps])
                record["fallbacks"] = int(sum(r.plan.fallback for r in steps))
                record["handovers"] = int(sum(r.plan.detail == "piqp" for r in steps))
                records[label].append(record)
    out = []
    for label, _ in runners:
        mine = records[label]
        all_times = np.concatenate([r["times"] for r in mine])[warmup_cycles:] * 1e3
        total, solver, mpc = all_times[:, 3], all_times[:, 4], all_times[:, 2]
        iterations = np.concatenate([r["iterations"] for r in mine])
        calm = [r for r in mine if not r["emergency"]]

        def pick(key: str, q: float, rows: list[dict[str, Any]] = calm) -> float:
            values = np.array([r[key] for r in rows], float)
            values = values[np.isfinite(values)]
            return float(np.percentile(values, q)) if values.size else float("nan")

        out.append(CycleTiming(
            policy=label, cycles=int(total.size), median_ms=float(np.median(total)),
            p99_ms=float(np.percentile(total, 99)), max_ms=float(total.max()),
            stage_median_ms={k: float(np.median(all_times[:, i]))
                             for i, k in enumerate(("perception", "generators", "mpc"))},
            solver_median_ms=float(np.median(solver)),
            overhead=float(np.median(total) / max(float(np.median(solver)), 1e-12)),
            mpc_outside_solver_share=float(np.median((mpc - solver) / np.maximum(mpc, 1e-12))),
            iterations_p99=float(np.percentile(iterations, 99)),
            qps_over_1000_iterations=int((iterations >= 1000).sum()),
            fallbacks=sum(r["fallbacks"] for r in mine), handovers=sum(r["handovers"] for r in mine),
            episodes=len(mine), emergency_episodes=len(mine) - len(calm),
            body_outside_median_cm=100.0 * pick("aggregate", 50),
            body_outside_p99_cm=100.0 * pick("aggregate", 99),
            learned_outside_median_cm=100.0 * pick("learned", 50),
            learned_outside_p99_cm=100.0 * pick("learned", 99),
            min_clearance_cm=100.0 * pick("clearance", 0),
            min_clearance_all_cm=100.0 * pick("clearance", 0, mine)))
    return out


def format_cycle_timing(timings: Sequence[CycleTiming], horizon_steps: int = 50) -> str:
    """Markdown tables of :func:`time_planner_cycles`: times, then solver and envelope figures."""
    lines = [f"| policy (N = {horizon_steps}) | cycles | median [ms] | p99 [ms] | p99/median | "
             "max [ms] | perception | generators + aggregation | MPC | solver | overhead "
             "(cycle/solver) | MPC outside solver |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for t in timings:
        st = t.stage_median_ms
        lines.append(f"| {t.policy} | {t.cycles} | {t.median_ms:.3f} | {t.p99_ms:.3f} | "
                     f"{t.p99_ms / t.median_ms:.2f} | {t.max_ms:.2f} | "
                     f"{st['perception']:.3f} | {st['generators']:.3f} | {st['mpc']:.3f} | "
                     f"{t.solver_median_ms:.3f} | {t.overhead:.2f} | "
                     f"{100 * t.mpc_outside_solver_share:.0f} % |")
    lines += ["", "| policy | iterations p99 | QPs >= 1000 it | fallbacks | PIQP hand-overs | episodes "
              "(emergency) | body outside envelope median / p99 [cm] | outside learned median / p99 [cm] | "
              "min hazard clearance [cm] (all) |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for t in timings:
        lines.append(f"| {t.policy} | {t.iterations_p99:.0f} | {t.qps_over_1000_iterations} | "
                     f"{t.fallbacks} | {t.handovers} | {t.episodes} ({t.emergency_episodes}) | "
                     f"{t.body_outside_median_cm:.2f} / {t.body_outside_p99_cm:.2f} | "
                     f"{t.learned_outside_median_cm:.2f} / {t.learned_outside_p99_cm:.2f} | "
                     f"{t.min_clearance_cm:.1f} ({t.min_clearance_all_cm:.1f}) |")
    lines.append("\nEnvelope figures over the episodes without an emergency manoeuvre; times are wall "
                 "clock on a possibly shared machine: compare rows, not absolute values.")
    return "\n".join(lines)
