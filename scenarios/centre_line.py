"""A smooth reference path from a jagged centre line (e.g. lanelets joined along a route).

Mapped lanelet polylines are jagged: vertices a few centimetres off the true centre, kinks where
two lanelets meet, a vertex every metre or every twenty. A path through every vertex inherits all
of it (the biarcs of :meth:`ReferencePath.from_polyline` turn at radii below a metre on some real
towns). :func:`smooth_reference_path` fits instead a cubic smoothing spline to each coordinate
over the polyline's chord length (:func:`scipy.interpolate.make_smoothing_spline`, the minimiser of
``sum (f(u_i) - x_i)^2 + lam * integral f''(u)^2 du``), which is twice continuously differentiable,
so its curvature is continuous.

The weight ``lam`` is the largest whose spline stays within ``_SPLINE_SHARE`` of
``max_deviation_m`` of the polyline (the deviation grows with ``lam``; bisection on ``log lam``):
the smoothest path the bound allows. If that one still turns more tightly than ``min_radius_m``,
no path within the bound can be driven and the function raises.

:func:`centre_line_path` keeps the exact path through every vertex
(:meth:`ReferencePath.from_polyline`) when that one is already smooth, i.e. no piece turns more
tightly than ``min_radius_m`` and the curvature of neighbouring pieces differs by at most
``MAX_CURVATURE_STEP_1PM`` (the project's own streets step by less than 0.008 1/m, and a clean
arc's biarcs by less than 0.001 1/m). So a file written from a project scenario reads back
exactly, and only jagged centre lines are smoothed.

The spline becomes a :class:`~scenarios.ReferencePath` (pieces of constant curvature, so the
closed-form projection of :meth:`ReferencePath.to_frenet` stays) by cutting it into pieces whose
heading change equals the spline's over the same stretch: the path's heading equals the spline's
at every cut, and its curvature is the spline's mean curvature over each piece. A piece is at most
``step_m`` long and shorter where the curvature changes fast, so that neighbouring pieces differ
by about ``MAX_CURVATURE_STEP_1PM`` at most: continuous curvature up to that step. Pieces of nearly
equal curvature are merged (a straight stays one piece).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.interpolate import BSpline, make_smoothing_spline

from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios.road import PathSegment, ReferencePath

__all__ = ["MAX_CURVATURE_STEP_1PM", "SmoothedPath", "centre_line_path", "smooth_reference_path"]

MAX_CURVATURE_STEP_1PM = 0.01
"""Largest curvature step between neighbouring pieces of a path kept through every vertex [1/m]."""

_MERGE_CURVATURE_1PM = 1e-4
_MERGE_OFFSET_M = 1e-3
_ZERO_CURVATURE_1PM = 1e-9
_MIN_POINTS = 8
_FINE_M = 0.02
_END_EXTENSION_M = 10.0
_BISECTION_STEPS = 10
_CHORD_POINTS_M = 2.0
_SPLINE_SHARE = 0.8
_GAUSS_U, _GAUSS_W = np.polynomial.legendre.leggauss(5)


@dataclass(frozen=True)
class SmoothedPath:
    """A reference path smoothed from a polyline, with what the smoothing cost."""

    path: ReferencePath
    """The smooth path (pieces of constant curvature, see the module docstring)."""
    max_deviation_m: float
    """Largest distance between the path and the polyline, either way (Hausdorff) [m]."""
    min_radius_m: float
    """Smallest turning radius of the path [m] (``inf`` for a straight)."""
    lam: float
    """The spline's smoothing weight [m^3]."""


def centre_line_path(points_xy_m: np.ndarray, max_deviation_m: float = 0.25,
                     min_radius_m: float = 1.0) -> SmoothedPath:
    """The exact path through the vertices when it is smooth, else the smoothed one (module docstring).

    Parameters and errors as :func:`smooth_reference_path`.

    Parameters
    ----------
    points_xy_m
        Vertices of the centre line in the world frame, shape (n, 2) [m].
    max_deviation_m
        Farthest the smoothed path may lie from the vertices' polyline [m].
    min_radius_m
        Tightest turning radius of the smoothed path [m].
    """
    try:
        exact = ReferencePath.from_polyline(points_xy_m)
    except InvalidInputError:
        exact = None
    if exact is not None:
        k = exact._k  # the path's own piece curvatures
        tightest = float(np.abs(k).max())
        steps = np.abs(np.diff(k))
        smooth = steps.size == 0 or float(steps.max()) <= MAX_CURVATURE_STEP_1PM
        if tightest * min_radius_m <= 1.0 and smooth:
            return SmoothedPath(exact, 0.0, 1.0 / tightest if tightest > 0.0 else math.inf, 0.0)
    return smooth_reference_path(points_xy_m, max_deviation_m, min_radius_m)


def smooth_reference_path(points_xy_m: np.ndarray, max_deviation_m: float = 0.25,
                          min_radius_m: float = 1.0, step_m: float = 1.0) -> SmoothedPath:
    """A curvature-continuous path within ``max_deviation_m`` of a polyline (module docstring).

    Parameters
    ----------
    points_xy_m
        Vertices in driving order, shape (n, 2), n >= 2 after dropping repeats [m].
    max_deviation_m
        Largest distance allowed between the path and the polyline [m], in (0, 5].
    min_radius_m
        Smallest turning radius the path may have [m], at least 1 m (e.g. the ego's turning
        circle).
    step_m
        Longest piece of constant curvature [m] (points are added every 2 m on longer chords).

    Raises
    ------
    InvalidInputError
        For fewer than two distinct vertices, non-finite coordinates, or a polyline that no path
        within ``max_deviation_m`` follows without turning more tightly than ``min_radius_m``.
    """
    require_range("max_deviation_m", max_deviation_m, 0.0, 5.0, unit="m")
    require_range("min_radius_m", min_radius_m, 1.0, 1e4, low_inclusive=True, unit="m")
    require_range("step_m", step_m, 0.0, 10.0, unit="m")
    pts = np.asarray(points_xy_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise InvalidInputError(f"a polyline needs finite points of shape (n, 2), got shape {pts.shape}")
    keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) >= 0.01])
    pts = pts[keep]
    if len(pts) < 2:
        raise InvalidInputError("a polyline needs at least two vertices 0.01 m apart")
    line = shapely.LineString(pts)
    # Long chords are straight by the mapper's word: points on them keep the spline on them.
    spacing = min(_CHORD_POINTS_M, line.length / _MIN_POINTS)
    dense = shapely.get_coordinates(shapely.segmentize(line, spacing))
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(dense, axis=0).T))])
    # The smoothing spline is natural (no curvature at its ends), which would bend the path's
    # last metres straight: it is fitted to the polyline extended along its end chords, and
    # only the polyline's own stretch is kept.
    ext_u, ext_xy = _extended(u, dense, min(_END_EXTENSION_M, u[-1]), spacing)

    def fit(lam: float) -> BSpline:
        return make_smoothing_spline(ext_u, ext_xy, lam=lam)  # both coordinates, one weight

    u_fine = np.linspace(0.0, u[-1], max(math.ceil(u[-1] / 0.25), 2) + 1)
    on_line = np.column_stack([np.interp(u_fine, u, dense[:, 0]), np.interp(u_fine, u, dense[:, 1])])

    def measure(spline: BSpline) -> tuple[float, float]:
        # The distance between the spline and the polyline at equal parameter bounds the
        # Hausdorff distance either way, and costs no search for nearest points.
        gap = float(np.hypot(*(spline(u_fine) - on_line).T).max())
        return gap, _min_radius(spline, u_fine)

    # The smoothest spline within the bound, less a margin for cutting it into pieces; lam is in
    # units of m^3 (u in metres), and 10 halvings of 14 decades place it within 3 % of the largest.
    target = _SPLINE_SHARE * max_deviation_m
    lo, hi = -6.0, 8.0
    if measure(fit(10.0 ** lo))[0] > target:
        lo = -12.0  # a polyline with vertices metres apart: nearly interpolate it
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if measure(fit(10.0 ** mid))[0] <= target:
            lo = mid
        else:
            hi = mid
    lam = 10.0 ** lo
    spline = fit(lam)
    deviation, radius = measure(spline)
    if radius < min_radius_m:
        raise InvalidInputError(
            f"no path within {max_deviation_m:g} m of the polyline turns less tightly than "
            f"{min_radius_m:g} m: the smoothest one needs a radius of {radius:.2f} m near "
            f"({_tightest_xy(spline, u_fine)})")
    path = _pieces(spline, u[-1], step_m)
    xy = np.column_stack(path.point(np.linspace(0.0, path.length_m, u_fine.size)))
    deviation = _hausdorff(xy, line)
    if deviation > max_deviation_m:  # the pieces follow the spline to about a millimetre
        raise InvalidInputError(f"the smoothed path strays {deviation:.3f} m from the polyline, more "
                                f"than {max_deviation_m:g} m")
    tightest = float(np.abs(path._k).max())  # the path's own piece curvatures
    radius_path = 1.0 / tightest if tightest > 0.0 else math.inf
    return SmoothedPath(path, deviation, radius_path, lam)


def _hausdorff(path_xy: np.ndarray, line: shapely.LineString) -> float:
    """Hausdorff distance between the path (its points, as a line) and the polyline [m]."""
    return float(shapely.hausdorff_distance(shapely.LineString(path_xy), line, densify=0.05))


def _curvature(spline: BSpline, u: np.ndarray) -> np.ndarray:
    """Signed curvature of the parametric spline at ``u`` [1/m]."""
    (dx, dy), (ddx, ddy) = spline(u, 1).T, spline(u, 2).T
    return (dx * ddy - dy * ddx) / np.maximum(np.hypot(dx, dy), 1e-12) ** 3


def _min_radius(spline: BSpline, u: np.ndarray) -> float:
    k = float(np.abs(_curvature(spline, u)).max())
    return 1.0 / k if k > 0.0 else math.inf


def _tightest_xy(spline: BSpline, u: np.ndarray) -> str:
    x, y = spline(u[int(np.argmax(np.abs(_curvature(spline, u))))])
    return f"{float(x):.1f}, {float(y):.1f}"


def _merge(lengths: np.ndarray, turns: np.ndarray) -> list[tuple[float, float]]:
    """``(length, turn)`` of runs of pieces joined into one of their mean curvature.

    A run grows while its curvatures stay within ``_MERGE_CURVATURE_1PM`` of its mean and the
    single piece would stray at most ``_MERGE_OFFSET_M`` sideways from the run (the integral of
    the heading difference), so merging moves the path by no more than that.
    """
    out: list[tuple[float, float]] = []
    start = 0
    for end in range(1, len(lengths) + 1):
        if end < len(lengths):
            run_len, run_turn = lengths[start:end + 1], turns[start:end + 1]
            mean = float(run_turn.sum() / run_len.sum())
            if np.abs(run_turn / run_len - mean).max() < _MERGE_CURVATURE_1PM:
                s_cut = np.cumsum(run_len)
                heading_gap = np.cumsum(run_turn) - mean * s_cut
                if float(np.abs(np.cumsum(heading_gap * run_len)).max()) <= _MERGE_OFFSET_M:
                    continue
        out.append((float(lengths[start:end].sum()), float(turns[start:end].sum())))
        start = end
    return out


def _extended(u: np.ndarray, xy: np.ndarray, length: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Parameters and points of the polyline with ``length`` more along each end chord."""
    n = max(math.ceil(length / spacing), 1)
    steps = np.arange(1, n + 1) * (length / n)
    t0 = (xy[1] - xy[0]) / (u[1] - u[0])
    t1 = (xy[-1] - xy[-2]) / (u[-1] - u[-2])
    before = xy[0] - steps[::-1, None] * t0
    after = xy[-1] + steps[:, None] * t1
    ext_u = np.concatenate([-steps[::-1], u, u[-1] + steps])
    return ext_u, np.vstack([before, xy, after])


def _pieces(spline: BSpline, u_end: float, step_m: float) -> ReferencePath:
    """The spline as pieces of constant curvature matching its heading at every cut.

    A cut every ``step_m``, and more often where the curvature changes fast: wherever it has
    varied by half of ``MAX_CURVATURE_STEP_1PM`` since the last cut, so that two neighbouring
    pieces' mean curvatures differ by about that step at most.
    """
    u_f = np.linspace(0.0, u_end, max(math.ceil(u_end / _FINE_M), 2) + 1)
    variation = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(_curvature(spline, u_f))))])
    key = np.floor(u_f / step_m) * 1e9 + np.floor(variation / (0.5 * MAX_CURVATURE_STEP_1PM))
    new = np.flatnonzero(np.diff(key) != 0) + 1
    cuts = np.unique(np.concatenate([[0.0], u_f[new], [u_end]]))
    tangent = spline(cuts, 1)
    heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
    # Arc length of each piece: 5-point Gauss-Legendre quadrature of the spline's speed.
    half = 0.5 * np.diff(cuts)
    nodes = (0.5 * (cuts[:-1] + cuts[1:]))[:, None] + half[:, None] * _GAUSS_U[None, :]
    speed = np.linalg.norm(spline(nodes, 1), axis=-1)
    lengths = half * (speed @ _GAUSS_W)
    turns = np.diff(heading)
    merged = _merge(lengths, turns)
    segments = []
    for length, turn in merged:
        k = turn / length
        segments.append(PathSegment(length, 0.0 if abs(k) < _ZERO_CURVATURE_1PM else k))
    x0, y0 = spline(0.0)
    start = (float(x0), float(y0))
    return ReferencePath(segments, start, float(heading[0]))
