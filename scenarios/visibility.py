"""The area a driver can see: a disc around the eye minus the shadow of every occluder.

:meth:`scenarios.World.line_of_sight` answers "is this point seen?" one point at a time; this
module gives the same answer as one polygon, for logs and viewers (the episode's MCAP file
draws it). A point is visible when the segment from the eye to it misses every occluder, so
the area hidden behind an occluder is the union, over its edges, of the region each edge hides:
the quadrilateral between the edge and its two ends pushed away from the eye past the range.
That union holds the occluder itself too (the eye outside it sees its inside only through an
edge), and it is exact for any simple polygon, convex or not, which a ray-casting sketch with a
finite number of rays is not. Shapely does the polygon algebra; no library offers the
visibility polygon of a point among polygons, hence the construction here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely

from preempt_base import InvalidInputError
from preempt_base.validation import require_range

__all__ = ["visible_area"]

_MAX_WEDGE_RAD = math.radians(30.0)
"""Largest angle between two consecutive far points of a shadow: the far side of a shadow is
drawn at twice the range (or of its farthest vertex), and with steps of at most 30 degrees its
chords stay at least 2 cos(15 deg) = 1.93 times the range from the eye, outside the disc."""
_DEGENERATE_RAD = 1e-12
"""An edge seen under a smaller angle (pointing at the eye) hides nothing."""


def _edge_shadow(eye: np.ndarray, p1: np.ndarray, p2: np.ndarray, far_m: float) -> shapely.Polygon | None:
    """The region edge ``p1``-``p2`` hides from ``eye``, cut at ``far_m`` from the eye (None: nothing)."""
    a1 = math.atan2(p1[1] - eye[1], p1[0] - eye[0])
    a2 = math.atan2(p2[1] - eye[1], p2[0] - eye[0])
    sweep = math.remainder(a2 - a1, 2.0 * math.pi)
    if abs(sweep) < _DEGENERATE_RAD or math.pi - abs(sweep) < _DEGENERATE_RAD:
        return None  # the edge points at the eye, or runs through it
    n = max(1, math.ceil(abs(sweep) / _MAX_WEDGE_RAD))
    angles = a1 + sweep * np.linspace(1.0, 0.0, n + 1)  # from p2's ray back to p1's
    far = eye + far_m * np.column_stack([np.cos(angles), np.sin(angles)])
    return shapely.Polygon(np.vstack([p1, p2, far]))


def visible_area(eye_xy: tuple[float, float], occluders: Sequence[shapely.Geometry], range_m: float,
                 quad_segs: int = 16) -> shapely.Geometry:
    """The part of the disc of ``range_m`` around ``eye_xy`` that no occluder hides.

    Parameters
    ----------
    eye_xy
        The eye's position, world frame [m].
    occluders
        Polygons (or multi-polygons) that block sight; empty geometries are skipped.
    range_m
        Radius of the disc [m], in (0, 10 000].
    quad_segs
        Segments per quarter circle of the disc's polygon (shapely's ``buffer``), in [1, 256].

    Returns
    -------
    shapely.Geometry
        A polygon, or a multi-polygon when an occluder cuts the disc apart; empty when the eye
        lies inside an occluder.

    Raises
    ------
    InvalidInputError
        A range or segment count outside its allowed interval, a non-finite eye or an occluder
        that is not a polygon.
    """
    require_range("range_m", range_m, 0.0, 10_000.0, unit="m")
    if isinstance(quad_segs, bool) or not isinstance(quad_segs, int) or not 1 <= quad_segs <= 256:
        raise InvalidInputError(f"quad_segs must be an integer in [1, 256], got {quad_segs!r}")
    eye = np.asarray(eye_xy, dtype=float)
    if eye.shape != (2,) or not np.all(np.isfinite(eye)):
        raise InvalidInputError(f"eye_xy must be two finite coordinates [m], got {eye_xy!r}")
    disc = shapely.Point(eye).buffer(range_m, quad_segs=quad_segs)
    shadows = []
    for geometry in occluders:
        if not isinstance(geometry, shapely.Polygon | shapely.MultiPolygon):
            raise InvalidInputError(f"occluders must be polygons, got {geometry.geom_type}")
        for polygon in getattr(geometry, "geoms", [geometry]):
            if polygon.is_empty or polygon.distance(shapely.Point(eye)) >= range_m:
                continue  # wholly beyond the range: hides nothing inside the disc
            if polygon.covers(shapely.Point(eye)):
                return shapely.Polygon()  # every sight line starts inside it (after a collision)
            # The far side lies beyond the range and beyond every vertex, so no shadow folds over.
            farthest_m = float(np.max(np.linalg.norm(np.asarray(polygon.exterior.coords) - eye, axis=1)))
            far_m = 2.0 * max(range_m, farthest_m)
            for ring in (polygon.exterior, *polygon.interiors):
                xy = np.asarray(ring.coords)
                shadows += [s for s in (_edge_shadow(eye, xy[i], xy[i + 1], far_m)
                                        for i in range(len(xy) - 1)) if s is not None]
    if not shadows:
        return disc
    # An edge's shadow may twist into a bow-tie where the edge is nearly in line with the eye;
    # make_valid keeps its area either way.
    return shapely.normalize(disc.difference(shapely.union_all(shapely.make_valid(np.array(shadows)))))
