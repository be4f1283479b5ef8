"""Pedestrians on the pathways: people walking along the street and, in the pilot, crossing it.

They make the street look lived in (the paper lines the pathways with moving pedestrians, so
that the one who walks out from behind the hazard is not the only person in view) and, in the
unrecorded pilot, some cross the road to prime the driver. They are not part of the scenario
spec, are not recorded, and are seen only where the visibility model gives a line of sight.
Everything derives from one seed, so a replay shows the same crowd.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios.road import Road
from scenarios.world import World

__all__ = ["Crowd", "CrowdSettings", "Walker", "pathway_bands_d_m"]

_PATHWAY_WIDTH_M = 2.5


def pathway_bands_d_m(road: Road) -> tuple[tuple[float, float], tuple[float, float]]:
    """Lateral extents ``(d_low, d_high)`` of the right and left pathways [m].

    Beyond each road edge lies the curb strip (``road.curb_width_m``, where a *far* hazard
    parks), then a pathway :data:`_PATHWAY_WIDTH_M` wide.

    Parameters
    ----------
    road
        The road (its edges).
    """
    right_inner = road.right_edge_d_m - road.curb_width_m
    left_inner = road.left_edge_d_m + road.curb_width_m
    return (right_inner - _PATHWAY_WIDTH_M, right_inner), (left_inner, left_inner + _PATHWAY_WIDTH_M)


@dataclass(frozen=True)
class CrowdSettings:
    """How many people walk the pathways and how many cross the road."""

    walkers_per_100m: float = 6.0
    """People walking along each pathway, per 100 m of street."""
    crossers: int = 0
    """People who step off a pathway and cross the road as the ego approaches (pilot only)."""
    crossing_tta_s: float = 2.8
    """A crosser starts walking when the ego's time to arrive drops to this [s]."""
    radius_m: float = 0.3
    """Radius of a person's footprint disc [m]."""

    def __post_init__(self) -> None:
        require_range("walkers_per_100m", self.walkers_per_100m, 0.0, 200.0, low_inclusive=True)
        if not isinstance(self.crossers, int) or not 0 <= self.crossers <= 20:
            raise InvalidInputError(f"crossers must be an integer in [0, 20], got {self.crossers!r}")
        require_range("crossing_tta_s", self.crossing_tta_s, 0.0, 30.0, unit="s")
        require_range("radius_m", self.radius_m, 0.0, 2.0, unit="m")


@dataclass
class Walker:
    """One person on a pathway (mutable during a run)."""

    s_m: float
    """Arc length of the centre [m]."""
    d_m: float
    """Lateral offset of the centre [m]."""
    speed_mps: float
    """Walking speed along the road [m/s], negative walking against the ego's direction."""
    palette: int
    """Index of the clothing colour."""
    crossing_d_mps: float = 0.0
    """Lateral speed once crossing [m/s] (0 for people who only walk along)."""
    crossing: bool = False
    """Whether the person is crossing the road now."""


class Crowd:
    """The people on the pathways of one run.

    Parameters
    ----------
    road
        The street.
    s_range_m
        Stretch of road they walk along ``(s_start, s_end)`` [m]; walkers wrap around inside it.
    seed
        Fixes everyone's place, speed and clothes.
    settings
        Density and crossers.
    """

    def __init__(
        self, road: Road, s_range_m: tuple[float, float], seed: int, settings: CrowdSettings | None = None
    ) -> None:
        self.road = road
        self.settings = settings if settings is not None else CrowdSettings()
        self.s_range_m = (float(s_range_m[0]), float(s_range_m[1]))
        rng = np.random.default_rng(seed)
        length = max(self.s_range_m[1] - self.s_range_m[0], 1.0)
        n_side = round(self.settings.walkers_per_100m * length / 100.0)
        self.walkers: list[Walker] = []
        for low, high in pathway_bands_d_m(road):
            for _ in range(n_side):
                self.walkers.append(
                    Walker(
                        s_m=float(rng.uniform(*self.s_range_m)),
                        d_m=float(rng.uniform(low + 0.6, high - 0.6)),
                        speed_mps=float(rng.choice([-1.0, 1.0]) * rng.uniform(0.9, 1.6)),
                        palette=int(rng.integers(0, 8)),
                    )
                )
        # Crossers wait at the pathway's edge, spread over the middle of the stretch.
        self._n_walkers = len(self.walkers)
        (_r_low, r_high), (l_low, _l_high) = pathway_bands_d_m(road)
        for k in range(self.settings.crossers):
            from_right = k % 2 == 0
            s = self.s_range_m[0] + length * (0.3 + 0.5 * (k + 0.5) / self.settings.crossers)
            self.walkers.append(
                Walker(
                    s_m=s,
                    d_m=(r_high - 0.4) if from_right else (l_low + 0.4),
                    speed_mps=0.0,
                    palette=int(rng.integers(0, 8)),
                    crossing_d_mps=1.4 if from_right else -1.4,
                )
            )

    def step(self, dt_s: float, ego_s_m: float, ego_front_m: float, ego_speed_mps: float) -> None:
        """Move everyone by ``dt_s``; crossers start when the ego is ``crossing_tta_s`` away.

        Parameters
        ----------
        dt_s
            Time step [s].
        ego_s_m
            The ego's rear axle along the road [m].
        ego_front_m
            Distance from the ego's rear axle to its front bumper [m].
        ego_speed_mps
            The ego's speed [m/s].
        """
        lo, hi = self.s_range_m
        span = hi - lo
        (r_low, _), (_, l_high) = pathway_bands_d_m(self.road)
        for i, w in enumerate(self.walkers):
            if i < self._n_walkers:
                w.s_m = lo + (w.s_m + w.speed_mps * dt_s - lo) % span
                continue
            if not w.crossing and w.crossing_d_mps != 0.0:
                gap = w.s_m - self.settings.radius_m - (ego_s_m + ego_front_m)
                if 0.0 <= gap <= self.settings.crossing_tta_s * max(ego_speed_mps, 0.5):
                    w.crossing = True
            if w.crossing:
                w.d_m += w.crossing_d_mps * dt_s
                if not r_low <= w.d_m <= l_high:
                    w.crossing = False
                    w.crossing_d_mps = 0.0

    def positions_xy(self) -> np.ndarray:
        """World positions of everyone, shape (n, 2) [m]."""
        if not self.walkers:
            return np.zeros((0, 2))
        s = np.array([w.s_m for w in self.walkers])
        d = np.array([w.d_m for w in self.walkers])
        x, y = self.road.reference_path.to_cartesian(s, d)
        return np.column_stack([x, y])

    def visible(self, world: World, ego_pose: np.ndarray) -> np.ndarray:
        """Per person, whether the driver has a line of sight to part of them.

        The world's own test (:meth:`World.pedestrian_visible`): sight lines from the eye to
        8 points on the rim of the person's disc (at 0.95 of its radius), blocked by the
        parked hazards; visible when any line is free.

        Parameters
        ----------
        world
            The world whose vehicles occlude.
        ego_pose
            The ego's Cartesian state; x, y and heading are used.
        """
        xy = self.positions_xy()
        if len(xy) == 0:
            return np.zeros(0, dtype=bool)
        r = 0.95 * self.settings.radius_m
        angles = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
        offsets = np.column_stack([r * np.cos(angles), r * np.sin(angles)])
        points = (xy[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
        seen = world.line_of_sight(world.eye_xy(ego_pose), points).reshape(len(xy), len(offsets))
        return np.any(seen, axis=1)

    def collision(self, body: shapely.Polygon) -> bool:
        """Whether the ego body touches anyone (only crossers can reach the road).

        Parameters
        ----------
        body
            The ego's footprint in the world frame.
        """
        r = self.settings.radius_m
        crossers = self.positions_xy()[self._n_walkers :]
        return any(shapely.distance(body, shapely.Point(float(x), float(y))) < r for x, y in crossers)
