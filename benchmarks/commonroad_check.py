"""CommonRoad's verdict on a driven episode, and the episode as a CommonRoad solution file.

:func:`check_episode` re-reads the episode's CommonRoad XML, resamples the driven trajectory
onto the file's own time grid and lets commonroad-drivability-checker judge it with its own
Python API (``commonroad_dc``):

* **collision**: the ego's body (the project's footprint, a box of the ego's length and width
  around its geometric centre) becomes a commonroad-io ``DynamicObstacle`` with a trajectory
  prediction, turned into a time-variant collision object by the checker's
  ``create_collision_object``, and is tested against ``create_collision_checker(scenario)``
  (static obstacles, dynamic obstacles' trajectories and set-based occupancies). The recorded
  ego trajectory the loader leaves out (``ignored_obstacle_ids``) is removed from the scenario
  first. Each obstacle is also tested on its own (which ones were touched), and the checker's
  ``time_slice`` gives the first grid step of contact;
* **road compliance**: the same body against the checker's ``create_road_boundary_obstacle``
  with its default method (``obb_rectangles``: thin oriented rectangles along the outline of
  the union of all lanelets, so a body that crosses the road's edge touches them; the
  ``triangulation`` method needs the non-free ``triangle`` package);
* **solution file**: the trajectory is written as a CommonRoad solution file (KS model, the
  vehicle type of the ego's preset, KS positions at the centre of gravity), read back with
  commonroad-io's ``CommonRoadSolutionReader`` and checked by the drivability checker's
  ``solution_checker``: it starts at the planning problem's initial state, it is kinematically
  feasible for CommonRoad's KS model with the vehicle type's own parameters
  (``feasibility_checker.trajectory_feasibility`` with ``VehicleDynamics.KS``), CommonRoad's
  vehicle shape at those states touches no obstacle (``obstacle_collision``), and it reaches
  the goal (``goal_reached``).

The project's own verdicts (what its world reported, ``EpisodeLog.collision``) are kept next to
CommonRoad's in :class:`CommonRoadVerdict`.

Needs commonroad-io 2024.x: commonroad-drivability-checker 2025.4's Python layer imports
``commonroad.geometry.shape``, which commonroad-io 2026.1 removed (the ``commonroad`` extra
pins the range).
"""

from __future__ import annotations

import importlib
import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from benchmarks.collision_attribution import ContactAttribution, attribute_contact
from benchmarks.episode_log import EpisodeLog
from preempt_base import InvalidInputError, PlannerError
from preempt_base.atomic import atomic_save
from scenarios.commonroad_io import read_commonroad_file
from scenarios.scripted import ScriptedScenarioSpec
from vehicle import VehicleParams

if TYPE_CHECKING:  # the optional extra: only for annotations
    from commonroad.planning.planning_problem import PlanningProblemSet
    from commonroad.scenario.scenario import Scenario

__all__ = ["COMMONROAD_VEHICLE_TYPES", "CommonRoadVerdict", "SolutionCheck", "check_episode",
           "check_solution", "ks_trajectory", "write_solution"]

COMMONROAD_VEHICLE_TYPES = {"ford-escort": 1, "bmw-320i": 2, "vw-vanagon": 3}
"""CommonRoad vehicle type id of each matching :class:`vehicle.VehicleParams` preset (the
presets are commonroad-vehicle-models' ``parameters_vehicle1/2/3``)."""

T = TypeVar("T")

_INSTALL_HINT = 'CommonRoad checks need the "commonroad" extra: pip install "preemptive-planner[commonroad]"'


@dataclass(frozen=True)
class SolutionCheck:
    """The drivability checker's solution checker on a solution file read back by commonroad-io.

    A check whose checker raised is None (not judged); its reason is in :attr:`errors`.
    """

    path: str
    """The solution file checked."""
    starts_at_initial_state: bool | None
    """``solution_checker.starts_at_correct_state``: the first state is the planning problem's."""
    ks_feasible: bool | None
    """``feasibility_checker.trajectory_feasibility`` for the KS model of the file's vehicle type."""
    ks_infeasible_step: int
    """Time step of the first state the KS model cannot reach (-1: feasible or not judged)."""
    obstacle_collision: bool | None
    """``solution_checker.obstacle_collision``: CommonRoad's vehicle shape at the KS states
    (centred at the centre of gravity) touches an obstacle."""
    goal_reached: bool | None
    """``solution_checker.goal_reached``."""
    messages: tuple[str, ...] = ()
    """What the checker said about each failed check."""
    errors: tuple[str, ...] = ()
    """``checker error: <check>: <reason>`` for each check whose checker raised."""

    @property
    def valid(self) -> bool:
        """Every check was judged and passed."""
        return self.starts_at_initial_state is True and self.ks_feasible is True \
            and self.obstacle_collision is False and self.goal_reached is True

    @property
    def failures(self) -> tuple[str, ...]:
        """Names of the failed checks (``name?`` for a check the checker could not judge)."""
        names = []
        clear = None if self.obstacle_collision is None else not self.obstacle_collision
        for name, passed in (("start", self.starts_at_initial_state), ("ks", self.ks_feasible),
                             ("collision", clear), ("goal", self.goal_reached)):
            if passed is None:
                names.append(f"{name}?")
            elif not passed:
                names.append(name)
        return tuple(names)


@dataclass(frozen=True)
class CommonRoadVerdict:
    """CommonRoad's verdict on one episode next to the project's own.

    A verdict whose checker raised is None (not judged) and the reason is in
    :attr:`checker_errors`: the checker's own failure is a verdict, not a crash of the run.
    """

    collision: bool | None
    """``create_collision_checker(scenario)`` says the body touches an obstacle on the file's grid."""
    collided_obstacle_ids: tuple[int, ...]
    """Ids of the obstacles touched (each tested on its own)."""
    first_collision_time_s: float
    """Time of the first touch [s] (NaN: none)."""
    road_compliant: bool | None
    """True when the body never touches ``create_road_boundary_obstacle``'s boundary."""
    first_off_road_time_s: float
    """Time of the first touch of the road boundary [s] (NaN: none)."""
    solution: SolutionCheck
    """The solution checker on the written solution file."""
    min_distance_m: dict[int, float] = field(default_factory=dict)
    """Smallest distance between the body and each obstacle over the grid [m] (0: touched;
    commonroad-io's shapes, measured with shapely)."""
    project_collision: str | None = None
    """What the project's world reported (``EpisodeLog.collision``)."""
    n_steps: int = 0
    """Steps of the file's grid checked."""
    contacts: tuple[ContactAttribution, ...] = ()
    """Each obstacle touched, with who drove into whom (:mod:`benchmarks.collision_attribution`)."""
    checker_errors: tuple[str, ...] = ()
    """``checker error: <check>: <reason>`` for each check whose checker raised (solution
    checks included)."""

    @property
    def kinematically_feasible(self) -> bool | None:
        """The checker's KS feasibility of the written trajectory."""
        return self.solution.ks_feasible

    @property
    def goal_reached(self) -> bool | None:
        """The checker's goal check of the written trajectory."""
        return self.solution.goal_reached

    @property
    def checker_error(self) -> str:
        """Every checker error, ``; ``-separated ("" when the checker judged everything)."""
        return "; ".join(self.checker_errors)

    @property
    def collision_caused_by_ego(self) -> bool | None:
        """A contact that is not a replayed road user driving into the ego from behind."""
        if self.collision is None:
            return None
        return self.collision and (not self.contacts or any(c.caused_by_ego for c in self.contacts))

    @property
    def attributions(self) -> tuple[str, ...]:
        """``hit from behind by <kind> <id>`` or ``ego hit <kind> <id>`` per obstacle touched."""
        return tuple(c.verdict for c in self.contacts)

    @property
    def project_collided(self) -> bool:
        """The project's verdict, restricted to obstacles (not the road boundary)."""
        return self.project_collision not in (None, "road_boundary")

    @property
    def project_road_compliant(self) -> bool:
        """The project's road verdict: its world never reported leaving the road."""
        return self.project_collision != "road_boundary"

    @property
    def agree(self) -> bool | None:
        """Whether the project's and CommonRoad's obstacle-collision verdicts agree."""
        return None if self.collision is None else self.project_collided == self.collision

    @property
    def road_agree(self) -> bool | None:
        """Whether the project's and CommonRoad's road verdicts agree."""
        return None if self.road_compliant is None else self.project_road_compliant == self.road_compliant

    def as_metrics(self) -> dict[str, Any]:
        """Flat metrics for tables and ``metrics.json``."""
        return {
            "commonroad_collision": self.collision,
            "commonroad_collision_caused_by_ego": self.collision_caused_by_ego,
            "commonroad_collision_attribution": list(self.attributions),
            "commonroad_collided_ids": list(self.collided_obstacle_ids),
            "commonroad_first_collision_s": self.first_collision_time_s,
            "commonroad_road_compliant": self.road_compliant,
            "commonroad_first_off_road_s": self.first_off_road_time_s,
            "commonroad_ks_feasible": self.kinematically_feasible,
            "commonroad_ks_infeasible_step": self.solution.ks_infeasible_step,
            "commonroad_goal_reached": self.goal_reached,
            "commonroad_solution_valid": self.solution.valid,
            "commonroad_solution_failures": list(self.solution.failures),
            "commonroad_solution_starts_at_initial_state": self.solution.starts_at_initial_state,
            "commonroad_solution_obstacle_collision": self.solution.obstacle_collision,
            "commonroad_min_distance_m": {str(k): v for k, v in self.min_distance_m.items()},
            "commonroad_checker_error": self.checker_error or None,
            "project_collision": self.project_collision,
            "project_road_compliant": self.project_road_compliant,
            "verdicts_agree": self.agree,
            "road_verdicts_agree": self.road_agree,
        }


def _module(name: str) -> Any:
    try:
        # Through importlib: the checker's pycrcc.pyi stub does not parse, which stops mypy.
        return importlib.import_module(name)
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise PlannerError(f"{_INSTALL_HINT} ({error})") from error


def _resample(log: EpisodeLog, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Ego states (x, y, heading, speed, steer) at the file's grid within the episode."""
    n = math.floor(log.times_s[-1] / dt + 1e-9) + 1
    t = np.arange(n) * dt
    states = log.ego_states.copy()
    states[:, 2] = np.unwrap(states[:, 2])
    out = np.column_stack([np.interp(t, log.times_s, states[:, i]) for i in range(5)])
    return t, out


def ks_trajectory(log: EpisodeLog, dt: float, params: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """``(times, states)`` of the episode on a grid of ``dt`` as CommonRoad KS states.

    x, y of the centre of gravity (``lr`` ahead of the rear axle), steering angle, speed, heading.
    """
    t, st = _resample(log, dt)
    x = st[:, 0] + params.lr_m * np.cos(st[:, 2])
    y = st[:, 1] + params.lr_m * np.sin(st[:, 2])
    return t, np.column_stack([x, y, st[:, 4], st[:, 3], st[:, 2]])


def _ego_obstacle(states: np.ndarray, t0: int, params: VehicleParams, obstacle_id: int) -> Any:
    """The driven body as a commonroad-io dynamic obstacle with a trajectory prediction."""
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import CustomState, InitialState
    from commonroad.scenario.trajectory import Trajectory

    # The project's body: a box around the geometric centre, not CommonRoad's box at the
    # centre of gravity, so that both verdicts judge the same footprint.
    offset = 0.5 * (params.body_front_m - params.rear_overhang_m)
    cx = states[:, 0] + offset * np.cos(states[:, 2])
    cy = states[:, 1] + offset * np.sin(states[:, 2])
    shape = Rectangle(length=params.length_m, width=params.width_m)
    initial = InitialState(time_step=t0, position=np.array([cx[0], cy[0]]), orientation=float(states[0, 2]),
                           velocity=float(states[0, 3]), acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    rest = [CustomState(time_step=t0 + k, position=np.array([cx[k], cy[k]]), orientation=float(states[k, 2]),
                        velocity=float(states[k, 3])) for k in range(1, len(states))]
    prediction = TrajectoryPrediction(Trajectory(t0 + 1, rest), shape) if rest else None
    return DynamicObstacle(obstacle_id, ObstacleType.CAR, shape, initial, prediction)


def _first_contact(checker: Any, ego: Any, t0: int, n: int, dt: float) -> float:
    """Time [s] of the first grid step at which ``checker`` touches the ego (NaN: none)."""
    for k in range(n):
        body = ego.obstacle_at_time(t0 + k)
        if body is not None and checker.time_slice(t0 + k).collide(body):
            return k * dt
    return math.nan


def _without_recorded_ego(scenario: Scenario, spec: ScriptedScenarioSpec) -> Scenario:
    for oid in spec.ignored_obstacle_ids:
        obstacle = scenario.obstacle_by_id(oid)
        if obstacle is not None:
            scenario.remove_obstacle(obstacle)
    return scenario


def _reason(error: BaseException) -> str:
    """The first line of the checker's message, and of the error that caused it."""
    def first_line(e: BaseException) -> str:
        text = str(e).strip()
        return f"{type(e).__name__}: {text.splitlines()[0]}" if text else type(e).__name__

    cause = error.__cause__ or error.__context__
    return first_line(error) + (f" (from {first_line(cause)})" if cause is not None else "")


def _judged(check: str, errors: list[str], run: Callable[[], T]) -> T | None:
    """``run()``, or None with ``checker error: <check>: <reason>`` in ``errors`` when it raises.

    commonroad-drivability-checker raises bare ``Exception`` from inside its checks (e.g. its
    feasibility checker on a trajectory of one state), so anything but the project's own errors
    (a missing extra, a file that cannot be written) is caught here and becomes a verdict.
    """
    try:
        return run()
    except PlannerError:
        raise
    except Exception as error:
        errors.append(f"checker error: {check}: {_reason(error)}")
        return None


@dataclass(frozen=True)
class _ObstacleVerdicts:
    collision: bool
    first_s: float
    collided: tuple[int, ...]
    distances: dict[int, float]
    contacts: tuple[ContactAttribution, ...]


def _velocity_at(obstacle: Any, step: int) -> tuple[float, float] | None:
    """The obstacle's velocity vector at ``step`` [m/s], None when the file gives none."""
    state = obstacle.state_at_time(step) if hasattr(obstacle, "state_at_time") else None
    speed = getattr(state, "velocity", None)
    heading = getattr(state, "orientation", None)
    if not isinstance(speed, int | float | np.floating) or not isinstance(heading, int | float | np.floating):
        return None  # no state (a set-based prediction), or intervals instead of values
    return float(speed) * math.cos(float(heading)), float(speed) * math.sin(float(heading))


def _obstacle_verdicts(scenario: Scenario, ego: Any, log: EpisodeLog, t0: int, n: int,
                       dt: float) -> _ObstacleVerdicts:
    dispatch = _module("commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch")
    pycrcc = _module("commonroad_dc.pycrcc")
    ego_co = dispatch.create_collision_object(ego)
    checker = dispatch.create_collision_checker(scenario)
    collision = bool(checker.collide(ego_co))
    first = _first_contact(checker, ego_co, t0, n, dt) if collision else math.nan
    collided: list[int] = []
    contacts: list[ContactAttribution] = []
    distances: dict[int, float] = {}
    bodies = [ego.occupancy_at_time(t0 + k).shape.shapely_object for k in range(n)]
    for obstacle in scenario.obstacles:
        if obstacle.obstacle_type.value == "roadBoundary":
            continue
        oid = int(obstacle.obstacle_id)
        single = pycrcc.CollisionChecker()
        single.add_collision_object(dispatch.create_collision_object(obstacle))
        hit = bool(single.collide(ego_co))
        if hit:
            collided.append(oid)
            touch_s = _first_contact(single, ego_co, t0, n, dt)
            step = t0 + round(touch_s / dt) if math.isfinite(touch_s) else None
            occupancy = obstacle.occupancy_at_time(step) if step is not None else None
            if step is not None and occupancy is not None:
                centre = occupancy.shape.shapely_object.centroid
                contacts.append(attribute_contact(oid, obstacle.obstacle_type.value, touch_s, log.times_s,
                                                  log.ego_states, (centre.x, centre.y),
                                                  _velocity_at(obstacle, step)))
        best = math.inf
        for k, body in enumerate(bodies):
            occupancy = obstacle.occupancy_at_time(t0 + k)
            if occupancy is not None:
                best = min(best, float(body.distance(occupancy.shape.shapely_object)))
        distances[oid] = 0.0 if hit else best
    return _ObstacleVerdicts(collision, first, tuple(collided), distances, tuple(contacts))


def _road_verdict(scenario: Scenario, ego: Any, t0: int, n: int, dt: float) -> tuple[bool, float]:
    """(off the road, time of the first touch of the road boundary [s] or NaN)."""
    dispatch = _module("commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch")
    boundary_module = _module("commonroad_dc.boundary.boundary")
    pycrcc = _module("commonroad_dc.pycrcc")
    ego_co = dispatch.create_collision_object(ego)
    _boundary_obstacle, boundary = boundary_module.create_road_boundary_obstacle(scenario)
    road = pycrcc.CollisionChecker()
    road.add_collision_object(boundary)
    off_road = bool(road.collide(ego_co))
    return off_road, (_first_contact(road, ego_co, t0, n, dt) if off_road else math.nan)


def check_episode(log: EpisodeLog, spec: ScriptedScenarioSpec, params: VehicleParams | None = None,
                  solution_path: str | os.PathLike | None = None) -> CommonRoadVerdict:
    """CommonRoad's verdict on an episode driven on a CommonRoad scenario (module docstring).

    A check whose checker raises is not judged (None) and the reason is in
    :attr:`CommonRoadVerdict.checker_errors`; the other checks still run.

    Parameters
    ----------
    log
        The episode.
    spec
        The scenario it was driven on, as :func:`scenarios.load_scenario` read it from XML.
    params
        The ego (default: the scenario's vehicle preset).
    solution_path
        Where to write the solution file that is checked (default: a temporary file).

    Raises
    ------
    InvalidInputError
        When ``spec`` was not read from a CommonRoad file or its preset has no CommonRoad vehicle.
    PlannerError
        When the ``commonroad`` extra is missing.
    """
    _require_commonroad_spec(spec, "check_episode")
    _module("commonroad_dc.pycrcc")  # the extra's install hint before any work
    preset = spec.vehicle_preset or "bmw-320i"
    params = params if params is not None else VehicleParams.preset(preset)
    scenario, problems = read_commonroad_file(spec.source_path)
    scenario = _without_recorded_ego(scenario, spec)
    pp = problems.planning_problem_dict[spec.planning_problem_id]
    t0 = int(pp.initial_state.time_step)
    dt = float(scenario.dt)
    times, states = _resample(log, dt)
    n = len(times)
    ego = _ego_obstacle(states, t0, params, scenario.generate_object_id())
    errors: list[str] = []
    obstacles = _judged("collision", errors, lambda: _obstacle_verdicts(scenario, ego, log, t0, n, dt))
    road = _judged("road boundary", errors, lambda: _road_verdict(scenario, ego, t0, n, dt))

    with tempfile.TemporaryDirectory() as tmp:
        target = Path(solution_path) if solution_path is not None else Path(tmp) / "solution.xml"
        write_solution(log, spec, target, params)
        solution = _check_solution(target, scenario, problems)
    return CommonRoadVerdict(
        collision=None if obstacles is None else obstacles.collision,
        collided_obstacle_ids=() if obstacles is None else obstacles.collided,
        first_collision_time_s=math.nan if obstacles is None else obstacles.first_s,
        road_compliant=None if road is None else not road[0],
        first_off_road_time_s=math.nan if road is None else road[1], solution=solution,
        min_distance_m={} if obstacles is None else obstacles.distances, project_collision=log.collision,
        n_steps=n, contacts=() if obstacles is None else obstacles.contacts,
        checker_errors=tuple(errors) + solution.errors)


def check_solution(solution_path: str | os.PathLike, spec: ScriptedScenarioSpec) -> SolutionCheck:
    """The drivability checker's solution checks on a solution file for ``spec``'s CommonRoad file.

    The file is read with commonroad-io's ``CommonRoadSolutionReader``; the recorded ego the
    loader left out is left out of the collision check.
    """
    _require_commonroad_spec(spec, "check_solution")
    scenario, problems = read_commonroad_file(spec.source_path)
    return _check_solution(Path(solution_path), _without_recorded_ego(scenario, spec), problems)


def _check_solution(path: Path, scenario: Scenario, problems: PlanningProblemSet) -> SolutionCheck:
    from commonroad.common.solution import CommonRoadSolutionReader

    checker = _module("commonroad_dc.feasibility.solution_checker")
    feasibility = _module("commonroad_dc.feasibility.feasibility_checker")
    dynamics = _module("commonroad_dc.feasibility.vehicle_dynamics")
    solution = CommonRoadSolutionReader.open(str(path))
    messages: list[str] = []
    errors: list[str] = []

    def fails(name: str, check: Any, *args: Any) -> bool | None:
        # The solution checker raises its own exception on a failed check; anything else it
        # raises is the checker's failure (None: not judged).
        def run() -> bool:
            try:
                check(*args)
            except checker.SolutionCheckerException as error:
                messages.append(f"{check.__name__}: {error}")
                return True
            return False

        return _judged(name, errors, run)

    started = fails("start", checker.starts_at_correct_state, solution, problems)
    collision = fails("solution collision", checker.obstacle_collision, scenario, problems, solution)
    missed = fails("goal", checker.goal_reached, scenario, problems, solution)
    feasible: bool | None = True
    infeasible_step = -1
    for pps in solution.planning_problem_solutions:
        vehicle = dynamics.VehicleDynamics.KS(pps.vehicle_type)

        def ks(trajectory: Any = pps.trajectory, vehicle: Any = vehicle) -> tuple[bool, Any]:
            try:
                return feasibility.trajectory_feasibility(trajectory, vehicle, float(scenario.dt))
            except feasibility.FeasibilityException as error:  # the checker's own "infeasible"
                messages.append(f"trajectory_feasibility: {error}")
                return False, None

        result = _judged("ks feasibility", errors, ks)
        if result is None:
            feasible = None
            continue
        ok, inputs = result
        if not ok:
            feasible = False if feasible is not None else None
            done = len(inputs.state_list) if inputs is not None else 0
            infeasible_step = int(pps.trajectory.initial_time_step) + done
    return SolutionCheck(path=str(path), starts_at_initial_state=None if started is None else not started,
                         ks_feasible=feasible, ks_infeasible_step=infeasible_step,
                         obstacle_collision=collision, goal_reached=None if missed is None else not missed,
                         messages=tuple(messages), errors=tuple(errors))


def _require_commonroad_spec(spec: ScriptedScenarioSpec, what: str) -> None:
    if not isinstance(spec, ScriptedScenarioSpec) or not spec.source_path:
        raise InvalidInputError(f"{what} needs a scenario read from a CommonRoad file")
    preset = spec.vehicle_preset or "bmw-320i"
    if preset not in COMMONROAD_VEHICLE_TYPES:
        raise InvalidInputError(f"vehicle preset {preset!r} has no CommonRoad vehicle type; use one of "
                                f"{sorted(COMMONROAD_VEHICLE_TYPES)}")


def _ks_states(ks: np.ndarray, t0: int) -> list[Any]:
    from commonroad.scenario.state import KSState

    return [KSState(time_step=t0 + k, position=np.array([row[0], row[1]]), steering_angle=float(row[2]),
                    velocity=float(row[3]), orientation=float(row[4])) for k, row in enumerate(ks)]


def write_solution(log: EpisodeLog, spec: ScriptedScenarioSpec, out_path: str | os.PathLike,
                   params: VehicleParams | None = None) -> Path:
    """Write the episode as a CommonRoad solution file (KS model, the preset's vehicle type).

    The file is written atomically; returns its path.
    """
    if not isinstance(spec, ScriptedScenarioSpec) or not spec.source_path:
        raise InvalidInputError("write_solution needs a scenario read from a CommonRoad file")
    try:
        from commonroad.common.solution import (
            CommonRoadSolutionWriter,
            CostFunction,
            PlanningProblemSolution,
            Solution,
            VehicleModel,
            VehicleType,
        )
        from commonroad.scenario.trajectory import Trajectory
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise PlannerError(_INSTALL_HINT) from error
    preset = spec.vehicle_preset or "bmw-320i"
    if preset not in COMMONROAD_VEHICLE_TYPES:
        raise InvalidInputError(f"vehicle preset {preset!r} has no CommonRoad vehicle type")
    params = params if params is not None else VehicleParams.preset(preset)
    scenario, problems = read_commonroad_file(spec.source_path)
    pp = problems.planning_problem_dict[spec.planning_problem_id]
    t0 = int(pp.initial_state.time_step)
    _t, ks = ks_trajectory(log, float(scenario.dt), params)
    trajectory = Trajectory(t0, _ks_states(ks, t0))
    solution = Solution(scenario.scenario_id, [PlanningProblemSolution(
        planning_problem_id=spec.planning_problem_id, vehicle_model=VehicleModel.KS,
        vehicle_type=VehicleType(COMMONROAD_VEHICLE_TYPES[preset]), cost_function=CostFunction.SM1,
        trajectory=trajectory)])
    def write(tmp: Path) -> None:
        CommonRoadSolutionWriter(solution).write_to_file(output_path=str(tmp.parent), filename=tmp.name,
                                                         overwrite=True)

    return atomic_save(out_path, write)
