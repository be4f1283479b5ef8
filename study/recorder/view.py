"""The driver's first-person view: a perspective projection of the street, built as a draw list.

:meth:`FirstPersonView.draw_list` turns the world at one instant into a list of flat-shaded
screen polygons (:class:`DrawItem`), far to near (painter's algorithm): sky and ground, the
pathways, curb strips, kerbs, the road and its markings, house fronts, parked hazards,
pedestrians, people on the pathways and oncoming cars. Only then does :meth:`render` paint
the list and the instruments (speedometer, pedals) with pygame, so what is drawn can be
checked without looking at pixels.

Occlusion follows the project's visibility model exactly: a pedestrian or an oncoming car
enters the draw list only when :meth:`World.visible_objects` reports it from the pose being
drawn (people on the pathways: when :meth:`World.line_of_sight` reaches part of them).
Parked hazards are always drawn, as the model always reports them. The painter's order then
hides the parts of a visible object that are behind a nearer one.

Camera: a pinhole at the driver's eye (:meth:`World.eye_xy`, ``eye_height_m`` above the road)
looking along the car's heading, horizontal field of view ``fov_deg``; polygons are clipped at
``near_m`` in front of the eye, so straight edges stay straight (a projective map).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios.world import World
from study.recorder._pygame import require_pygame
from study.recorder.crowd import Crowd, pathway_bands_d_m

__all__ = [
    "HAZARD_HEIGHTS_M",
    "PEDESTRIAN_COLOR",
    "DrawItem",
    "FirstPersonView",
    "Hud",
    "ViewSettings",
]

Color = tuple[int, int, int]

PEDESTRIAN_COLOR: Color = (230, 30, 40)
"""Shirt of the scenario's pedestrian (the one who may walk out); no other item uses it."""
HAZARD_HEIGHTS_M: dict[str, float] = {"van": 2.4, "truck": 3.4}
"""Body height of the parked hazard kinds [m] (others: 2.4 m)."""

_SKY: Color = (150, 190, 230)
_SKY_HORIZON: Color = (205, 220, 235)
_GRASS: Color = (96, 130, 80)
_ASPHALT: Color = (78, 78, 84)
_KERB: Color = (196, 196, 190)
_CURB_STRIP: Color = (150, 150, 146)
_PATHWAY: Color = (176, 166, 150)
_WHITE: Color = (235, 235, 230)
_YELLOW: Color = (230, 190, 40)
_HAZARD_COLORS: dict[str, Color] = {"van": (225, 228, 232), "truck": (60, 96, 160)}
_ONCOMING: Color = (40, 90, 170)
_GLASS: Color = (40, 50, 60)
_TYRES: Color = (30, 30, 32)
_SKIN: Color = (224, 180, 150)
_TROUSERS: Color = (45, 45, 70)
_CROWD_SHIRTS: tuple[Color, ...] = (
    (60, 120, 200),
    (40, 150, 90),
    (240, 200, 60),
    (140, 80, 160),
    (250, 140, 40),
    (90, 90, 90),
    (240, 240, 240),
    (120, 70, 40),
)
_BUILDINGS: tuple[Color, ...] = ((190, 160, 130), (170, 120, 100), (200, 190, 170), (150, 150, 160))
_PERSON_HEIGHT_M = 1.75
_PERSON_WIDTH_M = 0.5
_KERB_WIDTH_M = 0.2
_LINE_WIDTH_M = 0.12
_DASH_M, _GAP_M = 3.0, 9.0
_CAR_BODY_M, _CAR_ROOF_M = 0.85, 1.45


@dataclass(frozen=True)
class ViewSettings:
    """Window size and camera."""

    width_px: int = 1280
    """Window width [px]."""
    height_px: int = 720
    """Window height [px]."""
    fov_deg: float = 75.0
    """Horizontal field of view [deg]."""
    eye_height_m: float = 1.2
    """Height of the driver's eye above the road [m]."""
    horizon_fraction: float = 0.45
    """Height of the horizon as a fraction of the window from the top."""
    draw_distance_m: float = 170.0
    """Nothing further ahead than this is drawn [m]."""
    near_m: float = 0.3
    """Near clipping distance in front of the eye [m]."""
    hood: bool = True
    """Draw the car's bonnet and dashboard at the bottom of the view."""

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if not isinstance(value, int) or not 32 <= value <= 8192:
                raise InvalidInputError(f"{name} must be an integer in [32, 8192], got {value!r}")
        require_range("fov_deg", self.fov_deg, 10.0, 150.0, unit="deg")
        require_range("eye_height_m", self.eye_height_m, 0.2, 5.0, unit="m")
        require_range("horizon_fraction", self.horizon_fraction, 0.05, 0.95)
        require_range("draw_distance_m", self.draw_distance_m, 10.0, 2000.0, unit="m")
        require_range("near_m", self.near_m, 0.01, 5.0, unit="m")

    @property
    def focal_px(self) -> float:
        """Focal length of the pinhole [px]."""
        return 0.5 * self.width_px / math.tan(math.radians(0.5 * self.fov_deg))


@dataclass(frozen=True)
class DrawItem:
    """One flat-shaded polygon of the view."""

    kind: str
    """What it is: ``"sky"``, ``"ground"``, ``"pathway"``, ``"curb"``, ``"kerb"``, ``"road"``,
    ``"marking"``, ``"building"``, ``"hazard"``, ``"pedestrian"``, ``"crowd"`` or ``"oncoming"``."""
    index: int
    """Index of the object within its kind (the scenario spec's index; -1 for scenery)."""
    depth_m: float
    """Distance of the object from the eye [m] (painter's order key)."""
    points_px: np.ndarray
    """Screen polygon, shape (n, 2) [px]."""
    color: Color
    """Fill colour (RGB)."""


@dataclass(frozen=True)
class Hud:
    """The instruments and messages drawn over the view."""

    speed_mps: float = 0.0
    """Speed shown on the speedometer [m/s]."""
    steer: float = 0.0
    """Wheel position, fraction of full lock, positive left."""
    throttle: float = 0.0
    """Throttle travel [0, 1]."""
    brake: float = 0.0
    """Brake travel [0, 1]."""
    title: str = ""
    """Top-left line (scenario, run number)."""
    message: str = ""
    """Centred message (pause, countdown, instructions); empty for none."""
    lines: tuple[str, ...] = field(default_factory=tuple)
    """Further centred lines below the message."""


# A world polygon waiting to be projected: kind, index, depth, vertices (n, 3), colour.
_Candidate = tuple[str, int, float, np.ndarray, Color]


class _Prism:
    """A vertical prism over a convex footprint, its faces built once.

    What a frame needs is then only which faces turn to the eye and how far the prism is: the
    houses and parked hazards never move, so :class:`FirstPersonView` builds theirs once (the
    faces, shades and detail quads were rebuilt for every house in every frame: most of the
    draw list's time). ``details`` are ``(from, to, z_low, z_high, colour)`` quads painted on
    every visible face (fractions along the face's edge, heights in metres).
    """

    def __init__(
        self,
        kind: str,
        index: int,
        footprint: np.ndarray,
        z0: float,
        z1: float,
        color: Color,
        details: Sequence[tuple[float, float, float, float, Color]] = (),
    ) -> None:
        pts = np.asarray(footprint, dtype=float)
        x, y = pts[:, 0], pts[:, 1]
        if float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) < 0.0:
            pts = pts[::-1]
        self.kind, self.index, self.z1 = kind, index, z1
        self.points = pts
        self.centre = pts.mean(axis=0)
        edges = np.roll(pts, -1, axis=0) - pts
        self.normals = np.column_stack([edges[:, 1], -edges[:, 0]])
        norms = np.hypot(self.normals[:, 0], self.normals[:, 1])
        self.solid = norms > 1e-9
        self.faces: list[list[tuple[np.ndarray, Color]]] = []
        for i in range(len(pts)):
            a, edge = pts[i], edges[i]
            b = a + edge
            light = 0.82 + 0.18 * float(np.dot(self.normals[i] / norms[i], _LIGHT)) if self.solid[i] else 1.0
            face = [(np.array([[a[0], a[1], z0], [b[0], b[1], z0], [b[0], b[1], z1], [a[0], a[1], z1]]),
                     _shade(color, light))]
            for lo, hi, z_lo, z_hi, shade_color in details:
                p0, p1 = a + lo * edge, a + hi * edge
                quad = np.array(
                    [[p0[0], p0[1], z_lo], [p1[0], p1[1], z_lo], [p1[0], p1[1], z_hi], [p0[0], p0[1], z_hi]]
                )
                face.append((quad, shade_color))
            self.faces.append(face)
        self.top = (np.column_stack([pts, np.full(len(pts), z1)]), _shade(color, 1.05))

    def seen_from(self, eye: tuple[float, float], eye_height_m: float) -> tuple[float, list[_Candidate]]:
        """The prism's distance from ``eye`` and the polygons it shows there.

        The faces turned towards the eye and its top when the eye is above it.
        """
        depth = float(math.hypot(self.centre[0] - eye[0], self.centre[1] - eye[1]))
        # Back-face culling: of a convex prism only faces turned to the eye show, and they
        # do not overlap each other, so their order within the prism does not matter.
        facing = (np.einsum("ij,ij->i", np.asarray(eye) - self.points, self.normals) > 0.0) & self.solid
        out: list[_Candidate] = [
            (self.kind, self.index, depth, polygon, color)
            for i in np.flatnonzero(facing)
            for polygon, color in self.faces[i]
        ]
        if eye_height_m > self.z1:
            out.append((self.kind, self.index, depth, *self.top))
        return depth, out


class _Camera:
    def __init__(self, settings: ViewSettings, eye_xy: tuple[float, float], heading: float) -> None:
        self.ex, self.ey = eye_xy
        self.c, self.s = math.cos(heading), math.sin(heading)
        self.h = settings.eye_height_m
        self.f = settings.focal_px
        self.cx = 0.5 * settings.width_px
        self.cy = settings.horizon_fraction * settings.height_px
        self.w, self.hpx = settings.width_px, settings.height_px
        self.near = settings.near_m

    def forward(self, x: float, y: float) -> float:
        """Distance of a world point ahead of the eye along the view direction [m]."""
        return (x - self.ex) * self.c + (y - self.ey) * self.s

    def to_camera(self, xyz: np.ndarray) -> np.ndarray:
        """World (n, 3) -> camera (n, 3): forward, left, up (relative to the eye)."""
        dx, dy = xyz[:, 0] - self.ex, xyz[:, 1] - self.ey
        return np.column_stack([dx * self.c + dy * self.s, -dx * self.s + dy * self.c, xyz[:, 2] - self.h])

    def _screen(self, cam: np.ndarray) -> np.ndarray:
        return np.column_stack(
            [self.cx - self.f * cam[:, 1] / cam[:, 0], self.cy - self.f * cam[:, 2] / cam[:, 0]]
        )

    def project_all(self, candidates: Sequence[_Candidate]) -> list[DrawItem]:
        """Project many world polygons at once, in one NumPy pass.

        Per-polygon calls cost more than the arithmetic. Polygons are clipped at the near plane and
        what is off screen is dropped.
        """
        if not candidates:
            return []
        sizes = np.fromiter((len(c[3]) for c in candidates), dtype=int, count=len(candidates))
        ends = np.cumsum(sizes)
        starts = ends - sizes
        cam = self.to_camera(np.concatenate([c[3] for c in candidates]))
        ahead = cam[:, 0] >= self.near
        with np.errstate(divide="ignore", invalid="ignore"):
            screen = self._screen(cam)
        # Per polygon at once (reduceat): wholly ahead of the near plane, partly, and its screen
        # bounds; the per-polygon NumPy calls they replace cost more than the projection.
        whole = np.logical_and.reduceat(ahead, starts)
        partly = np.logical_or.reduceat(ahead, starts)
        u, v = screen[:, 0], screen[:, 1]
        with np.errstate(invalid="ignore"):
            off = ((np.maximum.reduceat(u, starts) < 0.0) | (np.minimum.reduceat(u, starts) > self.w)
                   | (np.maximum.reduceat(v, starts) < 0.0) | (np.minimum.reduceat(v, starts) > self.hpx))
        out: list[DrawItem] = []
        for k, (kind, index, depth, _poly, color) in enumerate(candidates):
            if whole[k]:
                if off[k]:
                    continue
                pts = screen[starts[k]:ends[k]]
            elif partly[k]:
                clipped = _clip_near(cam[starts[k]:ends[k]], self.near)
                if len(clipped) < 3:
                    continue
                pts = self._screen(clipped)
                pu, pv = pts[:, 0], pts[:, 1]
                if pu.max() < 0.0 or pu.min() > self.w or pv.max() < 0.0 or pv.min() > self.hpx:
                    continue
            else:
                continue
            out.append(DrawItem(kind, index, depth, pts, color))
        return out


def _clip_near(cam: np.ndarray, near: float) -> np.ndarray:
    """Sutherland-Hodgman clipping of a polygon against the plane ``forward >= near``."""
    out: list[np.ndarray] = []
    n = len(cam)
    for i in range(n):
        a, b = cam[i], cam[(i + 1) % n]
        a_in, b_in = a[0] >= near, b[0] >= near
        if a_in:
            out.append(a)
        if a_in != b_in:
            t = (near - a[0]) / (b[0] - a[0])
            out.append(a + t * (b - a))
    return np.asarray(out).reshape(-1, 3)


def _shade(color: Color, factor: float) -> Color:
    return (
        min(int(color[0] * factor), 255),
        min(int(color[1] * factor), 255),
        min(int(color[2] * factor), 255),
    )


_LIGHT = np.array([0.45, 0.8])  # horizontal direction of the sun, for shading vertical faces
_LIGHT = _LIGHT / np.linalg.norm(_LIGHT)


class FirstPersonView:
    """Draws the street of a :class:`World` from the driver's seat.

    Parameters
    ----------
    world
        The scenario being driven (its road, hazards, pedestrians, oncoming cars, visibility).
    settings
        Window and camera.
    crowd
        People on the pathways, or ``None``.
    scenery_seed
        Fixes the house fronts along the street.
    """

    def __init__(
        self,
        world: World,
        settings: ViewSettings | None = None,
        crowd: Crowd | None = None,
        scenery_seed: int = 0,
    ) -> None:
        self.world = world
        self.settings = settings if settings is not None else ViewSettings()
        self.crowd = crowd
        road = world.road
        path = road.reference_path
        # Band edges need vertices only where the road bends: pygame's polygon fill costs
        # grow with the vertex count, and a straight stretch is exact with its two ends.
        knots: list[float] = []
        s = 0.0
        for seg in path.segments:
            if seg.curvature_1pm != 0.0:
                knots.extend(np.arange(s, s + seg.length_m, 2.0).tolist())
            else:
                knots.append(s)
            s += seg.length_m
        knots.append(s)
        self._knots = np.asarray(knots)
        (r_low, r_high), (l_low, l_high) = pathway_bands_d_m(road)
        rd, ld = road.right_edge_d_m, road.left_edge_d_m
        self._bands: list[tuple[str, float, float, Color]] = [
            ("pathway", r_low, r_high, _PATHWAY),
            ("curb", r_high, rd - _KERB_WIDTH_M, _CURB_STRIP),
            ("kerb", rd - _KERB_WIDTH_M, rd, _KERB),
            ("pathway", l_low, l_high, _PATHWAY),
            ("curb", ld + _KERB_WIDTH_M, l_low, _CURB_STRIP),
            ("kerb", ld, ld + _KERB_WIDTH_M, _KERB),
            ("road", rd, ld, _ASPHALT),
            ("marking", rd + 0.15, rd + 0.15 + _LINE_WIDTH_M, _WHITE),
            ("marking", ld - 0.15 - _LINE_WIDTH_M, ld - 0.15, _WHITE),
        ]
        self._dashes: list[tuple[float, float, np.ndarray, Color]] = []
        for k in range(1, road.n_lanes):
            d = rd + k * road.lane_width_m - 0.5 * _LINE_WIDTH_M
            if road.traffic == "bi" and k == 1:
                # Two-way street: a solid yellow centre line.
                self._bands.append(("marking", d, d + _LINE_WIDTH_M, _YELLOW))
            else:
                for s0 in np.arange(-40.0, path.length_m + 80.0, _DASH_M + _GAP_M):
                    poly = self._strip(s0, s0 + _DASH_M, d, d + _LINE_WIDTH_M)
                    self._dashes.append((s0, s0 + _DASH_M, poly, _WHITE))
        self._band_d = np.array([d for _kind, d0, d1, _color in self._bands for d in (d0, d1)])
        self._band_edges = [
            tuple(path.to_cartesian(self._knots, np.full(self._knots.shape, d)) for d in (d0, d1))
            for _kind, d0, d1, _color in self._bands
        ]
        self._buildings = self._houses(np.random.default_rng(scenery_seed), r_low, l_high)
        # Houses and parked hazards do not move: their faces are built here, once.
        self._house_prisms = [_Prism("building", -1, poly, 0.0, height, color)
                              for poly, height, color in self._buildings]
        self._hazard_prisms = []
        for i, (hazard, footprint) in enumerate(zip(world.spec.hazards, world.hazard_polygons, strict=True)):
            height = HAZARD_HEIGHTS_M.get(hazard.kind, 2.4)
            details = [(0.0, 1.0, 0.0, 0.35, _TYRES)]
            if hazard.kind != "truck":
                details.append((0.12, 0.88, 0.58 * height, 0.85 * height, _GLASS))
            color = _HAZARD_COLORS.get(hazard.kind, (200, 200, 200))
            outline = np.asarray(footprint.exterior.coords)[:-1]
            self._hazard_prisms.append(_Prism("hazard", i, outline, 0.0, height, color, details))
        self._font_cache: dict[int, object] = {}

    # Static geometry ------------------------------------------------------------------------
    def _strip(self, s0: float, s1: float, d0: float, d1: float, step_m: float = 4.0) -> np.ndarray:
        path = self.world.road.reference_path
        s = np.linspace(s0, s1, max(math.ceil((s1 - s0) / step_m) + 1, 2))
        xr, yr = path.to_cartesian(s, np.full(s.shape, d0))
        xl, yl = path.to_cartesian(s[::-1], np.full(s.shape, d1))
        x, y = np.concatenate([xr, xl]), np.concatenate([yr, yl])
        return np.column_stack([x, y, np.zeros_like(x)])

    def _houses(
        self, rng: np.random.Generator, r_low: float, l_high: float
    ) -> list[tuple[np.ndarray, float, Color]]:
        """House fronts beyond the pathways: ``(footprint (n, 2), height, colour)``."""
        path = self.world.road.reference_path
        out: list[tuple[np.ndarray, float, Color]] = []
        for side in (-1.0, 1.0):
            s = -40.0
            d_front = (r_low - 1.0) if side < 0 else (l_high + 1.0)
            while s < path.length_m + 80.0:
                length = float(rng.uniform(9.0, 22.0))
                depth = float(rng.uniform(8.0, 12.0))
                d0, d1 = sorted((d_front, d_front + side * depth))
                poly = self._strip(s, s + length, d0, d1, step_m=length)[:, :2]
                out.append(
                    (poly, float(rng.uniform(5.0, 13.0)), _BUILDINGS[int(rng.integers(len(_BUILDINGS)))])
                )
                s += length + float(rng.uniform(1.0, 5.0))
        return out

    # Per frame ------------------------------------------------------------------------------
    def draw_list(self, ego_pose: np.ndarray) -> list[DrawItem]:
        """Everything the driver sees from ``ego_pose``.

        (Cartesian ``x, y, heading, ...``), in painting order (first painted first).

        Parameters
        ----------
        ego_pose
            The ego's Cartesian state; x, y and heading are used.
        """
        st = self.settings
        world = self.world
        eye = world.eye_xy(ego_pose)
        cam = _Camera(st, eye, float(ego_pose[2]))
        w, h = st.width_px, st.height_px
        horizon = cam.cy
        items: list[DrawItem] = [
            DrawItem(
                "sky", -1, math.inf, np.array([[0, 0], [w, 0], [w, horizon], [0, horizon]], float), _SKY
            ),
            DrawItem(
                "sky",
                -1,
                math.inf,
                np.array(
                    [[0, horizon - 0.06 * h], [w, horizon - 0.06 * h], [w, horizon], [0, horizon]], float
                ),
                _SKY_HORIZON,
            ),
            DrawItem(
                "ground", -1, math.inf, np.array([[0, horizon], [w, horizon], [w, h], [0, h]], float), _GRASS
            ),
        ]
        path = world.road.reference_path
        s_eye = float(path.to_frenet(eye[0], eye[1])[0])
        s_lo, s_hi = s_eye - 5.0, s_eye + st.draw_distance_m
        ground: list[_Candidate] = []
        # The band edges at the knots are built once; a frame adds only where the drawn
        # stretch begins and ends, for every edge in one call.
        inside = (self._knots > s_lo) & (self._knots < s_hi)
        ends_s = np.tile([s_lo, s_hi], len(self._band_d))
        ends_x, ends_y = path.to_cartesian(ends_s, np.repeat(self._band_d, 2))
        for k, (kind, _d0, _d1, color) in enumerate(self._bands):
            (rx, ry), (lx, ly) = self._band_edges[k]
            r, left = 4 * k, 4 * k + 2  # (start, end) of the right edge, then of the left edge
            x = np.concatenate([[ends_x[r]], rx[inside], [ends_x[r + 1]],
                                [ends_x[left + 1]], lx[inside][::-1], [ends_x[left]]])
            y = np.concatenate([[ends_y[r]], ry[inside], [ends_y[r + 1]],
                                [ends_y[left + 1]], ly[inside][::-1], [ends_y[left]]])
            ground.append((kind, -1, math.inf, np.column_stack([x, y, np.zeros_like(x)]), color))
        for s0, s1, poly, color in self._dashes:
            if s1 >= s_lo and s0 <= s_hi:
                ground.append(("marking", -1, math.inf, poly, color))

        objects: list[tuple[float, list[_Candidate]]] = []
        for house in self._house_prisms:
            if -30.0 < cam.forward(house.centre[0], house.centre[1]) < st.draw_distance_m:
                objects.append(house.seen_from(eye, cam.h))
        for hazard in self._hazard_prisms:
            objects.append(hazard.seen_from(eye, cam.h))
        for obj in world.visible_objects(ego_pose):
            if obj.kind == "pedestrian":
                objects.append(
                    self._person("pedestrian", obj.index, (obj.x_m, obj.y_m), PEDESTRIAN_COLOR, eye)
                )
            elif obj.kind == "oncoming":
                foot = np.asarray(world.oncoming_footprint(obj.index).exterior.coords)[:-1]
                tyres = [(0.0, 1.0, 0.0, 0.3, _TYRES)]
                depth, body = self._prism(
                    "oncoming", obj.index, foot, 0.0, _CAR_BODY_M, _ONCOMING, eye, cam.h, tyres
                )
                centre = foot.mean(axis=0)
                cabin = centre + 0.8 * (foot - centre)
                _, roof = self._prism(
                    "oncoming", obj.index, cabin, _CAR_BODY_M, _CAR_ROOF_M, _GLASS, eye, cam.h
                )
                objects.append((depth, body + roof))
        if self.crowd is not None:
            seen = self.crowd.visible(world, ego_pose)
            for k, (walker, xy) in enumerate(zip(self.crowd.walkers, self.crowd.positions_xy(), strict=True)):
                if seen[k]:
                    shirt = _CROWD_SHIRTS[walker.palette % len(_CROWD_SHIRTS)]
                    objects.append(self._person("crowd", k, (float(xy[0]), float(xy[1])), shirt, eye))
        objects.sort(key=lambda o: -o[0])
        candidates = ground + [part for _depth, parts in objects for part in parts]
        items.extend(cam.project_all(candidates))
        return items

    @staticmethod
    def _prism(
        kind: str,
        index: int,
        footprint: np.ndarray,
        z0: float,
        z1: float,
        color: Color,
        eye: tuple[float, float],
        eye_height_m: float,
        details: Sequence[tuple[float, float, float, float, Color]] = (),
    ) -> tuple[float, list[_Candidate]]:
        """A vertical prism over a footprint, seen from ``eye`` (see :class:`_Prism`)."""
        return _Prism(kind, index, footprint, z0, z1, color, details).seen_from(eye, eye_height_m)

    @staticmethod
    def _person(
        kind: str, index: int, xy: tuple[float, float], shirt: Color, eye: tuple[float, float]
    ) -> tuple[float, list[_Candidate]]:
        """A person as a billboard turned to the eye: trousers, shirt and head."""
        dx, dy = xy[0] - eye[0], xy[1] - eye[1]
        depth = math.hypot(dx, dy)
        if depth < 1e-6:
            return depth, []
        side = np.array([-dy, dx]) / depth * (0.5 * _PERSON_WIDTH_M)
        base = np.asarray(xy, dtype=float)
        out: list[_Candidate] = []
        for z0, z1, scale, color in (
            (0.0, 0.85, 0.8, _TROUSERS),
            (0.85, 1.5, 1.0, shirt),
            (1.5, _PERSON_HEIGHT_M, 0.45, _SKIN),
        ):
            a, b = base - scale * side, base + scale * side
            quad = np.array([[a[0], a[1], z0], [b[0], b[1], z0], [b[0], b[1], z1], [a[0], a[1], z1]])
            out.append((kind, index, depth, quad, color))
        return depth, out

    # Painting -------------------------------------------------------------------------------
    def _font(self, size: int) -> object:
        font = self._font_cache.get(size)
        if font is None:
            pygame = require_pygame()
            if not pygame.font.get_init():
                pygame.font.init()
            font = pygame.font.Font(None, size)
            self._font_cache[size] = font
        return font

    def render(self, surface: object, ego_pose: np.ndarray, hud: Hud | None = None) -> list[DrawItem]:
        """Paint the view of ``ego_pose`` and the instruments on a pygame surface.

        Returns the draw list that was painted.

        Parameters
        ----------
        surface
            A pygame surface.
        ego_pose
            The ego's Cartesian state; x, y and heading are used.
        hud
            Speedometer and messages; none drawn when None.
        """
        items = self.draw_list(ego_pose)
        self.paint(surface, items, hud)
        return items

    def paint(self, surface: object, items: Sequence[DrawItem], hud: Hud | None = None) -> None:
        """Paint a draw list, the bonnet and the instruments on a pygame surface.

        Parameters
        ----------
        surface
            A pygame surface.
        items
            The draw list (:meth:`draw_list`).
        hud
            Speedometer and messages; none drawn when None.
        """
        pygame = require_pygame()
        draw_polygon = pygame.draw.polygon
        fill = surface.fill  # type: ignore[attr-defined]
        for item in items:
            if item.kind in ("sky", "ground"):
                # Axis-aligned rectangles: a fill is several times faster than a polygon.
                (x0, y0), (x1, y1) = item.points_px.min(axis=0), item.points_px.max(axis=0)
                fill(item.color, (int(x0), int(y0), math.ceil(x1 - x0), math.ceil(y1 - y0)))
            else:
                draw_polygon(surface, item.color, item.points_px)
        if self.settings.hood:
            self._hood(surface)
        if hud is not None:
            self._hud(surface, hud)

    def _hood(self, surface: object) -> None:
        pygame = require_pygame()
        w, h = self.settings.width_px, self.settings.height_px
        bonnet = [(0, h), (0.12 * w, 0.86 * h), (0.88 * w, 0.86 * h), (w, h)]
        pygame.draw.polygon(surface, (28, 32, 40), bonnet)
        pygame.draw.polygon(surface, (18, 18, 22), [(0, h), (0, 0.93 * h), (w, 0.93 * h), (w, h)])

    def _text(self, surface: object, text: str, size: int, centre: tuple[float, float], color: Color) -> None:
        font = self._font(size)
        image = font.render(text, True, color)  # type: ignore[attr-defined]
        rect = image.get_rect(center=(int(centre[0]), int(centre[1])))
        surface.blit(image, rect)  # type: ignore[attr-defined]

    def _hud(self, surface: object, hud: Hud) -> None:
        pygame = require_pygame()
        w, h = self.settings.width_px, self.settings.height_px
        scale = h / 720.0
        # Speedometer: 0-80 km/h over a 240 degree dial.
        r = 78 * scale
        cx, cy = w - 110 * scale, h - 100 * scale
        pygame.draw.circle(surface, (12, 12, 16), (cx, cy), r + 6 * scale)
        pygame.draw.circle(surface, (200, 200, 205), (cx, cy), r + 6 * scale, max(int(2 * scale), 1))
        kmh = max(hud.speed_mps, 0.0) * 3.6
        for v in range(0, 81, 10):
            a = math.radians(210.0 - 240.0 * v / 80.0)
            p0 = (cx + 0.82 * r * math.cos(a), cy - 0.82 * r * math.sin(a))
            p1 = (cx + 0.98 * r * math.cos(a), cy - 0.98 * r * math.sin(a))
            pygame.draw.line(surface, (230, 230, 230), p0, p1, max(int(2 * scale), 1))
            self._text(
                surface,
                str(v),
                int(18 * scale),
                (cx + 0.64 * r * math.cos(a), cy - 0.64 * r * math.sin(a)),
                (200, 200, 200),
            )
        a = math.radians(210.0 - 240.0 * min(kmh, 85.0) / 80.0)
        tip = (cx + 0.9 * r * math.cos(a), cy - 0.9 * r * math.sin(a))
        pygame.draw.line(surface, (255, 80, 40), (cx, cy), tip, max(int(4 * scale), 1))
        pygame.draw.circle(surface, (200, 200, 205), (cx, cy), 6 * scale)
        self._text(surface, f"{kmh:3.0f} km/h", int(26 * scale), (cx, cy + 0.45 * r), (255, 255, 255))
        # Pedals and wheel position, bottom left.
        x0, y0, bh, bw = 30 * scale, h - 30 * scale, 90 * scale, 16 * scale
        for k, (value, color) in enumerate(((hud.throttle, (60, 200, 90)), (hud.brake, (220, 60, 50)))):
            x = x0 + k * (bw + 10 * scale)
            pygame.draw.rect(surface, (50, 50, 55), (x, y0 - bh, bw, bh))
            pygame.draw.rect(surface, color, (x, y0 - bh * value, bw, bh * value))
        wx, wy, wr = x0 + 110 * scale, y0 - 0.5 * bh, 38 * scale
        pygame.draw.circle(surface, (160, 160, 165), (wx, wy), wr, max(int(5 * scale), 1))
        a = math.pi / 2 + hud.steer * math.radians(135.0)
        pygame.draw.line(
            surface, (160, 160, 165), (wx, wy), (wx + wr * math.cos(a), wy - wr * math.sin(a)), 4
        )
        if hud.title:
            font = self._font(int(28 * scale))
            image = font.render(hud.title, True, (255, 255, 255))  # type: ignore[attr-defined]
            surface.blit(image, (int(16 * scale), int(12 * scale)))  # type: ignore[attr-defined]
        if hud.message:
            lines: Sequence[str] = (hud.message, *hud.lines)
            box_h = (60 + 34 * (len(lines) - 1)) * scale
            top = 0.3 * h
            veil = pygame.Surface((w, int(box_h)), pygame.SRCALPHA)
            veil.fill((0, 0, 0, 170))
            surface.blit(veil, (0, int(top)))  # type: ignore[attr-defined]
            self._text(surface, hud.message, int(44 * scale), (0.5 * w, top + 30 * scale), (255, 255, 255))
            for k, line in enumerate(hud.lines):
                self._text(
                    surface, line, int(28 * scale), (0.5 * w, top + (66 + 34 * k) * scale), (230, 230, 230)
                )
