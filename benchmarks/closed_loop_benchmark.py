"""The closed-loop benchmark: the episode list, the episode function, and the report.

An episode is ``(family, variation, policy, seed)`` (:class:`benchmarks.sweep.EpisodeSpec`); the
families are :mod:`scenarios.families`. The episode's seed jitters the scene
(:func:`scenarios.jitter_scenario`) and decides whether the pedestrian walks out, so every
policy meets identical episodes and no two episodes are the same scene. Planner policies
perceive with :data:`PERCEPTION_LATENCY_S` (0.3 s) of latency; the simulated human gets the
world as it is, as its reaction time already covers perception (it would count twice).

A run covers one or both pedestrian triggers (``tta``: a fixed time to arrival; ``aimed``: at
the car's footprint), each in its own sub-directory, and writes per trigger: the policies'
collision and near-miss rates, paired comparisons (McNemar, cluster-bootstrap ratio,
:mod:`benchmarks.statistics`), the ablation rows, the tuned rule's Pareto front and the
minimum-distance distributions.
"""

from __future__ import annotations

import csv
import dataclasses
import gc
import hashlib
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.closed_loop import ClosedLoopSettings, Policy, run_episode
from benchmarks.metrics import episode_metrics, format_summary_table, summarize_by_policy
from benchmarks.policies import (
    ABLATION_POLICIES,
    CLEARANCE_ABLATION_M,
    POLICIES,
    RULE_GRID,
    default_benchmark_policies,
    headline_pairs,
    make_policy,
    rule_grid_policy,
)
from benchmarks.statistics import (
    EVENTS,
    PairedComparison,
    compare_policies,
    format_comparisons,
    format_rates,
    policy_rates,
)
from benchmarks.sweep import EpisodeSpec, SweepSummary, read_records, run_sweep, settings_path
from constraints import LEARNED_HAZARDS
from preempt_base import InvalidInputError
from preempt_base.atomic import atomic_open, atomic_write_text
from preempt_base.json_output import JsonObject, to_json
from preempt_base.validation import require_range
from scenarios import OOTD_FAMILIES, PEDESTRIAN_TRIGGERS, STUDY_SCENARIO_NAMES, ScenarioSpec, family_scenario
from scenarios.families import FAMILIES
from vehicle import VehicleParams

__all__ = [
    "EPISODE_RECORDS",
    "PERCEPTION_LATENCY_S",
    "TUNING_RECORDS",
    "BenchmarkEpisodeRunner",
    "BenchmarkReport",
    "CycleTiming",
    "ParetoPoint",
    "benchmark_episodes",
    "clearance_models",
    "episode_figures",
    "episode_latency_s",
    "episode_scenario",
    "format_cycle_timing",
    "holds_benchmark_records",
    "rule_pareto",
    "run_benchmark_episode",
    "run_closed_loop_benchmark",
    "time_planner_cycles",
    "write_episode_csv",
]

PERCEPTION_LATENCY_S = 0.3
"""Perception latency of the benchmark's planner policies [s]: what a policy sees is 3 control
periods old (detection and tracking), so a pedestrian stepping out is reacted to as a real car
would."""

TUNING_SEED_OFFSET = 1_000_000
"""The rule is tuned on episodes with seeds from here on, disjoint from the benchmark's."""


def benchmark_episodes(n_scenarios: int = 500, policies: Sequence[str] | None = None,
                       base_seed: int = 0, families: Sequence[str] | None = None) -> list[EpisodeSpec]:
    """The benchmark sweep: ``n_scenarios`` episodes, each run by every policy.

    40 % are study scenarios (cycled, a new seed each), 20 % out-of-training, 10 % network
    streets and 30 % random variations; the seed of episode ``i`` is ``base_seed + i``. Given
    ``families``, episode ``i`` is variation ``i // len(families)`` of family
    ``families[i % len(families)]`` instead (e.g. ``["parked-row"]``).

    Parameters
    ----------
    n_scenarios
        Number of episodes (each run by every policy).
    policies
        Policy names; every registered policy when None.
    base_seed
        Seed of the first episode.
    families
        Scenario families to draw from instead of the default mix.
    """
    if not isinstance(n_scenarios, int) or n_scenarios < 1:
        raise InvalidInputError(f"n_scenarios must be a positive integer, got {n_scenarios!r}")
    if not isinstance(base_seed, int) or base_seed < 0:
        raise InvalidInputError(f"base_seed must be a non-negative integer, got {base_seed!r}")
    policies = tuple(POLICIES) if policies is None else tuple(policies)
    for policy in policies:
        if policy not in POLICIES:
            raise InvalidInputError(f"unknown policy {policy!r}; choose from {list(POLICIES)}")
    items: list[tuple[str, int, int]] = []
    if families is not None:
        families = list(families)
        if not families:
            raise InvalidInputError("families must name at least one scenario family")
        for family in families:
            FAMILIES.lookup(family)  # an unknown name is reported with the known ones
        items = [(families[i % len(families)], i // len(families), base_seed + i) for i in range(n_scenarios)]
        return [EpisodeSpec(family, variation, policy, seed) for family, variation, seed in items
                for policy in policies]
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


_POLICY_CACHE: dict[tuple[str, str | None], Policy] = {}


def _policy(name: str, models_path: str | None) -> Policy:
    """One policy object per process (its MPC is built once), keyed by name and model file."""
    key = (name, models_path)
    if key not in _POLICY_CACHE:
        models = None
        if models_path is not None and POLICIES[name].uses_learned_models:
            from constraints import ScenarioModelSet

            models = ScenarioModelSet.load(models_path)
        _POLICY_CACHE[key] = make_policy(name, models=models)
    return _POLICY_CACHE[key]


def episode_latency_s(policy: Policy, latency_s: float) -> float:
    """Perception latency to simulate for ``policy``.

    None for one whose own reaction time already includes perception (``includes_perception_latency``, the
    simulated human).
    """
    return 0.0 if getattr(policy, "includes_perception_latency", False) else float(latency_s)


@dataclass(frozen=True)
class BenchmarkEpisodeRunner:
    """Picklable episode function for sweeps: model files, latency, trigger, emergence, jitter."""

    models_path: str | None = None
    """Scenario-model file of the learned policies; None uses the shipped models."""
    perception_latency_s: float = PERCEPTION_LATENCY_S
    """Perception latency of the planner policies [s] (the human has its own reaction time)."""
    trigger: str = "tta"
    """Pedestrian trigger of every episode: ``"tta"`` or ``"aimed"``."""
    emergence: float | None = None
    """Probability that the pedestrian walks out; None keeps the families' 0.3."""
    jitter: bool = True
    """Jitter every scene from the episode's seed."""
    policy_models: tuple[tuple[str, str], ...] = ()
    """``(policy, model file)`` pairs overriding ``models_path`` (the clearance ablation)."""

    def __post_init__(self) -> None:
        require_range("perception_latency_s", self.perception_latency_s, 0.0, 5.0, low_inclusive=True,
                      unit="s")
        if self.trigger not in PEDESTRIAN_TRIGGERS:
            raise InvalidInputError(f"trigger must be one of {list(PEDESTRIAN_TRIGGERS)}, "
                                    f"got {self.trigger!r}")
        if self.emergence is not None:
            require_range("emergence", self.emergence, 0.0, 1.0, low_inclusive=True)

    def __call__(self, spec: EpisodeSpec) -> JsonObject:
        """Run one episode and return its record."""
        models = dict(self.policy_models).get(spec.policy, self.models_path)
        return _run_episode(spec, models, self)


def run_benchmark_episode(spec: EpisodeSpec) -> JsonObject:
    """Run one benchmark episode (shipped models, defaults of :class:`BenchmarkEpisodeRunner`).

    Parameters
    ----------
    spec
        The episode (scene, seed and policy).
    """
    return _run_episode(spec, None, BenchmarkEpisodeRunner())


def episode_scenario(spec: EpisodeSpec, runner: BenchmarkEpisodeRunner) -> ScenarioSpec:
    """The (jittered) scene of an episode under a runner's trigger and emergence."""
    return family_scenario(spec.family, spec.variation, seed=spec.seed if runner.jitter else None,
                           emergence=runner.emergence, trigger=runner.trigger)


def _run_episode(spec: EpisodeSpec, models_path: str | None,
                 runner: BenchmarkEpisodeRunner) -> JsonObject:
    t0 = time.perf_counter()
    policy = _policy(spec.policy, models_path)
    scenario = episode_scenario(spec, runner)
    latency = episode_latency_s(policy, runner.perception_latency_s)
    log = run_episode(scenario, policy, spec.seed, ClosedLoopSettings(perception_latency_s=latency))
    record = episode_metrics(log)
    record["scenario"] = scenario.name
    record["trigger"] = runner.trigger
    record["perception_latency_s"] = latency
    record["steps"] = log.n_steps
    record["wall_time_s"] = time.perf_counter() - t0
    return record


@dataclass(frozen=True)
class BenchmarkReport:
    """Where a benchmark run put its outputs, and its headline tables."""

    out_dir: Path
    """Output directory."""
    table_markdown: str
    """The report (also in ``summary.md``)."""
    files: dict[str, Path]
    """Named output files (``records``, ``csv``, ``summary``, plots, ``gif``), per trigger
    prefixed ``<trigger>/``; the first trigger's also without the prefix."""
    sweep: SweepSummary
    """What the last sweep ran."""
    comparisons: dict[str, list[PairedComparison]] = dataclasses.field(default_factory=dict)
    """Paired comparisons per trigger."""


_CSV_SKIP = ("cycle_time_histogram",)


EPISODE_RECORDS = "episodes.jsonl"
"""Records of one trigger's episodes, in ``OUT/<trigger>/``."""
TUNING_RECORDS = "rule_tuning.jsonl"
"""Records of one trigger's rule-tuning episodes, in ``OUT/<trigger>/``."""


def holds_benchmark_records(out_dir: str | Path) -> bool:
    """Whether ``out_dir`` holds records (or recorded settings) of a benchmark run to resume.

    Parameters
    ----------
    out_dir
        A benchmark's output folder.
    """
    folder = Path(out_dir)
    return any((folder / trigger / name).exists() or settings_path(folder / trigger / name).exists()
               for trigger in PEDESTRIAN_TRIGGERS for name in (EPISODE_RECORDS, TUNING_RECORDS))


def write_episode_csv(records: Iterable[JsonObject], path: Path) -> Path:
    """One row per episode with every scalar field of the records (written atomically)."""
    writer = None
    with atomic_open(path, "w", newline="") as handle:
        for record in records:
            row = {k: v for k, v in record.items() if k not in _CSV_SKIP}
            if writer is None:
                writer = csv.DictWriter(handle, fieldnames=sorted(row), extrasaction="ignore")
                writer.writeheader()
            writer.writerow(row)
    return path


def _file_sha256(path: str | Path) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as error:
        raise InvalidInputError(f"cannot read the model file {path}: {error.strerror or error}") from None


def clearance_models(out_dir: str | Path, clearances: Sequence[float] = CLEARANCE_ABLATION_M,
                     n_drivers: int = 24, seed: int = 0) -> dict[str, Path]:
    """Re-run the default study once per driver-clearance assumption and train models on it.

    The population's ``clearance_uni_m`` mean is set to each value and ``clearance_bi_m`` to
    0.8 of it (the default population's ratio); everything else is the default study. Returns
    ``{"learned-clearance-C": model file}``; files already there are reused (resumable).
    """
    from constraints import TrainingSettings, train_models
    from study import default_population_config, load_demonstrations, run_study

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = default_population_config()
    files: dict[str, Path] = {}
    for c in clearances:
        require_range("clearance", c, 0.0, 10.0, unit="m")
        path = out / f"models-clearance-{c:g}.json"
        files[f"learned-clearance-{c:g}"] = path
        if path.exists():
            continue
        params = dict(base.parameters)
        for name, value in (("clearance_uni_m", c), ("clearance_bi_m", 0.8 * c)):
            dist = params[name]
            params[name] = dataclasses.replace(dist, mean=value, min=min(dist.min, value),
                                               max=max(dist.max, value))
        config = dataclasses.replace(base, name=f"{base.name}-clearance-{c:g}", parameters=params)
        study = out / f"study-clearance-{c:g}"
        run_study(study, n_drivers=n_drivers, seed=seed, config=config, overwrite=True)
        models = train_models(load_demonstrations(study), TrainingSettings())
        models.save(path)
    return files


@dataclass(frozen=True)
class ParetoPoint:
    """One parameter point of the rule on the tuning episodes."""

    policy: str
    """Policy name (``rule-gNN``)."""
    label: str
    """Its parameters in words."""
    collision_rate: float
    """Pedestrian collisions per emerged pedestrian."""
    near_miss_rate: float
    """Collisions or near misses per emerged pedestrian."""
    travel_time_s: float
    """Mean travel time to the goal [s]."""
    on_front: bool
    """No other point has both a lower-or-equal collision rate and travel time (one lower)."""


def _rule_label(index: int) -> str:
    s = RULE_GRID[index]
    walk = f"walk {s.walking_speed_mps:g} m/s" if s.walking_speed_mps > 0 else "no walk credit"
    return f"a {s.decel_mps2:g} m/s^2, t_r {s.reaction_time_s:g} s, {walk}"


def rule_pareto(records: Iterable[JsonObject]) -> tuple[list[ParetoPoint], str]:
    """The rule grid's collision-rate vs travel-time points, the front, and the best point.

    The best point (the benchmark's rule baseline) has the lowest collision rate, ties broken
    by the lower near-miss rate, then the lower travel time.
    """
    grid = {rule_grid_policy(i): i for i in range(len(RULE_GRID))}
    rates = policy_rates(r for r in records if r["policy"] in grid)
    if not rates:
        raise InvalidInputError("no rule-grid records to build the Pareto front from")
    raw = [(name, r.rate("collision"), r.rate("near_miss"), r.travel_time_s) for name, r in rates.items()]
    points = []
    for name, c, nm, t in raw:
        dominated = any((c2 <= c and t2 <= t) and (c2 < c or t2 < t) for _n, c2, _m, t2 in raw)
        points.append(ParetoPoint(name, _rule_label(grid[name]), c, nm, t, not dominated))
    best = min(points, key=lambda p: (np.nan_to_num(p.collision_rate, nan=9.0),
                                      np.nan_to_num(p.near_miss_rate, nan=9.0),
                                      np.nan_to_num(p.travel_time_s, nan=1e9)))
    return sorted(points, key=lambda p: p.travel_time_s), best.policy


def _format_pareto(points: Sequence[ParetoPoint], best: str) -> str:
    lines = ["| point | parameters | collision rate | collision or near miss | travel time [s] | on front |",
             "|---|---|---:|---:|---:|---|"]
    for p in points:
        mark = " (best: the baseline)" if p.policy == best else ""
        lines.append(f"| {p.policy}{mark} | {p.label} | {p.collision_rate:.3f} | {p.near_miss_rate:.3f} | "
                     f"{p.travel_time_s:.2f} | {'yes' if p.on_front else ''} |")
    return "\n".join(lines)




def run_closed_loop_benchmark(out_dir: str | Path, n_scenarios: int = 500,
                              policies: Sequence[str] | None = None, *, executor: str = "local",
                              address: str | None = None, workers: int | None = None,
                              progress: bool = True, plots: bool = True,
                              gif_episode: EpisodeSpec | None = None,
                              models_path: str | Path | None = None,
                              perception_latency_s: float = PERCEPTION_LATENCY_S,
                              triggers: Sequence[str] = ("tta",), emergence: float | None = None,
                              ablations: bool = False, tune_rule: int = 0, base_seed: int = 0,
                              n_boot: int = 4000, overwrite: bool = False,
                              families: Sequence[str] | None = None) -> BenchmarkReport:
    """Run (or resume) the benchmark and write its report, CSV, plots and GIF.

    Parameters
    ----------
    out_dir
        Output directory; per trigger a sub-directory whose ``episodes.jsonl`` makes the run
        resumable.
    n_scenarios
        Episodes per policy and trigger.
    policies
        Policies compared (default: lane-keeping, rule, learned, human).
    executor, address, workers, progress
        See :func:`benchmarks.sweep.run_sweep`.
    plots
        Write the PNG plots and the GIF (needs matplotlib and pillow).
    gif_episode
        Episode animated in the GIF; default: the first study episode of the learned policy in
        which the pedestrian walks out.
    models_path
        Scenario models of the learned policies (a ``preempt train`` file); default: the shipped
        ones. Records of a resumed run must come from the same models.
    perception_latency_s
        Perception latency of the planner policies [s] (a resumed run must use the same).
    triggers
        Pedestrian triggers, each run separately: ``"tta"`` and/or ``"aimed"``.
    emergence
        Probability that the pedestrian walks out (None: the families' 0.3).
    ablations
        Add the ablation rows (:data:`benchmarks.policies.ABLATION_POLICIES`); the clearance rows
        re-run the study and retrain first (:func:`clearance_models`).
    tune_rule
        When positive, tune the rule over :data:`benchmarks.policies.RULE_GRID` on this many
        separate episodes (seeds from :data:`TUNING_SEED_OFFSET`) per trigger, and use the best
        point as the ``rule`` row; 0 keeps the rule's default parameters.
    base_seed
        Seed of the first episode.
    n_boot
        Bootstrap resamples of the ratio intervals.
    overwrite
        Discard the records of an earlier run in ``out_dir`` and start again. Without it, a run
        whose recorded settings (perception latency, emergence, model file contents, seed,
        families) differ is refused.
    families
        Scenario families of the episodes (see :func:`benchmark_episodes`); None: the standard mix.
    """
    triggers = tuple(dict.fromkeys(triggers))
    if not triggers or any(t not in PEDESTRIAN_TRIGGERS for t in triggers):
        raise InvalidInputError(f"triggers must be a non-empty subset of {list(PEDESTRIAN_TRIGGERS)}, "
                                f"got {list(triggers)}")
    if not isinstance(tune_rule, int) or tune_rule < 0:
        raise InvalidInputError(f"tune_rule must be a non-negative integer, got {tune_rule!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # What the records depend on besides their keys. The model file counts by its contents, so
    # retraining into the same path is a different experiment.
    settings = {"perception_latency_s": float(perception_latency_s), "base_seed": int(base_seed),
                "emergence": None if emergence is None else float(emergence),
                "models_sha256": _file_sha256(models_path) if models_path is not None else "shipped"}
    if families is not None:
        settings["families"] = ",".join(families)
    main = list(policies) if policies is not None else list(default_benchmark_policies())
    policy_models: dict[str, str] = {}
    if ablations:
        main += [p for p in ABLATION_POLICIES if p not in main]
        policy_models = {k: str(v) for k, v in clearance_models(out / "clearance").items()}
    files: dict[str, Path] = {}
    sections = [f"# Closed-loop benchmark: {n_scenarios} episodes per policy and trigger", "",
                f"Perception latency {perception_latency_s:g} s for the planner policies (the simulated "
                "human's own reaction time covers perception). Every episode is a jittered scene "
                "(`scenarios.JITTER_RANGES`), identical for every policy; pedestrian emergence "
                f"probability {0.3 if emergence is None else emergence:g}; episode seeds from {base_seed}.",
                "", "Rates are per episode in which the pedestrian walked out, with 95 % Wilson "
                "intervals (which assume independent episodes). Ratios are baseline rate / candidate "
                "rate (\"times fewer\") on identical episodes, with 95 % bootstrap intervals that "
                "resample whole scenarios; a ratio is a claim only when its lower bound exceeds 1. "
                "McNemar's exact test uses the discordant pairs.", ""]
    comparisons: dict[str, list[PairedComparison]] = {}
    sweep = None
    summary_json: dict[str, dict[str, object]] = {}
    for trigger in triggers:
        sub = out / trigger
        sub.mkdir(parents=True, exist_ok=True)
        runner = BenchmarkEpisodeRunner(None if models_path is None else str(models_path),
                                        float(perception_latency_s), trigger, emergence, True,
                                        tuple(sorted(policy_models.items())))
        labels: dict[str, str] = {}
        run_policies = list(main)
        pareto_text = ""
        if tune_rule:
            grid = [rule_grid_policy(i) for i in range(len(RULE_GRID))]
            tuning = benchmark_episodes(tune_rule, grid, base_seed + TUNING_SEED_OFFSET)
            run_sweep(tuning, sub / TUNING_RECORDS, runner, executor=executor,  # type: ignore[arg-type]
                      address=address, workers=workers, progress=progress,
                      settings={**settings, "trigger": trigger}, overwrite=overwrite)
            files[f"{trigger}/rule_tuning_settings"] = settings_path(sub / TUNING_RECORDS)
            keys = {e.key for e in tuning}
            points, best = rule_pareto(r for r in read_records(sub / TUNING_RECORDS) if r["key"] in keys)
            pareto_text = (f"Rule tuned on {tune_rule} separate episodes (seeds from "
                           f"{base_seed + TUNING_SEED_OFFSET}); best point **{best}** is the `rule` row.\n\n"
                           + _format_pareto(points, best))
            atomic_write_text(sub / "rule_pareto.md", pareto_text + "\n")
            files[f"{trigger}/rule_pareto"] = sub / "rule_pareto.md"
            summary_json.setdefault(trigger, {})["rule_pareto"] = [dataclasses.asdict(p) for p in points]
            summary_json[trigger]["rule_best"] = best
            if plots:
                from benchmarks import plots as plotting

                files[f"{trigger}/rule_pareto_plot"] = plotting.plot_rule_pareto(
                    points, best, sub / "rule_pareto.png")
            run_policies = [best if p == "rule" else p for p in run_policies]
            labels[best] = f"rule (tuned {best}: {_rule_label(int(best[-2:]))})"
        episodes = benchmark_episodes(n_scenarios, run_policies, base_seed, families)
        records_path = sub / EPISODE_RECORDS
        sweep = run_sweep(episodes, records_path, runner, executor=executor,  # type: ignore[arg-type]
                          address=address, workers=workers, progress=progress,
                          settings={**settings, "trigger": trigger}, overwrite=overwrite)
        files[f"{trigger}/settings"] = settings_path(records_path)
        wanted = {e.key for e in episodes}

        def records(path: Path = records_path, wanted: set[str] = wanted) -> Iterable[JsonObject]:
            return (r for r in read_records(path) if r["key"] in wanted)

        rule_name = next((p for p in run_policies if p == "rule" or p.startswith("rule-g")), "rule")
        order = [p for p in run_policies if p not in ABLATION_POLICIES]
        rates = policy_rates(records(), order=run_policies)
        all_records = list(records())
        pairs = [(rule_name if b == "rule" else b, c) for b, c in headline_pairs()]
        pairs = [(b, c) for b, c in pairs if b in rates and c in rates]
        headline = [compare_policies(all_records, b, c, event, n_boot) for b, c in pairs for event in EVENTS]
        ablation_rows = [p for p in run_policies if p in ABLATION_POLICIES]
        ablation_cmp = [compare_policies(all_records, "lane-keeping", p, "collision", n_boot)
                        for p in ablation_rows if "lane-keeping" in rates]
        comparisons[trigger] = headline + ablation_cmp
        summaries = summarize_by_policy(iter(all_records), order=tuple(run_policies))
        section = [f"## Trigger `{trigger}`", "", "### Policies", "",
                   format_rates({k: v for k, v in rates.items() if k in order}, labels), "",
                   "### Paired comparisons", "", format_comparisons(headline, labels), ""]
        if ablation_rows:
            section += ["### Ablations (each against lane keeping, collisions)", "",
                        format_rates({k: rates[k] for k in ablation_rows}), "",
                        format_comparisons(ablation_cmp, labels), ""]
        if pareto_text:
            section += ["### Rule baseline: Pareto front", "", pareto_text, ""]
        section += ["### Details", "", format_summary_table(summaries), ""]
        sections += section
        files[f"{trigger}/records"] = records_path
        files[f"{trigger}/csv"] = write_episode_csv(iter(all_records), sub / "episodes.csv")
        summary_json.setdefault(trigger, {}).update({
            "policies": {k: dataclasses.asdict(v) for k, v in rates.items()},
            "comparisons": [{**dataclasses.asdict(c), "claim": c.claim} for c in comparisons[trigger]],
            "labels": labels,
            "details": {name: {
                "episodes": s.episodes, "emerged": s.emerged,
                "pedestrian_collisions": s.pedestrian_collisions,
                "pedestrian_collision_rate": s.pedestrian_collision_rate,
                "pedestrian_collision_interval": list(s.pedestrian_collision_interval),
                "hazard_collisions": s.hazard_collisions, "boundary_collisions": s.boundary_collisions,
                "oncoming_collisions": s.oncoming_collisions, "timeouts": s.timeouts,
                "travel_time_s": s.mean("travel_time_s"),
                "min_pedestrian_distance_m": s.mean("min_pedestrian_distance_m"),
                "cycle_time_median_ms": s.cycle_time_ms(0.5), "cycle_time_p99_ms": s.cycle_time_ms(0.99)}
                for name, s in summaries.items()}})
        if plots:
            from benchmarks import plots as plotting

            files[f"{trigger}/min_distance_plot"] = plotting.plot_min_distance(
                all_records, [p for p in order], sub / "min_distance.png", labels)
            files.update({f"{trigger}/{k}": v for k, v in plotting.benchmark_plots(
                records_path, wanted, sub,
                title=f"Closed-loop benchmark, trigger {trigger}: {n_scenarios} episodes per policy, "
                      f"perception latency {perception_latency_s:g} s").items()})
            chosen = gif_episode or _choose_gif_episode(records_path, wanted)
            if chosen is not None:
                files.update({f"{trigger}/{k}": v for k, v in episode_figures(
                    chosen, sub, policies=[p for p in order], perception_latency_s=perception_latency_s,
                    runner=runner).items()})
    for key, value in list(files.items()):  # the first trigger's files also without the prefix
        files.setdefault(key.split("/", 1)[1], value)
    text = "\n".join(sections)
    files["summary"] = atomic_write_text(out / "summary.md", text)
    files["summary_json"] = atomic_write_text(out / "summary.json", to_json(summary_json, indent=2))
    if sweep is None:  # unreachable: triggers is non-empty
        raise InvalidInputError("no trigger was run")
    return BenchmarkReport(out_dir=out, table_markdown=text, files=files, sweep=sweep,
                           comparisons=comparisons)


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
    p99_running_ms: float = float("nan")
    """99th percentile without each episode's first cycle, which starts the MPC cold (a
    linearisation around coasting and ``cold_start_sqp_iterations`` QPs) [ms]."""
    first_cycle_max_ms: float = float("nan")
    """Largest first cycle of an episode [ms]."""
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
    refinements: int = 0
    """Cycles whose OSQP solution was continued at tighter tolerances to pass the consistency
    check (``MpcSettings.consistency_refine_iterations``) instead of going to PIQP."""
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
    cyclic_garbage: int = 0
    """Objects in reference cycles the episodes left behind, found by a collection after each
    (:func:`time_planner_cycles` pauses the collector while an episode runs; 0 shows that the
    pause hid no work of the planner's)."""


def episode_figures(episode: EpisodeSpec, out_dir: str | Path, policies: Sequence[str] | None = None,
                    perception_latency_s: float = 0.0,
                    runner: BenchmarkEpisodeRunner | None = None) -> dict[str, Path]:
    """Re-run one benchmark episode for every policy: comparison PNG, and a GIF of ``episode.policy``.

    Here, beside the episodes it re-runs, so that the plot module only draws. ``runner`` (a
    :class:`BenchmarkEpisodeRunner`) gives the
    episode's jittered scene, trigger and emergence; without it the unjittered family scene is
    used. The simulated human gets no perception latency (its reaction time covers it).
    """
    from benchmarks.plots import animate_episode, plot_policy_comparison

    if runner is not None:
        spec = episode_scenario(episode, runner)
    else:
        spec = family_scenario(episode.family, episode.variation)
    out = Path(out_dir)
    logs = {}
    for name in policies or tuple(POLICIES):
        policy = make_policy(name)
        latency = episode_latency_s(policy, perception_latency_s)
        logs[name] = run_episode(spec, policy, episode.seed, ClosedLoopSettings(perception_latency_s=latency))
    files = {"trajectories_plot": plot_policy_comparison(
        list(logs.values()), spec, out / "trajectories_and_speeds.png",
        note=f"perception latency {perception_latency_s:g} s")}
    chosen = logs.get(episode.policy) or next(iter(logs.values()))
    files["gif"] = animate_episode(chosen, spec, out / f"episode_{chosen.policy}.gif")
    return files


# The log of a keep_details episode: its extra["steps"] holds the planner's results, not the JSON
# EpisodeLog.extra is typed as, so these helpers read it untyped.
def _cycle_figures(spec: ScenarioSpec, log: Any, params: VehicleParams) -> dict[str, Any]:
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
                        mpc_variants: Mapping[str, Mapping[str, object]] | None = None) -> list[CycleTiming]:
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
    runners: list[tuple[str, PlannerPolicy]] = []
    for name in policies:
        for label, overrides in variants.items():
            policy = make_policy(name)
            if not isinstance(policy, PlannerPolicy):
                raise InvalidInputError(f"policy {name!r} has no planner to time")
            if overrides:
                base = policy.settings
                changes: dict[str, Any] = dict(overrides)  # any field's value: MpcSettings checks them
                policy.settings = _replace(base, mpc=_replace(base.mpc, **changes))
            runners.append((f"{name} [{label}]" if label else name, policy))
    records: dict[str, list[dict[str, Any]]] = {label: [] for label, _ in runners}
    for family in families:
        spec = family_scenario(family)
        for seed in seeds:
            for label, policy in runners:
                log, garbage = _run_collector_paused(spec, policy, seed)
                steps = log.extra["steps"]
                record = _cycle_figures(spec, log, policy.params)
                stages = ("perception", "generators", "mpc", "total")
                record["times"] = np.array([[r.timings_s[k] for k in stages]
                                            + [r.plan.solve_time_s + r.plan.update_time_s]
                                            for r in steps])
                record["iterations"] = np.array([r.plan.iterations for r in steps])
                record["fallbacks"] = int(sum(r.plan.fallback for r in steps))
                record["handovers"] = int(sum(r.plan.detail == "piqp" for r in steps))
                record["refinements"] = int(sum(r.plan.detail == "refined" for r in steps))
                record["garbage"] = garbage
                records[label].append(record)
    out = []
    for label, _ in runners:
        mine = records[label]
        all_times = np.concatenate([r["times"] for r in mine])[warmup_cycles:] * 1e3
        first = np.concatenate([np.arange(len(r["times"])) == 0 for r in mine])[warmup_cycles:]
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
            p99_running_ms=float(np.percentile(total[~first], 99)),
            first_cycle_max_ms=float(total[first].max()) if first.any() else float("nan"),
            stage_median_ms={k: float(np.median(all_times[:, i]))
                             for i, k in enumerate(("perception", "generators", "mpc"))},
            solver_median_ms=float(np.median(solver)),
            overhead=float(np.median(total) / max(float(np.median(solver)), 1e-12)),
            mpc_outside_solver_share=float(np.median((mpc - solver) / np.maximum(mpc, 1e-12))),
            iterations_p99=float(np.percentile(iterations, 99)),
            qps_over_1000_iterations=int((iterations >= 1000).sum()),
            fallbacks=sum(r["fallbacks"] for r in mine), handovers=sum(r["handovers"] for r in mine),
            refinements=sum(r["refinements"] for r in mine),
            episodes=len(mine), emergency_episodes=len(mine) - len(calm),
            body_outside_median_cm=100.0 * pick("aggregate", 50),
            body_outside_p99_cm=100.0 * pick("aggregate", 99),
            learned_outside_median_cm=100.0 * pick("learned", 50),
            learned_outside_p99_cm=100.0 * pick("learned", 99),
            min_clearance_cm=100.0 * pick("clearance", 0),
            min_clearance_all_cm=100.0 * pick("clearance", 0, mine),
            cyclic_garbage=sum(r["garbage"] for r in mine)))
    return out


def _run_collector_paused(spec: ScenarioSpec, policy: Policy, seed: int) -> tuple[Any, int]:
    """One timed episode with Python's cyclic garbage collector paused.

    Returns the episode's log and the number of objects in reference cycles a collection found
    right after it. The harness keeps every cycle's details, so the collector's allocation count
    climbs while an episode runs, and its passes, which traverse everything kept so far, land
    inside timed cycles: measured on the learned policy (8 scenarios x 3 seeds), one
    generation-2 pass of 92-102 ms in a single cycle (the table's maximum) and passes of about
    0.2 ms in one cycle of 30. The planner itself leaves no reference cycles (the count, 0 in
    every episode, is :attr:`CycleTiming.cyclic_garbage`), so the pause removes only the
    harness's own cost, and a count above 0 would show that it hid some of the planner's.
    """
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()
    try:
        log = run_episode(spec, policy, seed, ClosedLoopSettings(keep_details=True))
    finally:
        if enabled:
            gc.enable()
    return log, gc.collect()


def format_cycle_timing(timings: Sequence[CycleTiming], horizon_steps: int = 50) -> str:
    """Markdown tables of :func:`time_planner_cycles`: times, then solver and envelope figures.

    Parameters
    ----------
    timings
        The cycle timings, one per policy.
    horizon_steps
        The MPC horizon N the timings were taken with.
    """
    lines = [f"| policy (N = {horizon_steps}) | cycles | median [ms] | p99 [ms] | p99/median | "
             "p99 without first cycles (ratio) | first cycle max | max [ms] | perception | "
             "generators + aggregation | MPC | solver | overhead (cycle/solver) | MPC outside solver |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for t in timings:
        st = t.stage_median_ms
        lines.append(f"| {t.policy} | {t.cycles} | {t.median_ms:.3f} | {t.p99_ms:.3f} | "
                     f"{t.p99_ms / t.median_ms:.2f} | {t.p99_running_ms:.3f} "
                     f"({t.p99_running_ms / t.median_ms:.2f}) | {t.first_cycle_max_ms:.2f} | "
                     f"{t.max_ms:.2f} | "
                     f"{st['perception']:.3f} | {st['generators']:.3f} | {st['mpc']:.3f} | "
                     f"{t.solver_median_ms:.3f} | {t.overhead:.2f} | "
                     f"{100 * t.mpc_outside_solver_share:.0f} % |")
    lines += ["", "The first cycle of an episode starts the MPC cold (several QPs around a coasting "
              "rollout).", "",
              "| policy | iterations p99 | QPs >= 1000 it | fallbacks | refined / PIQP hand-overs | "
              "episodes (emergency) | body outside envelope median / p99 [cm] | "
              "outside learned median / p99 [cm] | min hazard clearance [cm] (all) |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for t in timings:
        lines.append(f"| {t.policy} | {t.iterations_p99:.0f} | {t.qps_over_1000_iterations} | "
                     f"{t.fallbacks} | {t.refinements} / {t.handovers} | "
                     f"{t.episodes} ({t.emergency_episodes}) | "
                     f"{t.body_outside_median_cm:.2f} / {t.body_outside_p99_cm:.2f} | "
                     f"{t.learned_outside_median_cm:.2f} / {t.learned_outside_p99_cm:.2f} | "
                     f"{t.min_clearance_cm:.1f} ({t.min_clearance_all_cm:.1f}) |")
    garbage = ", ".join(f"{t.policy} {t.cyclic_garbage}" for t in timings)
    lines.append("\nEnvelope figures over the episodes without an emergency manoeuvre; times are wall "
                 "clock on a possibly shared machine: compare rows, not absolute values. Python's "
                 "garbage collector is paused while an episode runs (the harness keeps every "
                 "cycle's details, and its passes over them would land in timed cycles); objects "
                 f"in reference cycles found after the episodes: {garbage}.")
    return "\n".join(lines)
