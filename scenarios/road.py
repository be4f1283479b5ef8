"""Roads: a reference path of piecewise constant curvature, lanes, and the sub-lane index.

The reference path is the centre line of the ego's (right-hand) driving lane, so ``d = 0``
there and ``d`` grows to the left. Outside ``[0, length_m]`` the path is extended along its end
tangents, so :meth:`ReferencePath.to_cartesian` and :meth:`ReferencePath.to_frenet` are exact
inverses everywhere within the curvature radius of every arc.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, overload

import numpy as np

from preempt_base import InvalidInputError
from preempt_base.validation import require_finite, require_range
from scenarios.kerbside import ParkingArea
from scenarios.lane_width import LaneWidthProfile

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
        # Asked every cycle (the lateral-acceleration generator, the planner's curvature).
        self._straight = not bool(np.any(self._k))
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
        self._s0_list = [float(v) for v in self._s0]

    @classmethod
    def straight(
        cls, length_m: float, start_xy_m: tuple[float, float] = (0.0, 0.0), start_heading_rad: float = 0.0
    ) -> ReferencePath:
        """A single straight piece of ``length_m`` metres.

        Parameters
        ----------
        length_m
            Length of the path [m].
        start_xy_m
            World position of its start [m].
        start_heading_rad
            Heading of the line [rad], counter-clockwise from +x.
        """
        return cls([PathSegment(length_m, 0.0)], start_xy_m, start_heading_rad)

    @classmethod
    def from_polyline(cls, points_xy_m: np.ndarray | Sequence[Sequence[float]],
                      min_spacing_m: float = 0.01) -> ReferencePath:
        """A smooth path through every vertex of a polyline (e.g. a lanelet's centre line).

        Each span between two vertices is a *biarc*: two circular arcs meeting with a common
        tangent, leaving the first vertex and reaching the second along the tangent of the
        circle through that vertex and its neighbours. The path therefore passes exactly
        through every vertex with a continuous heading (curvature is piecewise constant), is
        exact on straight and circular polylines, and keeps the closed-form projection of
        :meth:`to_frenet`. Consecutive pieces of equal curvature are merged (a straight
        lanelet is one straight piece).

        Parameters
        ----------
        points_xy_m
            Vertices in driving order, shape (n, 2), n >= 2 after dropping repeats [m].
        min_spacing_m
            Vertices closer than this to the previous kept one are dropped (lanelets joined
            end to start repeat their shared vertex) [m].

        Raises
        ------
        InvalidInputError
            For fewer than two distinct vertices, non-finite coordinates, or a kink the path
            cannot follow (a turn of more than 90 degrees within one span, or a radius below
            1 m).
        """
        pts = np.asarray(points_xy_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise InvalidInputError(f"a polyline needs points of shape (n, 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise InvalidInputError("polyline points must be finite")
        require_range("min_spacing_m", min_spacing_m, 0.0, 10.0, unit="m")
        keep = [pts[0]]
        for p in pts[1:]:
            if math.hypot(p[0] - keep[-1][0], p[1] - keep[-1][1]) >= min_spacing_m:
                keep.append(p)
        pts = np.array(keep)
        if len(pts) < 2:
            raise InvalidInputError(
                f"a polyline needs at least two vertices {min_spacing_m:g} m apart, got {len(pts)}")
        headings = _vertex_headings(pts)
        pieces: list[tuple[float, float]] = []
        for i in range(len(pts) - 1):
            for length, curvature in _biarc(pts[i], headings[i], pts[i + 1], headings[i + 1], i):
                if length <= 1e-9:
                    continue
                if pieces and abs(pieces[-1][1] - curvature) < 1e-9:
                    pieces[-1] = (pieces[-1][0] + length, pieces[-1][1])
                else:
                    pieces.append((length, curvature))
        return cls(pieces, (float(pts[0, 0]), float(pts[0, 1])), float(headings[0]))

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
    @property
    def is_straight(self) -> bool:
        """True when the curvature is zero everywhere (every piece straight)."""
        return self._straight

    def _index(self, s: np.ndarray) -> np.ndarray:
        index = np.searchsorted(self._s0, s, side="right") - 1
        # np.clip's definition without its Python-level dispatch (a few us per call).
        return np.minimum(np.maximum(index, 0), len(self.segments) - 1)

    def _local(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-point segment start pose, curvature and distance along it.

        (tangent extension outside the domain: curvature 0 before ``s = 0`` and after ``length_m``).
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
            # Binary search: paths fitted to lanelet polylines have hundreds of pieces.
            i = max(bisect.bisect_right(self._s0_list, s) - 1, 0)
            x0, y0, h0 = float(self._x0[i]), float(self._y0[i]), float(self._h0[i])
            ds = s - self._s0_list[i]
            k = 0.0 if s < 0.0 else float(self._k[i])
        if k == 0.0:
            return x0 + ds * math.cos(h0), y0 + ds * math.sin(h0), h0, 0.0
        h = h0 + k * ds
        return x0 + (math.sin(h) - math.sin(h0)) / k, y0 - (math.cos(h) - math.cos(h0)) / k, h, k

    @overload
    def curvature(self, s_m: float) -> float: ...

    @overload
    def curvature(self, s_m: np.ndarray) -> np.ndarray: ...

    def curvature(self, s_m: float | np.ndarray) -> float | np.ndarray:
        """Path curvature at ``s`` [1/m] (vectorised).

        Parameters
        ----------
        s_m
            Arc lengths along the path [m], a number or an array.
        """
        if isinstance(s_m, float | int):
            return np.float64(self._pose_scalar(float(s_m))[3])
        s = np.asarray(s_m, dtype=float)
        inside = (s >= 0.0) & (s <= self.length_m)
        return np.where(inside, self._k[self._index(s)], 0.0)

    @overload
    def heading(self, s_m: float) -> float: ...

    @overload
    def heading(self, s_m: np.ndarray) -> np.ndarray: ...

    def heading(self, s_m: float | np.ndarray) -> float | np.ndarray:
        """Path heading at ``s`` [rad] (vectorised, not wrapped).

        Parameters
        ----------
        s_m
            Arc lengths along the path [m], a number or an array.
        """
        if isinstance(s_m, float | int):
            return np.float64(self._pose_scalar(float(s_m))[2])
        s = np.asarray(s_m, dtype=float)
        _x0, _y0, h0, k, ds = self._local(s)
        return h0 + k * ds

    def point(self, s_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World position of the path at ``s`` [m].

        Parameters
        ----------
        s_m
            Arc lengths along the path [m], a number or an array.
        """
        s = np.asarray(s_m, dtype=float)
        x0, y0, h0, k, ds = self._local(s)
        return _advance(x0, y0, h0, k, ds)

    @overload
    def to_cartesian(self, s_m: float, d_m: float) -> tuple[float, float]: ...

    @overload
    def to_cartesian(self, s_m: np.ndarray, d_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    @overload
    def to_cartesian(self, s_m: float | np.ndarray, d_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def to_cartesian(self, s_m: float | np.ndarray, d_m: float | np.ndarray
                     ) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` [m] of road-frame points ``(s, d)``, ``d`` positive left.

        Parameters
        ----------
        s_m
            Arc lengths along the path [m], a number or an array.
        d_m
            Lateral offsets [m], positive left, broadcast with ``s_m``.
        """
        if isinstance(s_m, float | int) and isinstance(d_m, float | int):
            x0, y0, h0, _k = self._pose_scalar(float(s_m))
            return np.float64(x0 - d_m * math.sin(h0)), np.float64(y0 + d_m * math.cos(h0))
        s = np.asarray(s_m, dtype=float)
        d = np.asarray(d_m, dtype=float)
        x, y = self.point(s)
        h = self.heading(s)
        return x - d * np.sin(h), y + d * np.cos(h)

    @overload
    def to_frenet(self, x_m: float, y_m: float) -> tuple[float, float]: ...

    @overload
    def to_frenet(self, x_m: np.ndarray, y_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    @overload
    def to_frenet(self, x_m: float | np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def to_frenet(self, x_m: float | np.ndarray, y_m: float | np.ndarray
                  ) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
        """Road-frame ``(s, d)`` [m] of world points: the nearest-point projection on the path.

        Each piece is projected in closed form; the nearest admissible projection wins.

        Parameters
        ----------
        x_m
            World x [m], a number or an array.
        y_m
            World y [m], the same shape as ``x_m``.
        """
        if len(self.segments) == 1 and self._k[0] == 0.0:
            # A straight road (the study's) has one closed form everywhere, tangents included.
            c, sn = math.cos(self.start_heading_rad), math.sin(self.start_heading_rad)
            if isinstance(x_m, float | int) and isinstance(y_m, float | int):
                ex, ey = float(x_m) - self.start_xy_m[0], float(y_m) - self.start_xy_m[1]
                return np.float64(ex * c + ey * sn), np.float64(-ex * sn + ey * c)
            ax = np.asarray(x_m, dtype=float) - self.start_xy_m[0]
            ay = np.asarray(y_m, dtype=float) - self.start_xy_m[1]
            return ax * c + ay * sn, -ax * sn + ay * c
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        shape = np.broadcast(x, y).shape
        px = np.broadcast_to(x, shape).reshape(-1, 1)
        py = np.broadcast_to(y, shape).reshape(-1, 1)
        s0, x0, y0, h0, k, lo, hi = self._pieces()
        # Every point against every piece at once (points x pieces); a lanelet path has hundreds
        # of pieces, so a Python loop over them would dominate a simulation step.
        dx, dy = px - x0, py - y0
        c0, n0 = np.cos(h0), np.sin(h0)
        straight = k == 0.0
        k_safe = np.where(straight, 1.0, k)
        r = 1.0 / k_safe
        cx, cy = x0 - r * n0, y0 + r * c0
        phi = np.arctan2(py - cy, px - cx)
        phi0 = np.arctan2(y0 - cy, x0 - cx)
        sign = np.sign(k_safe)
        dphi = np.mod((phi - phi0) * sign + math.pi, 2 * math.pi) - math.pi
        rho = np.hypot(px - cx, py - cy)
        s_loc = np.where(straight, dx * c0 + dy * n0, dphi * np.abs(r))
        d = np.where(straight, -dx * n0 + dy * c0, (np.abs(r) - rho) * sign)
        ok = (s_loc >= lo - 1e-9) & (s_loc <= hi + 1e-9)
        dist = np.where(ok, np.abs(d), np.inf)
        best = np.argmin(dist, axis=1)
        rows = np.arange(best.size)
        found = np.isfinite(dist[rows, best])
        # A point can fall in no piece's range only in the gap of a convex kink, which paths
        # with continuous heading do not have; fall back to the start.
        best_s = np.where(found, s0[best] + s_loc[rows, best], 0.0).reshape(shape)
        best_d = np.where(found, d[rows, best], 0.0).reshape(shape)
        if best_s.ndim == 0:
            return np.float64(best_s), np.float64(best_d)
        return best_s, best_d

    def _pieces(self) -> tuple[np.ndarray, ...]:
        """Per projection piece: start s, start pose, curvature, admissible local range.

        The segments plus the tangent extensions before the start and after the end.
        """
        cached = getattr(self, "_pieces_cache", None)
        if cached is not None:
            return cached
        inf = np.inf
        s0 = np.concatenate([self._s0, [0.0, self.length_m]])
        x0 = np.concatenate([self._x0, [self.start_xy_m[0], self._end[0]]])
        y0 = np.concatenate([self._y0, [self.start_xy_m[1], self._end[1]]])
        h0 = np.concatenate([self._h0, [self.start_heading_rad, self._end[2]]])
        k = np.concatenate([self._k, [0.0, 0.0]])
        lo = np.concatenate([np.zeros(len(self._len)), [-inf, 0.0]])
        hi = np.concatenate([self._len, [0.0, inf]])
        self._pieces_cache = (s0, x0, y0, h0, k, lo, hi)
        return self._pieces_cache


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _vertex_headings(pts: np.ndarray) -> np.ndarray:
    """Tangent heading at each vertex.

    That of the circle through it and its two neighbours (exact on circular polylines; the end vertices use
    the circle of the first/last three).
    """
    n = len(pts)
    chords = np.diff(pts, axis=0)
    chord_h = np.arctan2(chords[:, 1], chords[:, 0])
    chord_len = np.hypot(chords[:, 0], chords[:, 1])
    out = np.empty(n)
    if n == 2:
        out[:] = chord_h[0]
        return out

    def curvature(i: int) -> float:
        """Signed curvature of the circle through vertices i-1, i, i+1."""
        turn = _wrap(float(chord_h[i] - chord_h[i - 1]))
        span = float(np.hypot(*(pts[i + 1] - pts[i - 1])))
        return 2.0 * math.sin(turn) / span

    for i in range(1, n - 1):
        k = curvature(i)
        out[i] = chord_h[i - 1] + math.asin(max(-1.0, min(1.0, 0.5 * chord_len[i - 1] * k)))
    k_first, k_last = curvature(1), curvature(n - 2)
    out[0] = chord_h[0] - math.asin(max(-1.0, min(1.0, 0.5 * chord_len[0] * k_first)))
    out[-1] = chord_h[-1] + math.asin(max(-1.0, min(1.0, 0.5 * chord_len[-1] * k_last)))
    return np.unwrap(out)


def _arc_to(a: np.ndarray, heading: float, b: np.ndarray, span: int) -> tuple[float, float, float]:
    """``(length, curvature, end heading)`` of an arc from ``a`` to ``b``.

    The circular arc leaves ``a`` along ``heading`` and passes through ``b``.
    """
    cx, cy = float(b[0] - a[0]), float(b[1] - a[1])
    chord = math.hypot(cx, cy)
    if chord < 1e-12:
        return 0.0, 0.0, heading
    alpha = _wrap(math.atan2(cy, cx) - heading)
    if abs(alpha) >= 0.5 * math.pi:
        raise InvalidInputError(f"polyline span {span} turns by more than 90 degrees; the path cannot "
                                "follow it")
    if abs(alpha) < 1e-12:
        return chord, 0.0, heading
    curvature = 2.0 * math.sin(alpha) / chord
    if abs(curvature) > 1.0 / _MIN_RADIUS_M:
        raise InvalidInputError(
            f"polyline span {span} needs a radius of {1.0 / abs(curvature):.2f} m, below {_MIN_RADIUS_M:g} m")
    return chord * alpha / math.sin(alpha), curvature, heading + 2.0 * alpha


def _biarc(p0: np.ndarray, h0: float, p1: np.ndarray, h1: float, span: int) -> list[tuple[float, float]]:
    """The two ``(length, curvature)`` arcs from ``p0``.

    (heading ``h0``) to ``p1`` (heading ``h1``), with equal tangent lengths (the classic symmetric biarc).
    """
    t0 = np.array([math.cos(h0), math.sin(h0)])
    t1 = np.array([math.cos(h1), math.sin(h1)])
    v = p1 - p0
    tt = t0 + t1
    a = 2.0 * (1.0 - float(t0 @ t1))
    b = float(v @ tt)
    c = float(v @ v)
    if a < 1e-12:
        if b <= 0.0:
            raise InvalidInputError(f"polyline span {span} runs against its tangents; the path cannot "
                                    "follow it")
        dist = c / (2.0 * b)
    else:
        dist = (-b + math.sqrt(b * b + a * c)) / a
    joint = 0.5 * (p0 + dist * t0 + p1 - dist * t1)
    len1, k1, h_mid = _arc_to(p0, h0, joint, span)
    len2, k2, _h_end = _arc_to(joint, h_mid, p1, span)
    return [(len1, k1), (len2, k2)]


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
        """Index of the 0.2 m strip containing ``d``, 0 at the right road edge.

        (may be negative on the curb).

        Parameters
        ----------
        d_m
            Lateral offsets [m], positive left, a number or an array.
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
    lane_width_profile: LaneWidthProfile | None = None
    """The lane width along the road where it varies (a real route's lanelets), else None: one
    width, ``lane_width_m``, everywhere. The road's edges and the ego lane's left edge follow it
    (:meth:`right_edge_at`, :meth:`left_edge_at`, :meth:`own_lane_left_at`); ``lane_width_m``
    stays the nominal width that lane centres and sub-lanes are counted in. Every lane is taken
    as wide as the ego's."""
    parking_areas: tuple[ParkingArea, ...] = ()
    """Kerbside context from a map: where vehicles may park beside the road, in driving order."""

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
        if self.lane_width_profile is not None and not isinstance(self.lane_width_profile, LaneWidthProfile):
            raise InvalidInputError(f"lane_width_profile must be a LaneWidthProfile or None, got "
                                    f"{type(self.lane_width_profile).__name__}")
        object.__setattr__(self, "parking_areas", tuple(self.parking_areas))
        for i, area in enumerate(self.parking_areas):
            if not isinstance(area, ParkingArea):
                raise InvalidInputError(f"parking_areas[{i}] must be a ParkingArea, got "
                                        f"{type(area).__name__}")

    # Edges along s: with no profile these are the constant edges of LaneGeometry, the same
    # floats, so a road without a profile behaves exactly as before profiles existed.
    def lane_width_at(self, s_m: float | np.ndarray) -> np.ndarray:
        """Lane width at ``s`` [m] (vectorised).

        Parameters
        ----------
        s_m
            Arc length(s) along the reference path [m].

        Returns
        -------
        numpy.ndarray
            The width at each ``s`` [m]: the profile's, else ``lane_width_m``.
        """
        if self.lane_width_profile is None:
            return np.full(np.shape(s_m), self.lane_width_m)
        return self.lane_width_profile.width_at(s_m)

    def right_edge_at(self, s_m: float | np.ndarray) -> np.ndarray:
        """Lateral offset of the right road edge at ``s`` [m] (vectorised).

        Parameters
        ----------
        s_m
            Arc length(s) along the reference path [m].

        Returns
        -------
        numpy.ndarray
            ``-w(s) / 2``, the shape of ``s_m`` [m].
        """
        if self.lane_width_profile is None:
            return np.full(np.shape(s_m), self.right_edge_d_m)
        return -0.5 * self.lane_width_profile.width_at(s_m)

    def left_edge_at(self, s_m: float | np.ndarray) -> np.ndarray:
        """Lateral offset of the left road edge at ``s`` [m] (vectorised).

        Parameters
        ----------
        s_m
            Arc length(s) along the reference path [m].

        Returns
        -------
        numpy.ndarray
            ``(n_lanes - 1/2) w(s)``, the shape of ``s_m`` [m].
        """
        if self.lane_width_profile is None:
            return np.full(np.shape(s_m), self.left_edge_d_m)
        return (self.n_lanes - 0.5) * self.lane_width_profile.width_at(s_m)

    def own_lane_left_at(self, s_m: float | np.ndarray) -> np.ndarray:
        """Lateral offset of the ego lane's left edge at ``s`` [m] (vectorised).

        Parameters
        ----------
        s_m
            Arc length(s) along the reference path [m].

        Returns
        -------
        numpy.ndarray
            ``w(s) / 2``, the shape of ``s_m`` [m].
        """
        if self.lane_width_profile is None:
            return np.full(np.shape(s_m), self.own_lane_left_d_m)
        return 0.5 * self.lane_width_profile.width_at(s_m)

    def width_knots(self, s_lo_m: float, s_hi_m: float) -> np.ndarray:
        """Where the edges bend inside ``(s_lo_m, s_hi_m)`` [m]: the profile's knots, none without one.

        Parameters
        ----------
        s_lo_m, s_hi_m
            The stretch of road [m].

        Returns
        -------
        numpy.ndarray
            Increasing arc lengths [m], possibly empty.
        """
        if self.lane_width_profile is None:
            return np.empty(0)
        return self.lane_width_profile.knots_between(s_lo_m, s_hi_m)

    def lane_center_d_m(self, lane: int) -> float:
        """Lateral offset of the centre of lane ``lane`` (0 = ego lane) [m].

        Parameters
        ----------
        lane
            Lane index, 0 for the ego lane, counting leftwards.
        """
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
            self.lane_width_profile,
            self.parking_areas,
        )

    def to_dict(self) -> dict:
        """A JSON/TOML-friendly description (the profile and parking areas only when the road has them)."""
        out: dict = {
            "reference_path": self.reference_path.to_dict(),
            "lane_width_m": self.lane_width_m,
            "n_lanes": self.n_lanes,
            "traffic": self.traffic,
            "speed_limit_mps": self.speed_limit_mps,
            "curb_width_m": self.curb_width_m,
            "name": self.name,
        }
        if self.lane_width_profile is not None:
            out["lane_width_profile"] = self.lane_width_profile.to_dict()
        if self.parking_areas:
            out["parking_areas"] = [area.to_dict() for area in self.parking_areas]
        return out
