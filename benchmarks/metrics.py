"""Episode metrics and their summary per policy.

Per-episode figures come from an :class:`~benchmarks.episode_log.EpisodeLog`
(:func:`episode_metrics`); :func:`summarize_by_policy` streams sweep records and aggregates
them per policy without holding the records in memory. The pedestrian collision rate is taken
over the episodes in which a pedestrian emerged, with the Wilson score interval
(:func:`wilson_interval`), which keeps its coverage for small counts and rates near 0.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from benchmarks.episode_log import EpisodeLog
from planner.mpc import body_lateral_extent
from preempt_base import InvalidInputError, JsonObject, JsonValue

__all__ = [
    "CYCLE_HISTOGRAM_EDGES_MS",
    "PolicySummary",
    "cycle_overruns",
    "cycle_time_histogram",
    "episode_metrics",
    "format_summary_table",
    "histogram_quantile_ms",
    "summarize_by_policy",
    "wilson_interval",
]

CYCLE_HISTOGRAM_EDGES_MS = np.concatenate([[0.0], np.geomspace(0.01, 1000.0, 401)])
"""Bin edges of the planner cycle-time histogram [ms]: 0, then 400 log-spaced bins (~3 % wide)."""


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Parameters
    ----------
    successes, trials
        Counts, ``0 <= successes <= trials``. With no trials the interval is (0, 1).
    confidence
        Two-sided confidence level in (0, 1).

    Returns
    -------
    (low, high)
    """
    if not 0 <= successes <= trials:
        raise InvalidInputError(f"need 0 <= successes <= trials, got {successes} of {trials}")
    if not 0.0 < confidence < 1.0:
        raise InvalidInputError(f"confidence must lie in (0, 1), got {confidence}")
    if trials == 0:
        return 0.0, 1.0
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + confidence / 2.0))
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials))
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


def cycle_time_histogram(cycle_times_s: np.ndarray) -> dict[str, int]:
    """Sparse histogram of planner cycle times on :data:`CYCLE_HISTOGRAM_EDGES_MS` (bin -> count).

    Parameters
    ----------
    cycle_times_s
        Planner cycle times [s].
    """
    ms = np.asarray(cycle_times_s, dtype=float) * 1e3
    ms = ms[np.isfinite(ms)]
    counts, _ = np.histogram(np.clip(ms, 0.0, CYCLE_HISTOGRAM_EDGES_MS[-1] * 0.999999),
                             CYCLE_HISTOGRAM_EDGES_MS)
    return {str(i): int(c) for i, c in enumerate(counts) if c}


def histogram_quantile_ms(histogram: dict[str, int], q: float) -> float:
    """Quantile ``q`` in [0, 1] of a cycle-time histogram [ms] (upper edge of the bin reached).

    Parameters
    ----------
    histogram
        A histogram of :func:`cycle_time_histogram`.
    q
        The quantile, in [0, 1].
    """
    if not histogram:
        return float("nan")
    idx = np.array(sorted(int(k) for k in histogram))
    counts = np.array([histogram[str(i)] for i in idx], dtype=float)
    cum = np.cumsum(counts) / counts.sum()
    pos = int(np.searchsorted(cum, q, side="left"))
    return float(CYCLE_HISTOGRAM_EDGES_MS[idx[min(pos, idx.size - 1)] + 1])


def _finite_or_nan(value: float) -> float:
    return float(value) if np.isfinite(value) else float("nan")


@dataclass(frozen=True)
class _LoggedBody:
    """The ego's body dimensions as the episode log records them (a ``BodyDimensions``)."""

    body_front_m: float
    rear_overhang_m: float
    half_width_m: float


def episode_metrics(log: EpisodeLog) -> JsonObject:
    """Figures of one episode from its log (see :class:`~benchmarks.episode_log.EpisodeLog`).

    Returns a flat dict: ``outcome``, ``collision`` (kind or None), ``pedestrian_emerged``,
    ``min_pedestrian_distance_m`` (body to pedestrian, NaN without a pedestrian),
    ``min_ttc_s`` (time to collision with a visible pedestrian in the ego's path),
    ``hazard_passing_speed_mps`` (ego speed when its reference point passes the first hazard's
    centre), ``travel_time_s`` (to the goal, ``EpisodeLog.goal_time_s``; NaN if not reached),
    ``peak_decel_mps2``, ``peak_jerk_mps3``, ``rms_jerk_mps3``, ``peak_lateral_accel_mps2``,
    ``max_envelope_violation_m`` (body outside the aggregated lateral envelope),
    ``max_speed_violation_mps``, ``cycle_time_*``, ``cycle_time_histogram`` and
    ``cycle_overruns`` (planner cycles that took longer than the control period, the logged
    samples' spacing: on a car, the command would have come late).

    Parameters
    ----------
    log
        The episode's log.
    """
    t = log.times_s
    speed = log.ego_states[:, 3]
    steer = log.ego_states[:, 4]
    accel = log.applied_inputs[:, 0]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.1
    jerk = np.diff(accel) / dt if accel.size > 1 else np.zeros(1)
    lateral = speed**2 * np.tan(steer) / log.wheelbase_m
    s, d = log.ego_s_m, log.ego_d_m
    hazard_speed = float("nan")
    if log.hazard_s_m.size:
        s_h = float(log.hazard_s_m[0])
        if s.size > 1 and s[-1] >= s_h >= s[0]:
            hazard_speed = float(np.interp(s_h, s, speed))
    body = _LoggedBody(log.ego_body_front_m, log.ego_rear_overhang_m, 0.5 * log.ego_width_m)
    frenet = np.column_stack([s, d, log.ego_heading_error_rad])
    right, left = body_lateral_extent(frenet, body)
    over_left = left - log.envelope_upper_m
    over_right = log.envelope_lower_m - right
    violation = np.nanmax(np.concatenate([[0.0], np.where(np.isfinite(over_left), over_left, np.nan),
                                          np.where(np.isfinite(over_right), over_right, np.nan)]))
    speed_over = speed - log.envelope_speed_upper_mps
    speed_violation = np.nanmax(np.concatenate([[0.0], np.where(np.isfinite(speed_over), speed_over,
                                                                np.nan)]))
    if np.isnan(log.cycle_times_s).all():  # no planner, no envelope: nothing to violate
        violation = speed_violation = float("nan")
    cycle = log.cycle_times_s[np.isfinite(log.cycle_times_s)]
    return {
        "outcome": log.outcome,
        "collision": log.collision,
        "pedestrian_emerged": bool(log.pedestrian_emerged),
        "pedestrian_collision": log.collision == "pedestrian",
        "min_pedestrian_distance_m": _finite_or_nan(log.min_pedestrian_distance_m),
        "min_ttc_s": _finite_or_nan(log.min_ttc_s),
        "hazard_passing_speed_mps": hazard_speed,
        "travel_time_s": float(log.goal_time_s) if log.outcome == "goal" else float("nan"),
        "distance_m": float(s[-1] - s[0]) if s.size else 0.0,
        "peak_decel_mps2": float(max(0.0, -np.min(accel))) if accel.size else 0.0,
        "peak_jerk_mps3": float(np.max(np.abs(jerk))),
        "rms_jerk_mps3": float(np.sqrt(np.mean(jerk**2))),
        "peak_lateral_accel_mps2": float(np.max(np.abs(lateral))),
        "max_envelope_violation_m": float(violation),
        "max_speed_violation_mps": float(speed_violation),
        "fallbacks": int(log.fallbacks),
        "cycle_time_median_ms": float(np.median(cycle) * 1e3) if cycle.size else float("nan"),
        "cycle_time_p99_ms": float(np.percentile(cycle, 99) * 1e3) if cycle.size else float("nan"),
        "cycle_time_max_ms": float(np.max(cycle) * 1e3) if cycle.size else float("nan"),
        "cycle_time_histogram": dict(cycle_time_histogram(cycle)),
        "cycle_overruns": cycle_overruns(log.cycle_times_s, dt),
    }


def cycle_overruns(cycle_times_s: np.ndarray, period_s: float) -> int:
    """How many planner cycles took longer than the control period (NaN entries: no planner)."""
    cycle = np.asarray(cycle_times_s, dtype=float)
    return int(np.count_nonzero(cycle[np.isfinite(cycle)] > period_s))


@dataclass
class PolicySummary:
    """Aggregate figures of one policy over a sweep."""

    policy: str
    """Policy name."""
    episodes: int = 0
    """Episodes counted."""
    emerged: int = 0
    """Episodes in which a pedestrian emerged."""
    pedestrian_collisions: int = 0
    """Episodes that ended in a collision with a pedestrian."""
    hazard_collisions: int = 0
    """Collisions with parked hazards."""
    boundary_collisions: int = 0
    """Road-boundary departures."""
    oncoming_collisions: int = 0
    """Collisions with oncoming traffic."""
    timeouts: int = 0
    """Episodes that neither reached the goal nor collided."""
    cycle_overruns: int = 0
    """Planner cycles, over every episode, that took longer than the control period."""
    _sums: dict[str, list[float]] = field(default_factory=dict, repr=False)
    _histogram: dict[str, int] = field(default_factory=dict, repr=False)

    _MEANS = ("min_pedestrian_distance_m", "min_ttc_s", "hazard_passing_speed_mps", "travel_time_s",
              "peak_decel_mps2", "peak_jerk_mps3", "rms_jerk_mps3", "peak_lateral_accel_mps2")
    _MAXES = ("max_envelope_violation_m", "max_speed_violation_mps")

    def add(self, record: Mapping[str, JsonValue]) -> None:
        """Count one episode record.

        Parameters
        ----------
        record
            One episode record of a sweep file.
        """
        self.episodes += 1
        self.emerged += bool(record.get("pedestrian_emerged"))
        collision = record.get("collision")
        self.pedestrian_collisions += collision == "pedestrian"
        self.hazard_collisions += collision == "hazard"
        self.boundary_collisions += collision == "road_boundary"
        self.oncoming_collisions += collision == "oncoming"
        self.timeouts += record.get("outcome") == "timeout"
        self.cycle_overruns += int(_figure(record, "cycle_overruns") or 0)
        for name in self._MEANS:
            value = _figure(record, name)
            if value is not None and math.isfinite(value):
                acc = self._sums.setdefault(name, [0.0, 0.0])
                acc[0] += float(value)
                acc[1] += 1
        for name in self._MAXES:
            value = _figure(record, name)
            if value is not None and math.isfinite(value):
                acc = self._sums.setdefault(name, [0.0, 0.0])
                acc[0] = max(acc[0], float(value))
                acc[1] += 1
        histogram = record.get("cycle_time_histogram") or {}
        if not isinstance(histogram, Mapping):
            raise InvalidInputError(f"episode record field 'cycle_time_histogram' must be an object of "
                                    f"counts, got {histogram!r}")
        for key in histogram:
            self._histogram[key] = self._histogram.get(key, 0) + int(
                _figure(histogram, key, "cycle_time_histogram bin") or 0)

    def mean(self, name: str) -> float:
        """Mean of a per-episode figure over the episodes where it is defined (NaN if none).

        Parameters
        ----------
        name
            Name of a per-episode figure of the records.
        """
        acc = self._sums.get(name)
        return acc[0] / acc[1] if acc and acc[1] else float("nan")

    def maximum(self, name: str) -> float:
        """Largest value of a per-episode maximum figure (NaN if none).

        Parameters
        ----------
        name
            Name of a per-episode maximum figure of the records.
        """
        acc = self._sums.get(name)
        return acc[0] if acc and acc[1] else float("nan")

    @property
    def pedestrian_collision_rate(self) -> float:
        """Collisions per emerged pedestrian (NaN if none emerged)."""
        return self.pedestrian_collisions / self.emerged if self.emerged else float("nan")

    @property
    def pedestrian_collision_interval(self) -> tuple[float, float]:
        """95 % Wilson interval of :attr:`pedestrian_collision_rate`."""
        return wilson_interval(self.pedestrian_collisions, self.emerged)

    def cycle_time_ms(self, q: float) -> float:
        """Quantile of the planner cycle time over every cycle of the policy [ms].

        Parameters
        ----------
        q
            The quantile, in [0, 1].
        """
        return histogram_quantile_ms(self._histogram, q)


def _figure(record: Mapping[str, JsonValue], name: str, what: str = "episode record field") -> float | None:
    """The number ``record[name]``, None when it is absent or null (JSON's undefined figure)."""
    value = record.get(name)
    if value is None:
        return None
    if not isinstance(value, int | float):
        raise InvalidInputError(f"{what} {name!r} must be a number or null, got {value!r}")
    return float(value)


def summarize_by_policy(records: Iterable[Mapping[str, JsonValue]],
                        order: Sequence[str] = ()) -> dict[str, PolicySummary]:
    """Aggregate streamed episode records per policy.

    Policies named in ``order`` come first, in that order; others follow as they first appear.

    Parameters
    ----------
    records
        Episode records (:func:`read_records`).
    order
        Policies to list first, in this order.
    """
    out: dict[str, PolicySummary] = {}
    for record in records:
        policy = str(record["policy"])
        out.setdefault(policy, PolicySummary(policy)).add(record)
    rank = {name: i for i, name in enumerate(order)}
    return dict(sorted(out.items(), key=lambda item: rank.get(item[0], len(rank))))


def _fmt(value: float, digits: int = 2) -> str:
    return "n/a" if not np.isfinite(value) else f"{value:.{digits}f}"


def format_summary_table(summaries: dict[str, PolicySummary]) -> str:
    """Markdown table of the per-policy summaries.

    Parameters
    ----------
    summaries
        Policy name -> its summary (:func:`summarize_by_policy`).
    """
    header = ("| policy | episodes | emerged | ped. collision rate [95 % CI] | hazard/boundary/oncoming "
              "collisions | timeouts | min ped. distance [m] | min TTC [s] | speed at hazard [m/s] | "
              "travel time [s] | peak decel [m/s^2] | peak jerk [m/s^3] | peak lat. accel [m/s^2] | "
              "max envelope violation [m] | cycle median / p99 [ms] |")
    lines = [header, "|" + "---|" * 15]
    for name, s in summaries.items():
        lo, hi = s.pedestrian_collision_interval
        rate = s.pedestrian_collision_rate
        rate_text = "n/a" if not np.isfinite(rate) else f"{rate:.3f} [{lo:.3f}, {hi:.3f}]"
        lines.append(
            f"| {name} | {s.episodes} | {s.emerged} | {rate_text} | {s.hazard_collisions}/"
            f"{s.boundary_collisions}/{s.oncoming_collisions} | {s.timeouts} | "
            f"{_fmt(s.mean('min_pedestrian_distance_m'))} | {_fmt(s.mean('min_ttc_s'))} | "
            f"{_fmt(s.mean('hazard_passing_speed_mps'))} | {_fmt(s.mean('travel_time_s'))} | "
            f"{_fmt(s.mean('peak_decel_mps2'))} | {_fmt(s.mean('peak_jerk_mps3'))} | "
            f"{_fmt(s.mean('peak_lateral_accel_mps2'))} | {_fmt(s.maximum('max_envelope_violation_m'), 3)}"
            f" | {_fmt(s.cycle_time_ms(0.5), 3)} / {_fmt(s.cycle_time_ms(0.99), 3)} |"
        )
    return "\n".join(lines)
