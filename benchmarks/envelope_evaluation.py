"""Leave-one-driver-out evaluation of the learned envelopes against a per-bin baseline.

For every driver, both envelope models are trained on the *other* drivers' good demonstrations
and asked how much of the held-out driver's good demonstrations lie inside their
``mean +/- k std`` band (k = 1 by default), for the car's centre:

* **key-frame model**: the scenario models of :func:`constraints.train_models` (and, for
  comparison, the same trained with ``spread_along_road=False``);
* **per-bin baseline**: for every 0.5 m bin of hazard-relative distance, the mean and standard
  deviation over demonstrations of the lateral offset and speed (each demonstration first
  averaged within the bin), linearly interpolated between bin centres.

Both use the same standard-deviation floors, and both are scored on the same stretch of road:
from the key-frame model's D_thresh point to its last key-frame, where the learned envelope is
active. A sample is inside when its lateral offset *and* its speed are inside the band; a
trajectory counts as inside when at least ``trajectory_share`` of its samples are.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from constraints._hazard_geometry import hazard_side_sign
from constraints.model import ScenarioModelSet
from constraints.training import TrainingSettings, train_models
from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios import to_hazard_frame
from study import DemonstrationSet, Run

__all__ = ["BinnedEnvelopeModel", "EnvelopeScore", "LeaveOneDriverOutResult", "format_evaluation",
           "leave_one_driver_out"]

BIN_WIDTH_M = 0.5
"""Bin width of the baseline along the road (the study's analysis bins) [m]."""
KEYFRAME_MODEL = "key-frame model"
"""Label of the learned scenario models."""
PLAIN_KEYFRAME_MODEL = "key-frame, plain"
"""Label of the learned models without the along-road spread folded in."""
BASELINE_MODEL = "per-bin baseline"
"""Label of the per-bin mean +/- std baseline."""


def _hazard_frame_track(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y, x mirrored to a right-side hazard, speed) of one run."""
    x, y = to_hazard_frame(run.s_m, run.d_m, run.hazard)
    return np.asarray(y, float), hazard_side_sign(run.hazard) * np.asarray(x, float), np.asarray(
        run.speed_mps, float)


@dataclass(frozen=True)
class BinnedEnvelopeModel:
    """Per-bin mean and standard deviation of lateral offset and speed, per scenario."""

    centres_m: dict[str, np.ndarray]
    """Bin centres (hazard-relative distance) per scenario [m]."""
    values: dict[str, np.ndarray]
    """Per scenario, shape (4, bins): lateral mean, lateral std [m], speed mean, speed std [m/s]."""

    @classmethod
    def fit(cls, runs: Sequence[Run], min_lateral_std_m: float = 0.05, min_speed_std_mps: float = 0.1,
            window_m: tuple[float, float] = (-70.0, 40.0)) -> BinnedEnvelopeModel:
        """Fit on good runs grouped by scenario (each run averaged within a bin first).

        Parameters
        ----------
        runs
            Demonstration runs (the caller picks the good ones), grouped by their scenario.
        min_lateral_std_m
            Floor of the lateral spread per bin [m].
        min_speed_std_mps
            Floor of the speed spread per bin [m/s].
        window_m
            Hazard-frame range ``(first, last)`` of the bins [m].
        """
        edges = np.arange(window_m[0], window_m[1] + BIN_WIDTH_M, BIN_WIDTH_M)
        groups: dict[str, list[Run]] = defaultdict(list)
        for run in runs:
            groups[str(run.scenario)].append(run)
        centres, values = {}, {}
        for name, members in groups.items():
            lateral = np.full((len(members), edges.size - 1), np.nan)
            speed = np.full_like(lateral, np.nan)
            for row, run in enumerate(members):
                y, x, v = _hazard_frame_track(run)
                index = np.digitize(y, edges) - 1
                inside = (index >= 0) & (index < edges.size - 1)
                counts = np.bincount(index[inside], minlength=edges.size - 1)
                filled = counts > 0
                lateral[row, filled] = (np.bincount(index[inside], x[inside], edges.size - 1)[filled]
                                        / counts[filled])
                speed[row, filled] = (np.bincount(index[inside], v[inside], edges.size - 1)[filled]
                                      / counts[filled])
            covered = np.sum(np.isfinite(lateral), axis=0) >= 2
            if covered.sum() < 2:
                continue
            with np.errstate(invalid="ignore"):
                stats = np.vstack([
                    np.nanmean(lateral[:, covered], axis=0),
                    np.maximum(np.nanstd(lateral[:, covered], axis=0, ddof=1), min_lateral_std_m),
                    np.nanmean(speed[:, covered], axis=0),
                    np.maximum(np.nanstd(speed[:, covered], axis=0, ddof=1), min_speed_std_mps),
                ])
            centres[name] = 0.5 * (edges[:-1] + edges[1:])[covered]
            values[name] = stats
        return cls(centres, values)

    def evaluate(self, scenario: str, y_m: np.ndarray) -> tuple[np.ndarray, ...]:
        """Lateral mean, lateral std, speed mean, speed std at distances ``y_m``.

        Parameters
        ----------
        scenario
            A scenario the model was fitted on.
        y_m
            Hazard-frame distances along the road [m].
        """
        if scenario not in self.centres_m:
            raise InvalidInputError(f"the baseline has no scenario {scenario!r}")
        c, v = self.centres_m[scenario], self.values[scenario]
        return tuple(np.interp(y_m, c, row) for row in v)


@dataclass(frozen=True)
class EnvelopeScore:
    """How much of the held-out data one envelope model contains."""

    model: str
    """Model label."""
    lateral_inside: float
    """Share of samples whose lateral offset is inside the band."""
    speed_inside: float
    """Share of samples whose speed is inside the band."""
    both_inside: float
    """Share of samples inside in both."""
    trajectories_inside: float
    """Share of trajectories with at least ``trajectory_share`` of their samples inside in both."""
    mean_lateral_width_m: float
    """Mean width of the lateral band (2 k std), for judging tightness [m]."""
    n_samples: int
    """Samples scored."""
    n_trajectories: int
    """Trajectories scored."""


@dataclass(frozen=True)
class LeaveOneDriverOutResult:
    """Scores of both models over every fold."""

    scores: tuple[EnvelopeScore, ...]
    """One score per model."""
    n_folds: int
    """Number of held-out drivers."""
    k_sigma: float
    """Band half-width in standard deviations."""
    trajectory_share: float = 0.9
    """Share of samples a trajectory needs inside to count as inside."""


def leave_one_driver_out(
    dataset: DemonstrationSet | Iterable[Run], settings: TrainingSettings | None = None, k_sigma: float = 1.0,
    trajectory_share: float = 0.9, max_folds: int | None = None, compare_plain_spread: bool = True,
) -> LeaveOneDriverOutResult:
    """Run the evaluation (see the module docstring).

    Parameters
    ----------
    dataset
        Demonstrations (a ``DemonstrationSet`` or an iterable of runs).
    settings
        Training settings of the key-frame model.
    k_sigma
        Band half-width in standard deviations.
    trajectory_share
        Share of a trajectory's samples that must be inside for it to count as inside.
    max_folds
        Hold out only the first this many drivers (all when None).
    compare_plain_spread
        Also score the key-frame model trained with ``spread_along_road=False`` (the plain
        per-key-frame spread), to show what folding in the along-road spread does.
    """
    require_range("k_sigma", k_sigma, 0.0, 10.0)
    require_range("trajectory_share", trajectory_share, 0.0, 1.0)
    settings = settings or TrainingSettings()
    runs = list(dataset.good_runs()) if hasattr(dataset, "good_runs") else [
        r for r in dataset if getattr(r, "good", True)]
    drivers = sorted({r.driver_id for r in runs})
    if len(drivers) < 2:
        raise InvalidInputError(f"leave-one-driver-out needs at least 2 drivers, got {len(drivers)}")
    folds = drivers[:max_folds] if max_folds else drivers
    names = (KEYFRAME_MODEL, PLAIN_KEYFRAME_MODEL, BASELINE_MODEL) if compare_plain_spread else (
        KEYFRAME_MODEL, BASELINE_MODEL)
    tallies = {name: _Tally() for name in names}
    for held_out in folds:
        train = [r for r in runs if r.driver_id != held_out]
        test = [r for r in runs if r.driver_id == held_out]
        models = train_models(train, settings)
        plain = (train_models(train, replace(settings, spread_along_road=False))
                 if compare_plain_spread else None)
        baseline = BinnedEnvelopeModel.fit(train, settings.min_lateral_std_m, settings.min_speed_std_mps,
                                           (settings.window_start_m, settings.window_end_m))
        for run in test:
            _score_run(run, models, plain, baseline, k_sigma, trajectory_share, tallies)
    scores = tuple(t.score(name) for name, t in tallies.items())
    return LeaveOneDriverOutResult(scores, len(folds), k_sigma, trajectory_share)


class _Tally:
    def __init__(self) -> None:
        self.lateral = self.speed = self.both = self.samples = 0
        self.trajectories = self.inside_trajectories = 0
        self.width_sum = 0.0

    def add(self, lateral: np.ndarray, speed: np.ndarray, width: np.ndarray, share: float) -> None:
        both = lateral & speed
        self.lateral += int(lateral.sum())
        self.speed += int(speed.sum())
        self.both += int(both.sum())
        self.samples += both.size
        self.width_sum += float(width.sum())
        self.trajectories += 1
        self.inside_trajectories += int(both.mean() >= share)

    def score(self, name: str) -> EnvelopeScore:
        n = max(self.samples, 1)
        return EnvelopeScore(name, self.lateral / n, self.speed / n, self.both / n,
                             self.inside_trajectories / max(self.trajectories, 1), self.width_sum / n,
                             self.samples, self.trajectories)


def _score_run(run: Run, models: ScenarioModelSet, plain: ScenarioModelSet | None,
               baseline: BinnedEnvelopeModel, k: float, share: float, tallies: dict[str, _Tally]) -> None:
    if run.scenario not in models.names or run.scenario not in baseline.centres_m:
        return
    model = models[run.scenario]
    y, x, v = _hazard_frame_track(run)
    scored = (y >= -model.d_thresh_m) & (y <= model.keyframe_y_m[-1])
    if scored.sum() < 2:
        return
    y, x, v = y[scored], x[scored], v[scored]
    bands = [(KEYFRAME_MODEL, model.evaluate(y)), (BASELINE_MODEL, baseline.evaluate(run.scenario, y))]
    if plain is not None:
        bands.append((PLAIN_KEYFRAME_MODEL, plain[run.scenario].evaluate(y)))
    for name, (x_mu, x_sd, v_mu, v_sd) in bands:
        tallies[name].add(np.abs(x - x_mu) <= k * x_sd, np.abs(v - v_mu) <= k * v_sd, 2 * k * x_sd, share)


def format_evaluation(result: LeaveOneDriverOutResult) -> str:
    """A plain-text table of the evaluation.

    Parameters
    ----------
    result
        The leave-one-driver-out evaluation.
    """
    lines = [f"leave-one-driver-out, {result.n_folds} folds, band mean +/- {result.k_sigma:g} std",
             f"{'model':<18} {'lateral':>8} {'speed':>8} {'both':>8} "
             f"{'traj>=' + format(result.trajectory_share, '.0%'):>10} {'width m':>8} "
             f"{'samples':>8} {'traj':>5}"]
    for s in result.scores:
        lines.append(f"{s.model:<18} {s.lateral_inside:8.3f} {s.speed_inside:8.3f} {s.both_inside:8.3f} "
                     f"{s.trajectories_inside:10.3f} {s.mean_lateral_width_m:8.3f} {s.n_samples:8d} "
                     f"{s.n_trajectories:5d}")
    return "\n".join(lines)
