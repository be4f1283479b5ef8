"""Drive every CommonRoad XML of a folder with each policy and tabulate CommonRoad's verdicts.

One episode per (file, policy), seed 0, the ego the loader names (CommonRoad's BMW 320i), no
perception latency. Each row holds CommonRoad's collision verdict (raw, and whether the ego
caused it: :mod:`benchmarks.collision_attribution`) and road compliance, KS feasibility, whether
the goal was reached, the drivability checker's solution checks on the written solution file,
the project's own outcome and collision verdict, the minimum distance to each obstacle, when
the goal was reached, the episode's duration and the planner's cycle time. A check the checker
could not judge says why (``checker_error``); a file or policy that fails is reported in its
row (``error``), not raised, and the other files run.

**Peers** (:mod:`benchmarks.peers`): with ``peers`` (``("reactive-planner",)``) each file is also
driven by that planner in the peers' own environment; its solution file becomes an episode
(:func:`benchmarks.peers.judge.episode_from_solution`) judged by the same checks, in a row whose
``policy`` is the peer's name and whose ``outcome`` is how the peer's run ended. Whenever the
peers' environment is installed, every row with a trajectory also gets CriMe's measures
(``crime_*`` columns) and the CPU time of a cycle beside its wall time; without it (and without
``peers``) the table is as it was. A peer or CriMe that fails says why in its row.

The output folder is built aside and put in place when the run is complete (no solution file
of an earlier run beside the new ones); an existing, non-empty one is refused before any work
unless ``overwrite``.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from benchmarks.closed_loop import ClosedLoopSettings, file_input_hold_s, run_episode
from benchmarks.commonroad_check import check_episode
from benchmarks.episode_log import EpisodeLog
from benchmarks.peers.environment import PEERS, peer_environment, require_peers
from benchmarks.peers.judge import episode_from_solution
from benchmarks.peers.runner import run_crime, run_peer
from benchmarks.policies import POLICIES, default_benchmark_policies, make_policy
from preempt_base import InvalidInputError, ModelFileError, PlannerError, ScenarioFileError
from preempt_base.atomic import atomic_directory, atomic_write_text, check_output, output_lock
from preempt_base.scratch import scratch_directory
from scenarios import load_scenario
from scenarios.scripted import ScriptedScenarioSpec
from vehicle import VehicleParams

__all__ = ["COLUMNS", "PEER_COLUMNS", "CommonRoadBenchmarkReport", "CommonRoadRow", "markdown_table",
           "run_commonroad_benchmark"]

COLUMNS = ("scenario", "policy", "cr_collision", "cr_collision_by_ego", "attribution", "cr_collided_ids",
           "road_compliant", "ks_feasible", "goal_reached", "solution_valid", "solution_failures", "outcome",
           "project_collision", "verdicts_agree", "min_distance_m", "goal_time_s", "duration_s",
           "cycle_median_ms", "cycle_p99_ms", "checker_error", "error", "error_kind")
"""Columns of the CSV, in order."""

PEER_COLUMNS = ("cycle_cpu_median_ms", "crime_min_ttc_s", "crime_min_thw_s", "crime_max_decel_mps2",
                "crime_dce_m", "crime_ttce_s", "crime_error")
"""Columns added after :data:`COLUMNS` when the peers' environment is installed."""

_BAD_INPUT = (ScenarioFileError, InvalidInputError, ModelFileError)


@dataclass(frozen=True)
class CommonRoadRow:
    """One (file, policy) episode."""

    scenario: str
    """File stem."""
    policy: str
    """Policy name."""
    cr_collision: bool | None = None
    """CommonRoad's raw collision verdict (None: not run or not judged)."""
    cr_collision_by_ego: bool | None = None
    """A collision the ego caused: CommonRoad's collision, less a replayed road user driving into
    the ego from behind (:mod:`benchmarks.collision_attribution`)."""
    attribution: str = ""
    """``hit from behind by <kind> <id>`` / ``ego hit <kind> <id>`` per obstacle touched, ``; ``-separated."""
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
    """Names of the failed solution checks, ``;``-separated (``name?``: not judged)."""
    outcome: str = ""
    """The project's own outcome (``goal``: the planning problem's goal, as the checker tests it)."""
    project_collision: str = ""
    """The project's collision kind ("" for none)."""
    verdicts_agree: bool | None = None
    """Project and CommonRoad obstacle-collision verdicts agree."""
    min_distance_m: str = ""
    """``id: distance`` per obstacle present during the episode [m], ``;``-separated."""
    goal_time_s: float = math.nan
    """When the goal was first reached [s] (NaN: not reached)."""
    duration_s: float = math.nan
    """Duration of the episode [s]."""
    cycle_median_ms: float = math.nan
    """Median planner cycle [ms] (NaN for the human policy)."""
    cycle_p99_ms: float = math.nan
    """99th percentile planner cycle [ms]."""
    checker_error: str = ""
    """``checker error: <check>: <reason>`` for each check the checker could not judge."""
    error: str = ""
    """Why the row has no result ("" when it has one)."""
    error_kind: str = ""
    """``input`` (the file was refused as it was read), ``run`` (the episode or its check
    failed), ``peer`` (the peer wrote no trajectory) or ""."""
    cycle_cpu_median_ms: float = math.nan
    """Median CPU time of a planning cycle [ms] (``time.process_time``; a peer: of a call of its planner)."""
    crime_min_ttc_s: float | None = None
    """CriMe: smallest time to collision [s] (None: no finite value or not computed)."""
    crime_min_thw_s: float | None = None
    """CriMe: smallest time headway [s]."""
    crime_max_decel_mps2: float | None = None
    """CriMe: largest required braking (``ALongReq``, positive) [m/s^2]."""
    crime_dce_m: float | None = None
    """CriMe: distance of closest encounter [m]."""
    crime_ttce_s: float | None = None
    """CriMe: time of the closest encounter from the start [s]."""
    crime_error: str = ""
    """Why CriMe's measures are missing, or which it could not compute."""

    def values(self, columns: Sequence[str] = COLUMNS) -> list[object]:
        """The row in column order.

        Parameters
        ----------
        columns
            Column names (default: :data:`COLUMNS`).

        Returns
        -------
        list
            The values of those columns.
        """
        return [getattr(self, c) for c in columns]


@dataclass(frozen=True)
class CommonRoadBenchmarkReport:
    """The rows and the files written."""

    rows: tuple[CommonRoadRow, ...]
    """One per (file, policy)."""
    table_markdown: str
    """The Markdown table."""
    files: dict[str, Path] = field(default_factory=dict)
    """``csv``, ``markdown`` and the solutions folder."""

    @property
    def failed(self) -> tuple[CommonRoadRow, ...]:
        """The rows without a result."""
        return tuple(r for r in self.rows if r.error)


def _fmt(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.2f}"
    return str(value) if value != "" else "-"


def markdown_table(rows: Sequence[CommonRoadRow], with_peers: bool = False) -> str:
    """The rows as a Markdown table.

    Parameters
    ----------
    rows
        The rows.
    with_peers
        Add the CPU cycle median and CriMe's measures (:data:`PEER_COLUMNS`).

    Returns
    -------
    str
        The table, one line per row.
    """
    columns = [("scenario", "scenario"), ("policy", "policy"), ("CR collision", "cr_collision"),
               ("caused by ego", "cr_collision_by_ego"), ("attribution", "attribution"),
               ("road compliant", "road_compliant"), ("KS feasible", "ks_feasible"),
               ("goal reached", "goal_reached"), ("CR solution check", "solution_valid"),
               ("outcome", "outcome"), ("project collision", "project_collision"),
               ("agree", "verdicts_agree"),
               ("min distance [m] (id: m)", "min_distance_m"), ("goal at [s]", "goal_time_s"),
               ("duration [s]", "duration_s"), ("cycle median [ms]", "cycle_median_ms"),
               ("cycle p99 [ms]", "cycle_p99_ms"), ("checker error", "checker_error"), ("error", "error")]
    if with_peers:
        columns[-2:-2] = [("cycle median CPU [ms]", "cycle_cpu_median_ms"),
                          ("CriMe min TTC [s]", "crime_min_ttc_s"),
                          ("CriMe min THW [s]", "crime_min_thw_s"),
                          ("CriMe max req. decel. [m/s²]", "crime_max_decel_mps2"),
                          ("CriMe DCE [m]", "crime_dce_m"), ("CriMe TTCE [s]", "crime_ttce_s"),
                          ("CriMe error", "crime_error")]
    lines = ["| " + " | ".join(h for h, _ in columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        cells = [_fmt(getattr(row, k)).replace("|", "/") for _, k in columns]
        if row.cr_collision and row.cr_collided_ids:
            cells[2] = f"yes ({row.cr_collided_ids})"
        if row.solution_valid is not None:
            cells[8] = "valid" if row.solution_valid else f"fails: {row.solution_failures}"
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _judged_row(path: Path, spec: object, log: EpisodeLog, vehicle: VehicleParams, policy: str,
                solutions: Path) -> CommonRoadRow:
    """CommonRoad's verdicts on ``log`` (the solution file goes to ``solutions``)."""
    verdict = check_episode(log, spec, vehicle,  # type: ignore[arg-type]
                            solution_path=solutions / f"{path.stem}__{policy}.xml")
    cycles = log.cycle_times_s[np.isfinite(log.cycle_times_s)] * 1e3
    cpu = log.cycle_cpu_times_s[np.isfinite(log.cycle_cpu_times_s)] * 1e3
    return CommonRoadRow(
        scenario=path.stem, policy=policy, cr_collision=verdict.collision,
        cr_collision_by_ego=verdict.collision_caused_by_ego, attribution="; ".join(verdict.attributions),
        cr_collided_ids=";".join(str(i) for i in verdict.collided_obstacle_ids),
        road_compliant=verdict.road_compliant, ks_feasible=verdict.kinematically_feasible,
        goal_reached=verdict.goal_reached, solution_valid=verdict.solution.valid,
        solution_failures=";".join(verdict.solution.failures), outcome=log.outcome,
        project_collision=log.collision or "", verdicts_agree=verdict.agree,
        # Obstacles that exist at some step of the episode (a recorded one may appear later).
        min_distance_m="; ".join(f"{k}: {v:.2f}" for k, v in verdict.min_distance_m.items()
                                 if math.isfinite(v)),
        goal_time_s=float(log.goal_time_s), duration_s=float(log.times_s[-1]),
        cycle_median_ms=float(np.median(cycles)) if cycles.size else math.nan,
        cycle_p99_ms=float(np.percentile(cycles, 99)) if cycles.size else math.nan,
        checker_error=verdict.checker_error,
        cycle_cpu_median_ms=float(np.median(cpu)) if cpu.size else math.nan)


def _episode_row(path: Path, spec: object, policy: str, seed: int, solutions: Path) -> CommonRoadRow:
    preset = getattr(spec, "vehicle_preset", None) or "bmw-320i"
    vehicle = VehicleParams.preset(preset)
    log = run_episode(spec, make_policy(policy, vehicle), seed,  # type: ignore[arg-type]
                      ClosedLoopSettings(vehicle=vehicle, input_hold_s=file_input_hold_s(spec)))  # type: ignore[arg-type]
    return _judged_row(path, spec, log, vehicle, policy, solutions)


def _peer_row(path: Path, spec: ScriptedScenarioSpec, peer: str, solutions: Path, python: Path,
              timeout_s: float) -> CommonRoadRow:
    """The file driven by ``peer`` in its environment, judged like a policy's episode."""
    problem = spec.planning_problem_id
    if problem is None:  # a file read from CommonRoad always names its planning problem
        return CommonRoadRow(scenario=path.stem, policy=peer, error=f"{peer}: no planning problem",
                             error_kind="peer")
    with scratch_directory("preempt-peer-solution-") as folder:
        run = run_peer(peer, path, problem, folder / "solution.xml", python,
                       ignored_obstacle_ids=spec.ignored_obstacle_ids, timeout_s=timeout_s)
        solution = run.solution_path
        if run.error or solution is None:
            return CommonRoadRow(scenario=path.stem, policy=peer, outcome=run.status,
                                 error=f"{peer}: {run.error}"[:300].replace("|", "/"), error_kind="peer")
        vehicle = VehicleParams.preset(spec.vehicle_preset or "bmw-320i")
        outcome = run.status if not run.message else f"{run.status}: {run.message}"
        log = episode_from_solution(solution, spec, peer, vehicle, outcome)
    row = _judged_row(path, spec, log, vehicle, peer, solutions)
    wall, cpu = np.asarray(run.cycle_wall_s) * 1e3, np.asarray(run.cycle_cpu_s) * 1e3
    # The peer ends its loop at its goal: the goal time is the end of its trajectory.
    goal_s = float(log.times_s[-1]) if run.status == "goal" else math.nan
    return replace(row, project_collision="", verdicts_agree=None, goal_time_s=goal_s,
                   cycle_median_ms=float(np.median(wall)) if wall.size else math.nan,
                   cycle_p99_ms=float(np.percentile(wall, 99)) if wall.size else math.nan,
                   cycle_cpu_median_ms=float(np.median(cpu)) if cpu.size else math.nan)


def _with_crime(row: CommonRoadRow, path: Path, spec: ScriptedScenarioSpec, solutions: Path, python: Path,
                timeout_s: float) -> CommonRoadRow:
    """``row`` with CriMe's measures of its solution file."""
    solution = solutions / f"{path.stem}__{row.policy}.xml"
    if row.error or not solution.is_file():
        return row
    m = run_crime(path, solution, python, ignored_obstacle_ids=spec.ignored_obstacle_ids, timeout_s=timeout_s)
    return replace(row, crime_min_ttc_s=m.min_ttc_s, crime_min_thw_s=m.min_thw_s,
                   crime_max_decel_mps2=m.max_required_deceleration_mps2, crime_dce_m=m.dce_m,
                   crime_ttce_s=m.ttce_s, crime_error=m.error.replace("|", "/")[:300])


def run_commonroad_benchmark(directory: str | os.PathLike, out_dir: str | os.PathLike,
                             policies: Sequence[str] | None = None,
                             progress: bool = True, seed: int = 0,
                             overwrite: bool = False, peers: Sequence[str] = (),
                             peers_venv: str | os.PathLike | None = None,
                             peer_timeout_s: float = 900.0) -> CommonRoadBenchmarkReport:
    """Drive every ``*.xml`` in ``directory`` with each policy and peer (see the module docstring).

    Writes ``commonroad.csv``, ``commonroad.md`` and one solution file per episode under
    ``solutions/`` in ``out_dir``, all at once when the run is complete.

    Parameters
    ----------
    directory
        Folder of CommonRoad ``.xml`` files.
    out_dir
        Output folder.
    policies
        Registered policy names (default: :func:`benchmarks.policies.default_benchmark_policies`).
    progress
        Show a progress bar.
    seed
        Seed of every episode.
    overwrite
        Replace an existing ``out_dir``.
    peers
        Peer planners to drive each file with as well (keys of :data:`benchmarks.peers.PEERS`).
    peers_venv
        The peers' environment (default: :func:`benchmarks.peers.default_peers_venv`); when it is
        installed, CriMe's measures are added to every row.
    peer_timeout_s
        Time allowed to one peer or CriMe run [s].

    Returns
    -------
    CommonRoadBenchmarkReport
        The rows, the table and the files written.

    Raises
    ------
    InvalidInputError
        ``directory`` holds no ``.xml`` file, a policy or peer is not registered, ``peers`` is
        given and the peers' environment is not installed (the install hint), or ``out_dir``
        exists (and is not empty) without ``overwrite``; checked before any episode runs.
    OutputError
        ``out_dir`` cannot be written, or another process is writing it.
    """
    folder = Path(directory)
    if not folder.is_dir():
        raise InvalidInputError(f"{folder} is not a directory of CommonRoad files")
    files = sorted(folder.glob("*.xml"))
    if not files:
        raise InvalidInputError(f"{folder} holds no .xml files")
    policies = list(policies) if policies is not None else list(default_benchmark_policies())
    unknown = [p for p in policies if p not in POLICIES]
    if unknown or not policies:
        raise InvalidInputError(f"policies: unknown {unknown}; registered: {', '.join(POLICIES)}")
    unknown_peers = [p for p in peers if p not in PEERS]
    if unknown_peers:
        raise InvalidInputError(f"--peers: unknown {unknown_peers}; registered: {', '.join(PEERS)}")
    if not (math.isfinite(peer_timeout_s) and peer_timeout_s > 0):
        raise InvalidInputError(f"peer_timeout_s must be a positive number of seconds, got {peer_timeout_s}")
    environment = require_peers(peers_venv) if peers else peer_environment(peers_venv)
    python = environment.python if environment.installed else None
    out = check_output(out_dir, overwrite=overwrite, kind="dir")
    jobs = [(f, p, False) for f in files for p in policies] + [(f, p, True) for f in files for p in peers]
    jobs.sort(key=lambda job: files.index(job[0]))  # each file's policies, then its peers
    rows: list[CommonRoadRow] = []
    with output_lock(out):
        # Again under the lock: another run may have put its folder there since the first check.
        check_output(out, overwrite=overwrite, kind="dir")
        table = _run_into(out, jobs, seed, progress, rows, python, peer_timeout_s)
    return CommonRoadBenchmarkReport(tuple(rows), table, {"csv": out / "commonroad.csv",
                                                          "markdown": out / "commonroad.md",
                                                          "solutions": out / "solutions"})


def _run_into(out: Path, jobs: list[tuple[Path, str, bool]], seed: int, progress: bool,
              rows: list[CommonRoadRow], python: Path | None, timeout_s: float) -> str:
    """Run ``jobs`` into a folder built aside and put in place of ``out``; returns the table.

    ``python`` is the peers' interpreter (None: not installed, no peers and no CriMe columns).
    """
    with atomic_directory(out, replace=True) as tmp:
        solutions = tmp / "solutions"
        solutions.mkdir()
        from tqdm import tqdm

        specs: dict[Path, object] = {}
        for path, name, is_peer in tqdm(jobs, desc="commonroad", unit="episode", disable=not progress):
            # "input": the file was refused as it was read; "run": the episode or its check failed.
            stage = "input"
            try:
                if path not in specs:
                    specs[path] = load_scenario(path)
                stage = "run"
                spec = specs[path]
                # A peer job exists only with the peers installed (run_commonroad_benchmark checks).
                if is_peer and python is not None:
                    row = _peer_row(path, spec, name, solutions, python, timeout_s)  # type: ignore[arg-type]
                else:
                    row = _episode_row(path, spec, name, seed, solutions)
                if python is not None:
                    row = _with_crime(row, path, spec, solutions, python, timeout_s)  # type: ignore[arg-type]
                rows.append(row)
            except (PlannerError, ValueError, KeyError, AttributeError, TypeError, RuntimeError, IndexError,
                    ArithmeticError) as error:
                # One failing file or policy must not end the run; say what failed in its row.
                message = f"{type(error).__name__}: {error}".replace("|", "/").replace("\n", " ")
                kind = "input" if stage == "input" and isinstance(error, _BAD_INPUT) else "run"
                rows.append(CommonRoadRow(scenario=path.stem, policy=name, error=message[:300],
                                          error_kind=kind))
        with_peers = python is not None
        columns = COLUMNS + PEER_COLUMNS if with_peers else COLUMNS
        table = markdown_table(rows, with_peers)
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(columns)
        for row in rows:
            writer.writerow(row.values(columns))
        atomic_write_text(tmp / "commonroad.csv", buffer.getvalue())
        atomic_write_text(tmp / "commonroad.md", table)
    return table
