"""Wall-clock cost of the full study pipeline (used by ``preempt bench study``)."""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["StudyTiming", "format_study_timing", "time_study"]


@dataclass(frozen=True)
class StudyTiming:
    """Seconds spent in each stage of one study + analysis."""

    n_drivers: int
    """Drivers simulated."""
    n_runs: int
    """Recorded runs (pilot runs not counted)."""
    simulate_and_write_s: float
    """Population draw, pilot and study runs, atomic write [s]."""
    load_s: float
    """Validating load of the dataset [s]."""
    analysis_s: float
    """The paper's analysis [s]."""
    report_s: float
    """Markdown, CSV and PNG report [s]."""

    @property
    def total_s(self) -> float:
        """Everything [s]."""
        return self.simulate_and_write_s + self.load_s + self.analysis_s + self.report_s


def time_study(n_drivers: int = 24, seed: int = 0, plots: bool = True) -> StudyTiming:
    """Run ``preempt study`` + ``preempt analyze`` in a temporary directory and time each stage.

    Parameters
    ----------
    n_drivers
        Size of the population.
    seed
        Seed of the study.
    plots
        Also write (and time) the report's plots.
    """
    # Imported here: loading the study and SciPy's statistics costs every `import benchmarks`
    # (and every `preempt drive`) seconds otherwise.
    from study.analysis import analyze_demonstrations
    from study.demonstrations import load_demonstrations
    from study.report import write_report
    from study.runner import SIMULATED_NOTE, run_study

    with tempfile.TemporaryDirectory(prefix="study-timing-") as tmp:
        root = Path(tmp)
        t0 = time.perf_counter()
        result = run_study(root / "data", n_drivers=n_drivers, seed=seed)
        t1 = time.perf_counter()
        data = load_demonstrations(root / "data")
        t2 = time.perf_counter()
        analysis = analyze_demonstrations(data)
        t3 = time.perf_counter()
        write_report(analysis, root / "report", source_note=SIMULATED_NOTE, plots=plots)
        t4 = time.perf_counter()
    return StudyTiming(n_drivers, len(result.runs), t1 - t0, t2 - t1, t3 - t2, t4 - t3)


def format_study_timing(timing: StudyTiming, target_s: float = 60.0) -> str:
    """A small table of the stages and the verdict against the target.

    Parameters
    ----------
    timing
        The figures of :func:`time_study`.
    target_s
        The target total time [s].
    """
    rows = [
        ("simulate + write", timing.simulate_and_write_s),
        ("load + validate", timing.load_s),
        ("analysis", timing.analysis_s),
        ("report (md, csv, png)", timing.report_s),
        ("total", timing.total_s),
    ]
    lines = [
        f"study timing: {timing.n_drivers} drivers x 8 scenarios = {timing.n_runs} runs (+ pilots)",
        f"{'stage':<24}{'seconds':>10}",
    ]
    lines += [f"{name:<24}{value:>10.2f}" for name, value in rows]
    verdict = "meets" if timing.total_s < target_s else "MISSES"
    lines.append(f"{verdict} the {target_s:g} s target")
    return "\n".join(lines)
