"""Timing of training and of envelope generation (the ``envelope-timing`` benchmark)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from constraints.generator import EnvelopeGenerator
from constraints.model import ScenarioModelSet
from constraints.training import TrainingSettings, train_models
from scenarios import Hazard

__all__ = ["EnvelopeTiming", "benchmark_hazards", "format_envelope_timing", "time_envelope_pipeline"]

TRAINING_TARGET_S = 5.0
"""Training on the default study should take less than this [s]."""
GENERATE_TARGETS_MS = {1: 0.5, 3: 1.5}
"""Median `generate` time targets by number of hazards [ms]."""


def benchmark_hazards(count: int) -> list[Hazard]:
    """``count`` hazards in a row, alternating van / truck, near / far, every 25 m (right side)."""
    kinds = [("van", 5.2, 2.0, -2.55), ("truck", 9.0, 2.5, -3.3)]
    hazards = []
    for index in range(count):
        kind, length, width, d = kinds[index % 2]
        hazards.append(Hazard(s_m=100.0 + 25.0 * index, d_m=d, length_m=length, width_m=width, kind=kind,
                              closeness="near" if index % 2 == 0 else "far"))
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


def time_envelope_pipeline(dataset: Any | None, models: ScenarioModelSet | None = None,
                           hazard_counts: tuple[int, ...] = (1, 2, 3, 5), calls: int = 2000,
                           settings: TrainingSettings | None = None) -> EnvelopeTiming:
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
    medians, p95 = {}, {}
    for count in hazard_counts:
        hazards = benchmark_hazards(count)
        ego_s = hazards[0].s_m - 40.0
        for _ in range(50):
            generator.generate(ego_s, 0.0, 0.0, 10.0, hazards, "uni")
        samples = np.empty(calls)
        for index in range(calls):
            started = time.perf_counter()
            generator.generate(ego_s + (index % 20), 0.0, 0.0, 10.0, hazards, "uni")
            samples[index] = time.perf_counter() - started
        medians[count] = float(np.median(samples) * 1e3)
        p95[count] = float(np.percentile(samples, 95) * 1e3)
    return EnvelopeTiming(training_s, n_runs, medians, p95, calls)


def format_envelope_timing(timing: EnvelopeTiming) -> str:
    """A plain-text table with the targets."""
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
    return "\n".join(lines)
