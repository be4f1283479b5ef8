"""The trade-off study: collision risk against travel time, for the learned policy and the baselines.

Every policy of :data:`benchmarks.policies.TRADEOFF_POLICIES` and a set of the rule's grid
points drive the same episodes (the closed-loop benchmark's standard mix, jittered, every
pedestrian walking out), per pedestrian trigger. Each policy is one point: its collision rate,
and its "collision or closer than 0.5 m to the pedestrian" rate, per episode, against its travel time as a
*paired* difference to lane keeping on the episodes that every point finished (the mean over a
policy's own finished episodes favours a policy that collides on the hard ones, and a common set
makes all points of a plot differences on the same episodes). Intervals and tests resample whole
scenes (:func:`benchmarks.statistics.cluster_mean_interval`,
:func:`benchmarks.statistics.clustered_mcnemar_p`).

A collision is one of any kind (:data:`TRADEOFF_EVENTS`): with the pedestrian, an oncoming car,
a parked vehicle or the road's edge. Counting the pedestrian alone rewards a policy that leaves
its lane blindly: moving 1.5 m over hit oncoming cars in 12 of 200 time-to-arrival episodes,
each ending before the pedestrian could be met. The pedestrian collisions are shown beside.

The rule is tuned on layouts that never appear in the evaluation: random variations and
parked rows from variation :data:`TUNING_VARIATION_OFFSET` on (the evaluation's random
variations are numbered from 0 and it has no parked rows), with seeds from
:data:`benchmarks.closed_loop_benchmark.TUNING_SEED_OFFSET`. Two points are chosen there: the
lowest risk (fewest collisions, then near misses, then travel time) and the one at the learned
policy's travel time (the lowest risk among the points within :data:`MATCHED_TIME_TOLERANCE` of
it, paired, else the nearest in time). Both are evaluated beside the grid points of
:data:`RULE_POINTS`.

A *front* of a group of baseline points (move over with ``X`` swept, move over and slow, the
rule's grid, lane keeping with its speed scaled) is the lower-left hull of its points in (travel
time, rate), joined by straight lines. A point lies *beyond* a front when no point of the group
is as fast and as safe (one of them strictly) and the front, where it spans the point's travel
time, is above it; outside the span the fastest or the slowest point of the group decides.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.closed_loop_benchmark import (
    EPISODE_RECORDS,
    PERCEPTION_LATENCY_S,
    TUNING_RECORDS,
    TUNING_SEED_OFFSET,
    BenchmarkEpisodeRunner,
    benchmark_episodes,
    episode_scenario,
)
from benchmarks.policies import RULE_GRID, TRADEOFF_POLICIES, rule_grid_policy
from benchmarks.statistics import (
    ANY_COLLISION_EVENTS,
    PairedEventDifference,
    PairedTravelTime,
    cluster_mean_interval,
    episode_event,
    finished_episodes,
    lower_left_front,
    paired_event_difference,
    paired_travel_time,
)
from benchmarks.sweep import EpisodeSpec, read_records, run_sweep
from preempt_base import InvalidInputError
from preempt_base.atomic import atomic_write_text
from preempt_base.json_output import to_json
from scenarios import PEDESTRIAN_TRIGGERS

__all__ = [
    "MATCHED_TIME_TOLERANCE",
    "RULE_POINTS",
    "TRADEOFF_EVENTS",
    "TUNING_FAMILIES",
    "TUNING_VARIATION_OFFSET",
    "TradeoffPoint",
    "TradeoffReport",
    "beyond_front",
    "choose_rule_points",
    "evaluation_policies",
    "front",
    "policy_group",
    "road_type_table",
    "run_tradeoff",
    "tradeoff_points",
    "tuning_episodes",
]

RULE_POINTS = (6, 8)
"""Indices of :data:`benchmarks.policies.RULE_GRID` evaluated besides the two tuned points: the
plain stop rule at 5 m/s^2 after 0.3 s (the safe, slow end; the closed-loop benchmark's tuned
rule) and 2 m/s of walk credit at the same braking (one of the grid's fastest), so the rule's
front spans the grid's travel times whichever points the tuning picks."""
TUNING_FAMILIES = ("random", "parked-row")
"""Families of the tuning episodes, alternating."""
TUNING_VARIATION_OFFSET = 1_000_000
"""Tuning episode ``i`` is variation ``TUNING_VARIATION_OFFSET + i``: layouts the evaluation never has."""
MATCHED_TIME_TOLERANCE = 0.05
"""A rule point is at the learned policy's travel time when their paired difference is within
this fraction of the learned policy's mean."""
REFERENCE = "lane-keeping"
"""Travel times are paired differences to this policy."""
TRADEOFF_EVENTS = dict(zip(("collision", "near_miss"), ANY_COLLISION_EVENTS, strict=True))
"""The study's two events and what scores them (:func:`benchmarks.statistics.episode_event`): a
collision of any kind, and that or the pedestrian closer than 0.5 m, on every episode."""
LEARNED_POLICIES = ("learned", "learned-oncoming", "learned-phantom", "learned-two-way",
                    "learned-two-way-stop", "learned-two-way-stop-no-floor")
"""The learned policy and its two-way variants: the points judged against the fronts."""


def policy_group(policy: str) -> str:
    """The group of a trade-off point: the baselines' fronts are drawn per group.

    Parameters
    ----------
    policy
        A policy name.

    Returns
    -------
    str
        ``"lane keeping, speed scaled"``, ``"move over"``, ``"move over and slow"``, ``"rule"``,
        ``"learned"`` or the policy itself.
    """
    if policy == REFERENCE or policy.startswith("lane-keeping-speed-"):
        return "lane keeping, speed scaled"
    if policy.startswith("move-over-"):
        return "move over and slow" if "-slow-" in policy else "move over"
    if policy.startswith("rule-g"):
        return "rule"
    if policy in LEARNED_POLICIES:
        return "learned"
    return policy


BASELINE_GROUPS = ("lane keeping, speed scaled", "move over", "move over and slow", "rule")
"""The groups whose fronts the learned points are judged against."""


def tuning_episodes(n_episodes: int, policies: Sequence[str], base_seed: int = 0) -> list[EpisodeSpec]:
    """The rule's tuning episodes: layouts that never appear in the evaluation.

    Parameters
    ----------
    n_episodes
        Episodes per policy.
    policies
        Policies driven on each.
    base_seed
        Seed of the evaluation's first episode; the tuning seeds start at it plus
        :data:`benchmarks.closed_loop_benchmark.TUNING_SEED_OFFSET`.

    Returns
    -------
    list of EpisodeSpec
        Episode ``i`` is variation ``TUNING_VARIATION_OFFSET + i`` of
        ``TUNING_FAMILIES[i % 2]``, run by every policy.
    """
    if not isinstance(n_episodes, int) or n_episodes < 1:
        raise InvalidInputError(f"n_episodes must be a positive integer, got {n_episodes!r}")
    return [EpisodeSpec(TUNING_FAMILIES[i % len(TUNING_FAMILIES)], TUNING_VARIATION_OFFSET + i, policy,
                        base_seed + TUNING_SEED_OFFSET + i)
            for i in range(n_episodes) for policy in policies]


@dataclass(frozen=True)
class TradeoffPoint:
    """One policy under one trigger: its risk against its travel time."""

    policy: str
    """Policy name."""
    group: str
    """Its group (:func:`policy_group`)."""
    trigger: str
    """Pedestrian trigger."""
    episodes: int
    """Episodes driven (the rates' denominator)."""
    emerged: int
    """Episodes in which the pedestrian walked out (an episode that ends in a collision first
    has none)."""
    collisions: int
    """Episodes that ended in a collision of any kind (:data:`TRADEOFF_EVENTS`)."""
    pedestrian_collisions: int
    """Of them, collisions with the pedestrian."""
    collision_rate: float
    """Collisions per episode."""
    collision_low: float
    """Lower end of its 95 % cluster-bootstrap interval."""
    collision_high: float
    """Upper end."""
    near_misses: int
    """Collisions or passes closer than 0.5 m to the pedestrian."""
    near_miss_rate: float
    """Per episode."""
    near_miss_low: float
    """Lower end of its 95 % cluster-bootstrap interval."""
    near_miss_high: float
    """Upper end."""
    goal_rate: float
    """Share of the episodes that reached the goal."""
    time: PairedTravelTime
    """Travel time against lane keeping on the episodes every point of the study finished."""

    def rate(self, event: str) -> float:
        """The collision or near-miss rate.

        Parameters
        ----------
        event
            ``"collision"`` or ``"near_miss"`` (a key of :data:`TRADEOFF_EVENTS`).

        Returns
        -------
        float
            The rate.
        """
        return self.collision_rate if event == "collision" else self.near_miss_rate


def tradeoff_points(records: Iterable[Mapping[str, Any]], policies: Sequence[str], trigger: str,
                    n_boot: int = 2000) -> list[TradeoffPoint]:
    """The trade-off point of every policy with records.

    Parameters
    ----------
    records
        Episode records of one trigger.
    policies
        Policies, in table order (lane keeping among them, the travel times' reference).
    trigger
        The trigger (a label).
    n_boot
        Bootstrap resamples.

    Returns
    -------
    list of TradeoffPoint
        One per policy that drove an episode.
    """
    rows = [dict(r) for r in records]
    driven = [p for p in policies if any(r["policy"] == p for r in rows)]
    # Every point's travel time is a difference on the same episodes: those all of them finished.
    common = set.intersection(*(finished_episodes(rows, p) for p in driven)) if driven else set()
    out = []
    for policy in driven:
        mine = [r for r in rows if r["policy"] == policy]
        emerged = sum(bool(r.get("pedestrian_emerged")) for r in mine)
        pedestrian = sum(episode_event(r, "collision") for r in mine)
        clusters = [str(r.get("scenario", r["family"])) for r in mine]
        hits = [float(episode_event(r, TRADEOFF_EVENTS["collision"])) for r in mine]
        close = [float(episode_event(r, TRADEOFF_EVENTS["near_miss"])) for r in mine]
        c, c_lo, c_hi = cluster_mean_interval(clusters, hits, n_boot=n_boot)
        m, m_lo, m_hi = cluster_mean_interval(clusters, close, n_boot=n_boot)
        goal = sum(r.get("outcome") == "goal" for r in mine) / len(mine)
        out.append(TradeoffPoint(policy, policy_group(policy), trigger, len(mine), emerged, int(sum(hits)),
                                 int(pedestrian), c, c_lo, c_hi, int(sum(close)), m, m_lo, m_hi, goal,
                                 paired_travel_time(rows, REFERENCE, policy, n_boot=n_boot, episodes=common)))
    return out


def front(points: Sequence[TradeoffPoint], event: str) -> list[TradeoffPoint]:
    """The lower-left hull of points in (paired travel time, rate), fastest first.

    Parameters
    ----------
    points
        The points of one group.
    event
        ``"collision"`` or ``"near_miss"``.

    Returns
    -------
    list of TradeoffPoint
        The points no other point dominates, by increasing travel time.
    """
    return lower_left_front(points, lambda p: p.time.difference_s, lambda p: p.rate(event))


def beyond_front(point: TradeoffPoint, group: Sequence[TradeoffPoint], event: str) -> bool:
    """Whether ``point`` lies beyond the front of ``group`` (see the module docstring).

    Parameters
    ----------
    point
        The point judged.
    group
        The baseline points.
    event
        ``"collision"`` or ``"near_miss"``.

    Returns
    -------
    bool
        False when a group point is as fast and as safe, or the front is at or below it.
    """
    t, r = point.time.difference_s, point.rate(event)
    hull = front(group, event)
    if not hull or not (math.isfinite(t) and math.isfinite(r)):
        return False
    for q in hull:
        qt, qr = q.time.difference_s, q.rate(event)
        if qt <= t and qr <= r:
            return False
    times = np.array([q.time.difference_s for q in hull])
    rates = np.array([q.rate(event) for q in hull])
    return bool(r < float(np.interp(t, times, rates)))


def _paired_time(records: Sequence[Mapping[str, Any]], baseline: str, candidate: str) -> PairedTravelTime:
    return paired_travel_time([dict(r) for r in records], baseline, candidate, n_boot=200)


def choose_rule_points(records: Iterable[Mapping[str, Any]], learned: str = "learned"
                       ) -> tuple[str, str, str]:
    """The rule's tuned points on the tuning episodes.

    Parameters
    ----------
    records
        Tuning records of every grid point and of ``learned``.
    learned
        The policy whose travel time the matched point meets.

    Returns
    -------
    tuple of str
        ``(lowest risk, matched travel time, table)``: the two grid policies and a Markdown
        table of the grid on the tuning episodes.
    """
    rows = [dict(r) for r in records]
    grid = [rule_grid_policy(i) for i in range(len(RULE_GRID))]
    stats = []
    for name in grid:
        mine = [r for r in rows if r["policy"] == name]
        if not mine:
            continue
        hits = sum(episode_event(r, TRADEOFF_EVENTS["collision"]) for r in mine) / len(mine)
        close = sum(episode_event(r, TRADEOFF_EVENTS["near_miss"]) for r in mine) / len(mine)
        vs_learned = _paired_time(rows, learned, name)
        stats.append((name, hits, close, vs_learned))
    if not stats:
        raise InvalidInputError("no rule-grid records on the tuning episodes")
    lowest = min(stats, key=lambda s: (s[1], s[2], np.nan_to_num(s[3].difference_s, nan=1e9)))[0]
    matched_pool = [s for s in stats if abs(s[3].relative) <= MATCHED_TIME_TOLERANCE]
    if matched_pool:
        matched = min(matched_pool, key=lambda s: (s[1], s[2], abs(s[3].difference_s)))[0]
    else:
        matched = min(stats, key=lambda s: np.nan_to_num(abs(s[3].difference_s), nan=1e9))[0]
    lines = [f"| grid point | parameters | collision rate | collision or < 0.5 m | travel time vs {learned} "
             "(paired) | chosen |", "|---|---|---:|---:|---:|---|"]
    for name, hits, close, t in stats:
        s = RULE_GRID[int(name[-2:])]
        chosen = " / ".join(w for w, n in (("lowest risk", lowest), ("matched time", matched)) if n == name)
        lines.append(f"| {name} | a {s.decel_mps2:g} m/s^2, t_r {s.reaction_time_s:g} s, walk "
                     f"{s.walking_speed_mps:g} m/s | {hits:.3f} | {close:.3f} | {t.difference_s:+.2f} s "
                     f"({100 * t.relative:+.1f} %) | {chosen} |")
    return lowest, matched, "\n".join(lines)


@dataclass(frozen=True)
class TradeoffReport:
    """What :func:`run_tradeoff` wrote and found."""

    out_dir: Path
    """Output directory."""
    points: dict[str, list[TradeoffPoint]]
    """The points per trigger."""
    tuned: dict[str, tuple[str, str]]
    """Per trigger the rule's (lowest-risk, matched-time) grid points."""
    comparisons: dict[str, list[tuple[PairedEventDifference, PairedTravelTime]]]
    """Per trigger the learned points against the tuned rule and the nearest baselines."""
    summary_markdown: str
    """The report (also ``OUT/tradeoff.md``)."""
    files: dict[str, Path]
    """Named output files."""


def _pct(low: float, high: float) -> str:
    return f"[{100 * low:.1f}, {100 * high:.1f}]"


def _points_table(points: Sequence[TradeoffPoint], labels: Mapping[str, str]) -> str:
    lines = ["| policy | group | episodes (pedestrian out) | collision % [95 % CI] | of which pedestrian | "
             "collision or < 0.5 m % [95 % CI] | "
             f"travel time vs {REFERENCE} [s] (paired, 95 % CI; pairs) | reached goal |",
             "|---|---|---:|---|---:|---|---|---:|"]
    for p in points:
        t = p.time
        lines.append(f"| {labels.get(p.policy, p.policy)} | {p.group} | {p.episodes} ({p.emerged}) | "
                     f"{p.collisions}: "
                     f"{100 * p.collision_rate:.1f} {_pct(p.collision_low, p.collision_high)} | "
                     f"{p.pedestrian_collisions} | "
                     f"{p.near_misses}: {100 * p.near_miss_rate:.1f} "
                     f"{_pct(p.near_miss_low, p.near_miss_high)} | "
                     f"{t.difference_s:+.2f} [{t.low_s:+.2f}, {t.high_s:+.2f}]; {t.pairs} | "
                     f"{100 * p.goal_rate:.0f} % |")
    return "\n".join(lines)


def _fronts_table(points: Sequence[TradeoffPoint]) -> str:
    lines = ["| learned point | event | " + " | ".join(f"beyond {g}" for g in BASELINE_GROUPS) + " |",
             "|---|---|" + "---|" * len(BASELINE_GROUPS)]
    for p in points:
        if p.group != "learned":
            continue
        for event in ("collision", "near_miss"):
            cells = []
            for g in BASELINE_GROUPS:
                group = [q for q in points if q.group == g]
                cells.append(("yes" if beyond_front(p, group, event) else "no") if group else "n/a")
            lines.append(f"| {p.policy} | {event} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _comparisons(records: Sequence[Mapping[str, Any]], points: Sequence[TradeoffPoint],
                 tuned: tuple[str, str], n_boot: int) -> list[tuple[PairedEventDifference, PairedTravelTime]]:
    rows = [dict(r) for r in records]
    pairs: list[tuple[str, str]] = []
    for candidate in (p.policy for p in points if p.group == "learned"):
        mine = next(p for p in points if p.policy == candidate)
        baselines = list(dict.fromkeys(tuned))
        for g in BASELINE_GROUPS:  # each group's point nearest in travel time
            group = [q for q in points if q.group == g and math.isfinite(q.time.difference_s)]
            if group:
                near = min(group, key=lambda q: abs(q.time.difference_s - mine.time.difference_s)).policy
                if near not in baselines:
                    baselines.append(near)
        pairs += [(b, candidate) for b in baselines]
    return [(paired_event_difference(rows, b, c, event, n_boot=n_boot),
             paired_travel_time(rows, b, c, n_boot))
            for b, c in pairs for event in TRADEOFF_EVENTS.values()]


def _comparisons_table(comparisons: Sequence[tuple[PairedEventDifference, PairedTravelTime]],
                       labels: Mapping[str, str]) -> str:
    lines = ["| candidate vs baseline | event | pairs (scenes) | events baseline / candidate | "
             "rate difference % [95 % cluster CI] | clustered McNemar p | exact McNemar p | "
             "travel time difference [s] [95 % CI] |", "|---|---|---:|---:|---|---:|---:|---|"]
    for d, t in comparisons:
        lines.append(f"| {d.candidate} vs {labels.get(d.baseline, d.baseline)} | {d.event} | {d.pairs} "
                     f"({d.clusters}) | {d.baseline_events} / {d.candidate_events} | "
                     f"{100 * d.difference:+.1f} {_pct(d.low, d.high)} | {d.clustered_p:.3g} | "
                     f"{d.exact_p:.3g} | {t.difference_s:+.2f} [{t.low_s:+.2f}, {t.high_s:+.2f}] |")
    return "\n".join(lines)


def _csv(points: Sequence[TradeoffPoint]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["trigger", "policy", "group", "episodes", "emerged", "collisions",
                     "pedestrian_collisions", "collision_rate", "collision_low",
                     "collision_high", "near_misses", "near_miss_rate", "near_miss_low", "near_miss_high",
                     "goal_rate", "travel_time_difference_s", "travel_time_low_s", "travel_time_high_s",
                     "travel_time_pairs", "reference_travel_time_s"])
    for p in points:
        t = p.time
        writer.writerow([p.trigger, p.policy, p.group, p.episodes, p.emerged, p.collisions,
                         p.pedestrian_collisions, f"{p.collision_rate:.6g}",
                         f"{p.collision_low:.6g}", f"{p.collision_high:.6g}", p.near_misses,
                         f"{p.near_miss_rate:.6g}", f"{p.near_miss_low:.6g}", f"{p.near_miss_high:.6g}",
                         f"{p.goal_rate:.6g}", f"{t.difference_s:.6g}", f"{t.low_s:.6g}", f"{t.high_s:.6g}",
                         t.pairs, f"{t.baseline_mean_s:.6g}"])
    return buffer.getvalue()


def road_type_table(records: Sequence[Mapping[str, Any]], policies: Sequence[str],
                    runner: BenchmarkEpisodeRunner) -> str:
    """Collisions (any kind) and near misses per policy on one-way and on two-way roads (Markdown).

    The learned policy's collisions under the time-to-arrival trigger were mostly on two-way
    roads; this is the measurement the two-way policy is judged by.

    Parameters
    ----------
    records
        Episode records of one trigger.
    policies
        Policies, in table order.
    runner
        The episodes' runner (with its trigger and emergence each scene is rebuilt for its road type).

    Returns
    -------
    str
        One row per policy.
    """
    traffic: dict[tuple[str, int, int], str] = {}
    for r in records:
        key = (str(r["family"]), int(r["variation"]), int(r["seed"]))
        if key not in traffic:
            spec = EpisodeSpec(key[0], key[1], str(r["policy"]), key[2])
            traffic[key] = str(episode_scenario(spec, runner).road.traffic)
    lines = ["| policy | one-way: collisions (pedestrian) / episodes | one-way: collision or < 0.5 m | "
             "two-way: collisions (pedestrian) / episodes | two-way: collision or < 0.5 m |",
             "|---|---:|---:|---:|---:|"]
    for policy in policies:
        cells = []
        for road in ("uni", "bi"):
            mine = [r for r in records if r["policy"] == policy
                    and traffic[(str(r["family"]), int(r["variation"]), int(r["seed"]))] == road]
            hits = sum(episode_event(dict(r), TRADEOFF_EVENTS["collision"]) for r in mine)
            walked_into = sum(episode_event(dict(r), "collision") for r in mine)
            close = sum(episode_event(dict(r), TRADEOFF_EVENTS["near_miss"]) for r in mine)
            cells += [f"{hits} ({walked_into}) / {len(mine)}", f"{close} / {len(mine)}"]
        lines.append(f"| {policy} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def evaluation_policies(tuned: tuple[str, str], rule_points: Sequence[int] = RULE_POINTS) -> list[str]:
    """The evaluation's policies: the trade-off set, the tuned rule points and the grid points.

    Parameters
    ----------
    tuned
        The rule's (lowest-risk, matched-time) grid points.
    rule_points
        Further grid indices.

    Returns
    -------
    list of str
        Without duplicates, in table order.
    """
    return list(dict.fromkeys([*TRADEOFF_POLICIES, *tuned, *(rule_grid_policy(i) for i in rule_points)]))


def run_tradeoff(out_dir: str | Path, n_episodes: int = 200, triggers: Sequence[str] = ("tta", "aimed"), *,
                 tune_episodes: int = 30, rule_points: Sequence[int] = RULE_POINTS,
                 workers: int | None = None, progress: bool = True, plots: bool = True, base_seed: int = 0,
                 n_boot: int = 2000, perception_latency_s: float = PERCEPTION_LATENCY_S,
                 overwrite: bool = False) -> TradeoffReport:
    """Tune the rule on its own layouts, run every trade-off policy on the same episodes, and report.

    Parameters
    ----------
    out_dir
        Output directory: per trigger ``OUT/<trigger>/rule_tuning.jsonl`` and ``episodes.jsonl``
        (resumable, as ``bench closed-loop``); ``OUT/tradeoff.md``, ``tradeoff.csv``,
        ``tradeoff.json`` and ``tradeoff.png``.
    n_episodes
        Evaluation episodes per policy and trigger.
    triggers
        Pedestrian triggers, ``"tta"`` and/or ``"aimed"``.
    tune_episodes
        Tuning episodes per grid point and trigger.
    rule_points
        Grid indices evaluated besides the tuned points.
    workers
        Local worker processes (1 runs in this process).
    progress
        Show progress.
    plots
        Write the figure (needs matplotlib).
    base_seed
        Seed of the first evaluation episode.
    n_boot
        Bootstrap resamples of every interval.
    perception_latency_s
        Perception latency of the planner policies [s].
    overwrite
        Discard earlier records in ``out_dir``.

    Returns
    -------
    TradeoffReport
        The points, tuned rules, comparisons and files.
    """
    triggers = tuple(dict.fromkeys(triggers))
    if not triggers or any(t not in PEDESTRIAN_TRIGGERS for t in triggers):
        raise InvalidInputError(f"triggers must be a non-empty subset of {list(PEDESTRIAN_TRIGGERS)}, "
                                f"got {list(triggers)}")
    for i in rule_points:
        if not isinstance(i, int) or not 0 <= i < len(RULE_GRID):
            raise InvalidInputError(f"rule points must be indices 0-{len(RULE_GRID) - 1} of the rule grid, "
                                    f"got {i!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    settings = {"perception_latency_s": float(perception_latency_s), "base_seed": int(base_seed),
                "emergence": 1.0, "models_sha256": "shipped"}
    files: dict[str, Path] = {}
    points: dict[str, list[TradeoffPoint]] = {}
    tuned: dict[str, tuple[str, str]] = {}
    comparisons: dict[str, list[tuple[PairedEventDifference, PairedTravelTime]]] = {}
    labels: dict[str, dict[str, str]] = {}
    sections = [f"# Trade-off study: {n_episodes} episodes per point and trigger", "",
                f"Every pedestrian walks out; perception latency {perception_latency_s:g} s; evaluation "
                f"seeds from {base_seed}; the rule tuned on {tune_episodes} episodes per grid point of "
                f"layouts the evaluation never has ({', '.join(TUNING_FAMILIES)} from variation "
                f"{TUNING_VARIATION_OFFSET}). Rates with 95 % cluster-bootstrap (BCa, scenes resampled) "
                "intervals; a collision is one of any kind (the pedestrian, another road user, a parked "
                "vehicle, the road's edge), per episode; a point's travel time is the paired difference to "
                f"{REFERENCE} on the "
                "episodes every point finished (the same for all points), a comparison's on the episodes "
                "both of its policies finished.", ""]
    for trigger in triggers:
        sub = out / trigger
        sub.mkdir(parents=True, exist_ok=True)
        runner = BenchmarkEpisodeRunner(None, float(perception_latency_s), trigger, 1.0, True)
        grid = [rule_grid_policy(i) for i in range(len(RULE_GRID))]
        tuning = tuning_episodes(tune_episodes, [*grid, "learned"], base_seed)
        run_sweep(tuning, sub / TUNING_RECORDS, runner, workers=workers, progress=progress,
                  settings={**settings, "trigger": trigger, "tuning": "disjoint-layouts"},
                  overwrite=overwrite)
        keys = {e.key for e in tuning}
        lowest, matched, tuning_table = choose_rule_points(r for r in read_records(sub / TUNING_RECORDS)
                                                           if r["key"] in keys)
        tuned[trigger] = (lowest, matched)
        labels[trigger] = {lowest: f"{lowest} (rule tuned: lowest risk)"}
        labels[trigger][matched] = (f"{matched} (rule tuned: lowest risk and matched time)"
                                    if matched == lowest else f"{matched} (rule tuned: matched time)")
        policies = evaluation_policies((lowest, matched), rule_points)
        episodes = benchmark_episodes(n_episodes, policies, base_seed)
        run_sweep(episodes, sub / EPISODE_RECORDS, runner, workers=workers, progress=progress,
                  settings={**settings, "trigger": trigger}, overwrite=overwrite)
        wanted = {e.key for e in episodes}
        records = [r for r in read_records(sub / EPISODE_RECORDS) if r["key"] in wanted]
        points[trigger] = tradeoff_points(records, policies, trigger, n_boot)
        comparisons[trigger] = _comparisons(records, points[trigger], tuned[trigger], n_boot)
        sections += [f"## Trigger `{trigger}`", "", "### Rule tuned on the tuning layouts", "",
                     tuning_table, "",
                     "### Points", "", _points_table(points[trigger], labels[trigger]), "",
                     "### By road type", "", road_type_table(records, policies, runner), "",
                     "### Do the learned points lie beyond each baseline's front?", "",
                     _fronts_table(points[trigger]), "",
                     "### Paired comparisons (the tuned rule, and each group's point nearest in travel time)",
                     "",
                     _comparisons_table(comparisons[trigger], labels[trigger]), ""]
    text = "\n".join(sections)
    files["summary"] = atomic_write_text(out / "tradeoff.md", text + "\n")
    files["csv"] = atomic_write_text(out / "tradeoff.csv", _csv([p for t in triggers for p in points[t]]))
    files["json"] = atomic_write_text(out / "tradeoff.json", to_json({
        "points": {t: [asdict(p) for p in points[t]] for t in triggers},
        "tuned_rule": {t: {"lowest_risk": tuned[t][0], "matched_time": tuned[t][1]} for t in triggers},
        "comparisons": {t: [{"events": asdict(d), "travel_time": asdict(tt)} for d, tt in comparisons[t]]
                        for t in triggers}}, indent=2))
    if plots:
        from benchmarks.plots import plot_tradeoff

        files["figure"] = plot_tradeoff(points, tuned, out / "tradeoff.png")
    return TradeoffReport(out, points, tuned, comparisons, text, files)

