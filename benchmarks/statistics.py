"""Statistics of the closed-loop benchmark: rates, paired tests and clustered ratio intervals.

Episodes are *paired*: every policy drives the same jittered scene with the same seed, so two
policies are compared on identical episodes with McNemar's exact test (the discordant pairs
are binomial with p = 1/2 under the null; :func:`scipy.stats.binomtest`, as statsmodels is not
a dependency). Episodes are *not independent*: every family is one road layout seen many times
with small jitter, so the collision-rate ratio's interval comes from a bootstrap that resamples
whole scenarios (clusters) with all their episodes, for both policies together, each
resample's rates drawn from their Jeffreys posteriors so that a count of zero keeps its
uncertainty (:func:`bootstrap_ratios`). scipy's :func:`scipy.stats.bootstrap` resamples single
observations, which would treat the episodes of one scene as independent; hence the short
resampling loop here. A ratio is a *claim* only when the lower end of its 95 % interval is
above 1 and McNemar's test rejects equal rates at the 5 % level.

Two events are scored per episode in which the pedestrian walked out: a pedestrian collision,
and a *near miss or collision* (the body came closer than :data:`NEAR_MISS_M` to the
pedestrian, or hit it). Two more count collisions of any kind, per episode
(:data:`ANY_COLLISION_EVENTS`): a policy that swerves into an oncoming car before the
pedestrian walks out has no pedestrian event, so pedestrian rates alone would reward it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from benchmarks.metrics import wilson_interval
from preempt_base import InvalidInputError
from preempt_base.validation import require_range

__all__ = [
    "ANY_COLLISION_EVENTS",
    "EVENTS",
    "NEAR_MISS_M",
    "PairedComparison",
    "PairedEventDifference",
    "PairedTravelTime",
    "PolicyRates",
    "bootstrap_ratios",
    "cluster_mean_interval",
    "clustered_mcnemar_p",
    "compare_policies",
    "episode_event",
    "finished_episodes",
    "format_comparisons",
    "format_rates",
    "lower_left_front",
    "mcnemar_exact_p",
    "paired_event_difference",
    "paired_travel_time",
    "policy_rates",
    "ratio_interval",
]

NEAR_MISS_M = 0.5
"""Body-to-pedestrian distance below which an episode counts as a near miss [m]."""

EVENTS = ("collision", "near_miss")
"""Scored events: ``"collision"`` (pedestrian hit) and ``"near_miss"`` (hit or closer than
:data:`NEAR_MISS_M`)."""
ANY_COLLISION_EVENTS = ("any_collision", "any_collision_or_near_miss")
"""Events of any road user, scored on every episode (whether or not the pedestrian walked out):
``"any_collision"`` (the episode ended in a collision with anything: the pedestrian, another
road user, a parked vehicle or the road's edge) and ``"any_collision_or_near_miss"`` (that, or
the pedestrian closer than :data:`NEAR_MISS_M`)."""


def _check_event(event: str) -> None:
    """Raise unless ``event`` is one of :data:`EVENTS` or :data:`ANY_COLLISION_EVENTS`."""
    if event not in EVENTS + ANY_COLLISION_EVENTS:
        raise InvalidInputError(f"event must be one of {list(EVENTS + ANY_COLLISION_EVENTS)}, got {event!r}")


def episode_event(record: dict[str, Any], event: str) -> bool:
    """Whether an episode record shows ``event``.

    Parameters
    ----------
    record
        An episode record (``collision``, the kind of road user hit or None, and
        ``min_pedestrian_distance_m``).
    event
        One of :data:`EVENTS` (pedestrian events) or :data:`ANY_COLLISION_EVENTS`.

    Returns
    -------
    bool
        Whether the episode had the event.
    """
    _check_event(event)
    if event in ANY_COLLISION_EVENTS:
        hit = record.get("collision") is not None
    else:
        hit = record.get("collision") == "pedestrian"
    if event in ("collision", "any_collision"):
        return hit
    distance = record.get("min_pedestrian_distance_m")
    return hit or (distance is not None and math.isfinite(distance) and distance < NEAR_MISS_M)


def mcnemar_exact_p(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pair counts.

    Parameters
    ----------
    only_a, only_b
        Pairs in which only the first / only the second policy had the event.
    """
    for name, value in (("only_a", only_a), ("only_b", only_b)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise InvalidInputError(f"{name} must be a non-negative integer, got {value!r}")
    n = int(only_a) + int(only_b)
    if n == 0:
        return 1.0
    from scipy.stats import binomtest

    return float(binomtest(int(only_a), n, 0.5, alternative="two-sided").pvalue)


def _ratio(events_a: float, trials_a: float, events_b: float, trials_b: float) -> float:
    """``rate_a / rate_b``; inf when only b is zero, NaN when undefined."""
    if trials_a <= 0 or trials_b <= 0:
        return math.nan
    rate_a, rate_b = events_a / trials_a, events_b / trials_b
    if rate_b == 0.0:
        return math.inf if rate_a > 0.0 else math.nan
    return rate_a / rate_b


def bootstrap_ratios(clusters: Sequence[Any], events_a: Sequence[float], trials_a: Sequence[float],
                     events_b: Sequence[float], trials_b: Sequence[float], n_boot: int = 4000,
                     seed: int = 0, jeffreys: bool = False) -> np.ndarray:
    """Bootstrap distribution of ``rate_a / rate_b``, resampling whole clusters.

    Each paired episode ``i`` belongs to ``clusters[i]`` and carries, per policy, its event
    count and trial count (0 or 1 each: an episode without emergence is no trial). A resample
    draws as many clusters as there are, with replacement, and sums events and trials of every
    episode in them. ``rate_b = 0 < rate_a`` gives ``inf``; a resample with both rates zero
    shows no difference and counts as a ratio of 1 (dropping it would push the interval
    towards ``inf`` whenever events are rare, claiming what the data cannot show).

    With ``jeffreys`` each resample's rates are drawn from their Jeffreys posteriors
    ``Beta(e + 1/2, t - e + 1/2)`` instead of taken as ``e / t``. Resampling alone cannot show
    the uncertainty of a count of zero (every resample of a policy without events has rate 0,
    so 5 collisions against none would give an interval at infinity); the draw adds the
    binomial uncertainty of small counts, which makes the interval conservative, as a claim
    needs. The benchmark's report uses it.
    """
    arrays = [np.asarray(x, dtype=float) for x in (events_a, trials_a, events_b, trials_b)]
    n = len(clusters)
    if any(a.shape != (n,) for a in arrays):
        raise InvalidInputError("clusters, events and trials must have the same length")
    if not isinstance(n_boot, int) or n_boot < 1:
        raise InvalidInputError(f"n_boot must be a positive integer, got {n_boot!r}")
    if n == 0:
        return np.empty(0)
    _, index = np.unique(np.asarray([str(c) for c in clusters]), return_inverse=True)
    k = int(index.max()) + 1
    sums = np.stack([np.bincount(index, weights=a, minlength=k) for a in arrays])  # (4, k)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, k, size=(n_boot, k))
    counts = np.stack([np.bincount(row, minlength=k) for row in draws])  # (n_boot, k)
    ea, ta, eb, tb = (counts @ sums.T).T
    if jeffreys:
        valid = (ta > 0) & (tb > 0)
        ea, ta, eb, tb = ea[valid], ta[valid], eb[valid], tb[valid]
        return rng.beta(ea + 0.5, ta - ea + 0.5) / rng.beta(eb + 0.5, tb - eb + 0.5)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate_a = ea / ta
        rate_b = eb / tb
        ratio = np.where(rate_b > 0, rate_a / rate_b, np.where(rate_a > 0, np.inf, 1.0))
    # A resample without trials for a policy (no emergence drawn) has no ratio at all.
    return ratio[(ta > 0) & (tb > 0)]


def ratio_interval(ratios: np.ndarray, confidence: float = 0.95) -> tuple[float, float]:
    """Percentile interval of a bootstrap distribution that may hold ``inf`` (no interpolation)."""
    require_range("confidence", confidence, 0.0, 1.0, high_inclusive=False)
    values = np.asarray(ratios, dtype=float)
    if values.size == 0:
        return math.nan, math.nan
    alpha = 0.5 * (1.0 - confidence)
    # inverted_cdf picks sample values, so an inf tail stays inf instead of turning into NaN.
    low, high = np.quantile(values, [alpha, 1.0 - alpha], method="inverted_cdf")
    return float(low), float(high)


@dataclass(frozen=True)
class PolicyRates:
    """Per-policy event rates over the episodes in which the pedestrian walked out."""

    policy: str
    """Policy name."""
    episodes: int
    """Episodes of the policy."""
    emerged: int
    """Episodes in which the pedestrian walked out (the trials)."""
    collisions: int
    """Pedestrian collisions among them."""
    near_misses: int
    """Collisions or passes closer than :data:`NEAR_MISS_M` among them."""
    travel_time_s: float
    """Mean travel time over the episodes that reached the goal [s]."""
    goal_rate: float
    """Share of episodes that reached the goal."""

    def rate(self, event: str) -> float:
        """Events per emerged pedestrian (NaN without emergence)."""
        count = self.collisions if event == "collision" else self.near_misses
        return count / self.emerged if self.emerged else math.nan

    def interval(self, event: str) -> tuple[float, float]:
        """95 % Wilson interval of :meth:`rate` (ignores clustering; see the comparisons)."""
        count = self.collisions if event == "collision" else self.near_misses
        return wilson_interval(count, self.emerged)


def policy_rates(records: Iterable[dict[str, Any]], order: Sequence[str] = ()) -> dict[str, PolicyRates]:
    """:class:`PolicyRates` per policy from episode records (``order`` first)."""
    acc: dict[str, list[float]] = {}
    for r in records:
        a = acc.setdefault(r["policy"], [0, 0, 0, 0, 0.0, 0])
        a[0] += 1
        if r.get("pedestrian_emerged"):
            a[1] += 1
            a[2] += episode_event(r, "collision")
            a[3] += episode_event(r, "near_miss")
        t = r.get("travel_time_s")
        if r.get("outcome") == "goal" and t is not None and math.isfinite(t):
            a[4] += t
            a[5] += 1
    rank = {n: i for i, n in enumerate(order)}
    out = {}
    for name in sorted(acc, key=lambda n: rank.get(n, len(rank))):
        e, m, c, nm, tt, g = acc[name]
        out[name] = PolicyRates(name, int(e), int(m), int(c), int(nm), tt / g if g else math.nan,
                                g / e if e else math.nan)
    return out


@dataclass(frozen=True)
class PairedComparison:
    """A candidate policy against a baseline on the same episodes, for one event."""

    baseline: str
    """Policy compared against (the ratio's numerator)."""
    candidate: str
    """Policy compared (the ratio's denominator)."""
    event: str
    """``"collision"`` or ``"near_miss"``."""
    pairs: int
    """Episodes both policies drove in which the pedestrian walked out for at least one."""
    clusters: int
    """Distinct scenarios among the pairs."""
    baseline_events: int
    """Events of the baseline in the pairs."""
    candidate_events: int
    """Events of the candidate in the pairs."""
    only_baseline: int
    """Pairs in which only the baseline had the event."""
    only_candidate: int
    """Pairs in which only the candidate had the event."""
    mcnemar_p: float
    """Two-sided exact McNemar p-value."""
    ratio: float
    """Baseline rate / candidate rate ("times fewer"); inf when the candidate had none."""
    ratio_low: float
    """Lower end of the 95 % cluster-bootstrap interval of the ratio (Jeffreys-smoothed rates,
    see :func:`bootstrap_ratios`)."""
    ratio_high: float
    """Upper end (may be inf)."""
    travel_time_change: float
    """Candidate's mean travel time over the baseline's, minus 1, on episodes both finished."""

    @property
    def claim(self) -> bool:
        """Whether the ratio is a claim.

        Only when its 95 % lower bound exceeds 1 and McNemar's exact test rejects equal rates at
        5 % (False for NaN bounds).
        """
        return bool(self.ratio_low > 1.0 and self.mcnemar_p < 0.05)


def _episode_id(record: dict[str, Any]) -> str:
    return f"{record['family']}/{record['variation']}/{record['seed']}"


def compare_policies(records: Iterable[dict[str, Any]], baseline: str, candidate: str,
                     event: str = "collision", n_boot: int = 4000, seed: int = 0) -> PairedComparison:
    """Paired comparison of two policies over the episodes both drove (see the module docstring).

    Records need ``policy``, ``family``, ``variation``, ``seed``, ``pedestrian_emerged``,
    ``collision``, ``min_pedestrian_distance_m``, ``outcome``, ``travel_time_s`` and
    ``scenario`` (the cluster: the scene's name, shared by all its jittered episodes).
    """
    by_policy: dict[str, dict[str, dict[str, Any]]] = {baseline: {}, candidate: {}}
    for r in records:
        if r["policy"] in by_policy:
            by_policy[r["policy"]][_episode_id(r)] = r
    common = sorted(set(by_policy[baseline]) & set(by_policy[candidate]))
    clusters, ea, ta, eb, tb = [], [], [], [], []
    only_a = only_b = 0
    times_a, times_b = [], []
    for key in common:
        ra, rb = by_policy[baseline][key], by_policy[candidate][key]
        if ra.get("outcome") == "goal" and rb.get("outcome") == "goal":
            times_a.append(float(ra["travel_time_s"]))
            times_b.append(float(rb["travel_time_s"]))
        emerged_a, emerged_b = bool(ra.get("pedestrian_emerged")), bool(rb.get("pedestrian_emerged"))
        if not (emerged_a or emerged_b):
            continue
        hit_a = emerged_a and episode_event(ra, event)
        hit_b = emerged_b and episode_event(rb, event)
        only_a += hit_a and not hit_b
        only_b += hit_b and not hit_a
        clusters.append(str(ra.get("scenario", ra["family"])))
        ea.append(float(hit_a))
        ta.append(float(emerged_a))
        eb.append(float(hit_b))
        tb.append(float(emerged_b))
    ratio = _ratio(sum(ea), sum(ta), sum(eb), sum(tb))
    low, high = ratio_interval(bootstrap_ratios(clusters, ea, ta, eb, tb, n_boot, seed, jeffreys=True))
    change = (float(np.mean(times_b)) / float(np.mean(times_a)) - 1.0) if times_a else math.nan
    return PairedComparison(baseline, candidate, event, len(clusters), len(set(clusters)), int(sum(ea)),
                            int(sum(eb)), int(only_a), int(only_b), mcnemar_exact_p(int(only_a), int(only_b)),
                            ratio, low, high, change)


def _f(value: float, digits: int = 2) -> str:
    if math.isinf(value):
        return "inf"
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"


def format_rates(rates: dict[str, PolicyRates], labels: dict[str, str] | None = None) -> str:
    """Markdown table: collision and near-miss rates with Wilson intervals, travel time."""
    labels = labels or {}
    lines = [f"| policy | episodes | emerged | collision rate [95 % CI] | collision or < {NEAR_MISS_M:g} m "
             "[95 % CI] | reached goal | travel time [s] |", "|---|---:|---:|---|---|---:|---:|"]
    for name, r in rates.items():
        cells = []
        for event, count in (("collision", r.collisions), ("near_miss", r.near_misses)):
            lo, hi = r.interval(event)
            cells.append("n/a" if not r.emerged else f"{count}/{r.emerged} = {r.rate(event):.3f} "
                         f"[{lo:.3f}, {hi:.3f}]")
        lines.append(f"| {labels.get(name, name)} | {r.episodes} | {r.emerged} | {cells[0]} | {cells[1]} | "
                     f"{_f(100 * r.goal_rate, 0)} % | {_f(r.travel_time_s)} |")
    return "\n".join(lines)


def format_comparisons(comparisons: Sequence[PairedComparison], labels: dict[str, str] | None = None) -> str:
    """Markdown table of paired comparisons (ratio = baseline rate / candidate rate)."""
    labels = labels or {}
    lines = ["| candidate vs baseline | event | pairs (scenarios) | events baseline / candidate | "
             "discordant (baseline only / candidate only) | McNemar p | ratio [95 % cluster CI] | claim | "
             "travel time change |", "|---|---|---:|---:|---:|---:|---|---|---:|"]
    for c in comparisons:
        if c.claim:
            claim = f"yes: {_f(c.ratio_low)}x or more fewer"
        else:
            claim = "no (lower bound <= 1)" if not c.ratio_low > 1.0 else "no (McNemar p >= 0.05)"
        lines.append(f"| {labels.get(c.candidate, c.candidate)} vs {labels.get(c.baseline, c.baseline)} | "
                     f"{c.event} | {c.pairs} ({c.clusters}) | {c.baseline_events} / {c.candidate_events} | "
                     f"{c.only_baseline} / {c.only_candidate} | {c.mcnemar_p:.3g} | {_f(c.ratio)} "
                     f"[{_f(c.ratio_low)}, {_f(c.ratio_high)}] | {claim} | "
                     f"{_f(100 * c.travel_time_change, 1)} % |")
    return "\n".join(lines)


# Cluster-aware estimates for the trade-off study -----------------------------------------------
#
# A cluster is a scene (the record's ``scenario``): every jittered episode of a study scene or an
# out-of-training family shares one. The bootstrap below resamples whole clusters; it is
# scipy.stats.bootstrap given one row per cluster (its sum and its count, ``paired=True``), so
# resampling rows is resampling clusters, and its BCa interval is used (the percentile interval
# of a ratio of sums undercovers with few clusters). No Jeffreys draw: the interval is meant to
# cover 95 %, and tests/benchmarks/test_statistics_coverage.py measures that it does.


def _sum_over_count(sums: np.ndarray, counts: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.sum(sums, axis=axis) / np.sum(counts, axis=axis)


def cluster_mean_interval(clusters: Sequence[Any], values: Sequence[float], confidence: float = 0.95,
                          n_boot: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """Mean of ``values`` and its cluster-bootstrap BCa interval.

    Parameters
    ----------
    clusters
        Cluster of each value (any hashable label; compared as strings).
    values
        One number per observation (an event as 0/1, a paired difference).
    confidence
        Coverage of the interval.
    n_boot
        Bootstrap resamples.
    seed
        Seed of the resampling.

    Returns
    -------
    tuple of float
        ``(mean, low, high)``: NaN without values; the interval collapses onto the mean when
        every cluster has the same mean (nothing to resample) or there is a single cluster.
    """
    require_range("confidence", confidence, 0.0, 1.0, high_inclusive=False)
    if not isinstance(n_boot, int) or n_boot < 1:
        raise InvalidInputError(f"n_boot must be a positive integer, got {n_boot!r}")
    x = np.asarray(values, dtype=float)
    if x.shape != (len(clusters),):
        raise InvalidInputError(f"clusters and values must have the same length, got {len(clusters)} "
                                f"and {x.shape}")
    if x.size == 0:
        return math.nan, math.nan, math.nan
    if not np.isfinite(x).all():
        raise InvalidInputError("values must be finite numbers")
    _, index = np.unique(np.asarray([str(c) for c in clusters]), return_inverse=True)
    sums = np.bincount(index, weights=x)
    counts = np.bincount(index).astype(float)
    mean = float(sums.sum() / counts.sum())
    per_cluster = sums / counts
    if sums.size < 2 or np.ptp(per_cluster) == 0.0:
        return mean, mean, mean
    from scipy.stats import bootstrap

    result = bootstrap((sums, counts), _sum_over_count, paired=True, vectorized=True,
                       confidence_level=confidence, n_resamples=n_boot, method="BCa",
                       random_state=np.random.default_rng(seed))
    low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
    if not (math.isfinite(low) and math.isfinite(high)):  # BCa undefined (degenerate jackknife)
        result = bootstrap((sums, counts), _sum_over_count, paired=True, vectorized=True,
                           confidence_level=confidence, n_resamples=n_boot, method="percentile",
                           random_state=np.random.default_rng(seed))
        low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
    return mean, low, high


def clustered_mcnemar_p(clusters: Sequence[Any], events_a: Sequence[bool] | np.ndarray,
                        events_b: Sequence[bool] | np.ndarray) -> float:
    """Two-sided p-value of McNemar's test for clustered pairs (Durkalski et al., 2003).

    With ``b_k`` / ``c_k`` the pairs of cluster ``k`` in which only the first / only the second
    policy had the event, ``X = (sum b_k - sum c_k)^2 / sum (b_k - c_k)^2`` is chi-squared with
    one degree of freedom under equal rates, whatever the correlation inside a cluster; with one
    pair per cluster it is McNemar's statistic without continuity correction.

    Parameters
    ----------
    clusters
        Cluster of each pair.
    events_a, events_b
        Whether the first / the second policy had the event in each pair.

    Returns
    -------
    float
        The p-value; 1 without discordant pairs.
    """
    a = np.asarray(events_a, dtype=bool)
    b = np.asarray(events_b, dtype=bool)
    if a.shape != (len(clusters),) or b.shape != a.shape:
        raise InvalidInputError("clusters and both event sequences must have the same length")
    if a.size == 0:
        return 1.0
    _, index = np.unique(np.asarray([str(c) for c in clusters]), return_inverse=True)
    diff = np.bincount(index, weights=(a & ~b).astype(float) - (b & ~a).astype(float))
    denominator = float(np.sum(diff * diff))
    if denominator == 0.0:
        return 1.0
    from scipy.stats import chi2

    return float(chi2.sf(float(diff.sum()) ** 2 / denominator, 1))


@dataclass(frozen=True)
class PairedTravelTime:
    """A candidate's travel time against a baseline's on the episodes both finished."""

    baseline: str
    """Policy compared against."""
    candidate: str
    """Policy compared."""
    pairs: int
    """Episodes both policies drove to the goal."""
    clusters: int
    """Distinct scenes among them."""
    baseline_mean_s: float
    """Baseline's mean travel time over those episodes [s]."""
    difference_s: float
    """Mean of candidate minus baseline travel time over those episodes [s]."""
    low_s: float
    """Lower end of its 95 % cluster-bootstrap interval [s]."""
    high_s: float
    """Upper end [s]."""

    @property
    def relative(self) -> float:
        """The difference as a fraction of the baseline's mean (NaN without pairs)."""
        return self.difference_s / self.baseline_mean_s if self.pairs else math.nan


def finished_episodes(records: Iterable[dict[str, Any]], policy: str) -> set[str]:
    """The episodes (``family/variation/seed``) that ``policy`` drove to the goal.

    Parameters
    ----------
    records
        Episode records.
    policy
        The policy.

    Returns
    -------
    set of str
        Episode ids, as :func:`paired_travel_time` takes them.
    """
    return {_episode_id(r) for r in records if r["policy"] == policy and r.get("outcome") == "goal"
            and r.get("travel_time_s") is not None and math.isfinite(float(r["travel_time_s"]))}


def paired_travel_time(records: Iterable[dict[str, Any]], baseline: str, candidate: str,
                       n_boot: int = 2000, seed: int = 0,
                       episodes: Collection[str] | None = None) -> PairedTravelTime:
    """Travel time of ``candidate`` minus ``baseline``, paired on the episodes both finished.

    The mean over each policy's own finished episodes is biased when one policy collides more:
    the episodes it fails to finish are the hard ones, and they drop out of its mean only.

    Parameters
    ----------
    records
        Episode records (``policy``, ``family``, ``variation``, ``seed``, ``outcome``,
        ``travel_time_s``, ``scenario``).
    baseline, candidate
        The two policies.
    n_boot
        Bootstrap resamples of the interval.
    seed
        Seed of the resampling.
    episodes
        Only these episode ids (:func:`finished_episodes`); e.g. the episodes every policy of a
        plot finished, so that all its points are differences on the same episodes.

    Returns
    -------
    PairedTravelTime
        NaN figures without common finished episodes.
    """
    by_policy: dict[str, dict[str, dict[str, Any]]] = {baseline: {}, candidate: {}}
    for r in records:
        if r["policy"] in by_policy and r.get("outcome") == "goal":
            t = r.get("travel_time_s")
            if t is not None and math.isfinite(float(t)):
                by_policy[r["policy"]][_episode_id(r)] = r
    common = sorted(set(by_policy[baseline]) & set(by_policy[candidate]))
    if episodes is not None:
        common = [k for k in common if k in episodes]
    clusters = [str(by_policy[baseline][k].get("scenario", by_policy[baseline][k]["family"])) for k in common]
    base = np.array([float(by_policy[baseline][k]["travel_time_s"]) for k in common])
    cand = np.array([float(by_policy[candidate][k]["travel_time_s"]) for k in common])
    mean, low, high = cluster_mean_interval(clusters, cand - base, n_boot=n_boot, seed=seed)
    return PairedTravelTime(baseline, candidate, len(common), len(set(clusters)),
                            float(base.mean()) if common else math.nan, mean, low, high)


@dataclass(frozen=True)
class PairedEventDifference:
    """A candidate's event rate against a baseline's on the same episodes, clusters respected."""

    baseline: str
    """Policy compared against."""
    candidate: str
    """Policy compared."""
    event: str
    """One of :data:`EVENTS` or :data:`ANY_COLLISION_EVENTS`."""
    pairs: int
    """Episodes both drove (for a pedestrian event: in which the pedestrian walked out for both)."""
    clusters: int
    """Distinct scenes among them."""
    baseline_events: int
    """Events of the baseline in the pairs."""
    candidate_events: int
    """Events of the candidate in the pairs."""
    difference: float
    """Candidate rate minus baseline rate (negative: the candidate is safer)."""
    low: float
    """Lower end of the 95 % cluster-bootstrap (BCa) interval of the difference."""
    high: float
    """Upper end."""
    clustered_p: float
    """Two-sided p of the clustered McNemar test (:func:`clustered_mcnemar_p`)."""
    exact_p: float
    """Two-sided p of McNemar's exact test, which treats the pairs as independent."""


def paired_event_difference(records: Iterable[dict[str, Any]], baseline: str, candidate: str,
                            event: str = "collision", n_boot: int = 2000, seed: int = 0
                            ) -> PairedEventDifference:
    """The paired difference of event rates, with a cluster-bootstrap interval and clustered test.

    Parameters
    ----------
    records
        Episode records (see :func:`compare_policies`).
    baseline, candidate
        The two policies.
    event
        One of :data:`EVENTS` (on the episodes in which the pedestrian walked out for both) or
        :data:`ANY_COLLISION_EVENTS` (on every episode both drove).
    n_boot
        Bootstrap resamples of the interval.
    seed
        Seed of the resampling.

    Returns
    -------
    PairedEventDifference
        NaN figures without pairs.
    """
    _check_event(event)
    every_episode = event in ANY_COLLISION_EVENTS
    by_policy: dict[str, dict[str, dict[str, Any]]] = {baseline: {}, candidate: {}}
    for r in records:
        if r["policy"] in by_policy and (every_episode or r.get("pedestrian_emerged")):
            by_policy[r["policy"]][_episode_id(r)] = r
    common = sorted(set(by_policy[baseline]) & set(by_policy[candidate]))
    clusters = [str(by_policy[baseline][k].get("scenario", by_policy[baseline][k]["family"])) for k in common]
    a = np.array([episode_event(by_policy[baseline][k], event) for k in common], dtype=bool)
    b = np.array([episode_event(by_policy[candidate][k], event) for k in common], dtype=bool)
    mean, low, high = cluster_mean_interval(clusters, b.astype(float) - a.astype(float), n_boot=n_boot,
                                            seed=seed)
    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(b & ~a))
    return PairedEventDifference(baseline, candidate, event, len(common), len(set(clusters)), int(a.sum()),
                                 int(b.sum()), mean, low, high, clustered_mcnemar_p(clusters, a, b),
                                 mcnemar_exact_p(only_a, only_b))


_P = TypeVar("_P")


def lower_left_front(points: Sequence[_P], x: Callable[[_P], float], y: Callable[[_P], float]) -> list[_P]:
    """The points no other point dominates in (x, y), lower being better in both, by increasing x.

    Parameters
    ----------
    points
        Any objects.
    x, y
        Their coordinates (e.g. travel time and collision rate); points with a non-finite
        coordinate are left out.

    Returns
    -------
    list
        The front, sorted by ``x``.
    """
    valid = [(x(p), y(p), p) for p in points]
    valid = [v for v in valid if math.isfinite(v[0]) and math.isfinite(v[1])]
    kept = [v for v in valid if not any(
        (w[0] <= v[0] and w[1] <= v[1]) and (w[0], w[1]) != (v[0], v[1]) for w in valid)]
    return [p for _x, _y, p in sorted(kept, key=lambda v: (v[0], v[1]))]
