"""Roads: a reference path of piecewise constant curvature, lanes, and the sub-lane index.

The reference path is the centre line of the ego's (right-hand) driving lane, so ``d = 0``
there and ``d`` grows to the left. Outside ``[0, length_m]`` the path is extended along its end
tangents, so :meth:`ReferencePath.to_cartesian` and :meth:`ReferencePath.to_frenet` are exact
inverses everywhere within the curvature radius of every arc.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from common import InvalidInputError
from common.validation import require_finite, require_range

__all__ = ["SUB_LANE_WIDTH_M", "LaneGeometry", "PathSegment", "ReferencePath", "Road", "Traffic"]

SUB_LANE_WIDTH_M = 0.2
"""Width of one sub-lane strip [m] (the paper's 0.2 m); index 0 starts at the right road edge."""

Traffic = Literal["uni", "bi"]
_TRAFFIC = ("uni", "bi")
_MIN_RADIUS_M = 1.0


@dataclass(frozen=True)
class PathSegment:
    """One piece of a reference path with constant curvature."""

    length_m: float
    """Arc length of the piece [m], positive."""
    curvature_1pm: float = 0.0
    """Signed curvature [1/m], positive turning left; 0 for a straight piece."""

    def __post_init__(self) -> None:
        require_range("length_m", self.length_m, 0.0, 1e6, unit="m")
        require_range(
            "curvature_1pm",
            self.curvature_1pm,
            -1.0 / _MIN_RADIUS_M,
            1.0 / _MIN_RADIUS_M,
            low_inclusive=True,
            unit="1/m",
        )


class ReferencePath:
    """A planar path of straight and circular pieces, parametrised by arc length ``s``.

    Parameters
    ----------
    segments
        The pieces in driving order (``PathSegment`` or ``(length_m, curvature_1pm)`` pairs).
    start_xy_m
        World position of ``s = 0`` [m].
    start_heading_rad
        World heading of the path at ``s = 0`` [rad], counter-clockwise from +x.
    """

    def __init__(
        self,
        segments: Sequence[PathSegment | tuple[float, float]],
        start_xy_m: tuple[float, float] = (0.0, 0.0),
        start_heading_rad: float = 0.0,
    ) -> None:
        if len(segments) == 0:
            raise InvalidInputError("a reference path needs at least one segment, got none")
        self.segments: tuple[PathSegment, ...] = tuple(
            seg if isinstance(seg, PathSegment) else PathSegment(float(seg[0]), float(seg[1]))
            for seg in segments
        )
        self.start_xy_m = (
            require_finite("start_xy_m[0]", start_xy_m[0]),
            require_finite("start_xy_m[1]", start_xy_m[1]),
        )
        self.start_heading_rad = require_finite("start_heading_rad", start_heading_rad)
        n = len(self.segments)
        self._s0 = np.zeros(n)
        self._x0 = np.zeros(n)
        self._y0 = np.zeros(n)
        self._h0 = np.zeros(n)
        self._k = np.array([seg.curvature_1pm for seg in self.segments])
        self._len = np.array([seg.length_m for seg in self.segments])
        s, x, y, h = 0.0, self.start_xy_m[0], self.start_xy_m[1], self.start_heading_rad
        for i, seg in enumerate(self.segments):
            self._s0[i], self._x0[i], self._y0[i], self._h0[i] = s, x, y, h
            x, y = _advance(x, y, h, seg.curvature_1pm, seg.length_m)
            h += seg.curvature_1pm * seg.length_m
            s += seg.length_m
        self.length_m = float(s)
        """Total arc length [m]."""
        self._end = (x, y, h)

    @classmethod
    def straight(
        cls, length_m: float, start_xy_m: tuple[float, float] = (0.0, 0.0), start_heading_rad: float = 0.0
    ) -> ReferencePath:
        """A single straight piece of ``length_m`` metres."""
        return cls([PathSegment(length_m, 0.0)], start_xy_m, start_heading_rad)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ReferencePath):
            return NotImplemented
        return (self.segments, self.start_xy_m, self.start_heading_rad) == (
            other.segments,
            other.start_xy_m,
            other.start_heading_rad,
        )

    def __hash__(self) -> int:
        return hash((self.segments, self.start_xy_m, self.start_heading_rad))

    def __repr__(self) -> str:
        return (
            f"ReferencePath({len(self.segments)} segments, length_m={self.length_m:g}, "
            f"start_xy_m={self.start_xy_m}, start_heading_rad={self.start_heading_rad:g})"
        )

    def mirrored(self) -> ReferencePath:
        """The path mirrored about the world x axis (curvatures and start heading negated)."""
        return ReferencePath(
            [PathSegment(seg.length_m, -seg.curvature_1pm) for seg in self.segments],
            (self.start_xy_m[0], -self.start_xy_m[1]),
            -self.start_heading_rad,
        )

    def to_dict(self) -> dict:
        """A JSON/TOML-friendly description."""
        return {
            "start_xy_m": list(self.start_xy_m),
            "start_heading_rad": self.start_heading_rad,
            "segments": [
                {"length_m": seg.length_m, "curvature_1pm": seg.curvature_1pm} for seg in self.segments
            ],
        }

    # Evaluation ------------------------------------------------------------------------------
    def _index(self, s: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self.segments) - 1)

    def _local(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-point segment start pose, curvature and distance along it (tangent extension
        outside the domain: curvature 0 before ``s = 0`` and after ``length_m``).
        """
        i = self._index(s)
        ds = s - self._s0[i]
        k = np.where((s < 0.0) | (s > self.length_m), 0.0, self._k[i])
        after = s > self.length_m
        x0 = np.where(after, self._end[0], self._x0[i])
        y0 = np.where(after, self._end[1], self._y0[i])
        h0 = np.where(after, self._end[2], self._h0[i])
        ds = np.where(after, s - self.length_m, ds)
        return x0, y0, h0, k * np.ones_like(ds), ds

    def _pose_scalar(self, s: float) -> tuple[float, float, float, float]:
        """``(x, y, heading, curvature)`` at one ``s``; the hot path of simulations."""
        if s > self.length_m:
            x0, y0, h0 = self._end
            ds, k = s - self.length_m, 0.0
        else:
            i = 0
            starts = self._s0
            for j in range(len(starts) - 1, -1, -1):
                if s >= starts[j]:
                    i = j
                    break
            x0, y0, h0 = float(self._x0[i]), float(self._y0[i]), float(self._h0[i])
            ds = s - float(starts[i])
            k = 0.0 if s < 0.0 else float(self._k[i])
        if k == 0.0:
            return x0 + ds * math.cos(h0), y0 + ds * math.sin(h0), h0, 0.0
        h = h0 + k * ds
        return x0 + (math.sin(h) - math.sin(h0)) / k, y0 - (math.cos(h) - math.cos(h0)) / k, h, k

    def curvature(self, s_m: float | np.ndarray) -> np.ndarray:
        """Path curvature at ``s`` [1/m] (vectorised)."""
        if isinstance(s_m, float | int):
            return np.float64(self._pose_scalar(float(s_m))[3])
        s = np.asarray(s_m, dtype=float)
        inside = (s >= 0.0) & (s <= self.length_m)
        return np.where(inside, self._k[self._index(s)], 0.0)

    def heading(self, s_m: float | np.ndarray) -> np.ndarray:
        """Path heading at ``s`` [rad] (vectorised, not wrapped)."""
        if isinstance(s_m, float | int):
            return np.float64(self._pose_scalar(float(s_m))[2])
        s = np.asarray(s_m, dtype=float)
        _x0, _y0, h0, k, ds = self._local(s)
        return h0 + k * ds

    def point(self, s_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World position of the path at ``s`` [m]."""
        s = np.asarray(s_m, dtype=float)
        x0, y0, h0, k, ds = self._local(s)
        return _advance(x0, y0, h0, k, ds)

    def to_cartesian(self, s_m: float | np.ndarray, d_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` [m] of road-frame points ``(s, d)``, ``d`` positive left."""
        if isinstance(s_m, float | int) and isinstance(d_m, float | int):
            x, y, h, _k = self._pose_scalar(float(s_m))
            return np.float64(x - d_m * math.sin(h)), np.float64(y + d_m * math.cos(h))
        s = np.asarray(s_m, dtype=float)
        d = np.asarray(d_m, dtype=float)
        x, y = self.point(s)
        h = self.heading(s)
        return x - d * np.sin(h), y + d * np.cos(h)

    def to_frenet(self, x_m: float | np.ndarray, y_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Road-frame ``(s, d)`` [m] of world points: the nearest-point projection on the path.

        Each piece is projected in closed form; the nearest admissible projection wins.
        """
        if len(self.segments) == 1 and self._k[0] == 0.0:
            # A straight road (the study's) has one closed form everywhere, tangents included.
            h0 = self.start_heading_rad
            c, s = math.cos(h0), math.sin(h0)
            if isinstance(x_m, float | int) and isinstance(y_m, float | int):
                dx, dy = float(x_m) - self.start_xy_m[0], float(y_m) - self.start_xy_m[1]
                return np.float64(dx * c + dy * s), np.float64(-dx * s + dy * c)
            dx = np.asarray(x_m, dtype=float) - self.start_xy_m[0]
            dy = np.asarray(y_m, dtype=float) - self.start_xy_m[1]
            return dx * c + dy * s, -dx * s + dy * c
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        best_dist = np.full(np.broadcast(x, y).shape, np.inf)
        best_s = np.zeros_like(best_dist)
        best_d = np.zeros_like(best_dist)
        pieces = [
            (self._s0[i], self._x0[i], self._y0[i], self._h0[i], self._k[i], self._len[i], 0.0, self._len[i])
            for i in range(len(self.segments))
        ]
        # Tangent extensions before the start and after the end.
        pieces.append(
            (0.0, self.start_xy_m[0], self.start_xy_m[1], self.start_heading_rad, 0.0, 0.0, -np.inf, 0.0)
        )
        pieces.append((self.length_m, *self._end, 0.0, 0.0, 0.0, np.inf))
        for s0, x0, y0, h0, k, _length, lo, hi in pieces:
            if k == 0.0:
                dx, dy = x - x0, y - y0
                t = dx * math.cos(h0) + dy * math.sin(h0)
                d = -dx * math.sin(h0) + dy * math.cos(h0)
                ok = (t >= lo - 1e-9) & (t <= hi + 1e-9)
                dist = np.abs(d)
                s_loc = t
            else:
                r = 1.0 / k
                cx, cy = x0 - r * math.sin(h0), y0 + r * math.cos(h0)
                # Angle of the point seen from the centre, measured like the path's heading.
                phi = np.arctan2(y - cy, x - cx)
                phi0 = math.atan2(y0 - cy, x0 - cx)
                dphi = np.mod((phi - phi0) * math.copysign(1.0, k) + math.pi, 2 * math.pi) - math.pi
                s_loc = dphi * abs(r)
                rho = np.hypot(x - cx, y - cy)
                d = (abs(r) - rho) * math.copysign(1.0, k)
                ok = (s_loc >= lo - 1e-9) & (s_loc <= hi + 1e-9)
                dist = np.abs(d)
            better = ok & (dist < best_dist)
            best_dist = np.where(better, dist, best_dist)
            best_s = np.where(better, s0 + s_loc, best_s)
            best_d = np.where(better, d, best_d)
        # A point can fall in no piece's range only in the gap of a convex kink, which
        # piecewise-circular paths with continuous heading do not have; fall back to the endpoints.
        missing = ~np.isfinite(best_dist)
        if np.any(missing):
            best_s = np.where(missing, 0.0, best_s)
            best_d = np.where(missing, 0.0, best_d)
        return best_s, best_d


def _advance(
    x: np.ndarray | float,
    y: np.ndarray | float,
    h: np.ndarray | float,
    k: np.ndarray | float,
    ds: np.ndarray | float,
) -> tuple:
    """Position after driving ``ds`` along a circle of curvature ``k`` from pose ``(x, y, h)``."""
    k = np.asarray(k, dtype=float)
    small = np.abs(k) < 1e-12
    k_safe = np.where(small, 1.0, k)
    x_arc = x + (np.sin(h + k * ds) - np.sin(h)) / k_safe
    y_arc = y - (np.cos(h + k * ds) - np.cos(h)) / k_safe
    x_line = x + ds * np.cos(h)
    y_line = y + ds * np.sin(h)
    return np.where(small, x_line, x_arc), np.where(small, y_line, y_arc)


class LaneGeometry:
    """Lateral lane layout in the road frame, for classes with ``lane_width_m`` and ``n_lanes``.

    The ego lane is the right-most lane and centred on d = 0; further lanes lie to its left.
    """

    lane_width_m: float
    n_lanes: int

    @property
    def right_edge_d_m(self) -> float:
        """Lateral offset of the right road edge (the curb) [m]."""
        return -0.5 * self.lane_width_m

    @property
    def left_edge_d_m(self) -> float:
        """Lateral offset of the left road edge [m]."""
        return self.right_edge_d_m + self.n_lanes * self.lane_width_m

    @property
    def own_lane_left_d_m(self) -> float:
        """Lateral offset of the left edge of the ego lane [m]."""
        return 0.5 * self.lane_width_m

    def sub_lane(self, d_m: float | np.ndarray) -> np.ndarray:
        """Index of the 0.2 m strip containing ``d``, 0 at the right road edge (may be negative
        on the curb).
        """
        return np.floor((np.asarray(d_m, dtype=float) - self.right_edge_d_m) / SUB_LANE_WIDTH_M).astype(int)


@dataclass(frozen=True)
class Road(LaneGeometry):
    """A road along a reference path: lanes, traffic direction and speed limit.

    The ego lane is the right-most lane, centred on the reference path. Further lanes lie to
    its left; on a two-way (``"bi"``) road they carry opposing traffic.
    """

    reference_path: ReferencePath
    """Centre line of the ego's driving lane."""
    lane_width_m: float = 3.5
    """Width of every lane [m]."""
    n_lanes: int = 2
    """Number of lanes (the ego lane plus lanes to its left)."""
    traffic: Traffic = "uni"
    """``"uni"`` (one-way, no traffic) or ``"bi"`` (two-way, opposing traffic in the left lanes)."""
    speed_limit_mps: float = 11.2
    """Posted speed limit [m/s] (25 mph by default, a residential street)."""
    curb_width_m: float = 2.0
    """Width of the curb / sidewalk strip beyond the right road edge [m]."""
    name: str = field(default="road", compare=False)
    """A label for reports."""

    def __post_init__(self) -> None:
        if not isinstance(self.reference_path, ReferencePath):
            raise InvalidInputError(
                f"reference_path must be a ReferencePath, got {type(self.reference_path).__name__}"
            )
        require_range("lane_width_m", self.lane_width_m, 1.0, 10.0, unit="m")
        if not isinstance(self.n_lanes, int) or isinstance(self.n_lanes, bool) or not 1 <= self.n_lanes <= 8:
            raise InvalidInputError(f"n_lanes must be an integer in [1, 8], got {self.n_lanes!r}")
        if self.traffic not in _TRAFFIC:
            raise InvalidInputError(f"traffic must be one of {list(_TRAFFIC)}, got {self.traffic!r}")
        if self.traffic == "bi" and self.n_lanes < 2:
            raise InvalidInputError("a two-way ('bi') road needs n_lanes >= 2, got 1")
        require_range("speed_limit_mps", self.speed_limit_mps, 0.0, 70.0, unit="m/s")
        require_range("curb_width_m", self.curb_width_m, 0.0, 20.0, low_inclusive=True, unit="m")

    def lane_center_d_m(self, lane: int) -> float:
        """Lateral offset of the centre of lane ``lane`` (0 = ego lane) [m]."""
        if not 0 <= lane < self.n_lanes:
            raise InvalidInputError(f"lane must lie in [0, {self.n_lanes - 1}], got {lane}")
        return lane * self.lane_width_m

    def mirrored(self) -> Road:
        """The road with its path mirrored about the world x axis (lanes unchanged)."""
        return Road(
            self.reference_path.mirrored(),
            self.lane_width_m,
            self.n_lanes,
            self.traffic,
            self.speed_limit_mps,
            self.curb_width_m,
            self.name,
        )

    def to_dict(self) -> dict:
        """A JSON/TOML-friendly description."""
        return {
            "reference_path": self.reference_path.to_dict(),
            "lane_width_m": self.lane_width_m,
            "n_lanes": self.n_lanes,
            "traffic": self.traffic,
            "speed_limit_mps": self.speed_limit_mps,
            "curb_width_m": self.curb_width_m,
            "name": self.name,
        }
