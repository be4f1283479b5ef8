"""Scripted road users: pedestrians, cyclists and vehicles replayed from a file.

They follow a recorded trajectory or a set-based prediction, on the time grid of the file they
came from.

A :class:`ScriptedUser` does not react to the ego. Between two samples of its grid its pose is
interpolated linearly (the control period of the closed loop, 0.1 s, need not divide the
file's 0.25 s). A user with *occupancy sets* (CommonRoad's set-based prediction) has no single
pose: at a sample time its footprint is that sample's set, and between two samples the union of
the two sets, so a check on the control grid never misses a set the file's grid holds.

:class:`ScriptedScenarioSpec` is a :class:`~scenarios.ScenarioSpec` that also carries scripted
users and where it came from; :class:`~scenarios.World` replays them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios.road_users import ROAD_USER_KINDS, Mobility, RoadUserKindInfo, road_user_kind
from scenarios.spec import ScenarioSpec

__all__ = ["ScriptedScenarioSpec", "ScriptedUser"]

_SHAPES = ("circle", "rectangle")


@dataclass(frozen=True, eq=False)
class ScriptedUser:
    """One road user replayed from a file (world frame, times relative to the ego's start)."""

    kind: str
    """Its kind, a name of :data:`scenarios.ROAD_USER_KINDS` (CommonRoad's obstacle type as it
    stands; ``"parkedVehicle"`` for a recorded vehicle that never moves)."""
    object_id: int
    """Its id in the source file."""
    times_s: np.ndarray
    """Sample times of its trajectory [s], shape (T,), increasing; T >= 1."""
    xy_m: np.ndarray
    """Centre of its footprint per sample [m], shape (T, 2)."""
    heading_rad: np.ndarray
    """Heading per sample [rad], shape (T,)."""
    speed_mps: np.ndarray
    """Speed per sample [m/s], shape (T,)."""
    length_m: float
    """Footprint length [m] (a circle's diameter)."""
    width_m: float
    """Footprint width [m] (a circle's diameter)."""
    shape: str = "rectangle"
    """``"circle"`` or ``"rectangle"``."""
    occupancy_times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Times of its set-based prediction [s], shape (K,); empty for a trajectory."""
    occupancy_xy_m: tuple[np.ndarray, ...] = ()
    """Vertices of the occupancy set at each of ``occupancy_times_s`` [m], each shape (n, 2)."""

    def __post_init__(self) -> None:
        if self.kind not in ROAD_USER_KINDS:
            raise InvalidInputError(f"kind must be a name of ROAD_USER_KINDS ({', '.join(ROAD_USER_KINDS)}), "
                                    f"got {self.kind!r}")
        if self.shape not in _SHAPES:
            raise InvalidInputError(f"shape must be one of {list(_SHAPES)}, got {self.shape!r}")
        times = np.asarray(self.times_s, dtype=float).reshape(-1)
        xy = np.asarray(self.xy_m, dtype=float).reshape(-1, 2)
        heading = np.unwrap(np.asarray(self.heading_rad, dtype=float).reshape(-1))
        speed = np.asarray(self.speed_mps, dtype=float).reshape(-1)
        if times.size == 0 or not (times.size == xy.shape[0] == heading.size == speed.size):
            raise InvalidInputError(
                f"a scripted user needs equally many (>= 1) times, positions, headings and speeds; got "
                f"{times.size}, {xy.shape[0]}, {heading.size}, {speed.size}")
        if np.any(np.diff(times) <= 0.0):
            raise InvalidInputError("a scripted user's sample times must increase strictly")
        for name, arr in (("times_s", times), ("xy_m", xy), ("heading_rad", heading), ("speed_mps", speed)):
            if not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"{name} of scripted user {self.object_id} must be finite")
        require_range("length_m", self.length_m, 0.0, 60.0, unit="m")
        require_range("width_m", self.width_m, 0.0, 10.0, unit="m")
        occ_t = np.asarray(self.occupancy_times_s, dtype=float).reshape(-1)
        if occ_t.size != len(self.occupancy_xy_m):
            raise InvalidInputError("occupancy_times_s and occupancy_xy_m must have equal lengths")
        if np.any(np.diff(occ_t) <= 0.0):
            raise InvalidInputError("occupancy times must increase strictly")
        polygons = tuple(shapely.Polygon(np.asarray(v, dtype=float)) for v in self.occupancy_xy_m)
        for p in polygons:
            shapely.prepare(p)
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "xy_m", xy)
        object.__setattr__(self, "heading_rad", heading)
        object.__setattr__(self, "speed_mps", speed)
        object.__setattr__(self, "occupancy_times_s", occ_t)
        object.__setattr__(self, "_occupancy", polygons)

    @property
    def info(self) -> RoadUserKindInfo:
        """Its row of :data:`scenarios.ROAD_USER_KINDS`."""
        return road_user_kind(self.kind)

    @property
    def parked(self) -> bool:
        """True when it never moves (a parked vehicle, a static obstacle)."""
        return self.info.mobility is Mobility.STATIC

    @property
    def set_based(self) -> bool:
        """True when it comes with occupancy sets instead of a trajectory."""
        return self.occupancy_times_s.size > 0

    @property
    def end_time_s(self) -> float:
        """Last time it exists [s]; afterwards it has left the scenario."""
        last = float(self.times_s[-1])
        return max(last, float(self.occupancy_times_s[-1])) if self.set_based else last

    def active(self, t_s: float) -> bool:
        """Whether it is in the scenario at ``t_s`` (from its first sample to its last).

        Parameters
        ----------
        t_s
            Time since the start of the scenario [s].
        """
        return float(self.times_s[0]) - 1e-9 <= t_s <= self.end_time_s + 1e-9

    def pose(self, t_s: float) -> tuple[float, float, float, float]:
        """``(x, y, heading, speed)`` at ``t_s``, linearly interpolated on its grid (clamped).

        Parameters
        ----------
        t_s
            Time since the start of the scenario [s].
        """
        t = self.times_s
        return (float(np.interp(t_s, t, self.xy_m[:, 0])), float(np.interp(t_s, t, self.xy_m[:, 1])),
                float(np.interp(t_s, t, self.heading_rad)), float(np.interp(t_s, t, self.speed_mps)))

    def body(self, x: float, y: float, heading: float) -> shapely.Polygon:
        """Its footprint at a pose.

        Parameters
        ----------
        x
            World x of its centre [m].
        y
            World y of its centre [m].
        heading
            Heading [rad], counter-clockwise from +x.
        """
        if self.shape == "circle":
            return shapely.Point(x, y).buffer(0.5 * self.length_m, quad_segs=8)
        c, s = math.cos(heading), math.sin(heading)
        hl, hw = 0.5 * self.length_m, 0.5 * self.width_m
        return shapely.Polygon([(x + c * a - s * b, y + s * a + c * b)
                                for a, b in ((-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw))])

    def footprint(self, t_s: float) -> shapely.Geometry | None:
        """What it occupies at ``t_s``.

        Its body at the interpolated pose, or (set-based) the occupancy set of that sample or the union of
        the two sets around it; None when it is
        not in the scenario then.

        Parameters
        ----------
        t_s
            Time since the start of the scenario [s].
        """
        if not self.active(t_s):
            return None
        if not self.set_based:
            x, y, h, _v = self.pose(t_s)
            return self.body(x, y, h)
        occ_t = self.occupancy_times_s
        polys: list[shapely.Geometry] = self._occupancy  # type: ignore[attr-defined]
        if t_s < occ_t[0] - 1e-9:
            # Before the first set: its initial body, joined with the first set.
            x, y, h, _v = self.pose(float(self.times_s[0]))
            return shapely.union(self.body(x, y, h), polys[0])
        j = int(np.searchsorted(occ_t, t_s - 1e-9))
        if j < occ_t.size and abs(occ_t[j] - t_s) <= 1e-9:
            return polys[j]
        j = min(j, occ_t.size - 1)
        return shapely.union(polys[j - 1], polys[j]) if j > 0 else polys[j]

    def predicted_footprints(self, t_s: float, horizon_s: float) -> list[shapely.Geometry]:
        """Its footprint now and every occupancy set of the next ``horizon_s`` seconds.

        Parameters
        ----------
        t_s
            Time since the start of the scenario [s].
        horizon_s
            How far ahead the occupancy sets reach [s].
        """
        now = self.footprint(t_s)
        out = [] if now is None else [now]
        if self.set_based:
            polys: tuple[shapely.Geometry, ...] = self._occupancy  # type: ignore[attr-defined]
            for tk, poly in zip(self.occupancy_times_s, polys, strict=True):
                if t_s < tk <= t_s + horizon_s:
                    out.append(poly)
        return out


@dataclass(frozen=True)
class ScriptedScenarioSpec(ScenarioSpec):
    """A scenario with scripted road users and the file it came from (e.g. a CommonRoad XML)."""

    scripted_users: tuple[ScriptedUser, ...] = ()
    """Road users replayed from the file (see :class:`ScriptedUser`)."""
    time_step_s: float = 0.1
    """Time-step size of the file's grid [s]."""
    source_path: str = ""
    """The file it was read from ("" when built in code)."""
    ignored_obstacle_ids: tuple[int, ...] = ()
    """Obstacles of the file the world leaves out (a recorded ego trajectory, see the loader)."""
    planning_problem_id: int | None = None
    """The file's planning problem the scenario drives."""
    ego_start_heading_rad: float | None = None
    """World heading of the ego at the start [rad]; None starts along the path."""
    vehicle_preset: str | None = None
    """Name of the :class:`vehicle.VehicleParams` preset the file's ego is (None: the default car)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "scripted_users", tuple(self.scripted_users))
        for i, user in enumerate(self.scripted_users):
            if not isinstance(user, ScriptedUser):
                raise InvalidInputError(f"scripted_users[{i}] must be a ScriptedUser, got "
                                        f"{type(user).__name__}")
        require_range("time_step_s", self.time_step_s, 0.0, 10.0, unit="s")
