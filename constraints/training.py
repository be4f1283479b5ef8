"""Training scenario models from demonstrations: hazard frame -> key-frames -> DTW clusters.

For every good demonstration of a scenario:

1. transform the road-frame track ``(s, d)`` to the hazard-centric frame with
   :func:`scenarios.to_hazard_frame` (``y`` forward, ``x`` left, origin at the hazard's centre);
   for a hazard parked on the left, ``x`` is mirrored so every model describes a right-side
   hazard;
2. keep the samples inside the training window (``window_start_m`` .. ``window_end_m``,
   narrowed to the stretch the median demonstration of the scenario covers; demonstrations
   covering less are skipped) where the car moved forward;
3. extract key-frames of ``(x, speed)`` over ``y`` (:mod:`constraints.keyframes`).

The scenario's key-frame sequences are then aligned and averaged by DTW barycentre averaging
(:mod:`constraints.alignment`), giving the mean and standard deviation of ``y``, ``x`` and speed at
every mean key-frame. D_thresh, where the model switches on, is the drivers' own: the mean over
the scenario's demonstrations of the study analysis' onset estimate
(:func:`study.estimate_onset_distance_m`, a hinge fitted to the rise of each run's lateral
deviation), so the model starts where the data it was trained on starts. (Where the *mean*
curve first departs by ``onset_lateral_m`` comes 5-8 m later: a half-cosine rise leaves the
baseline slowly, and averaging runs with different onsets flattens it further.) Without any
evading demonstration, D_thresh is where the mean departs from its initial lateral offset or
speed by more than the onset thresholds. The active behaviour ends where the mean last differs
from its final value by more than those thresholds (not before the hazard's front).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import CubicSpline

from constraints._hazard_geometry import hazard_intrusion_m, hazard_side_sign
from constraints.alignment import cluster_keyframes
from constraints.keyframes import KeyframeSettings, extract_keyframes
from constraints.model import ScenarioModel, ScenarioModelSet
from preempt_base import InvalidInputError, JsonObject, JsonValue
from preempt_base.validation import require_range
from scenarios import to_hazard_frame
from scenarios.families import is_parked_row
from vehicle import VehicleParams

if TYPE_CHECKING:  # the study is what trains; importing it at run time would load it with the planner
    from study import DemonstrationSet, Run

__all__ = ["TrainingSettings", "train_models", "train_scenario_model"]

_COVER_SLACK_M = 1.0  # a demonstration may start or end this much inside the window [m]


@dataclass(frozen=True)
class TrainingSettings:
    """Settings of :func:`train_models`."""

    keyframes: KeyframeSettings = field(default_factory=KeyframeSettings)
    """Key-frame extraction tolerances."""
    window_start_m: float = -70.0
    """Hazard-relative distance where a demonstration starts to count [m] (negative: before)."""
    window_end_m: float = 40.0
    """Hazard-relative distance where it stops counting [m]."""
    y_scale_m: float = 5.0
    """Distance that counts as much as ``lateral_scale_m`` of lateral offset in DTW [m]."""
    lateral_scale_m: float = 0.25
    """Lateral scale of the DTW distance [m]."""
    speed_scale_mps: float = 0.5
    """Speed scale of the DTW distance [m/s]."""
    dtw_iterations: int = 5
    """Largest number of DTW barycentre iterations."""
    min_keyframe_spacing_m: float = 0.5
    """Mean key-frames closer than this along the road are merged [m]."""
    min_lateral_std_m: float = 0.05
    """Floor on the stored lateral standard deviation [m]."""
    min_speed_std_mps: float = 0.1
    """Floor on the stored speed standard deviation [m/s]."""
    onset_lateral_m: float = 0.15
    """Lateral departure from the initial mean that marks D_thresh [m]."""
    onset_speed_mps: float = 0.5
    """Speed departure from the initial mean that marks D_thresh [m/s]."""
    onset_from_demonstrations: bool = True
    """D_thresh from the demonstrations' own onsets (the analysis' estimator, averaged); False
    uses the departure of the mean curve by ``onset_lateral_m`` / ``onset_speed_mps``."""
    spread_along_road: bool = True
    """Fold the key-frames' spread along the road into the lateral and speed spread (see
    :func:`_at_fixed_distance`); False stores the plain per-key-frame spread."""
    min_demonstrations: int = 2
    """Scenarios with fewer usable demonstrations are skipped."""
    demo_vehicle_width_m: float = VehicleParams().width_m
    """Body width of the demonstration car [m], used when the data set does not state it."""

    def __post_init__(self) -> None:
        if not isinstance(self.keyframes, KeyframeSettings):
            raise InvalidInputError("keyframes must be a KeyframeSettings")
        require_range("window_start_m", self.window_start_m, -1e3, 0.0, unit="m")
        require_range("window_end_m", self.window_end_m, 0.0, 1e3, unit="m")
        for name in ("y_scale_m", "lateral_scale_m", "speed_scale_mps", "onset_lateral_m",
                     "onset_speed_mps", "min_lateral_std_m", "min_speed_std_mps"):
            require_range(name, getattr(self, name), 0.0, 1e3)
        require_range("min_keyframe_spacing_m", self.min_keyframe_spacing_m, 0.0, 50.0,
                      low_inclusive=True, unit="m")
        require_range("demo_vehicle_width_m", self.demo_vehicle_width_m, 0.0, 5.0, unit="m")
        for name in ("dtw_iterations", "min_demonstrations"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise InvalidInputError(f"{name} must be an integer >= 1, got {value!r}")


def _run_intrusion_m(run: Run) -> float:
    return hazard_intrusion_m(run.hazard, float(getattr(run, "lane_right_m", -1.75)),
                              float(getattr(run, "lane_left_m", 1.75)))


@dataclass(frozen=True)
class _Track:
    """One demonstration in the hazard frame (mirrored to a right-side hazard)."""

    y_m: np.ndarray
    x_m: np.ndarray
    speed_mps: np.ndarray
    driver_id: str


def _to_track(run: Run) -> _Track:
    hazard = run.hazard
    x, y = to_hazard_frame(run.s_m, run.d_m, hazard)
    x = hazard_side_sign(hazard) * np.asarray(x, dtype=float)
    return _Track(np.asarray(y, float), x, np.asarray(run.speed_mps, float), str(run.driver_id))


def _window(track: _Track, start_m: float, end_m: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Samples in the window with strictly increasing ``y`` (stand-still samples dropped)."""
    inside = (track.y_m >= start_m) & (track.y_m <= end_m)
    y, values = track.y_m[inside], np.column_stack([track.x_m[inside], track.speed_mps[inside]])
    if y.size < 4:
        return None
    keep = np.ones(y.size, dtype=bool)
    reached = y[0]
    for i in range(1, y.size):
        if y[i] > reached + 1e-3:
            reached = y[i]
        else:
            keep[i] = False
    return (y[keep], values[keep]) if keep.sum() >= 4 else None


def _merge_close(mean: np.ndarray, std: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Drop interior mean key-frames closer than ``spacing_m`` in ``y`` (column 0) to a kept one.

    The first and last key-frames (the window's ends) always stay; a dropped key-frame's
    standard deviation widens the kept neighbour's, so no spread is lost.
    """
    spacing = max(spacing_m, 1e-6)
    kept = [0]
    widened = std.copy()
    last = mean.shape[0] - 1
    for k in range(1, last):
        if mean[k, 0] - mean[kept[-1], 0] < spacing or mean[last, 0] - mean[k, 0] < spacing:
            widened[kept[-1]] = np.maximum(widened[kept[-1]], std[k])
            continue
        kept.append(k)
    kept.append(last)
    return mean[kept], widened[kept]


def _at_fixed_distance(mean: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lateral and speed spread at a fixed distance along the road.

    A key-frame's drivers reach it at different distances (spread ``std_y``). Seen at one fixed
    distance, where the mean curve has slope ``dm/dy``, that timing spread adds
    ``dm/dy * std_y`` to the spread of the value (first-order propagation):
    ``std_fixed = sqrt(std_value**2 + (dm/dy * std_y)**2)``. The envelope is used at fixed
    distances, so this is the spread it needs.
    """
    spline = CubicSpline(mean[:, 0], mean[:, 1:], axis=0, bc_type="natural")
    slope = spline(mean[:, 0], 1)
    spread_y = std[:, :1]
    fixed = np.sqrt(std[:, 1:] ** 2 + (slope * spread_y) ** 2)
    return fixed[:, 0], fixed[:, 1]


def train_scenario_model(
    name: str, runs: Iterable[Run], settings: TrainingSettings | None = None,
    demo_vehicle_width_m: float | None = None,
) -> ScenarioModel:
    """Train the model of one scenario from its good demonstrations.

    Parameters
    ----------
    name
        Scenario name stored in the model.
    runs
        Demonstrations with ``s_m``, ``d_m``, ``speed_mps`` arrays, a ``hazard`` (``s_m``,
        ``d_m``, ``length_m``, ``width_m``, ``side``), ``road_type`` and ``driver_id``.
    settings
        Training settings.
    demo_vehicle_width_m
        Width of the demonstration car [m]; ``settings.demo_vehicle_width_m`` when omitted.
    """
    settings = settings or TrainingSettings()
    runs = list(runs)
    if not runs:
        raise InvalidInputError(f"scenario {name!r} has no demonstrations to train on")
    road_types = {str(run.road_type) for run in runs}
    if len(road_types) != 1:
        raise InvalidInputError(f"scenario {name!r} mixes road types {sorted(road_types)}")
    tracks = [_to_track(run) for run in runs]
    # The window is narrowed to what the typical demonstration covers; demonstrations that
    # cover less are skipped, so one short recording does not shorten the whole model.
    start = max(settings.window_start_m, float(np.median([t.y_m.min() for t in tracks])))
    end = min(settings.window_end_m, float(np.median([t.y_m.max() for t in tracks])))
    tracks = [t for t in tracks
              if t.y_m.min() <= start + _COVER_SLACK_M and t.y_m.max() >= end - _COVER_SLACK_M]
    if end - start < 1.0:
        raise InvalidInputError(
            f"the demonstrations of scenario {name!r} share no stretch of road inside the training "
            f"window [{settings.window_start_m:g}, {settings.window_end_m:g}] m around the hazard")
    sequences, drivers = [], []
    for track in tracks:
        windowed = _window(track, start, end)
        if windowed is None:
            continue
        y, values = windowed
        knots = extract_keyframes(y, values, settings.keyframes)
        sequences.append(np.column_stack([y[knots], values[knots]]))
        drivers.append(track.driver_id)
    if len(sequences) < settings.min_demonstrations:
        raise InvalidInputError(
            f"scenario {name!r} has {len(sequences)} usable demonstrations, at least "
            f"{settings.min_demonstrations} are needed (min_demonstrations)")
    scale = np.array([settings.y_scale_m, settings.lateral_scale_m, settings.speed_scale_mps])
    clustered = cluster_keyframes(sequences, scale, iterations=settings.dtw_iterations)
    mean, std = _merge_close(clustered.mean, clustered.std, settings.min_keyframe_spacing_m)
    lateral_std, speed_std = std[:, 1], std[:, 2]
    if settings.spread_along_road:
        lateral_std, speed_std = _at_fixed_distance(mean, std)
    lateral_std = np.maximum(lateral_std, settings.min_lateral_std_m)
    speed_std = np.maximum(speed_std, settings.min_speed_std_mps)
    hazards = [run.hazard for run in runs]
    length = float(np.mean([h.length_m for h in hazards]))
    provisional = ScenarioModel(
        name=name, road_type=road_types.pop(), hazard_length_m=length,
        hazard_width_m=float(np.mean([h.width_m for h in hazards])),
        hazard_intrusion_m=float(np.mean([_run_intrusion_m(run) for run in runs])),
        demo_vehicle_width_m=float(demo_vehicle_width_m or settings.demo_vehicle_width_m),
        keyframe_y_m=mean[:, 0], keyframe_y_std_m=std[:, 0], lateral_mean_m=mean[:, 1],
        lateral_std_m=lateral_std, speed_mean_mps=mean[:, 2], speed_std_mps=speed_std,
        d_thresh_m=0.0, active_end_m=0.0, n_demonstrations=len(sequences),
        driver_ids=tuple(sorted(set(drivers))),
    )
    d_thresh, active_end = _behaviour_extent(provisional, settings)
    if settings.onset_from_demonstrations:
        onsets = [_demonstration_onset_m(t) for t in tracks]
        finite = [o for o in onsets if np.isfinite(o)]
        if finite:
            d_thresh = float(np.mean(finite))
    return _with_extent(provisional, d_thresh, active_end)


def _demonstration_onset_m(track: _Track) -> float:
    """Onset distance of one demonstration with the study analysis' estimator (NaN: no evasion)."""
    from study import AnalysisSettings, estimate_onset_distance_m

    analysis = AnalysisSettings()
    lo, hi = analysis.baseline_window_m
    base = (track.y_m >= lo) & (track.y_m <= hi)
    x0 = float(np.median(track.x_m[base])) if np.any(base) else float(track.x_m[0])
    return estimate_onset_distance_m(track.y_m, track.x_m - x0, analysis)


def _behaviour_extent(model: ScenarioModel, settings: TrainingSettings) -> tuple[float, float]:
    """(D_thresh, end of the active behaviour) of a model from its mean curves [m]."""
    y0, y1 = model.y_range_m
    y = np.linspace(y0, y1, max(2, int((y1 - y0) / 0.1) + 1))
    lateral, _, speed, _ = model.evaluate(y)
    departed = (np.abs(lateral - lateral[0]) > settings.onset_lateral_m) | (
        speed[0] - speed > settings.onset_speed_mps)
    d_thresh = float(-y[np.argmax(departed)]) if departed.any() else 0.0
    unsettled = (np.abs(lateral - lateral[-1]) > settings.onset_lateral_m) | (
        np.abs(speed - speed[-1]) > settings.onset_speed_mps)
    last = float(y[np.flatnonzero(unsettled)[-1]]) if unsettled.any() else y0
    return d_thresh, max(last, 0.5 * model.hazard_length_m)


def _with_extent(model: ScenarioModel, d_thresh_m: float, active_end_m: float) -> ScenarioModel:
    data = model.to_dict()
    data.update(d_thresh_m=d_thresh_m, active_end_m=active_end_m)
    return ScenarioModel.from_dict(data)


def train_models(dataset: DemonstrationSet | Iterable[Run],
                 settings: TrainingSettings | None = None) -> ScenarioModelSet:
    """Train one model per scenario found in ``dataset``.

    Parameters
    ----------
    dataset
        A :class:`study.DemonstrationSet` (uses ``good_runs()``), or any iterable of
        demonstrations; only runs flagged ``good`` (inside the road, no collision) are used.
    settings
        Training settings.

    Returns
    -------
    ScenarioModelSet
        The models, with the training settings and the number of runs in ``metadata``.
    """
    settings = settings or TrainingSettings()
    from study import DemonstrationSet

    runs = dataset.good_runs() if isinstance(dataset, DemonstrationSet) else [
        run for run in dataset if getattr(run, "good", True)]
    width = _demo_vehicle_width_m(dataset)
    groups: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        groups[str(run.scenario)].append(run)
    if not groups:
        raise InvalidInputError("the data set holds no good demonstrations to train on")
    models = []
    skipped: list[JsonValue] = []  # scenario names, kept for the model file's metadata
    for name in sorted(groups):
        # A row of parked cars is met as one occluder drawn out from a single scene's model
        # (scenarios.rows); its runs are not a scene model of their own.
        if len(groups[name]) < settings.min_demonstrations or is_parked_row(name):
            skipped.append(name)
            continue
        models.append(train_scenario_model(name, groups[name], settings, width))
    if not models:
        raise InvalidInputError(
            f"no scenario has {settings.min_demonstrations} good demonstrations; skipped {skipped}")
    # No time, date or machine in the payload: the same data and settings give the same file,
    # byte for byte (`preempt train` reports the time on the terminal instead).
    metadata: dict[str, JsonValue] = {"settings": _settings_dict(settings), "skipped_scenarios": skipped,
                                      "n_runs": len(runs)}
    return ScenarioModelSet(tuple(models), metadata)


def _demo_vehicle_width_m(dataset: DemonstrationSet | Iterable[Run]) -> float | None:
    """Width of the car named in a data set's manifest (``protocol.vehicle``), if it names one."""
    manifest = getattr(dataset, "manifest", None)
    name = manifest.get("protocol", {}).get("vehicle") if isinstance(manifest, dict) else None
    if not isinstance(name, str):
        return None
    try:
        return VehicleParams.preset(name).width_m
    except InvalidInputError:
        return None


def _settings_dict(settings: TrainingSettings) -> JsonObject:
    return asdict(settings)
