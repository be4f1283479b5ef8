"""CommonRoad's verdict on a driven episode, and the episode as a CommonRoad solution file.

:func:`check_episode` re-reads the episode's CommonRoad XML and judges the driven trajectory,
resampled onto the file's own time grid, with the drivability checker's collision library
(``commonroad_dc.pycrcc``):

* **collision** of the ego's body (the project's footprint: a box of the ego's length and
  width around its geometric centre) with every obstacle at every time step of the grid:
  static obstacles, dynamic obstacles' trajectories and set-based occupancies (the recorded
  ego trajectory the loader leaves out is left out here too);
* **road compliance**: the body against CommonRoad's road boundary obstacle, the area around
  the lanelet network minus its lanelets, triangulated (the drivability checker's
  ``triangulation`` boundary);
* **kinematic feasibility** for CommonRoad's KS model (commonroad-vehicle-models, the
  ego's parameter set): for every step of the grid, a constant steering velocity and
  acceleration within the model's bounds must carry the KS state to the next one (position
  within ``position_tolerance_m``, heading, speed and steering angle within theirs);
* **goal**: commonroad-io's :meth:`GoalRegion.is_reached` on the KS states.

commonroad-drivability-checker 2025.4's Python helpers (``create_collision_checker``, the
boundary construction, the feasibility and solution checkers) import
``commonroad.geometry.shape``, which commonroad-io 2026.1 no longer has; the checker's C++
collision core ``pycrcc`` is used directly instead, with the same shapes.

:func:`write_solution` writes the trajectory as a CommonRoad solution file (KS model, the
vehicle type of the ego's preset, KS positions at the centre of gravity as CommonRoad defines
them), which commonroad-io's :class:`CommonRoadSolutionReader` reads back.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from benchmarks.episode_log import EpisodeLog
from common import InvalidInputError, PlannerError
from common.validation import require_range
from scenarios.commonroad_io import read_commonroad_file
from scenarios.scripted import ScriptedScenarioSpec
from vehicle import VehicleParams

if TYPE_CHECKING:  # the optional extra: only for annotations
    from commonroad.scenario.scenario import Scenario

__all__ = ["COMMONROAD_VEHICLE_TYPES", "CommonRoadVerdict", "FeasibilitySettings", "check_episode",
           "ks_trajectory", "write_solution"]

COMMONROAD_VEHICLE_TYPES = {"ford-escort": 1, "bmw-320i": 2, "vw-vanagon": 3}
"""CommonRoad vehicle type id of each matching :class:`vehicle.VehicleParams` preset."""

_INSTALL_HINT = 'CommonRoad checks need the "commonroad" extra: pip install "preemptive-planner[commonroad]"'


@dataclass(frozen=True)
class FeasibilitySettings:
    """Tolerances of the KS feasibility check (the resampled states are not exact KS samples)."""

    position_tolerance_m: float = 0.05
    """Largest position error after one step with the best admissible inputs [m]."""
    heading_tolerance_rad: float = 0.01
    """Largest heading error [rad]."""
    speed_tolerance_mps: float = 0.05
    """Largest speed error [m/s]."""
    steer_tolerance_rad: float = 0.01
    """Largest steering-angle error [rad]."""

    def __post_init__(self) -> None:
        for name in ("position_tolerance_m", "heading_tolerance_rad", "speed_tolerance_mps",
                     "steer_tolerance_rad"):
            require_range(name, getattr(self, name), 0.0, 10.0)


@dataclass(frozen=True)
class CommonRoadVerdict:
    """CommonRoad's verdict on one episode next to the project's own."""

    collision: bool
    """True when the body touches any obstacle at a step of the file's grid."""
    collided_obstacle_ids: tuple[int, ...]
    """Ids of the obstacles touched."""
    first_collision_time_s: float
    """Time of the first touch [s] (NaN: none)."""
    road_compliant: bool
    """True when the body never touches the road boundary obstacle."""
    kinematically_feasible: bool
    """True when every step is reachable by CommonRoad's KS model within its input bounds."""
    worst_feasibility_error: float
    """Largest normalised residual of the KS reconstruction (<= 1 is feasible)."""
    goal_reached: bool
    """commonroad-io's goal check on the KS states."""
    min_distance_m: dict[int, float] = field(default_factory=dict)
    """Smallest distance between the body and each obstacle over the grid [m] (0: touched)."""
    project_collision: str | None = None
    """What the project's world reported (``EpisodeLog.collision``)."""
    n_steps: int = 0
    """Steps of the file's grid checked."""

    @property
    def project_collided(self) -> bool:
        """The project's verdict, restricted to obstacles (not the road boundary)."""
        return self.project_collision not in (None, "road_boundary")

    @property
    def agree(self) -> bool:
        """Whether the project's and CommonRoad's obstacle-collision verdicts agree."""
        return self.project_collided == self.collision

    def as_metrics(self) -> dict[str, Any]:
        """Flat metrics for tables and ``metrics.json``."""
        return {
            "commonroad_collision": self.collision,
            "commonroad_collided_ids": list(self.collided_obstacle_ids),
            "commonroad_first_collision_s": self.first_collision_time_s,
            "commonroad_road_compliant": self.road_compliant,
            "commonroad_ks_feasible": self.kinematically_feasible,
            "commonroad_ks_worst_error": self.worst_feasibility_error,
            "commonroad_goal_reached": self.goal_reached,
            "commonroad_min_distance_m": {str(k): v for k, v in self.min_distance_m.items()},
            "project_collision": self.project_collision,
            "verdicts_agree": self.agree,
        }


def _import() -> Any:
    import importlib

    try:
        # Through importlib: the package's pycrcc.pyi stub does not parse, which stops mypy.
        return importlib.import_module("commonroad_dc.pycrcc")
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise PlannerError(_INSTALL_HINT) from error


def _vehicle_parameters(preset: str) -> Any:
    vtype = COMMONROAD_VEHICLE_TYPES.get(preset)
    if vtype is None:
        raise InvalidInputError(f"vehicle preset {preset!r} has no CommonRoad vehicle type; use one of "
                                f"{sorted(COMMONROAD_VEHICLE_TYPES)}")
    import importlib

    return importlib.import_module(f"vehiclemodels.parameters_vehicle{vtype}").__dict__[
        f"parameters_vehicle{vtype}"]()


def _resample(log: EpisodeLog, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Ego states (x, y, heading, speed, steer) at the file's grid within the episode."""
    n = math.floor(log.times_s[-1] / dt + 1e-9) + 1
    t = np.arange(n) * dt
    states = log.ego_states.copy()
    states[:, 2] = np.unwrap(states[:, 2])
    out = np.column_stack([np.interp(t, log.times_s, states[:, i]) for i in range(5)])
    return t, out


def _body(state: np.ndarray, params: VehicleParams) -> tuple[float, float, float]:
    """Centre of the ego's body and its heading."""
    offset = 0.5 * (params.body_front_m - params.rear_overhang_m)
    return (float(state[0] + offset * math.cos(state[2])), float(state[1] + offset * math.sin(state[2])),
            float(state[2]))


def _pycrcc_shape(pycrcc: Any, occupancy: Any) -> tuple[Any, shapely.Geometry]:
    """A pycrcc shape (and its shapely twin) of a commonroad-io occupancy."""
    geometry = occupancy.shapely_object
    name = type(occupancy).__name__
    c = (geometry.centroid.x, geometry.centroid.y)
    if "Rect" in name:
        return pycrcc.RectOBB(0.5 * occupancy.length, 0.5 * occupancy.width, float(occupancy.orientation),
                              float(c[0]), float(c[1])), geometry
    if "Circle" in name:
        return pycrcc.Circle(float(occupancy.radius), float(c[0]), float(c[1])), geometry
    return _triangles(pycrcc, geometry), geometry


def _triangles(pycrcc: Any, geometry: shapely.Geometry) -> Any:
    group = pycrcc.ShapeGroup()
    triangles = shapely.constrained_delaunay_triangles(geometry)
    for tri in shapely.get_parts(triangles):
        xy = shapely.get_coordinates(tri)[:3]
        group.add_shape(pycrcc.Triangle(*xy.reshape(-1).tolist()))
    return group


def road_boundary(scenario: Scenario, margin_m: float = 20.0) -> shapely.Geometry:
    """The road boundary obstacle: the network's bounding box, grown by ``margin_m``, minus
    the union of its lanelets.
    """
    polys = [ll.polygon.shapely_object.buffer(1e-3) for ll in scenario.lanelet_network.lanelets]
    union = shapely.union_all(polys)
    area = shapely.box(*union.bounds).buffer(margin_m, join_style="mitre")
    return area.difference(union)


def ks_trajectory(log: EpisodeLog, dt: float, params: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """``(times, states)`` of the episode on a grid of ``dt`` as CommonRoad KS states:
    x, y of the centre of gravity (``lr`` ahead of the rear axle), steering angle, speed, heading.
    """
    t, st = _resample(log, dt)
    x = st[:, 0] + params.lr_m * np.cos(st[:, 2])
    y = st[:, 1] + params.lr_m * np.sin(st[:, 2])
    return t, np.column_stack([x, y, st[:, 4], st[:, 3], st[:, 2]])


def _feasibility(ks: np.ndarray, dt: float, vehicle: Any, settings: FeasibilitySettings) -> float:
    """Worst normalised residual of a per-step input reconstruction for the KS model."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import least_squares
    from vehiclemodels.vehicle_dynamics_ks import vehicle_dynamics_ks

    # KS's own state is at the rear axle.
    rear = ks.copy()
    rear[:, 0] -= vehicle.b * np.cos(ks[:, 4])
    rear[:, 1] -= vehicle.b * np.sin(ks[:, 4])
    scale = np.array([settings.position_tolerance_m, settings.position_tolerance_m,
                      settings.steer_tolerance_rad, settings.speed_tolerance_mps,
                      settings.heading_tolerance_rad])
    lo = [vehicle.steering.v_min, -vehicle.longitudinal.a_max]
    hi = [vehicle.steering.v_max, vehicle.longitudinal.a_max]
    worst = 0.0
    for k in range(len(rear) - 1):
        x0, x1 = rear[k], rear[k + 1]
        bounds_ok = (vehicle.steering.min - 1e-6 <= x1[2] <= vehicle.steering.max + 1e-6
                     and vehicle.longitudinal.v_min - 1e-6 <= x1[3] <= vehicle.longitudinal.v_max + 1e-6)
        if not bounds_ok:
            return math.inf

        def step(u: np.ndarray, x0: np.ndarray = x0) -> np.ndarray:
            sol = solve_ivp(lambda _t, x: vehicle_dynamics_ks(list(x), list(u), vehicle), (0.0, dt), x0,
                            rtol=1e-8, atol=1e-9)
            return sol.y[:, -1]

        def residual(u: np.ndarray, x1: np.ndarray = x1) -> np.ndarray:
            r = step(u) - x1
            r[4] = (r[4] + math.pi) % (2 * math.pi) - math.pi
            return r / scale

        guess = np.clip([(x1[2] - x0[2]) / dt, (x1[3] - x0[3]) / dt], lo, hi)
        fit = least_squares(residual, guess, bounds=(lo, hi), xtol=1e-10, ftol=1e-10)
        worst = max(worst, float(np.max(np.abs(fit.fun))))
    return worst


def check_episode(log: EpisodeLog, spec: ScriptedScenarioSpec, params: VehicleParams | None = None,
                  feasibility: FeasibilitySettings | None = None) -> CommonRoadVerdict:
    """CommonRoad's verdict on an episode driven on a CommonRoad scenario (module docstring).

    Parameters
    ----------
    log
        The episode.
    spec
        The scenario it was driven on, as :func:`scenarios.load_scenario` read it from XML.
    params
        The ego (default: the scenario's vehicle preset).
    feasibility
        Tolerances of the KS check.
    """
    if not isinstance(spec, ScriptedScenarioSpec) or not spec.source_path:
        raise InvalidInputError("check_episode needs a scenario read from a CommonRoad file")
    pycrcc = _import()
    preset = spec.vehicle_preset or "bmw-320i"
    params = params if params is not None else VehicleParams.preset(preset)
    feasibility = feasibility if feasibility is not None else FeasibilitySettings()
    scenario, problems = read_commonroad_file(spec.source_path)
    pp = problems.planning_problem_dict[spec.planning_problem_id]
    t0 = int(pp.initial_state.time_step)
    dt = float(scenario.dt)
    times, states = _resample(log, dt)
    bodies = [_body(st, params) for st in states]
    hl, hw = 0.5 * params.length_m, 0.5 * params.width_m
    ego_shapes = [pycrcc.RectOBB(hl, hw, h, x, y) for x, y, h in bodies]
    ego_geoms = [shapely.affinity.rotate(shapely.box(x - hl, y - hw, x + hl, y + hw), h, origin=(x, y),
                                         use_radians=True) for x, y, h in bodies]
    ignored = set(spec.ignored_obstacle_ids)
    collided: list[int] = []
    first = math.nan
    distances: dict[int, float] = {}
    for obstacle in scenario.obstacles:
        oid = int(obstacle.obstacle_id)
        if oid in ignored or obstacle.obstacle_type.value == "roadBoundary":
            continue
        best, hit = math.inf, False
        for k, (ego, geom) in enumerate(zip(ego_shapes, ego_geoms, strict=True)):
            occupancy = obstacle.occupancy_at_time(t0 + k)
            if occupancy is None:
                continue
            occ = getattr(occupancy, "shape", occupancy)
            shape, twin = _pycrcc_shape(pycrcc, occ)
            if ego.collide(shape):
                hit = True
                first = float(times[k]) if math.isnan(first) else min(first, float(times[k]))
            best = min(best, float(shapely.distance(geom, twin)))
        distances[oid] = 0.0 if hit else best
        if hit:
            collided.append(oid)
    boundary = _triangles(pycrcc, road_boundary(scenario))
    compliant = not any(ego.collide(boundary) for ego in ego_shapes)
    vehicle = _vehicle_parameters(preset)
    _t, ks = ks_trajectory(log, dt, params)
    worst = _feasibility(ks, dt, vehicle, feasibility)
    goal = _goal_reached(pp, ks, t0)
    return CommonRoadVerdict(collision=bool(collided), collided_obstacle_ids=tuple(collided),
                             first_collision_time_s=first, road_compliant=compliant,
                             kinematically_feasible=worst <= 1.0, worst_feasibility_error=worst,
                             goal_reached=goal, min_distance_m=distances, project_collision=log.collision,
                             n_steps=len(times))


def _ks_states(ks: np.ndarray, t0: int) -> list[Any]:
    from commonroad.scenario.state import KSState

    return [KSState(time_step=t0 + k, position=np.array([row[0], row[1]]), steering_angle=float(row[2]),
                    velocity=float(row[3]), orientation=float(row[4])) for k, row in enumerate(ks)]


def _goal_reached(pp: Any, ks: np.ndarray, t0: int) -> bool:
    return any(pp.goal.is_reached(state) for state in _ks_states(ks, t0))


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
    out = Path(out_path)
    tmp_name = f".{out.stem}.tmp{out.suffix or '.xml'}"
    CommonRoadSolutionWriter(solution).write_to_file(output_path=str(out.parent), filename=tmp_name,
                                                     overwrite=True)
    os.replace(out.parent / tmp_name, out)
    return out
