"""Timing of training and of envelope generation (the ``envelope-timing`` benchmark)."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from constraints import EnvelopeGenerator
from constraints.model import ScenarioModelSet
from constraints.training import TrainingSettings, train_models
from scenarios import Hazard
from study import DemonstrationSet, Run

__all__ = ["EnvelopeTiming", "benchmark_hazards", "benchmark_row", "format_envelope_timing",
           "time_envelope_pipeline"]

TRAINING_TARGET_S = 5.0
"""Training on the default study should take less than this [s]."""
GENERATE_TARGETS_MS = {1: 0.5, 3: 1.5}
"""Median `generate` time targets by number of hazards [ms]."""
ROW_TARGETS_MS = {12: 1.0}
"""Median `generate` time targets for a row of parked cars, by number of cars [ms]."""


def benchmark_hazards(count: int) -> list[Hazard]:
    """``count`` hazards in a row, alternating van / truck, near / far, every 25 m (right side).

    Parameters
    ----------
    count
        Number of hazards.
    """
    kinds = [("van", 5.2, 2.0, -2.55), ("truck", 9.0, 2.5, -3.3)]
    hazards = []
    for index in range(count):
        kind, length, width, d = kinds[index % 2]
        hazards.append(Hazard(s_m=100.0 + 25.0 * index, d_m=d, length_m=length, width_m=width, kind=kind,
                              closeness="near" if index % 2 == 0 else "far"))
    return hazards


def benchmark_row(count: int) -> list[Hazard]:
    """A row of ``count`` parked cars at the right kerb from s = 100 m (the ``parked-row`` family's).

    Sizes cycle through 3.8, 4.5 and 5.2 m long (1.7-2.0 m wide), 1.5 m apart, near the lane.
    """
    sizes = [(3.8, 1.7), (4.5, 1.8), (5.2, 2.0)]
    hazards, rear = [], 100.0
    for index in range(count):
        length, width = sizes[index % 3]
        hazards.append(Hazard(s_m=rear + 0.5 * length, d_m=-1.75 - 0.4 * width, length_m=length,
                              width_m=width, kind="car", closeness="near"))
        rear += length + 1.5
    return hazards


@dataclass(frozen=True)
class EnvelopeTiming:
    """Measured times."""

    training_s: float | None
    """Wall time of one `train_models` call on the data set (None when not measured) [s]."""
    n_runs: int
    """Good runs trained on."""
    generate_median_ms: dict[int, float]
    """Median time of one `generate` call by number of hazards [ms]."""
    generate_p95_ms: dict[int, float]
    """95th percentile of the same [ms]."""
    calls: int
    """Calls timed per hazard count."""
    row_median_ms: dict[int, float] = field(default_factory=dict)
    """Median time of one `generate` call for a row of parked cars, by number of cars [ms]."""
    row_p95_ms: dict[int, float] = field(default_factory=dict)
    """95th percentile of the same [ms]."""


def time_envelope_pipeline(dataset: DemonstrationSet | Iterable[Run] | None,
                           models: ScenarioModelSet | None = None,
                           hazard_counts: tuple[int, ...] = (1, 2, 3, 5), calls: int = 2000,
                           settings: TrainingSettings | None = None,
                           row_counts: tuple[int, ...] = (12,)) -> EnvelopeTiming:
    """Time training on ``dataset`` (if given) and `generate` for several hazard counts.

    Parameters
    ----------
    dataset
        Demonstrations to train on, or None to skip the training measurement.
    models
        Models for generation; the freshly trained ones (or the shipped defaults) when None.
    hazard_counts
        Numbers of hazards to time `generate` for.
    calls
        Timed calls per hazard count (after 50 warm-up calls).
    row_counts
        Numbers of cars of the rows (:func:`benchmark_row`) to time `generate` for, side by side.
    settings
        Training settings; the defaults when None.
    """
    training_s, n_runs = None, 0
    if dataset is not None:
        runs = list(dataset.good_runs()) if hasattr(dataset, "good_runs") else list(dataset)
        n_runs = len(runs)
        started = time.perf_counter()
        trained = train_models(dataset, settings)
        training_s = time.perf_counter() - started
        models = models or trained
    if models is None:
        from constraints.model import default_models

        models = default_models()
    generator = EnvelopeGenerator(models)
    medians: dict[int, float] = {}
    p95: dict[int, float] = {}
    row_medians: dict[int, float] = {}
    row_p95: dict[int, float] = {}
    cases = [(medians, p95, count, benchmark_hazards(count)) for count in hazard_counts]
    cases += [(row_medians, row_p95, count, benchmark_row(count)) for count in row_counts]
    for median_out, p95_out, count, hazards in cases:
        ego_s = hazards[0].s_m - 40.0
        for _ in range(50):
            generator.generate(ego_s, 0.0, 0.0, 10.0, hazards, "uni")
        samples = np.empty(calls)
        for index in range(calls):
            started = time.perf_counter()
            generator.generate(ego_s + (index % 20), 0.0, 0.0, 10.0, hazards, "uni")
            samples[index] = time.perf_counter() - started
        median_out[count] = float(np.median(samples) * 1e3)
        p95_out[count] = float(np.percentile(samples, 95) * 1e3)
    return EnvelopeTiming(training_s, n_runs, medians, p95, calls, row_medians, row_p95)


def format_envelope_timing(timing: EnvelopeTiming) -> str:
    """A plain-text table with the targets.

    Parameters
    ----------
    timing
        The figures of :func:`time_envelope_pipeline`.
    """
    lines = []
    if timing.training_s is not None:
        verdict = "meets" if timing.training_s < TRAINING_TARGET_S else "MISSES"
        lines.append(f"training on {timing.n_runs} good runs: {timing.training_s:.2f} s "
                     f"({verdict} the {TRAINING_TARGET_S:g} s target)")
    lines.append(f"generate, {timing.calls} calls each:")
    lines.append(f"{'hazards':>8} {'median ms':>10} {'p95 ms':>8} {'target ms':>10}")
    for count, median in timing.generate_median_ms.items():
        target = GENERATE_TARGETS_MS.get(count)
        mark = "" if target is None else f"{target:10.2f} {'ok' if median < target else 'MISSED'}"
        lines.append(f"{count:8d} {median:10.3f} {timing.generate_p95_ms[count]:8.3f} {mark}")
    for count, median in timing.row_median_ms.items():
        target = ROW_TARGETS_MS.get(count)
        mark = "" if target is None else f"{target:10.2f} {'ok' if median < target else 'MISSED'}"
        label = f"row {count}"
        lines.append(f"{label:>8} {median:10.3f} {timing.row_p95_ms[count]:8.3f} {mark}")
    return "\n".join(lines)
