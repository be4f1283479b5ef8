"""A scenario as a simulation: moving pedestrians and oncoming cars, visibility and collisions.

The ego vehicle is not part of the world; its state is passed in (Cartesian, rear-axle
reference point, see :mod:`vehicle.bicycle`). Whether a pedestrian walks out in a run is
decided once per :meth:`World.reset` from the world's seed, so a seed fixes a run.

Visibility is line of sight from the driver's eye to sample points of an object, blocked by the
footprint of every vehicle in the scene, parked or moving: the hazards, the oncoming cars and
every scripted road user whose kind :attr:`~scenarios.RoadUserKindInfo.blocks_sight` (polygon
occlusion with shapely, the occluders of the moment in an STRtree). An object never hides itself.

Scripted road users are reported with their kind of :data:`scenarios.ROAD_USER_KINDS`, their
velocity in the road frame and their heading relative to the road's tangent. Their future path
from the file (``predicted``) is handed on only when the world is built with
``file_predictions=True``: by default a planner sees what is there now, not what the file says
will happen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from preempt_base import InvalidInputError
from preempt_base.validation import require_finite_array, require_range
from scenarios.objects import Pedestrian, rectangle_footprint
from scenarios.road_users import RoadUserKind
from scenarios.scripted import ScriptedUser
from scenarios.spec import ScenarioSpec
from scenarios.visibility import visible_area
from vehicle import VehicleParams

__all__ = ["ObservedObject", "PedestrianState", "World", "ego_footprint"]

_PEDESTRIAN_SAMPLES = 8
_CLEAR_BEYOND_ROAD_M = 1.5
_PREDICTION_HORIZON_S = 8.0
_FEW_OCCLUDERS = 8


@dataclass(frozen=True)
class ObservedObject:
    """An object as the ego perceives it (only objects in line of sight are reported)."""

    kind: str
    """A name of :data:`scenarios.ROAD_USER_KINDS`: the study's roles ``"hazard"``,
    ``"pedestrian"`` and ``"oncoming"`` for the spec's own objects, a scripted user's own kind
    (``"car"``, ``"bicycle"``, ``"parkedVehicle"``, ...) for the others."""
    index: int
    """Index of the object within its kind in the scenario spec (scripted users continue after
    the spec's pedestrians, or after its oncoming cars for the other kinds)."""
    x_m: float
    """World x of its centre [m]."""
    y_m: float
    """World y of its centre [m]."""
    s_m: float
    """Arc length of its centre along the road [m]."""
    d_m: float
    """Lateral offset of its centre [m]."""
    speed_mps: float
    """Speed magnitude [m/s]."""
    vs_mps: float
    """Velocity along the road [m/s] (negative for oncoming cars)."""
    vd_mps: float
    """Velocity across the road [m/s], positive to the left."""
    length_m: float
    """Extent along the road [m] (diameter for a pedestrian)."""
    width_m: float
    """Extent across the road [m] (diameter for a pedestrian)."""
    side: str = ""
    """For a hazard, the road edge it is parked at (``Hazard.side``); "" for other objects."""
    heading_rad: float = 0.0
    """Heading relative to the road's tangent at ``s_m`` [rad], in (-pi, pi]."""
    parked: bool = False
    """True when the source says it never moves (a hazard, a parked vehicle)."""
    predicted: np.ndarray | None = field(default=None, compare=False)
    """Its future path from the file, shape (K, 3), columns (time from now [s], s [m], d [m]);
    None unless the world hands on file predictions (``World(..., file_predictions=True)``)."""


@dataclass
class PedestrianState:
    """Mutable state of one pedestrian during a run."""

    s_m: float
    """Arc length of its centre [m]."""
    d_m: float
    """Lateral offset of its centre [m]."""
    will_emerge: bool
    """Whether it walks out in this run (drawn at reset)."""
    walking: bool = False
    """Whether it is walking now."""
    emerged_at_s: float | None = None
    """World time at which it started walking [s]."""
    direction: float = 1.0
    """+1 walks towards +d (from a right-side hazard), -1 towards -d."""


def _wrap(angle: float) -> float:
    """``angle`` in (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def ego_footprint(state: np.ndarray, params: VehicleParams) -> shapely.Polygon:
    """World footprint of the ego body from a Cartesian rear-axle state.

    Parameters
    ----------
    state
        Cartesian rear-axle state ``(x, y, heading, ...)``.
    params
        The vehicle's footprint sizes.
    """
    x, y, h = float(state[0]), float(state[1]), float(state[2])
    c, s = math.cos(h), math.sin(h)
    lon = (-params.rear_overhang_m, params.body_front_m)
    hw = params.half_width_m
    corners = [
        (lon[i] * c - lat * s + x, lon[i] * s + lat * c + y)
        for i, lat in ((0, -hw), (1, -hw), (1, hw), (0, hw))
    ]
    return shapely.Polygon(corners)


class World:
    """The dynamic part of a scenario.

    Parameters
    ----------
    spec
        The scenario.
    seed
        Seed of the run's random draws (whether each pedestrian walks out).
    vehicle_params
        The ego's geometry, used for its front bumper in the pedestrian trigger.
    eye_offset_m
        Distance of the driver's eye ahead of the rear axle [m].
    file_predictions
        Report each scripted road user's future path from the file as
        :attr:`ObservedObject.predicted` (off by default: the planner predicts from what it
        perceives now).
    """

    def __init__(
        self,
        spec: ScenarioSpec,
        seed: int | None = 0,
        vehicle_params: VehicleParams | None = None,
        eye_offset_m: float = 1.3,
        file_predictions: bool = False,
    ) -> None:
        if not isinstance(spec, ScenarioSpec):
            raise InvalidInputError(f"spec must be a ScenarioSpec, got {type(spec).__name__}")
        self.spec = spec
        self.road = spec.road
        self.seed = seed
        self.vehicle_params = vehicle_params if vehicle_params is not None else VehicleParams()
        self.eye_offset_m = require_range(
            "eye_offset_m", eye_offset_m, -5.0, 10.0, low_inclusive=True, unit="m"
        )
        if not isinstance(file_predictions, bool):
            raise InvalidInputError(f"file_predictions must be True or False, got {file_predictions!r}")
        self.file_predictions = file_predictions
        """Whether scripted users are reported with their future path from the file."""
        self.hazard_polygons = tuple(h.footprint(self.road) for h in spec.hazards)
        for poly in self.hazard_polygons:
            shapely.prepare(poly)
        self.scripted_users: tuple[ScriptedUser, ...] = tuple(getattr(spec, "scripted_users", ()))
        """Road users replayed from a file (:class:`scenarios.ScriptedScenarioSpec`)."""
        self._sight_blockers = tuple(j for j, u in enumerate(self.scripted_users) if u.info.blocks_sight)
        self.reset()

    # Evolution ------------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Restart the run at time zero; a new ``seed`` redraws the random choices.

        Parameters
        ----------
        seed
            Seed of the random choices (pedestrian timing and the like); the current one when
            None.
        """
        if seed is not None:
            self.seed = seed
        rng = np.random.default_rng(self.seed)
        self.time_s = 0.0
        self._footprint_cache: dict[int, shapely.Polygon] = {}
        self._footprint_time_s = 0.0
        self._occluder_cache: tuple[float, shapely.STRtree | np.ndarray | None, np.ndarray] | None = None
        self._scripted_cache: tuple[float, list[shapely.Geometry | None]] | None = None
        self.pedestrians: list[PedestrianState] = []
        for ped in self.spec.pedestrians:
            hazard = self.spec.hazards[ped.hazard_index]
            s, d = ped.start_position(hazard)
            self.pedestrians.append(
                PedestrianState(
                    s_m=s,
                    d_m=d,
                    will_emerge=bool(rng.random() < ped.emergence_probability),
                    direction=hazard.sign,
                )
            )

    @property
    def pedestrian_emerged(self) -> bool:
        """Whether any pedestrian has started walking in this run."""
        return any(p.walking or p.emerged_at_s is not None for p in self.pedestrians)

    @property
    def pedestrian_will_emerge(self) -> bool:
        """Whether any pedestrian is drawn to walk out in this run."""
        return any(p.will_emerge for p in self.pedestrians)

    def step(self, ego_state: np.ndarray, dt_s: float) -> None:
        """Advance pedestrians and oncoming cars by ``dt_s`` given the ego's Cartesian state.

        Parameters
        ----------
        ego_state
            The ego's Cartesian rear-axle state ``(x, y, heading, speed, steer)``.
        dt_s
            Time step [s].
        """
        ego_state = require_finite_array("ego_state", ego_state)
        require_range("dt_s", dt_s, 0.0, 10.0, unit="s")
        self._last_dt_s = dt_s
        s_ego, d_ego = self.road.reference_path.to_frenet(ego_state[0], ego_state[1])
        s_front = float(s_ego) + self.vehicle_params.body_front_m
        speed = max(float(ego_state[3]), 0.1)
        for spec, state in zip(self.spec.pedestrians, self.pedestrians, strict=True):
            if state.will_emerge and not state.walking and state.emerged_at_s is None:
                if spec.trigger == "aimed":
                    late_s = self._aimed_lateness_s(spec, state, s_front, float(d_ego), speed)
                    fire = late_s is not None
                else:
                    gap = state.s_m - spec.radius_m - s_front
                    by_tta = spec.trigger_tta_s is not None and 0.0 <= gap / speed <= spec.trigger_tta_s
                    by_dist = spec.trigger_distance_m is not None and 0.0 <= gap <= spec.trigger_distance_m
                    fire, late_s = by_tta or by_dist, None
                if fire:
                    state.walking = True
                    state.emerged_at_s = self.time_s
                    if late_s:
                        # The aimed start fell inside the last period: walk the part already
                        # missed, so the timing does not depend on the 0.1 s grid.
                        state.d_m += state.direction * spec.walking_speed_mps * late_s
            if state.walking:
                state.d_m += state.direction * spec.walking_speed_mps * dt_s
                far_side = self.road.left_edge_d_m if state.direction > 0 else self.road.right_edge_d_m
                if state.direction * (state.d_m - far_side) > _CLEAR_BEYOND_ROAD_M:
                    state.walking = False
        self.time_s += dt_s

    def _aimed_lateness_s(self, spec: Pedestrian, state: PedestrianState, s_front_m: float,
                          d_ego_m: float, speed_mps: float) -> float | None:
        """How long ago the aimed pedestrian should have started, or None while it is too early.

        With the ego holding its speed and lateral position, its front bumper reaches the
        pedestrian's ``s`` in ``t_car``; the pedestrian needs ``t_walk`` to reach the aim point
        (``aim_fraction`` of the body width from its near side). It starts once
        ``t_car <= t_walk``; the difference is how late this period's check is.
        """
        width = self.vehicle_params.width_m
        d_aim = d_ego_m + state.direction * (spec.aim_fraction - 0.5) * width
        walk_m = state.direction * (d_aim - state.d_m)
        ahead_m = state.s_m - s_front_m
        if walk_m <= 0.0 or ahead_m < 0.0:
            return None  # already across the aim point, or the car is past it
        t_walk = walk_m / spec.walking_speed_mps
        t_car = ahead_m / speed_mps
        if t_car > t_walk:
            return None
        # At most one control period late: a later start is a car that sped up, not the grid.
        return min(t_walk - t_car, self._last_dt_s)

    # Geometry -------------------------------------------------------------------------------
    def pedestrian_xy(self, index: int) -> tuple[float, float]:
        """World position of pedestrian ``index`` [m].

        Parameters
        ----------
        index
            Index of the pedestrian in the scenario.
        """
        p = self.pedestrians[index]
        x, y = self.road.reference_path.to_cartesian(p.s_m, p.d_m)
        return float(x), float(y)

    def oncoming_sd(self, index: int) -> tuple[float, float]:
        """Road-frame position of oncoming car ``index`` now [m].

        Parameters
        ----------
        index
            Index of the oncoming car in the scenario.
        """
        car = self.spec.oncoming[index]
        return car.s_at(self.time_s), self.road.lane_center_d_m(car.lane)

    def oncoming_footprint(self, index: int) -> shapely.Polygon:
        """World footprint of oncoming car ``index`` now.

        Parameters
        ----------
        index
            Index of the oncoming car in the scenario.
        """
        if self._footprint_time_s != self.time_s:
            self._footprint_cache.clear()
            self._footprint_time_s = self.time_s
        cached = self._footprint_cache.get(index)
        if cached is None:
            car = self.spec.oncoming[index]
            s, d = self.oncoming_sd(index)
            cached = rectangle_footprint(self.road, s, d, car.length_m, car.width_m, samples=2)
            self._footprint_cache[index] = cached
        return cached

    def eye_xy(self, ego_pose: np.ndarray) -> tuple[float, float]:
        """World position of the driver's eye [m].

        Parameters
        ----------
        ego_pose
            The ego's Cartesian state; x, y and heading are used.
        """
        x, y, h = float(ego_pose[0]), float(ego_pose[1]), float(ego_pose[2])
        return x + self.eye_offset_m * math.cos(h), y + self.eye_offset_m * math.sin(h)

    def _occluders(self) -> tuple[shapely.STRtree | np.ndarray | None, np.ndarray]:
        """The footprints that block sight now (an STRtree when many, else an array), and whose.

        Owners: ``-1 - i`` for hazard ``i`` (never a target), ``i`` for oncoming car ``i`` and
        ``len(spec.oncoming) + j`` for scripted user ``j``; an object's own footprint does not
        hide it (see :meth:`_seen`).
        """
        cached = self._occluder_cache
        if cached is not None and cached[0] == self.time_s:
            return cached[1], cached[2]
        geoms: list[shapely.Geometry] = list(self.hazard_polygons)
        owners = [-1 - i for i in range(len(geoms))]
        for i in range(len(self.spec.oncoming)):
            geoms.append(self.oncoming_footprint(i))
            owners.append(i)
        n_oncoming = len(self.spec.oncoming)
        shapes = self._scripted_footprints()
        for j in self._sight_blockers:
            shape = shapes[j]
            if shape is not None:
                geoms.append(shape)
                owners.append(n_oncoming + j)
        # An STRtree pays off for many footprints (recorded traffic); a few (the study's street)
        # are tested against every sight line directly.
        tree: shapely.STRtree | np.ndarray | None = None
        if len(geoms) > _FEW_OCCLUDERS:
            tree = shapely.STRtree(geoms)
        elif geoms:
            tree = np.array(geoms, dtype=object)
        owner_arr = np.array(owners, dtype=int)
        self._occluder_cache = (self.time_s, tree, owner_arr)
        return tree, owner_arr

    def _seen(self, eye_xy: tuple[float, float], points_xy: np.ndarray,
              owner: int | np.ndarray | None = None) -> np.ndarray:
        """For each point, whether the segment from the eye misses every occluder but its owner's.

        ``owner`` is one owner for all points or one per point (see :meth:`_occluders`); None
        lets every occluder block.
        """
        points_xy = np.atleast_2d(np.asarray(points_xy, dtype=float))
        tree, owners = self._occluders()
        if tree is None:
            return np.ones(len(points_xy), dtype=bool)
        coords = np.empty((len(points_xy), 2, 2))
        coords[:, 0, :] = eye_xy
        coords[:, 1, :] = points_xy
        lines = shapely.linestrings(coords)
        if isinstance(tree, np.ndarray):
            line_idx, geom_idx = np.nonzero(shapely.intersects(lines[:, None], tree[None, :]))
        else:
            line_idx, geom_idx = tree.query(lines, predicate="intersects")
        if owner is not None:
            own = owner if np.isscalar(owner) else np.asarray(owner)[line_idx]
            line_idx = line_idx[owners[geom_idx] != own]
        seen = np.ones(len(points_xy), dtype=bool)
        seen[line_idx] = False
        return seen

    def line_of_sight(self, eye_xy: tuple[float, float], points_xy: np.ndarray) -> np.ndarray:
        """For each point (shape (n, 2)), whether the segment from the eye misses every vehicle.

        Every vehicle now: the hazards, the oncoming cars and the scripted road users whose kind
        blocks sight.

        Parameters
        ----------
        eye_xy
            World position of the eye [m].
        points_xy
            World points, shape (n, 2) [m].
        """
        return self._seen(eye_xy, points_xy)

    def visible_area(self, ego_pose: np.ndarray, range_m: float = 80.0) -> shapely.Geometry:
        """The area the driver sees from ``ego_pose`` now, within ``range_m`` of the eye.

        The region :meth:`line_of_sight` calls seen, as a polygon (:func:`scenarios.visibility.visible_area`):
        the disc around the eye minus what every vehicle now hides.

        Parameters
        ----------
        ego_pose
            Cartesian ego state (x, y, heading used) [m, m, rad].
        range_m
            Radius of the disc [m]; the world's line of sight itself has no range.

        Returns
        -------
        shapely.Geometry
            A polygon or multi-polygon, world frame [m].
        """
        tree, _owners = self._occluders()
        geoms = () if tree is None else (tree.geometries if isinstance(tree, shapely.STRtree) else tree)
        return visible_area(self.eye_xy(ego_pose), list(geoms), range_m)

    def pedestrian_visible(self, index: int, ego_pose: np.ndarray) -> bool:
        """Whether any part of pedestrian ``index`` is in line of sight of the driver.

        Parameters
        ----------
        index
            Index of the pedestrian in the scenario.
        ego_pose
            The ego's Cartesian state; x, y and heading are used.
        """
        x, y = self.pedestrian_xy(index)
        r = self.spec.pedestrians[index].radius_m
        angles = np.linspace(0.0, 2 * math.pi, _PEDESTRIAN_SAMPLES, endpoint=False)
        pts = np.column_stack([x + 0.95 * r * np.cos(angles), y + 0.95 * r * np.sin(angles)])
        return bool(np.any(self._seen(self.eye_xy(ego_pose), pts)))

    def visible_objects(self, ego_pose: np.ndarray) -> list[ObservedObject]:
        """Objects the ego can see from ``ego_pose`` (Cartesian; x, y, heading used).

        Parked hazards are always reported (they are what occludes); pedestrians and oncoming
        cars only when a line of sight to part of them exists.

        Parameters
        ----------
        ego_pose
            The ego's Cartesian state; x, y and heading are used.
        """
        out: list[ObservedObject] = []
        path = self.road.reference_path
        for i, h in enumerate(self.spec.hazards):
            x, y = path.to_cartesian(h.s_m, h.d_m)
            out.append(
                ObservedObject(
                    "hazard", i, float(x), float(y), h.s_m, h.d_m, 0.0, 0.0, 0.0, h.length_m, h.width_m,
                    h.side, parked=True,
                )
            )
        for i, (spec, state) in enumerate(zip(self.spec.pedestrians, self.pedestrians, strict=True)):
            if self.pedestrian_visible(i, ego_pose):
                x, y = self.pedestrian_xy(i)
                vd = state.direction * spec.walking_speed_mps if state.walking else 0.0
                out.append(
                    ObservedObject(
                        "pedestrian",
                        i,
                        x,
                        y,
                        state.s_m,
                        state.d_m,
                        abs(vd),
                        0.0,
                        vd,
                        2 * spec.radius_m,
                        2 * spec.radius_m,
                        heading_rad=math.copysign(0.5 * math.pi, vd) if vd else 0.0,
                    )
                )
        if self.spec.oncoming:
            eye = self.eye_xy(ego_pose)
            for i, car in enumerate(self.spec.oncoming):
                s, d = self.oncoming_sd(i)
                corners = np.array(self.oncoming_footprint(i).exterior.coords)[:-1]
                if np.any(self._seen(eye, corners, owner=i)):
                    x, y = path.to_cartesian(s, d)
                    out.append(
                        ObservedObject(
                            "oncoming",
                            i,
                            float(x),
                            float(y),
                            s,
                            d,
                            car.speed_mps,
                            -car.speed_mps,
                            0.0,
                            car.length_m,
                            car.width_m,
                            heading_rad=math.pi,
                        )
                    )
        out.extend(self._scripted_observations(ego_pose))
        return out

    def scripted_footprint(self, index: int) -> shapely.Geometry | None:
        """What scripted user ``index`` occupies now (None once it has left the scenario).

        Parameters
        ----------
        index
            Index of the scripted user in the scenario.
        """
        return self._scripted_footprints()[index]

    def _scripted_footprints(self) -> list[shapely.Geometry | None]:
        """Every scripted user's footprint now, computed once per time (sight, observation, collision)."""
        cached = self._scripted_cache
        if cached is None or cached[0] != self.time_s:
            cached = (self.time_s, [user.footprint(self.time_s) for user in self.scripted_users])
            self._scripted_cache = cached
        return cached[1]

    def _scripted_observations(self, ego_pose: np.ndarray, horizon_s: float = 5.0) -> list[ObservedObject]:
        """Scripted users in line of sight, each with its own kind.

        A pedestrian with occupancy sets is reported once per set of the next ``horizon_s`` (and its
        footprint now) as a standing pedestrian whose road-frame square covers that set, so the
        emergency constraints keep clear of every set. Indices continue after the spec's
        pedestrians (for pedestrians) or its oncoming cars (for every other kind).
        """
        out: list[ObservedObject] = []
        path = self.road.reference_path
        n_oncoming = len(self.spec.oncoming)
        active = [(j, now) for j, now in enumerate(self._scripted_footprints()) if now is not None]
        if not active:
            return out
        # Every active user's outline against the occluders in one query.
        points, point_user = shapely.get_coordinates([now for _j, now in active], return_index=True)
        owners = np.array([n_oncoming + j for j, _now in active])[point_user]
        seen = self._seen(self.eye_xy(ego_pose), points, owner=owners)
        visible = np.zeros(len(active), dtype=bool)
        visible[point_user[seen]] = True
        for (j, _now), in_sight in zip(active, visible, strict=True):
            if not in_sight:
                continue
            user = self.scripted_users[j]
            pedestrian = user.kind == RoadUserKind.PEDESTRIAN
            index = len(self.spec.pedestrians) + j if pedestrian else n_oncoming + j
            if pedestrian and user.set_based:
                out.extend(self._occupancy_squares(user, index, horizon_s))
                continue
            ux, uy, uh, uv = user.pose(self.time_s)
            us, ud = path.to_frenet(ux, uy)
            rel = _wrap(uh - float(path.heading(float(us))))
            vs, vd = uv * math.cos(rel), uv * math.sin(rel)
            predicted = self._file_prediction(user) if self.file_predictions else None
            out.append(ObservedObject(user.kind, index, ux, uy, float(us), float(ud), uv, vs, vd,
                                      user.length_m, user.width_m, heading_rad=rel, parked=user.parked,
                                      predicted=predicted))
        return out

    def _occupancy_squares(self, user: ScriptedUser, index: int, horizon_s: float) -> list[ObservedObject]:
        """A set-based pedestrian as standing pedestrians covering its footprint and each set ahead."""
        path = self.road.reference_path
        out = []
        for poly in user.predicted_footprints(self.time_s, horizon_s):
            xy = shapely.get_coordinates(poly)
            s, d = path.to_frenet(xy[:, 0], xy[:, 1])
            # Only the part on or next to the road matters; a set reaching far across the curb
            # must not move its square's centre off the road.
            d_lo = max(float(d.min()), self.road.right_edge_d_m - _CLEAR_BEYOND_ROAD_M)
            d_hi = min(float(d.max()), self.road.left_edge_d_m + _CLEAR_BEYOND_ROAD_M)
            if d_lo > d_hi:
                continue
            size = max(float(np.ptp(s)), d_hi - d_lo)
            sc, dc = 0.5 * float(s.min() + s.max()), 0.5 * (d_lo + d_hi)
            x, y = path.to_cartesian(sc, dc)
            out.append(ObservedObject("pedestrian", index, float(x), float(y), sc, dc, 0.0, 0.0, 0.0, size,
                                      size))
        return out

    def _file_prediction(self, user: ScriptedUser) -> np.ndarray:
        """Its recorded path over the next ``_PREDICTION_HORIZON_S``: rows (t from now, s, d)."""
        later = (user.times_s > self.time_s + 1e-9) & (user.times_s <= self.time_s + _PREDICTION_HORIZON_S)
        t = np.concatenate([[self.time_s], user.times_s[later]])
        x = np.interp(t, user.times_s, user.xy_m[:, 0])
        y = np.interp(t, user.times_s, user.xy_m[:, 1])
        s, d = self.road.reference_path.to_frenet(x, y)
        return np.column_stack([t - self.time_s, s, d])

    def collision(self, ego_state: np.ndarray, vehicle_params: VehicleParams | None = None) -> str | None:
        """What the ego body touches.

        ``"pedestrian"``, ``"hazard"``, ``"oncoming"`` (the spec's own objects), a scripted road
        user's kind (``"car"``, ``"bicycle"``, ``"parkedVehicle"``, ...), ``"road_boundary"``, or
        ``None``.

        Parameters
        ----------
        ego_state
            The ego's Cartesian rear-axle state.
        vehicle_params
            The ego's size; the default vehicle when None.
        """
        params = vehicle_params if vehicle_params is not None else self.vehicle_params
        body = ego_footprint(ego_state, params)
        for i, spec in enumerate(self.spec.pedestrians):
            x, y = self.pedestrian_xy(i)
            if shapely.distance(body, shapely.Point(x, y)) < spec.radius_m:
                return "pedestrian"
        for poly in self.hazard_polygons:
            if shapely.intersects(poly, body):
                return "hazard"
        for i in range(len(self.spec.oncoming)):
            if shapely.intersects(self.oncoming_footprint(i), body):
                return "oncoming"
        for user, shape in zip(self.scripted_users, self._scripted_footprints(), strict=True):
            if shape is not None and shapely.intersects(shape, body):
                return user.kind
        corners = np.array(body.exterior.coords)[:-1]
        s, d = self.road.reference_path.to_frenet(corners[:, 0], corners[:, 1])
        right: float | np.ndarray = self.road.right_edge_d_m
        left: float | np.ndarray = self.road.left_edge_d_m
        if self.road.lane_width_profile is not None:  # the edges where each corner is
            right, left = self.road.right_edge_at(s), self.road.left_edge_at(s)
        if np.any(d < right) or np.any(d > left):
            return "road_boundary"
        return None

    def object_states(self) -> list[dict]:
        """Poses and footprints of every scene object now, for logging."""
        path = self.road.reference_path
        out: list[dict] = []
        for i, (h, poly) in enumerate(zip(self.spec.hazards, self.hazard_polygons, strict=True)):
            x, y = path.to_cartesian(h.s_m, h.d_m)
            out.append(
                {
                    "kind": "hazard",
                    "index": i,
                    "x_m": float(x),
                    "y_m": float(y),
                    "s_m": h.s_m,
                    "d_m": h.d_m,
                    "heading_rad": float(path.heading(h.s_m)),
                    "footprint_xy_m": [list(c) for c in poly.exterior.coords[:-1]],
                }
            )
        for i, (spec, state) in enumerate(zip(self.spec.pedestrians, self.pedestrians, strict=True)):
            x, y = self.pedestrian_xy(i)
            circle = shapely.Point(x, y).buffer(spec.radius_m, quad_segs=4)
            out.append(
                {
                    "kind": "pedestrian",
                    "index": i,
                    "x_m": x,
                    "y_m": y,
                    "s_m": state.s_m,
                    "d_m": state.d_m,
                    "walking": state.walking,
                    "will_emerge": state.will_emerge,
                    "footprint_xy_m": [list(c) for c in circle.exterior.coords[:-1]],
                }
            )
        for i in range(len(self.spec.oncoming)):
            s, d = self.oncoming_sd(i)
            x, y = path.to_cartesian(s, d)
            out.append(
                {
                    "kind": "oncoming",
                    "index": i,
                    "x_m": float(x),
                    "y_m": float(y),
                    "s_m": s,
                    "d_m": d,
                    "heading_rad": float(path.heading(s)) + math.pi,
                    "footprint_xy_m": [list(c) for c in self.oncoming_footprint(i).exterior.coords[:-1]],
                }
            )
        return out
