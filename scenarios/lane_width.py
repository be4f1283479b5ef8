"""A lane width that varies along the road: a piecewise-linear profile over the arc length ``s``.

A real route's lanelets widen and narrow (a tapered lanelet before a junction, a wider lane at
a bus stop); the study's streets have one width. :class:`LaneWidthProfile` holds the width at
knots along the reference path, linear between them and held constant before the first and after
the last, the same convention as :class:`constraints.Envelope` so that a bound built from it is
exact. :meth:`LaneWidthProfile.from_bounds` measures one from a lane's left and right bound
polylines (a CommonRoad or Lanelet2 route).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import shapely

from preempt_base import InvalidInputError


class PathFrame(Protocol):
    """What :meth:`LaneWidthProfile.from_bounds` needs of a path: a :class:`scenarios.ReferencePath`.

    (The road module imports this one, so the path is named by what it offers.)
    """

    @property
    def length_m(self) -> float:
        """Total arc length [m]."""
        ...

    def to_cartesian(self, s_m: np.ndarray, d_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` of road-frame points.

        Parameters
        ----------
        s_m, d_m
            Arc length and lateral offset (positive left) [m].

        Returns
        -------
        tuple of numpy.ndarray
            ``(x, y)`` [m].
        """
        ...

    def to_frenet(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Road-frame ``(s, d)`` of world points.

        Parameters
        ----------
        x_m, y_m
            World position [m].

        Returns
        -------
        tuple of numpy.ndarray
            ``(s, d)`` [m].
        """
        ...


Polyline = np.ndarray | Sequence[Sequence[float]]
"""Vertices of a polyline, shape (n, 2) [m]."""

__all__ = ["MAX_WIDTH_KNOTS", "WIDTH_TOLERANCE_M", "LaneWidthProfile", "PathFrame"]

MAX_WIDTH_KNOTS = 4096
"""Most knots a profile may have (a long route's bounds simplified within the tolerance)."""
WIDTH_TOLERANCE_M = 0.01
"""How far a profile measured from bounds may deviate from the measured widths [m]: knots that a
straight line through their neighbours reproduces within it are dropped."""
_MIN_WIDTH_M, _MAX_WIDTH_M = 1.0, 10.0


@dataclass(frozen=True)
class LaneWidthProfile:
    """Lane width [m] at knots along the road; linear between knots, constant outside them."""

    s_m: tuple[float, ...]
    """Knot positions along the reference path, strictly increasing [m]."""
    width_m: tuple[float, ...]
    """Lane width at each knot [m], in [1, 10] like a road's lane width."""
    _s: np.ndarray = field(init=False, repr=False, compare=False)
    _w: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        s = np.asarray(self.s_m, dtype=float)
        w = np.asarray(self.width_m, dtype=float)
        if s.ndim != 1 or s.shape != w.shape or s.size < 1:
            raise InvalidInputError(f"a lane-width profile needs as many widths as knots (at least one), got "
                                    f"{s.size} knots and {w.size} widths")
        if s.size > MAX_WIDTH_KNOTS:
            raise InvalidInputError(f"a lane-width profile has at most {MAX_WIDTH_KNOTS} knots, got {s.size}")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(w))):
            raise InvalidInputError("lane-width profile knots and widths must be finite")
        if np.any(np.diff(s) <= 0.0):
            raise InvalidInputError("lane-width profile knots s_m must be strictly increasing")
        bad = np.flatnonzero((w < _MIN_WIDTH_M) | (w > _MAX_WIDTH_M))
        if bad.size:
            i = int(bad[0])
            raise InvalidInputError(f"lane-width profile width_m[{i}] is {w[i]:g} m at s = {s[i]:g} m; a "
                                    f"lane is {_MIN_WIDTH_M:g} to {_MAX_WIDTH_M:g} m wide")
        object.__setattr__(self, "s_m", tuple(float(v) for v in s))
        object.__setattr__(self, "width_m", tuple(float(v) for v in w))
        object.__setattr__(self, "_s", s)
        object.__setattr__(self, "_w", w)

    @classmethod
    def constant(cls, width_m: float) -> LaneWidthProfile:
        """One width everywhere.

        Parameters
        ----------
        width_m
            The lane width [m].

        Returns
        -------
        LaneWidthProfile
            A profile with a single knot at ``s = 0``.
        """
        return cls((0.0,), (float(width_m),))

    @property
    def is_constant(self) -> bool:
        """True when every knot has the same width."""
        return bool(np.all(self._w == self._w[0]))

    @property
    def min_width_m(self) -> float:
        """The narrowest width anywhere [m] (a knot's: the profile is linear between knots)."""
        return float(self._w.min())

    def width_at(self, s_m: float | np.ndarray) -> np.ndarray:
        """Lane width at ``s`` [m] (vectorised; constant before the first and after the last knot).

        Parameters
        ----------
        s_m
            Arc length(s) along the reference path [m].

        Returns
        -------
        numpy.ndarray
            The width at each ``s``, the shape of ``s_m`` [m].
        """
        return np.interp(np.asarray(s_m, dtype=float), self._s, self._w)

    def knots_between(self, s_lo_m: float, s_hi_m: float) -> np.ndarray:
        """The knots strictly inside ``(s_lo_m, s_hi_m)`` [m]: where a bound built from the profile bends.

        Parameters
        ----------
        s_lo_m, s_hi_m
            The stretch of road [m].

        Returns
        -------
        numpy.ndarray
            Increasing knot positions [m], possibly empty.
        """
        return self._s[(self._s > s_lo_m) & (self._s < s_hi_m)]

    def to_dict(self) -> dict:
        """A JSON/TOML-friendly description.

        Returns
        -------
        dict
            ``{"s_m": [...], "width_m": [...]}``, what ``road.lane_width_profile`` holds in a
            scenario file.
        """
        return {"s_m": list(self.s_m), "width_m": list(self.width_m)}

    @classmethod
    def from_bounds(cls, path: PathFrame, left_xy_m: Polyline | Sequence[Polyline],
                    right_xy_m: Polyline | Sequence[Polyline], step_m: float = 0.5,
                    tolerance_m: float = WIDTH_TOLERANCE_M) -> LaneWidthProfile:
        """The width of a lane between its bound polylines, measured across the reference path.

        Every ``step_m`` along ``path`` the normal to the path is intersected with each bound
        (shapely); the width there is the distance from the path to the nearest crossing on the
        left plus that on the right. A route of several lanelets gives its bounds piece by piece
        (lists of polylines, one per lanelet): each piece is measured only where its own lanelet
        lies along the path, so the gap between two lanelets that do not meet end to start (at
        a junction) is no bound. Stations where a normal crosses no bound (past the bounds' ends)
        are left out: the profile is held constant beyond the measured ones. Knots that the
        straight line through their neighbours reproduces within about ``tolerance_m`` are
        dropped (shapely's Douglas-Peucker simplification of the ``(s, width)`` polyline), so a
        lanelet of one width gives a single knot. Normals rather than projecting the bounds'
        vertices onto the path: at a sharp junction turn a vertex of the outer bound projects
        onto the wrong stretch of the path, a normal does not.

        Parameters
        ----------
        path
            The reference path of the lane (its centre line, ``d = 0``).
        left_xy_m, right_xy_m
            The lane's left and right bound vertices in driving order, shape (n, 2) [m], or one
            such polyline per lanelet of a route (as many on the left as on the right).
        step_m
            Spacing of the measuring stations along the path [m], in (0, 10].
        tolerance_m
            Largest deviation of the profile from the measured widths [m], in [0, 1].

        Returns
        -------
        LaneWidthProfile
            The measured profile, each width clipped to the lane-width range [1, 10] m.

        Raises
        ------
        InvalidInputError
            For bounds that are not (n, 2) finite arrays of at least two vertices, or that no
            normal of the path crosses on both sides.
        """
        if not 0.0 <= tolerance_m <= 1.0:
            raise InvalidInputError(f"tolerance_m must lie in [0, 1] m, got {tolerance_m!r}")
        if not 0.0 < step_m <= 10.0:
            raise InvalidInputError(f"step_m must lie in (0, 10] m, got {step_m!r}")
        n = max(math.ceil(path.length_m / step_m), 1)
        s = np.linspace(0.0, path.length_m, n + 1)
        x0, y0 = path.to_cartesian(s, np.zeros_like(s))
        origin = shapely.points(x0, y0)
        reach = 0.5 * _MAX_WIDTH_M + 1.0  # a half width plus what a smoothed path may be off the middle
        lefts, rights = _pieces("left", left_xy_m), _pieces("right", right_xy_m)
        if len(lefts) != len(rights):
            raise InvalidInputError(f"give as many left bound pieces as right ones, got {len(lefts)} and "
                                    f"{len(rights)}")
        pieces = list(zip(lefts, rights, strict=True))
        offsets = []
        for side, sign in ((0, 1.0), (1, -1.0)):
            x1, y1 = path.to_cartesian(s, np.full_like(s, sign * reach))
            ends_xy = np.stack([np.column_stack([x0, y0]), np.column_stack([x1, y1])], axis=1)
            normals = shapely.linestrings(ends_xy)
            nearest = np.full(s.size, np.nan)
            for piece in pieces:
                # Where this lanelet lies along the path: between its ends' middles.
                ends = 0.5 * (piece[0][[0, -1]] + piece[1][[0, -1]])
                s_ends, _d = path.to_frenet(ends[:, 0], ends[:, 1])
                inside = (s >= float(np.min(s_ends)) - step_m) & (s <= float(np.max(s_ends)) + step_m)
                if not np.any(inside):
                    continue
                crossings = shapely.intersection(normals[inside], shapely.LineString(piece[side]))
                # Distance to the nearest crossing; NaN where the normal crosses nothing.
                distance = shapely.distance(origin[inside], crossings)
                found = np.where(shapely.is_empty(crossings), np.nan, distance)
                nearest[inside] = np.fmin(nearest[inside], found)
            offsets.append(nearest)
        width = offsets[0] + offsets[1]
        measured = np.isfinite(width)
        if not np.any(measured):
            raise InvalidInputError("no normal of the path crosses both bounds: they do not run along it")
        s, width = s[measured], np.clip(width[measured], _MIN_WIDTH_M, _MAX_WIDTH_M)
        if len(s) > 1 and tolerance_m > 0.0:
            # Shapely's simplification keeps the end points and every knot that matters.
            simple = shapely.get_coordinates(shapely.simplify(shapely.LineString(np.column_stack([s, width])),
                                                              tolerance_m, preserve_topology=False))
            s, width = simple[:, 0], simple[:, 1]
        if len(s) == 1 or float(np.ptp(width)) <= tolerance_m:
            return cls.constant(float(np.median(width)))
        if len(s) > MAX_WIDTH_KNOTS:
            step = math.ceil(len(s) / MAX_WIDTH_KNOTS)
            s, width = np.concatenate([s[:-1:step], s[-1:]]), np.concatenate([width[:-1:step], width[-1:]])
        return cls(tuple(s), tuple(width))


def _pieces(name: str, bounds: Polyline | Sequence[Polyline]) -> list[np.ndarray]:
    """One bound as a list of (n, 2) polylines: itself, or its pieces (one per lanelet)."""
    first = np.asarray(bounds[0], dtype=float) if len(bounds) else np.empty((0,))
    if first.ndim == 1:
        pieces = [np.asarray(bounds, dtype=float)]
    else:
        pieces = [np.asarray(b, dtype=float) for b in bounds]
    for i, pts in enumerate(pieces):
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
            raise InvalidInputError(f"the {name} bound (piece {i}) needs at least two finite (x, y) "
                                    f"vertices, got an array of shape {pts.shape}")
    return pieces
