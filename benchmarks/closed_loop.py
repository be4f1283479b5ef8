"""Closed-loop episodes: a policy drives the plant through a scenario's world at 10 Hz.

Each control period:

1. the world reports what the ego can see from its current pose (hidden pedestrians are not
   reported, so no policy can react to them); with ``perception_latency_s`` the policy gets
   the report of that many seconds ago;
2. the episode ends on a collision (pedestrian, hazard, oncoming car, road boundary), when the
   rear axle passes the scenario's ``end_s_m`` (the goal), or at the time-out. On a CommonRoad
   scenario the goal is the planning problem's, tested on the file's grid as CommonRoad's
   solution checker tests it (:mod:`benchmarks.commonroad_goal`); the run goes on to the
   time-out or the end of the route's path (``end_s_m``), and its outcome is ``goal`` when the
   goal was reached at some grid time without a collision;
3. the policy turns the ego state and the visible objects into a command, timed as the
   planner's cycle time;
4. the world advances (pedestrians walk out when their trigger fires), then the plant applies
   the command: :class:`vehicle.Plant` with actuator saturation and the optional input delay.

Everything random is drawn from the episode's seed (the world's pedestrian draws and the
policy's own generator), so an episode is reproducible bit for bit.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import shapely

from benchmarks.commonroad_goal import goal_monitor
from benchmarks.episode_log import OBJECT_COLUMNS, EpisodeLog
from benchmarks.metrics import cycle_overruns
from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios import ObservedObject, ScenarioSpec, World, ego_footprint
from vehicle import KinematicBicycle, Plant, PlantSettings, VehicleParams

_LOG = logging.getLogger(__name__)

__all__ = ["ClosedLoopSettings", "Policy", "PolicyStep", "file_input_hold_s", "run_episode"]


@dataclass(frozen=True)
class PolicyStep:
    """What a policy returns for one control period."""

    command: np.ndarray
    """Acceleration [m/s^2] and steering rate [rad/s], shape (2,)."""
    envelope_bounds: tuple[float, float, float] = (-math.inf, math.inf, math.inf)
    """Aggregated envelope at the ego's s: body corridor lower, upper [m], speed upper [m/s]."""
    fallback: bool = False
    """True when the low level returned its fallback plan."""
    uses_planner: bool = True
    """False for policies without a planner (the simulated human); their cycle time is not logged."""
    detail: object = None
    """The policy's full result (e.g. :class:`planner.PlannerResult`), for inspection."""


class Policy(Protocol):
    """A driving policy: anything that maps the ego state and what it sees to a command."""

    name: str
    """Policy label used in records."""

    def reset(self, spec: ScenarioSpec, seed: int) -> None:
        """Prepare for a new episode on ``spec``.

        Parameters
        ----------
        spec
            The episode's scenario.
        seed
            The episode's seed.
        """

    def act(self, ego_state: np.ndarray, visible_objects: list[ObservedObject], t_s: float) -> PolicyStep:
        """The command for the Cartesian ego state and the currently visible objects.

        Parameters
        ----------
        ego_state
            The ego's Cartesian rear-axle state ``(x, y, heading, speed, steer)``.
        visible_objects
            What the ego sees now (:meth:`scenarios.World.visible_objects`).
        t_s
            Time since the start of the episode [s].
        """


@dataclass(frozen=True)
class ClosedLoopSettings:
    """How an episode is simulated."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    """The ego vehicle."""
    dt_s: float = 0.1
    """Control period (the planner's 10 Hz) [s]."""
    substeps: int = 4
    """Plant RK4 sub-steps per control period."""
    input_delay_s: float = 0.0
    """Actuator dead time [s] (whole control periods)."""
    steering_lag_s: float = 0.0
    """First-order steering lag of the plant [s]."""
    perception_latency_s: float = 0.0
    """Age of what the policy is told it sees [s] (whole control periods): objects reach the
    policy this long after they are in line of sight (detection and tracking time)."""
    max_duration_s: float | None = None
    """Time-out [s]; None uses the scenario's ``max_duration_s``."""
    keep_details: bool = False
    """Keep every policy result (plans, envelopes) in ``EpisodeLog.extra["steps"]`` and the
    driver's visible area at every sample in ``EpisodeLog.extra["visible_area"]`` (shapely
    geometries, :meth:`scenarios.World.visible_area`; memory!)."""
    visible_area_range_m: float = 80.0
    """Radius of the visible area kept with the details [m] (what a log viewer draws; the
    world's line of sight itself has no range)."""
    file_predictions: bool = False
    """Hand the policy each scripted road user's future path from the file
    (:attr:`scenarios.ObservedObject.predicted`); off, it predicts from what it sees now."""
    input_hold_s: float = 0.0
    """Hold each command this long, a whole number of control periods [s]; 0 (or one period):
    a new command every period. The policy still runs every period (what it sees, its plans),
    but the car takes its command only at multiples of the hold. CommonRoad's solution model
    holds its inputs over the file's time step (:func:`file_input_hold_s`)."""

    def __post_init__(self) -> None:
        if not isinstance(self.file_predictions, bool):
            raise InvalidInputError(f"file_predictions must be True or False, got {self.file_predictions!r}")
        if not isinstance(self.vehicle, VehicleParams):
            raise InvalidInputError(f"vehicle must be VehicleParams, got {type(self.vehicle).__name__}")
        require_range("dt_s", self.dt_s, 0.0, 1.0, unit="s")
        require_range("visible_area_range_m", self.visible_area_range_m, 0.0, 10_000.0, unit="m")
        if self.max_duration_s is not None:
            require_range("max_duration_s", self.max_duration_s, 0.0, 3600.0, unit="s")
        require_range("perception_latency_s", self.perception_latency_s, 0.0, 5.0, low_inclusive=True,
                      unit="s")
        PlantSettings(self.dt_s, self.substeps, self.steering_lag_s, self.input_delay_s)
        require_range("input_hold_s", self.input_hold_s, 0.0, 10.0, low_inclusive=True, unit="s")
        periods = self.input_hold_s / self.dt_s
        if self.input_hold_s > 0.0 and abs(periods - round(periods)) > 1e-9:
            raise InvalidInputError(f"input_hold_s must be a whole number of control periods "
                                    f"({self.dt_s:g} s), got {self.input_hold_s:g} s")

    @property
    def hold_periods(self) -> int:
        """Control periods each command is held (at least 1)."""
        return max(1, round(self.input_hold_s / self.dt_s))


def file_input_hold_s(spec: ScenarioSpec, dt_s: float = 0.1) -> float:
    """How long to hold each command on a scenario read from a file [s].

    A CommonRoad solution is checked with one input per step of the file's grid (the KS
    feasibility check): on a grid that is a whole number of control periods (0.2 s against
    0.1 s) the closed loop holds each command over one grid step, so that the driven
    trajectory is one that check can follow; on a grid that is not (0.25 s), or one period
    long, every command is taken (0).

    Parameters
    ----------
    spec
        The scenario (its ``time_step_s``, when it has one, is the file's grid).
    dt_s
        The control period [s].

    Returns
    -------
    float
        The hold for :attr:`ClosedLoopSettings.input_hold_s` [s].
    """
    grid = getattr(spec, "time_step_s", None)
    if not isinstance(grid, float) or not getattr(spec, "source_path", ""):
        return 0.0
    periods = grid / dt_s
    if round(periods) > 1 and abs(periods - round(periods)) < 1e-9:
        return round(periods) * dt_s
    return 0.0


def _start_state(spec: ScenarioSpec) -> np.ndarray:
    path = spec.road.reference_path
    x, y = path.to_cartesian(spec.ego_start_s_m, spec.ego_start_d_m)
    heading = getattr(spec, "ego_start_heading_rad", None)  # a file's ego may start off the path's heading
    return np.array([float(x), float(y), float(path.heading(spec.ego_start_s_m)) if heading is None
                     else float(heading), spec.ego_start_speed_mps, 0.0])


def _frenet(spec: ScenarioSpec, state: np.ndarray) -> np.ndarray:
    path = spec.road.reference_path
    s, d = path.to_frenet(state[0], state[1])
    s = float(s)
    err = (float(state[2]) - float(path.heading(s)) + math.pi) % (2 * math.pi) - math.pi
    return np.array([s, float(d), err, state[3], state[4]])


def run_episode(spec: ScenarioSpec, policy: Policy, seed: int,
                settings: ClosedLoopSettings | None = None) -> EpisodeLog:
    """Simulate one episode and return its full log.

    Parameters
    ----------
    spec
        The scenario (road, hazards, pedestrians, oncoming traffic, ego start, goal).
    policy
        The driving policy; :meth:`Policy.reset` is called first.
    seed
        Seed of the episode's random draws.
    settings
        Plant and loop settings.
    """
    st = settings if settings is not None else ClosedLoopSettings()
    params = st.vehicle
    world = World(spec, seed=seed, vehicle_params=params, file_predictions=st.file_predictions)
    plant = Plant(KinematicBicycle(params, "cartesian"), _start_state(spec),
                  PlantSettings(st.dt_s, st.substeps, st.steering_lag_s, st.input_delay_s))
    policy.reset(spec, seed)
    duration = st.max_duration_s if st.max_duration_s is not None else spec.max_duration_s
    max_steps = math.ceil(duration / st.dt_s)
    road = spec.road
    path = road.reference_path
    n_ped = len(spec.pedestrians)
    ped_radius = [p.radius_m for p in spec.pedestrians]

    times, states, frenet, inputs, bounds, cycles, fallbacks = [], [], [], [], [], [], []
    cpu_cycles: list[float] = []
    obj_cols: dict[str, list[Any]] = {k: [] for k in OBJECT_COLUMNS}
    details: list[Any] = []
    areas: list[shapely.Geometry] = []
    hazard_rows = []
    for i, h in enumerate(spec.hazards):
        hx, hy = path.to_cartesian(h.s_m, h.d_m)
        hazard_rows.append((f"hazard-{i}", h.kind, float(hx), float(hy), float(path.heading(h.s_m)),
                            h.length_m, h.width_m))
    # The outlines the world checks (bent along the road on a curve), not the boxes.
    hazard_outlines = [_outline(poly) for poly in world.hazard_polygons]
    outcome, collision = "timeout", None
    goal = goal_monitor(spec, params)
    goal_time = math.nan
    min_ped_dist, min_ttc = math.inf, math.inf
    state = plant.state.copy()
    latency_steps = round(st.perception_latency_s / st.dt_s)
    perceived: deque[list[Any]] = deque(maxlen=latency_steps + 1)
    for step in range(max_steps + 1):
        t_s = step * st.dt_s
        fr = _frenet(spec, state)
        visible = world.visible_objects(state)
        seen = {(o.kind, o.index) for o in visible}
        # Log the world as it is at this sample.
        for i, row in enumerate(hazard_rows):
            _append_object(obj_cols, step, *row, visible=("hazard", i) in seen, outline=hazard_outlines[i])
        body = ego_footprint(state, params) if n_ped else None
        for i in range(n_ped):
            px, py = world.pedestrian_xy(i)
            _append_object(obj_cols, step, f"pedestrian-{i}", "pedestrian", px, py, 0.0,
                           2 * ped_radius[i], 2 * ped_radius[i], visible=("pedestrian", i) in seen,
                           outline=_outline(shapely.Point(px, py).buffer(ped_radius[i], quad_segs=4)))
            gap = float(shapely.distance(body, shapely.Point(px, py))) - ped_radius[i]
            min_ped_dist = min(min_ped_dist, max(gap, 0.0))
        for i, car in enumerate(spec.oncoming):
            cs, cd = world.oncoming_sd(i)
            cx, cy = path.to_cartesian(cs, cd)
            _append_object(obj_cols, step, f"oncoming-{i}", "oncoming", float(cx), float(cy),
                           float(path.heading(cs)) + math.pi, car.length_m, car.width_m,
                           visible=("oncoming", i) in seen, outline=_outline(world.oncoming_footprint(i)))
        for j, user in enumerate(world.scripted_users):
            shape = world.scripted_footprint(j)
            if shape is None:
                continue
            centre = shape.centroid
            # The world reports scripted users after the spec's own (see World.visible_objects).
            kinds = ("pedestrian",) if user.kind == "pedestrian" else (user.kind,)
            index = len(spec.pedestrians if user.kind == "pedestrian" else spec.oncoming) + j
            _append_object(obj_cols, step, f"{user.kind}-{user.object_id}", user.kind, centre.x, centre.y,
                           user.pose(t_s)[2], user.length_m, user.width_m,
                           visible=any(o.kind in kinds and o.index == index for o in visible),
                           outline=_outline(shape))
            if user.kind == "pedestrian":
                body = body if body is not None else ego_footprint(state, params)
                min_ped_dist = min(min_ped_dist, float(shapely.distance(body, shape)))
        for obj in visible:
            if obj.kind == "pedestrian":
                ttc = _time_to_collision(fr, obj, params)
                min_ttc = min(min_ttc, ttc)
        if st.keep_details:
            areas.append(world.visible_area(state, st.visible_area_range_m))
        times.append(t_s)
        states.append(state.copy())
        frenet.append(fr)
        hit = world.collision(state, params)
        at_path_end = fr[0] >= spec.end_s_m
        if goal is None:
            reached = at_path_end
            goal_time = t_s if reached else goal_time
        else:
            # A CommonRoad planning problem's goal (time window, position, lanelets), tested as
            # CommonRoad's solution checker tests it. It does not end the run: a time window
            # often opens at the first step, and what follows is judged by CommonRoad as well.
            goal.update(t_s, state)
            goal_time = goal.reached_time_s
            reached = goal.reached and (at_path_end or step == max_steps)
        if hit is not None:
            outcome, collision = "collision", hit
        elif reached:
            outcome = "goal"
        if hit is not None or at_path_end or step == max_steps:
            inputs.append(np.zeros(2))
            bounds.append((math.nan, math.nan, math.nan))
            cycles.append(math.nan)
            cpu_cycles.append(math.nan)
            fallbacks.append(False)
            break
        t0, cpu0 = time.perf_counter(), time.process_time()
        perceived.append(visible)
        # The oldest report in the window; parked hazards are reported from the first step on.
        result = policy.act(state, perceived[0], t_s)
        cycle, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        cycles.append(cycle if result.uses_planner else math.nan)
        cpu_cycles.append(cpu if result.uses_planner else math.nan)
        bounds.append(result.envelope_bounds)
        fallbacks.append(result.fallback)
        if st.keep_details:
            details.append(result.detail)
        world.step(state, st.dt_s)
        if step % st.hold_periods == 0:
            command = np.asarray(result.command, dtype=float)
        state = plant.step(command)
        inputs.append(plant.last_applied.copy())

    _warn_overruns(np.asarray(cycles, float), st.dt_s, spec.name, getattr(policy, "name", "policy"))
    return EpisodeLog(
        scenario=spec.name, policy=getattr(policy, "name", type(policy).__name__), seed=int(seed),
        times_s=np.asarray(times), ego_states=np.asarray(states), ego_frenet=np.asarray(frenet),
        applied_inputs=np.asarray(inputs).reshape(-1, 2), envelope_bounds=np.asarray(bounds, float),
        cycle_times_s=np.asarray(cycles, float), fallback_flags=np.asarray(fallbacks, bool),
        objects={k: np.asarray(v) for k, v in obj_cols.items()}, outcome=outcome, collision=collision,
        pedestrian_emerged=world.pedestrian_emerged, ego_length_m=params.length_m,
        ego_width_m=params.width_m, ego_rear_overhang_m=params.rear_overhang_m,
        wheelbase_m=params.wheelbase_m,
        hazard_s_m=np.array([h.s_m for h in spec.hazards]),
        hazard_d_m=np.array([h.d_m for h in spec.hazards]),
        min_pedestrian_distance_m=min_ped_dist, min_ttc_s=min_ttc,
        goal_time_s=goal_time if outcome == "goal" else math.nan,
        cycle_cpu_times_s=np.asarray(cpu_cycles, float),
        extra={"steps": details, "visible_area": areas} if st.keep_details else {},
    )


def _warn_overruns(cycles_s: np.ndarray, period_s: float, scenario: str, policy: str) -> None:
    """One warning for an episode whose planner overran the control period.

    On a car the previous command would have been applied meanwhile; the count is in the
    metrics' ``cycle_overruns``.
    """
    overruns = cycle_overruns(cycles_s, period_s)
    if overruns:
        _LOG.warning("%s / %s: %d of %d planner cycles overran the %.0f ms control period (longest "
                     "%.1f ms)", scenario, policy, overruns, int(np.isfinite(cycles_s).sum()),
                     period_s * 1e3, float(np.nanmax(cycles_s)) * 1e3)


def _outline(geometry: shapely.Geometry) -> str:
    """World vertices of an outline as ``"x y;x y;..."`` [m] (the ``outline_xy_m`` column)."""
    return ";".join(f"{x:.3f} {y:.3f}" for x, y in shapely.get_coordinates(shapely.normalize(geometry)))


def _append_object(cols: dict[str, list[Any]], step: int, object_id: str, kind: str, x: float, y: float,
                   heading: float, length: float, width: float, visible: bool, outline: str = "") -> None:
    for key, value in (("step", step), ("object_id", object_id), ("kind", kind), ("x_m", x), ("y_m", y),
                       ("heading_rad", heading), ("length_m", length), ("width_m", width),
                       ("visible", int(visible)), ("outline_xy_m", outline)):
        cols[key].append(value)


def _time_to_collision(ego_frenet: np.ndarray, obj: Any, params: VehicleParams) -> float:
    """Time until the front bumper reaches a pedestrian standing in the body's lateral span [s].

    The span is the body's half width plus the pedestrian's radius around the ego's ``d``; a
    pedestrian outside it, behind the bumper, or an ego at standstill gives ``inf``.
    """
    s, d, speed = ego_frenet[0], ego_frenet[1], ego_frenet[3]
    gap = obj.s_m - 0.5 * obj.length_m - (s + params.body_front_m)
    in_path = abs(obj.d_m - d) <= params.half_width_m + 0.5 * obj.width_m
    if not in_path or gap < 0.0 or speed <= 0.05:
        return math.inf
    return float(gap / speed)
