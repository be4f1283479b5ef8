"""The paper's analysis of the hazard study.

Procedure
---------
1. Keep the non-collision ("good") runs only.
2. Express each run in the hazard-centric frame (ROS convention): ``y = s - s_hazard`` forward,
   ``x = d - d_hazard`` to the left.
3. **D_thresh** (documented estimator). Per run, the lateral deviation away from the hazard is
   ``e(y) = sign * (x(y) - x0)`` with ``x0`` the median lateral position over the baseline
   window (``baseline_window_m`` before the hazard) and ``sign = +1`` for a right-side hazard.
   Over the samples from ``fit_lead_m`` before the last one still below ``quiet_fraction`` of
   the peak up to the first one where ``e`` reaches ``onset_fraction`` of it, a hinge
   ``e = b + a * max(0, y - y0)^2`` is fitted by least squares (``y0`` on a 0.1 m grid; offset
   ``b`` and ``a >= 0`` in closed form); the run's onset distance is ``-y0``. The peak is taken
   up to ``peak_window_end_m``. Runs whose peak deviation is below
   ``min_evasion_m`` did not evade and have none. The D_thresh of a traffic condition and
   independent variable (small = van, large = truck, near, far) is the mean over its runs.
4. **Binning.** Speed and sub-lane (0.2 m strips, index 0 at the right road edge) are averaged
   in 0.5 m bins of ``y``. Only bins after D_thresh are used: ``-D_thresh(traffic) <= y <=
   window_end_m``, where ``D_thresh(traffic)`` is the estimate over all runs of that traffic
   condition, so the two levels being compared have bins of equal cardinality.
5. **Tests.** Per user, traffic condition, factor (size: van vs truck; closeness: near vs far)
   and dependent variable (sub-lane, speed): the user's bins of the two levels are paired by
   bin and by the other factor's level (e.g. van-near with truck-near, van-far with truck-far)
   and compared with ``scipy.stats.ttest_rel`` and ``scipy.stats.wilcoxon``. At the population
   level, each user's mean paired difference enters both tests across users (against zero).
   Samples from the moment a pedestrian starts walking out are left out of the bins
   (``drop_after_pedestrian``): from then on the driver reacts to the pedestrian rather than
   pre-empting the hazard, and one emergency stop would dominate a user's speed difference.
6. **Point of maximum curvature.** The mean lateral profile of each group (each run linearly
   interpolated at the 0.5 m bin centres, then averaged over the group's runs) is smoothed
   with a quintic smoothing spline (``scipy.interpolate.UnivariateSpline``, ``k = 5``, smoothing
   ``n * spline_noise_m^2``); the curvature ``x'' / (1 + x'^2)^1.5`` is evaluated on a 0.1 m
   grid and the ``y`` of its largest magnitude within ``[-D_thresh, curvature_window_end_m]``
   (the pre-emptive part, up to the hazard's centre) is reported.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
from scipy import interpolate, stats

from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios.families import is_parked_row
from scenarios.road import SUB_LANE_WIDTH_M
from study.demonstrations import DemonstrationSet, Run

__all__ = [
    "INDEPENDENT_VARIABLES",
    "AnalysisSettings",
    "GroupResult",
    "StudyAnalysis",
    "TestResult",
    "analyze_demonstrations",
    "bin_run",
    "estimate_onset_distance_m",
    "max_curvature_point_m",
    "paper_table1",
]

INDEPENDENT_VARIABLES = ("small", "large", "near", "far")
_FACTORS = {"size": ("small", "large"), "closeness": ("near", "far")}
_DEPENDENT = ("sub_lane", "speed")


@dataclass(frozen=True)
class AnalysisSettings:
    """Numbers of the analysis procedure (see the module docstring)."""

    bin_m: float = 0.5
    """Bin length along the road [m] (the paper's 0.5 m)."""
    baseline_window_m: tuple[float, float] = (-85.0, -60.0)
    """Hazard-frame ``y`` range giving each run's undisturbed lateral position [m]."""
    onset_fraction: float = 0.5
    """The onset hinge is fitted up to this fraction of the peak deviation."""
    quiet_fraction: float = 0.1
    """Deviation below this fraction of the peak counts as still at the baseline."""
    fit_lead_m: float = 15.0
    """The onset fit starts this far before the last baseline-level sample [m]."""
    peak_window_end_m: float = 10.0
    """The peak evasion is taken over ``y`` up to this [m] (past the hazard's front end)."""
    min_evasion_m: float = 0.2
    """Smallest peak deviation counted as an evasion [m]."""
    window_end_m: float = 5.0
    """Last hazard-frame ``y`` of the analysed window [m]."""
    curvature_window_end_m: float = 0.0
    """The point of maximum curvature is searched up to this ``y``: the pre-emptive part of the path,
    before the hazard's centre [m]."""
    spline_noise_m: float = 0.005
    """Assumed noise of the mean lateral profile for the smoothing spline [m]."""
    significance: float = 0.05
    """Significance level for counting users."""
    drop_after_pedestrian: bool = True
    """Leave samples from the moment a pedestrian starts walking out of the bins."""

    def __post_init__(self) -> None:
        require_range("bin_m", self.bin_m, 0.0, 10.0, unit="m")
        require_range("onset_fraction", self.onset_fraction, 0.0, 1.0)
        require_range("quiet_fraction", self.quiet_fraction, 0.0, 1.0, low_inclusive=True)
        require_range("fit_lead_m", self.fit_lead_m, 0.0, 200.0, low_inclusive=True, unit="m")
        require_range("peak_window_end_m", self.peak_window_end_m, -50.0, 100.0, unit="m")
        require_range("min_evasion_m", self.min_evasion_m, 0.0, 10.0, unit="m")
        require_range("window_end_m", self.window_end_m, -50.0, 100.0, unit="m")
        require_range("curvature_window_end_m", self.curvature_window_end_m, -50.0, 100.0, unit="m")
        require_range("spline_noise_m", self.spline_noise_m, 0.0, 1.0, unit="m")
        require_range("significance", self.significance, 0.0, 1.0)
        lo, hi = self.baseline_window_m
        if not lo < hi:
            raise InvalidInputError(f"baseline_window_m must be increasing, got {self.baseline_window_m}")


def paper_table1() -> list[dict]:
    """The paper's Table 1 as shipped with the package (``paper_table1.json``)."""
    text = resources.files("study").joinpath("paper_table1.json").read_text(encoding="utf-8")
    return list(json.loads(text)["rows"])


def _deviation(run: Run, settings: AnalysisSettings) -> tuple[np.ndarray, np.ndarray]:
    x, y = run.hazard_frame()
    lo, hi = settings.baseline_window_m
    base = (y >= lo) & (y <= hi)
    x0 = float(np.median(x[base])) if np.any(base) else float(x[0])
    return y, run.hazard.sign * (x - x0)


def estimate_onset_distance_m(
    y_m: np.ndarray, deviation_m: np.ndarray, settings: AnalysisSettings | None = None
) -> float:
    """Onset distance ``-y0`` of a hinge ``a * max(0, y - y0)^2`` fitted to the deviation's rise.

    Returns NaN when the peak deviation before ``peak_window_end_m`` is below ``min_evasion_m``.

    Parameters
    ----------
    y_m
        Hazard-frame positions along the road of one run's samples [m].
    deviation_m
        The run's lateral deviation from its start at those positions [m].
    settings
        Window and minimum evasion; the defaults when None.
    """
    settings = settings if settings is not None else AnalysisSettings()
    y = np.asarray(y_m, dtype=float)
    e = np.asarray(deviation_m, dtype=float)
    before = y <= settings.peak_window_end_m
    if not np.any(before):
        return math.nan
    peak = float(np.max(e[before]))
    if peak < settings.min_evasion_m:
        return math.nan
    k = int(np.argmax(before & (e >= settings.onset_fraction * peak)))
    # Fit only the rise itself: from ``fit_lead_m`` before the last sample still at the baseline
    # level, so slow wander far ahead of the evasion cannot pose as an early start.
    quiet = np.flatnonzero(e[: k + 1] <= settings.quiet_fraction * peak)
    start_y = y[quiet[-1]] - settings.fit_lead_m if len(quiet) else settings.baseline_window_m[0]
    idx = np.arange(len(y))
    sel = (y >= max(start_y, settings.baseline_window_m[0])) & (idx <= k)
    yy, ee = y[sel], e[sel]
    if len(yy) < 4:
        return math.nan
    # Least squares of e = b + a * max(0, y - y0)^2 for every y0 on the grid: a free offset b
    # absorbs what is left of the lane-keeping wander around the baseline.
    grid = np.arange(yy[0], yy[-1], 0.1)
    h = np.maximum(0.0, yy[None, :] - grid[:, None]) ** 2
    n = len(yy)
    sh, shh = h.sum(axis=1), np.einsum("ij,ij->i", h, h)
    se, she = ee.sum(), h @ ee
    det = n * shh - sh**2
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(det > 1e-12, (n * she - sh * se) / det, 0.0)
    a = np.maximum(a, 0.0)
    b = (se - a * sh) / n
    residual = np.sum((ee[None, :] - b[:, None] - a[:, None] * h) ** 2, axis=1)
    return float(-grid[int(np.argmin(residual))])


def bin_run(
    run: Run, settings: AnalysisSettings | None = None, y_range_m: tuple[float, float] = (-90.0, 30.0)
) -> dict[str, np.ndarray]:
    """0.5 m bins of a run in the hazard frame.

    Bin centres ``y_m`` and the mean ``x_m`` (lateral), ``sub_lane`` and ``speed`` per bin (NaN for empty
    bins; with ``drop_after_pedestrian``, samples
    from the first one where the pedestrian walks are left out).

    Parameters
    ----------
    run
        One demonstration run.
    settings
        Bin width and the pedestrian rule; the defaults when None.
    y_range_m
        Hazard-frame range ``(first, last)`` the bins cover [m].
    """
    settings = settings if settings is not None else AnalysisSettings()
    x, y = run.hazard_frame()
    edges = np.arange(y_range_m[0], y_range_m[1] + 1e-9, settings.bin_m)
    idx = np.digitize(y, edges) - 1
    n = len(edges) - 1
    ok = (idx >= 0) & (idx < n)
    if settings.drop_after_pedestrian:
        walking = np.flatnonzero(run.ped_walking == 1.0)
        if len(walking):
            ok[walking[0] :] = False
    sub_lane = np.floor((run.d_m - run.lane_right_m) / SUB_LANE_WIDTH_M)
    out = {"y_m": 0.5 * (edges[:-1] + edges[1:])}
    counts = np.bincount(idx[ok], minlength=n).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        for name, values in (("x_m", x), ("sub_lane", sub_lane), ("speed", run.speed_mps)):
            sums = np.bincount(idx[ok], weights=values[ok], minlength=n)
            out[name] = np.where(counts > 0, sums / counts, np.nan)
    return out


def max_curvature_point_m(
    y_m: np.ndarray, x_m: np.ndarray, window: tuple[float, float], noise_m: float = 0.005
) -> float:
    """``y`` of the largest curvature magnitude of a smoothing spline of ``x(y)`` within ``window``.

    Parameters
    ----------
    y_m
        Positions along the road (hazard frame) [m].
    x_m
        Lateral positions at ``y_m`` [m]; NaN entries are left out.
    window
        ``(low, high)`` range of ``y`` searched [m].
    noise_m
        Assumed noise of ``x``: the spline's smoothing is ``n * noise_m^2`` [m].

    Returns
    -------
    float
        The ``y`` of the largest curvature magnitude [m], NaN with fewer than six samples or an
        empty window.
    """
    y = np.asarray(y_m, dtype=float)
    x = np.asarray(x_m, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    y, x = y[ok], x[ok]
    if len(y) < 6:
        return math.nan
    # Quintic, not cubic: a cubic spline's second derivative is piecewise linear, so its largest
    # curvature always sits on a knot and the point jumps between the knots the fit picks (up to
    # 1.2 m off the true peak of a bump placed off the bins); a quintic's is a smooth quartic.
    spline = interpolate.UnivariateSpline(y, x, k=5, s=len(y) * noise_m**2)
    grid = np.arange(max(window[0], y[0]), min(window[1], y[-1]), 0.1)
    if len(grid) == 0:
        return math.nan
    d1, d2 = spline.derivative(1)(grid), spline.derivative(2)(grid)
    kappa = np.abs(d2) / (1.0 + d1**2) ** 1.5
    return float(grid[int(np.argmax(kappa))])


@dataclass(frozen=True)
class GroupResult:
    """Table 1 entries of one traffic condition and independent variable."""

    traffic: str
    """``"uni"`` or ``"bi"``."""
    independent_variable: str
    """``"small"``, ``"large"``, ``"near"`` or ``"far"``."""
    d_thresh_m: float
    """Mean onset distance over the group's runs [m]."""
    d_thresh_sd_m: float
    """Standard deviation of the runs' onset distances [m]."""
    max_curvature_point_m: float
    """Hazard-frame ``y`` of the largest curvature of the mean path [m]."""
    n_runs: int
    """Good runs in the group."""
    n_without_evasion: int
    """Good runs in which no evasion was detected."""


@dataclass(frozen=True)
class TestResult:
    """Both tests of one traffic condition, factor and dependent variable."""

    traffic: str
    """``"uni"`` or ``"bi"``."""
    factor: str
    """``"size"`` or ``"closeness"``."""
    dependent_variable: str
    """``"sub_lane"`` or ``"speed"``."""
    ttest_p: float
    """Population level: paired t-test over users' mean differences."""
    wilcoxon_p: float
    """Population level: Wilcoxon signed-rank test over users' mean differences."""
    mean_difference: float
    """Mean over users of their mean paired difference (second level - first level), e.g. large - small."""
    n_users: int
    """Users with at least one pair of good runs."""
    users_significant_ttest: int
    """Users whose own paired t-test gives p < significance."""
    users_significant_wilcoxon: int
    """Users whose own Wilcoxon test gives p < significance."""
    per_user: dict = field(default_factory=dict, compare=False)
    """driver_id -> (ttest p, wilcoxon p, n bins)."""


@dataclass(frozen=True)
class StudyAnalysis:
    """Everything the report shows."""

    groups: tuple[GroupResult, ...]
    """Table 1 rows."""
    tests: tuple[TestResult, ...]
    """The significance tests."""
    d_thresh_by_traffic_m: dict
    """Traffic -> D_thresh over all its runs [m] (start of the analysed window)."""
    profiles: dict
    """Scenario -> {"y_m", "x_mean", "x_sd", "speed_mean", "speed_sd", "n"} of binned good runs
    (``parked-row`` scenes too, in their first car's frame)."""
    n_runs: int
    """Runs of the study scenes in the dataset (``parked-row`` runs are not counted)."""
    n_good: int
    """Runs analysed."""
    drivers_hitting_pedestrian: int
    """Drivers who hit the pedestrian at least once."""
    n_drivers: int
    """Drivers in the dataset."""
    settings: AnalysisSettings
    """Settings used."""


def _interpolated(run: Run, y_bins: np.ndarray) -> dict[str, np.ndarray]:
    """A run's lateral position and speed interpolated at the bin centres (NaN outside the run).

    At 10 Hz and about 10 m/s a run has one sample per metre, so some of its 0.5 m bins are
    empty; profiles for plots and curvature use interpolation instead, the tests use the bins.
    """
    x, y = run.hazard_frame()
    order = np.argsort(y)
    y, x, v = y[order], x[order], run.speed_mps[order]
    inside = (y_bins >= y[0]) & (y_bins <= y[-1])
    return {
        "x_m": np.where(inside, np.interp(y_bins, y, x), np.nan),
        "speed": np.where(inside, np.interp(y_bins, y, v), np.nan),
    }


def _nanmean(rows: np.ndarray) -> np.ndarray:
    """Column means ignoring NaN; an all-NaN column stays NaN without a warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(rows, axis=0)


def _levels(run: Run) -> dict[str, str]:
    return {"size": run.size, "closeness": run.hazard.closeness}


def _pvalues(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    diff = b - a
    if len(diff) < 2:
        return math.nan, math.nan
    if np.allclose(diff, 0.0):
        return 1.0, 1.0
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        # Near-identical samples (e.g. a speed plan without noise) only cost precision.
        warnings.simplefilter("ignore", RuntimeWarning)
        t_p = float(stats.ttest_rel(a, b).pvalue)
        # Exact null distribution for small samples without ties or zeros, the normal
        # approximation otherwise (scipy's permutation fallback costs seconds per call).
        magnitudes = np.abs(diff)
        exact = len(diff) <= 25 and np.all(magnitudes > 0) and len(np.unique(magnitudes)) == len(diff)
        w_p = float(stats.wilcoxon(a, b, method="exact" if exact else "approx").pvalue)
    return (1.0 if math.isnan(t_p) else t_p), w_p


def analyze_demonstrations(
    data: DemonstrationSet | Sequence[Run], settings: AnalysisSettings | None = None
) -> StudyAnalysis:
    """Run the paper's analysis (module docstring) on a dataset.

    Parameters
    ----------
    data
        A dataset, or its runs.
    settings
        Binning, onset and test settings; the paper's when None.
    """
    settings = settings if settings is not None else AnalysisSettings()
    every_run = list(data.runs if isinstance(data, DemonstrationSet) else data)
    # Rows of parked cars are not one of the paper's conditions (one van or truck, near or far):
    # they are kept out of Table 1 and the tests and only get their mean profiles.
    rows = [r for r in every_run if is_parked_row(r.scenario)]
    runs = [r for r in every_run if not is_parked_row(r.scenario)]
    if not runs:
        raise InvalidInputError("the dataset has no runs of the study scenes to analyse")
    good = [r for r in runs if r.good]
    if not good:
        raise InvalidInputError("the dataset has no good (collision-free) runs to analyse")
    onset = {r.run_id: estimate_onset_distance_m(*_deviation(r, settings), settings) for r in good}
    binned = {r.run_id: bin_run(r, settings) for r in good}
    sampled = {r.run_id: _interpolated(r, binned[r.run_id]["y_m"]) for r in good}

    d_by_traffic = {}
    for traffic in ("uni", "bi"):
        values = [onset[r.run_id] for r in good if r.road_type == traffic and math.isfinite(onset[r.run_id])]
        d_by_traffic[traffic] = float(np.mean(values)) if values else math.nan

    groups = []
    for traffic in ("uni", "bi"):
        for iv in INDEPENDENT_VARIABLES:
            members = [r for r in good if r.road_type == traffic and iv in _levels(r).values()]
            d = np.array([onset[r.run_id] for r in members])
            finite = d[np.isfinite(d)]
            d_mean = float(np.mean(finite)) if len(finite) else math.nan
            point = math.nan
            if members and math.isfinite(d_mean):
                xs = np.vstack([sampled[r.run_id]["x_m"] for r in members])
                y_bins = binned[members[0].run_id]["y_m"]
                mean_x = _nanmean(xs)
                point = max_curvature_point_m(
                    y_bins, mean_x, (-d_mean, settings.curvature_window_end_m), settings.spline_noise_m
                )
            groups.append(
                GroupResult(
                    traffic,
                    iv,
                    d_mean,
                    float(np.std(finite)) if len(finite) else math.nan,
                    point,
                    len(members),
                    int(np.sum(~np.isfinite(d))),
                )
            )

    tests = []
    drivers = sorted({r.driver_id for r in runs})
    for traffic in ("uni", "bi"):
        start = d_by_traffic[traffic]
        for factor, (first, second) in _FACTORS.items():
            other = "closeness" if factor == "size" else "size"
            for dv in _DEPENDENT:
                per_user: dict[int, tuple[float, float, int]] = {}
                user_effects = []
                for driver in drivers:
                    mine = [r for r in good if r.driver_id == driver and r.road_type == traffic]
                    a_all, b_all = [], []
                    for other_level in {_levels(r)[other] for r in mine}:
                        ra = [
                            r
                            for r in mine
                            if _levels(r)[factor] == first and _levels(r)[other] == other_level
                        ]
                        rb = [
                            r
                            for r in mine
                            if _levels(r)[factor] == second and _levels(r)[other] == other_level
                        ]
                        if not ra or not rb or not math.isfinite(start):
                            continue
                        ya = binned[ra[0].run_id]["y_m"]
                        va = _nanmean(np.vstack([binned[r.run_id][dv] for r in ra]))
                        vb = _nanmean(np.vstack([binned[r.run_id][dv] for r in rb]))
                        keep = (
                            (ya >= -start) & (ya <= settings.window_end_m) & np.isfinite(va) & np.isfinite(vb)
                        )
                        a_all.append(va[keep])
                        b_all.append(vb[keep])
                    if not a_all:
                        continue
                    a, b = np.concatenate(a_all), np.concatenate(b_all)
                    if len(a) == 0:
                        continue
                    per_user[driver] = (*_pvalues(a, b), len(a))
                    user_effects.append(float(np.mean(b - a)))
                effects = np.array(user_effects)
                ua, ub = np.zeros_like(effects), effects
                t_p, w_p = _pvalues(ua, ub)
                alpha = settings.significance
                tests.append(
                    TestResult(
                        traffic,
                        factor,
                        dv,
                        t_p,
                        w_p,
                        float(np.mean(ub - ua)) if len(ua) else math.nan,
                        len(per_user),
                        sum(1 for v in per_user.values() if v[0] < alpha),
                        sum(1 for v in per_user.values() if v[1] < alpha),
                        per_user,
                    )
                )

    profiles = {}
    good_rows = [r for r in rows if r.good]
    binned.update({r.run_id: bin_run(r, settings) for r in good_rows})
    sampled.update({r.run_id: _interpolated(r, binned[r.run_id]["y_m"]) for r in good_rows})
    for name in sorted({r.scenario for r in (*good, *good_rows)}):
        members = [r for r in (*good, *good_rows) if r.scenario == name]
        xs = np.vstack([sampled[r.run_id]["x_m"] for r in members])
        vs = np.vstack([sampled[r.run_id]["speed"] for r in members])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN bins stay NaN
            profiles[name] = {
                "y_m": binned[members[0].run_id]["y_m"],
                "x_mean": np.nanmean(xs, axis=0),
                "x_sd": np.nanstd(xs, axis=0),
                "speed_mean": np.nanmean(vs, axis=0),
                "speed_sd": np.nanstd(vs, axis=0),
                "n": len(members),
                "hazard_length_m": members[0].hazard.length_m,
                "hazard_width_m": members[0].hazard.width_m,
                "lane_right_x_m": members[0].lane_right_m - members[0].hazard.d_m,
            }
    return StudyAnalysis(
        groups=tuple(groups),
        tests=tuple(tests),
        d_thresh_by_traffic_m=d_by_traffic,
        profiles=profiles,
        n_runs=len(runs),
        n_good=len(good),
        drivers_hitting_pedestrian=len({r.driver_id for r in runs if r.collision == "pedestrian"}),
        n_drivers=len(drivers),
        settings=settings,
    )
