"""Planner cycle times under a defined load and side by side with older code.

Used by ``preempt bench closed-loop-timing --load busy`` and ``--baseline DIR``.

* **A defined load** (``load="busy"``): one process spinning in a busy loop, pinned to one CPU,
  while the measured code runs pinned to another. On a 2-core machine that is "another busy
  process on the other core"; without CPU affinity (not Linux) both are left to the scheduler.
* **Side by side**: each code folder (this code and a checkout of older code) runs the same
  ``preempt bench closed-loop-timing`` in a fresh interpreter (``PYTHONPATH`` set to the folder),
  one after the other, the order swapped every round, under the same load. The ratios of one
  run are what to compare on a shared machine; absolute times move with the machine's load.
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import subprocess
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from benchmarks.baseline_checkout import baseline_root, require_package
from preempt_base import InvalidInputError, PlannerError

__all__ = ["LOADS", "RunningLoad", "SideBySideRun", "SideBySideTiming", "busy_load",
           "format_side_by_side", "pinned", "time_side_by_side"]

Load = Literal["none", "busy"]
LOADS: tuple[Load, ...] = ("none", "busy")
"""The loads ``--load`` takes: nothing else, or one busy-loop process on another CPU."""

# Spins, and ends by itself once its parent is gone (a parent killed by a signal runs no
# clean-up): the parent's id is looked at every million turns, a few times a second. The parent
# passes its id (reading it at start-up would take the new parent's of an orphan).
_BUSY_LOOP = """
import os, sys
parent = int(sys.argv[1])
turns = 0
while True:
    turns += 1
    if turns == 1_000_000:
        turns = 0
        if os.getppid() != parent:
            break
"""
_FIGURES = ("median_ms", "p99_ms", "p99_over_median", "generators_ms", "mpc_ms", "solver_ms")


def _cpus() -> list[int]:
    """The CPUs this process may run on, sorted (empty where affinity is not available)."""
    getter = getattr(os, "sched_getaffinity", None)
    return sorted(getter(0)) if getter is not None else []


@dataclass(frozen=True)
class RunningLoad:
    """The load of a :func:`busy_load` block."""

    cpu: int | None
    """The CPU left for the measured code (None without a load or without CPU affinity)."""
    pid: int | None
    """Process id of the busy loop (None without a load)."""


@contextlib.contextmanager
def busy_load(load: Load) -> Iterator[RunningLoad]:
    """Run a busy-loop process for the duration of the ``with`` block (``load == "busy"``).

    The loop is pinned to the last CPU this process may use; the block receives the CPU left
    for the measured code. The loop is stopped by its own id when the block ends, also on an
    error or Ctrl-C, and stops by itself within a second when this process dies.

    Parameters
    ----------
    load
        ``"none"`` or ``"busy"``.

    Yields
    ------
    RunningLoad
        The CPU to pin the measured code to, and the loop's process id.
    """
    if load not in LOADS:
        raise InvalidInputError(f"load must be one of {', '.join(LOADS)}, got {load!r}")
    if load == "none":
        yield RunningLoad(None, None)
        return
    cpus = _cpus()
    spinner = subprocess.Popen([sys.executable, "-c", _BUSY_LOOP, str(os.getpid())], stdin=subprocess.DEVNULL,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        measured: int | None = None
        if len(cpus) >= 2:
            os.sched_setaffinity(spinner.pid, {cpus[-1]})
            measured = cpus[0]
        yield RunningLoad(measured, spinner.pid)
    finally:
        spinner.terminate()
        try:
            spinner.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            spinner.kill()
            spinner.wait()


@contextlib.contextmanager
def pinned(cpu: int | None) -> Iterator[None]:
    """Pin the calling process to CPU ``cpu`` for the ``with`` block (nothing when None); restored after.

    Parameters
    ----------
    cpu
        The CPU, or None.

    Yields
    ------
    None
    """
    if cpu is None:
        yield
        return
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cpu})
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


@dataclass(frozen=True)
class SideBySideRun:
    """One policy's figures from one run of one code folder."""

    policy: str
    """Policy name."""
    version: str
    """``now`` (this code) or ``before`` (the baseline)."""
    round: int
    """Round of the run (0-based); the order of the versions alternates from round to round."""
    median_ms: float
    """Median stack cycle [ms]."""
    p99_ms: float
    """99th percentile of the stack cycle [ms]."""
    p99_over_median: float
    """``p99_ms / median_ms``."""
    generators_ms: float
    """Median of the generators and aggregation stage [ms]."""
    mpc_ms: float
    """Median of the MPC stage [ms]."""
    solver_ms: float
    """Median of the solver's own update and solve [ms]."""
    handovers: int
    """QPs handed to PIQP."""


@dataclass(frozen=True)
class SideBySideTiming:
    """Every run of :func:`time_side_by_side`."""

    runs: tuple[SideBySideRun, ...]
    """Per round, version and policy."""
    load: str
    """The load during the runs (see :data:`LOADS`)."""
    baseline: str | None
    """The baseline's source folder, or None when only this code ran."""
    seeds: int
    """Seeds per study scenario."""

    def ratio(self, policy: str, figure: str) -> float | None:
        """Median over the rounds of ``now / before`` for one figure; None without a baseline.

        Parameters
        ----------
        policy
            A policy of the runs.
        figure
            A figure of :class:`SideBySideRun` (``median_ms``, ``p99_over_median``...).

        Returns
        -------
        float or None
            The ratio.
        """
        if self.baseline is None:
            return None
        ratios = []
        for run in self.runs:
            if run.policy != policy or run.version != "now":
                continue
            before = next(r for r in self.runs if (r.policy, r.version, r.round)
                          == (policy, "before", run.round))
            ratios.append(getattr(run, figure) / getattr(before, figure))
        return statistics.median(ratios) if ratios else None


def _runs_of(timings: Sequence[dict[str, object]], version: str, round_: int) -> list[SideBySideRun]:
    """The figures of one ``closed-loop-timing --json`` summary's timings."""
    runs = []
    for t in timings:
        stages = t["stage_median_ms"]
        if not isinstance(stages, dict):
            raise PlannerError(f"unexpected closed-loop-timing summary: {t!r}")
        median, p99 = float(str(t["median_ms"])), float(str(t["p99_ms"]))
        runs.append(SideBySideRun(str(t["policy"]), version, round_, median, p99, p99 / median,
                                  float(stages["generators"]), float(stages["mpc"]),
                                  float(str(t["solver_median_ms"])), int(str(t["handovers"]))))
    return runs


def _timing_in(root: Path, policies: Sequence[str], seeds: int, cpu: int | None,
               timeout_s: float) -> list[dict[str, object]]:
    """``preempt bench closed-loop-timing --json`` of the code in ``root``, in a fresh interpreter.

    The command runs as ``root``'s own command-line package, under the name it has there
    (``cli`` in checkouts from before the rename).
    """
    env = {**os.environ, "PYTHONPATH": str(root)}
    command = [sys.executable, "-m", require_package(root, "preempt_cli"), "bench",
               "closed-loop-timing", "--policies",
               ",".join(policies), "--seeds", str(seeds), "--json"]
    done = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, timeout=timeout_s,
                          preexec_fn=None if cpu is None else lambda: os.sched_setaffinity(0, {cpu}))
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ["no message"]
        raise PlannerError(f"closed-loop-timing of {root} exited with {done.returncode}: {tail[0]}")
    summary = json.loads(done.stdout)
    return list(summary["timings"])


def time_side_by_side(policies: Sequence[str], seeds: int = 3, baseline: str | os.PathLike[str] | None = None,
                      load: Load = "none", rounds: int = 1, timeout_s: float = 3600.0) -> SideBySideTiming:
    """Cycle figures of this code (and of ``baseline``) under ``load``, each run a fresh process.

    Parameters
    ----------
    policies
        Planner policies to time (as ``--policies``).
    seeds
        Seeds per study scenario.
    baseline
        Source folder of older code, or None for this code alone.
    load
        ``"busy"`` runs a busy loop on another CPU for the whole run (see :func:`busy_load`).
    rounds
        Runs per version; the versions take turns, the order swapped every round.
    timeout_s
        Longest a single run may take [s].

    Returns
    -------
    SideBySideTiming
        Every run's figures.

    Raises
    ------
    InvalidInputError
        ``rounds`` below 1, or ``baseline`` is not a checkout of the project.
    PlannerError
        A run failed.
    """
    if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 1:
        raise InvalidInputError(f"rounds must be an integer of at least 1, got {rounds!r}")
    current = Path(__file__).resolve().parents[1]
    versions = {"now": current}
    if baseline is not None:
        root = baseline_root(baseline, ("planner/__init__.py",))
        require_package(root, "preempt_cli")  # before any run
        versions["before"] = root
    runs: list[SideBySideRun] = []
    with busy_load(load) as running:
        cpu = running.cpu
        for round_ in range(rounds):
            order = list(versions.items())
            if round_ % 2:
                order.reverse()
            for version, root in order:
                runs += _runs_of(_timing_in(root, policies, seeds, cpu, timeout_s), version, round_)
    return SideBySideTiming(tuple(runs), load, None if baseline is None else str(versions["before"]), seeds)


def format_side_by_side(timing: SideBySideTiming) -> str:
    """The runs as a Markdown table, and the ratios now / before when there is a baseline.

    Parameters
    ----------
    timing
        What :func:`time_side_by_side` measured.

    Returns
    -------
    str
        Markdown.
    """
    lines = [f"Load: {timing.load}; {timing.seeds} seed(s) per study scenario; each run a fresh process.",
             "", "| policy | version | round | median [ms] | p99 [ms] | p99/median | generators + "
             "aggregation [ms] | MPC [ms] | solver [ms] | PIQP hand-overs |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in timing.runs:
        lines.append(f"| {r.policy} | {r.version} | {r.round} | {r.median_ms:.3f} | {r.p99_ms:.3f} | "
                     f"{r.p99_over_median:.2f} | {r.generators_ms:.3f} | {r.mpc_ms:.3f} | "
                     f"{r.solver_ms:.3f} | {r.handovers} |")
    if timing.baseline is not None:
        lines += ["", f"Ratios now / before ({timing.baseline}), median over the rounds:", "",
                  "| policy | " + " | ".join(_FIGURES) + " |", "|---|" + "---:|" * len(_FIGURES)]
        for policy in dict.fromkeys(r.policy for r in timing.runs):
            cells = []
            for figure in _FIGURES:
                value = timing.ratio(policy, figure)
                cells.append("-" if value is None else f"{value:.3f}")
            lines.append(f"| {policy} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
