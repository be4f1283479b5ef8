"""Drive every CommonRoad XML of a folder with each policy and tabulate CommonRoad's verdicts.

One episode per (file, policy), seed 0, the ego the loader names (CommonRoad's BMW 320i), no
perception latency. Each row holds CommonRoad's collision verdict and road compliance, KS
feasibility, whether the goal was reached, the drivability checker's solution checks on the
written solution file, the project's own collision verdict, the minimum distance to each
obstacle, the travel time and the planner's cycle time. A file or policy that fails is reported
in its row (``error``), not raised.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from benchmarks.closed_loop import ClosedLoopSettings, run_episode
from benchmarks.commonroad_check import check_episode
from benchmarks.policies import make_policy
from common import InvalidInputError, PlannerError
from common.atomic import atomic_write_text
from scenarios import load_scenario
from vehicle import VehicleParams

__all__ = ["CommonRoadBenchmarkReport", "CommonRoadRow", "run_commonroad_benchmark"]

COLUMNS = ("scenario", "policy", "cr_collision", "cr_collided_ids", "road_compliant", "ks_feasible",
           "goal_reached", "solution_valid", "solution_failures", "project_collision", "verdicts_agree",
           "min_distance_m", "travel_time_s", "cycle_median_ms", "cycle_p99_ms", "error")
"""Columns of the CSV, in order."""


@dataclass(frozen=True)
class CommonRoadRow:
    """One (file, policy) episode."""

    scenario: str
    """File stem."""
    policy: str
    """Policy name."""
    cr_collision: bool | None = None
    """CommonRoad's collision verdict (None: not run)."""
    cr_collided_ids: str = ""
    """Obstacle ids touched, ``;``-separated."""
    road_compliant: bool | None = None
    """CommonRoad's road-boundary verdict."""
    ks_feasible: bool | None = None
    """KS feasibility of the driven trajectory."""
    goal_reached: bool | None = None
    """The solution checker's goal check."""
    solution_valid: bool | None = None
    """The drivability checker's solution checks all pass (start, KS feasibility, obstacle
    collision of CommonRoad's vehicle box, goal)."""
    solution_failures: str = ""
    """Names of the failed solution checks, ``;``-separated."""
    project_collision: str = ""
    """The project's collision kind ("" for none)."""
    verdicts_agree: bool | None = None
    """Project and CommonRoad obstacle-collision verdicts agree."""
    min_distance_m: str = ""
    """``id: distance`` per obstacle [m], ``;``-separated."""
    travel_time_s: float = math.nan
    """Duration of the episode [s]."""
    cycle_median_ms: float = math.nan
    """Median planner cycle [ms] (NaN for the human policy)."""
    cycle_p99_ms: float = math.nan
    """99th percentile planner cycle [ms]."""
    error: str = ""
    """Why the row has no result ("" when it has one)."""

    def values(self) -> list[object]:
        """The row in :data:`COLUMNS` order."""
        return [getattr(self, c) for c in COLUMNS]


@dataclass(frozen=True)
class CommonRoadBenchmarkReport:
    """The rows and the files written."""

    rows: tuple[CommonRoadRow, ...]
    """One per (file, policy)."""
    table_markdown: str
    """The Markdown table."""
    files: dict[str, Path] = field(default_factory=dict)
    """``csv``, ``markdown`` and the solutions folder."""


def _fmt(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.2f}"
    return str(value) if value != "" else "-"


def markdown_table(rows: Sequence[CommonRoadRow]) -> str:
    """The rows as a Markdown table."""
    head = ["scenario", "policy", "CR collision", "road compliant", "KS feasible", "goal reached",
            "CR solution check", "project collision", "agree", "min distance [m] (id: m)", "travel time [s]",
            "cycle median [ms]", "cycle p99 [ms]", "error"]
    keys = ["scenario", "policy", "cr_collision", "road_compliant", "ks_feasible", "goal_reached",
            "solution_valid", "project_collision", "verdicts_agree", "min_distance_m", "travel_time_s",
            "cycle_median_ms", "cycle_p99_ms", "error"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [_fmt(getattr(row, k)) for k in keys]
        if row.cr_collision and row.cr_collided_ids:
            cells[2] = f"yes ({row.cr_collided_ids})"
        if row.solution_valid is not None:
            cells[6] = "valid" if row.solution_valid else f"fails: {row.solution_failures}"
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run_commonroad_benchmark(directory: str | os.PathLike, out_dir: str | os.PathLike,
                             policies: Sequence[str] = ("lane-keeping", "rule", "learned", "human"),
                             progress: bool = True, seed: int = 0) -> CommonRoadBenchmarkReport:
    """Drive every ``*.xml`` in ``directory`` with each policy (see the module docstring).

    Writes ``commonroad.csv``, ``commonroad.md`` and one solution file per episode under
    ``solutions/`` in ``out_dir``.
    """
    folder = Path(directory)
    if not folder.is_dir():
        raise InvalidInputError(f"{folder} is not a directory of CommonRoad files")
    files = sorted(folder.glob("*.xml"))
    if not files:
        raise InvalidInputError(f"{folder} holds no .xml files")
    out = Path(out_dir)
    solutions = out / "solutions"
    solutions.mkdir(parents=True, exist_ok=True)
    jobs = [(f, p) for f in files for p in policies]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc="commonroad", unit="episode")
    rows: list[CommonRoadRow] = []
    specs: dict[Path, object] = {}
    for path, policy in jobs:
        try:
            if path not in specs:
                specs[path] = load_scenario(path)
            spec = specs[path]
            preset = getattr(spec, "vehicle_preset", None) or "bmw-320i"
            vehicle = VehicleParams.preset(preset)
            log = run_episode(spec, make_policy(policy, vehicle), seed,  # type: ignore[arg-type]
                              ClosedLoopSettings(vehicle=vehicle))
            verdict = check_episode(log, spec, vehicle,  # type: ignore[arg-type]
                                    solution_path=solutions / f"{path.stem}__{policy}.xml")
            cycles = log.cycle_times_s[np.isfinite(log.cycle_times_s)] * 1e3
            rows.append(CommonRoadRow(
                scenario=path.stem, policy=policy, cr_collision=verdict.collision,
                cr_collided_ids=";".join(str(i) for i in verdict.collided_obstacle_ids),
                road_compliant=verdict.road_compliant, ks_feasible=verdict.kinematically_feasible,
                goal_reached=verdict.goal_reached, solution_valid=verdict.solution.valid,
                solution_failures=";".join(verdict.solution.failures), project_collision=log.collision or "",
                verdicts_agree=verdict.agree,
                min_distance_m="; ".join(f"{k}: {v:.2f}" for k, v in verdict.min_distance_m.items()),
                travel_time_s=float(log.times_s[-1]),
                cycle_median_ms=float(np.median(cycles)) if cycles.size else math.nan,
                cycle_p99_ms=float(np.percentile(cycles, 99)) if cycles.size else math.nan))
        except (PlannerError, InvalidInputError, ValueError, KeyError, AttributeError, TypeError,
                RuntimeError, IndexError) as error:
            # One failing file or policy must not end the run; say what failed in its row.
            message = f"{type(error).__name__}: {error}".replace("|", "/").replace("\n", " ")
            rows.append(CommonRoadRow(scenario=path.stem, policy=policy, error=message[:200]))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    table = markdown_table(rows)
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow(row.values())
    atomic_write_text(out / "commonroad.csv", buffer.getvalue())
    atomic_write_text(out / "commonroad.md", table)
    return CommonRoadBenchmarkReport(tuple(rows), table, {"csv": out / "commonroad.csv",
                                                          "markdown": out / "commonroad.md",
                                                          "solutions": solutions})
