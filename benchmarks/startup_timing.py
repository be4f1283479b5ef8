"""How long a new process takes to plan (used by ``preempt bench startup``).

Every figure comes from a fresh interpreter (a subprocess with ``PYTHONPATH`` set to the code
measured), so nothing of this process's imports or compiled functions counts:

* the import time of each public package on its own;
* the first ``Planner(...)`` (default settings, the learned generators, on ``van-near-uni``)
  with a **cold** compiled-code cache (an empty ``PREEMPT_CACHE_DIR``) and with a **warm** one
  (the same folder, filled by the cold run), and that process's first planning cycle;
* a whole ``preempt drive --scenario van-near-uni --no-plots`` (warm cache), wall clock.

With ``baseline`` (a checkout of older code) each figure is measured for it too, side by side
and interleaved (this code, then the baseline, figure by figure).
Code without the cache compiles in every process, so its cold and warm figures are the same
thing measured twice. All subprocesses get a private ``TMPDIR`` and cache folder inside one
temporary folder that is removed at the end, so older code's compiler output is removed too.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from benchmarks.baseline_checkout import baseline_root, package_in, require_package
from preempt_base import InvalidInputError, PlannerError

__all__ = ["PACKAGES", "StartupRow", "StartupTiming", "format_startup_timing", "time_startup"]

PACKAGES = ("preempt_base", "vehicle", "scenarios", "study", "constraints", "planner", "benchmarks",
            "preempt_cli")
"""The public packages, in their import order."""
SCENARIO = "van-near-uni"
"""The episode planned and driven."""

_IMPORT = """
import time
started = time.perf_counter()
import {package}
print(time.perf_counter() - started)
"""
_FIRST_PLAN = """
import json, time
started = time.perf_counter()
import numpy as np
from planner import Planner, default_generators
from scenarios import World, study_scenario
from vehicle import VehicleParams
imported = time.perf_counter()
spec = study_scenario({scenario!r})
params = VehicleParams.midsize_sedan()
planner = Planner(spec.road, default_generators(params, "learned"), params)
built = time.perf_counter()
world, path = World(spec, seed=1), spec.road.reference_path
x, y = path.to_cartesian(spec.ego_start_s_m, 0.0)
state = np.array([x, y, path.heading(spec.ego_start_s_m), 10.0, 0.0])
planner.plan(state, world.visible_objects(state))
planned = time.perf_counter()
print(json.dumps({{"import_s": imported - started, "planner_s": built - imported,
                  "first_cycle_s": planned - built}}))
"""


@dataclass(frozen=True)
class StartupRow:
    """One figure, for the code measured and (when given) the baseline."""

    name: str
    """What was timed."""
    current_s: float
    """Median over the repeats, this code [s]."""
    baseline_s: float | None
    """Median over the repeats, the baseline [s]; None without a baseline."""

    @property
    def speedup(self) -> float | None:
        """``baseline_s / current_s``; None without a baseline."""
        if self.baseline_s is None or self.current_s <= 0.0:
            return None
        return self.baseline_s / self.current_s


@dataclass(frozen=True)
class StartupTiming:
    """The start-up figures of ``preempt bench startup``."""

    rows: tuple[StartupRow, ...]
    """Import times per package, first Planner cold and warm, first cycle, whole drive."""
    repeats: int
    """Processes started per figure (the median is reported)."""
    current: str
    """The code measured (its source folder)."""
    baseline: str | None
    """The baseline's source folder, or None."""


def _run(code: Sequence[str], root: Path, env: dict[str, str], timeout_s: float) -> tuple[float, str]:
    """Run a command in a fresh interpreter on ``root``'s code; (wall seconds, stdout)."""
    full_env = dict(os.environ, **env, PYTHONPATH=str(root))
    started = time.perf_counter()
    done = subprocess.run([sys.executable, *code], cwd=env["TMPDIR"], env=full_env, capture_output=True,
                          text=True, timeout=timeout_s)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ["no message"]
        raise PlannerError(f"{' '.join(code[:2])} on {root} exited with {done.returncode}: {tail[0]}")
    return wall, done.stdout


def _measure(roots: dict[str, Path], scratch: Path, repeats: int,
             timeout_s: float) -> dict[str, dict[str, float]]:
    """Every figure for each code folder of ``roots``: medians over ``repeats`` fresh processes.

    The codes take turns figure by figure (interleaved), so a change in the machine's load
    during the run falls on both alike.
    """
    samples: dict[str, dict[str, list[float]]] = {label: {} for label in roots}

    def add(label: str, figure: str, seconds: float) -> None:
        samples[label].setdefault(figure, []).append(seconds)

    for repeat in range(repeats):
        envs = {}
        for label in roots:
            tmp = scratch / label / f"tmp-{repeat}"
            tmp.mkdir(parents=True)
            envs[label] = {"TMPDIR": str(tmp), "PREEMPT_CACHE_DIR": str(scratch / label / f"cache-{repeat}"),
                           "MPLBACKEND": "Agg"}
        for package in PACKAGES:
            for label, root in roots.items():
                name = package_in(root, package)
                if name is None:  # a package older code does not have (the study, split out later)
                    continue
                _, out = _run(["-c", _IMPORT.format(package=name)], root, envs[label], timeout_s)
                add(label, f"import {package}", float(out))
        for state in ("cold", "warm"):  # the cold run fills the cache the warm one reads
            for label, root in roots.items():
                _, out = _run(["-c", _FIRST_PLAN.format(scenario=SCENARIO)], root, envs[label], timeout_s)
                figures = json.loads(out)
                add(label, f"first Planner(...), {state} cache", figures["planner_s"])
                add(label, f"first cycle, {state} cache", figures["first_cycle_s"])
        for label, root in roots.items():
            drive = ["-m", require_package(root, "preempt_cli"), "drive", "--scenario", SCENARIO,
                     "--no-plots", "--quiet", "--out",
                     str(Path(envs[label]["TMPDIR"]) / "drive")]
            wall, _ = _run(drive, root, envs[label], timeout_s)
            add(label, f"preempt drive --scenario {SCENARIO} --no-plots, warm cache", wall)
    return {label: {name: statistics.median(values) for name, values in figures.items()}
            for label, figures in samples.items()}


def time_startup(baseline: str | os.PathLike | None = None, repeats: int = 3,
                 timeout_s: float = 1800.0) -> StartupTiming:
    """Measure the start-up figures of this code and, when given, of ``baseline``.

    Parameters
    ----------
    baseline
        Source folder of the code to compare with (a checkout, put on ``PYTHONPATH``); None
        for this code alone.
    repeats
        Fresh processes per figure; the median is reported.
    timeout_s
        Longest one subprocess may run [s].

    Raises
    ------
    InvalidInputError
        ``repeats`` below 1, or ``baseline`` is not a folder holding the ``planner`` package.
    """
    if not isinstance(repeats, int) or repeats < 1:
        raise InvalidInputError(f"repeats must be a positive integer, got {repeats!r}")
    current = Path(__file__).resolve().parents[1]
    base = None
    if baseline is not None:
        base = baseline_root(baseline, ("planner/__init__.py",))
        require_package(base, "preempt_cli")  # the drive runs it: refused before any run
    roots = {"current": current} if base is None else {"current": current, "baseline": base}
    with tempfile.TemporaryDirectory(prefix="preempt-bench-startup-") as scratch:
        measured = _measure(roots, Path(scratch), repeats, timeout_s)
    # Rows in this code's order; a figure the baseline has no package for is "-" there.
    rows = tuple(StartupRow(name, value, measured["baseline"].get(name) if "baseline" in measured else None)
                 for name, value in measured["current"].items())
    return StartupTiming(rows, repeats, str(current), None if base is None else str(base))


def format_startup_timing(result: StartupTiming) -> str:
    """The figures as a Markdown table (seconds; the speed-up where there is a baseline).

    Parameters
    ----------
    result
        The figures of :func:`time_startup`.
    """
    with_base = result.baseline is not None
    head = "| figure | now [s] |" + (" before [s] | speed-up |" if with_base else "")
    rule = "|---|---:|" + ("---:|---:|" if with_base else "")
    lines = [f"Start-up of a fresh process, median of {result.repeats} "
             f"(now: {result.current}" + (f"; before: {result.baseline})" if with_base else ")"),
             "", head, rule]
    for row in result.rows:
        line = f"| {row.name} | {row.current_s:.3f} |"
        if with_base:
            before = "-" if row.baseline_s is None else f"{row.baseline_s:.3f}"
            speedup = "-" if row.speedup is None else f"{row.speedup:.1f}x"
            line += f" {before} | {speedup} |"
        lines.append(line)
    return "\n".join(lines)
