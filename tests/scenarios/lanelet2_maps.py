"""Small Lanelet2 maps built with lanelet2 itself and written with ``lanelet2.io.write``, for the tests."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from lanelet2.core import Area, AttributeMap, Lanelet, LaneletMap, LineString3d, Point3d, getId
from lanelet2.io import Origin, write
from lanelet2.projection import LocalCartesianProjector

ORIGIN = (49.0, 8.4)
"""Latitude and longitude [deg] the test maps are projected about."""

_LANELET = {"type": "lanelet", "subtype": "road", "location": "urban", "one_way": "yes"}


def line(points: Sequence[Point3d]) -> LineString3d:
    """A lane marking through ``points``."""
    return LineString3d(getId(), list(points), AttributeMap({"type": "line_thin", "subtype": "dashed"}))


def points(xy: np.ndarray) -> list[Point3d]:
    """New map points at ``xy`` [m], shape (n, 2)."""
    return [Point3d(getId(), float(x), float(y), 0.0) for x, y in xy]


def lanelet(left: LineString3d, right: LineString3d, speed_limit_kmh: float | None = None) -> Lanelet:
    """A one-way urban road lanelet between two bounds."""
    attributes = dict(_LANELET)
    if speed_limit_kmh is not None:
        attributes["speed_limit"] = f"{speed_limit_kmh:g}"
    return Lanelet(getId(), left, right, AttributeMap(attributes))


def parking(xy: np.ndarray) -> Area:
    """A parking area with outline ``xy`` [m] (shape (n, 2), not closed)."""
    ring = points(xy)
    outer = LineString3d(getId(), [*ring, ring[0]], AttributeMap({"type": "parking"}))
    return Area(getId(), [outer], [], AttributeMap({"type": "multipolygon", "subtype": "parking"}))


def save(lanelet_map: LaneletMap, path: Path) -> Path:
    """Write ``lanelet_map`` to ``path`` (projected about :data:`ORIGIN`)."""
    write(str(path), lanelet_map, LocalCartesianProjector(Origin(*ORIGIN)))
    return path


def route_file(map_path: Path, **keys: object) -> Path:
    """Write the sidecar ``<map>.route.toml`` with ``origin`` = :data:`ORIGIN` and ``keys``."""
    lines = [f"origin = [{ORIGIN[0]}, {ORIGIN[1]}]"]
    for key, value in keys.items():
        lines.append(f"{key} = {list(value) if isinstance(value, tuple) else value!r}")
    path = map_path.with_name(map_path.stem + ".route.toml")
    path.write_text("\n".join(lines) + "\n")
    return path


def tapered_street(path: Path, two_way: bool = True) -> tuple[Path, dict[str, int]]:
    """Three lanelets along +x: 3.5 m wide for 60 m, narrowing to 3.0 m over 40 m, 3.0 m for 60 m.

    With ``two_way`` an opposite lanelet shares the first lanelet's left bound; a parking area
    lies beside the right edge from x = 20 to 45 m, another 40 m off the road. Returns the file
    and the lanelets' ids (``first``, ``taper``, ``last``, ``opposite``, ``near_parking``,
    ``far_parking``).
    """
    xs = (0.0, 60.0, 100.0, 160.0)
    half = (1.75, 1.75, 1.5, 1.5)
    left = [points(np.array([[x, h]]))[0] for x, h in zip(xs, half, strict=True)]
    right = [points(np.array([[x, -h]]))[0] for x, h in zip(xs, half, strict=True)]
    lanelet_map = LaneletMap()
    lanes = [lanelet(line(left[i:i + 2]), line(right[i:i + 2]), 30.0 if i == 2 else None) for i in range(3)]
    for ll in lanes:
        lanelet_map.add(ll)
    ids = {"first": lanes[0].id, "taper": lanes[1].id, "last": lanes[2].id}
    if two_way:
        outer = line(points(np.array([[60.0, 5.25], [0.0, 5.25]])))
        opposite = lanelet(lanes[0].leftBound.invert(), outer)
        lanelet_map.add(opposite)
        ids["opposite"] = opposite.id
    near = parking(np.array([[20.0, -1.9], [45.0, -1.9], [45.0, -4.4], [20.0, -4.4]]))
    far = parking(np.array([[20.0, -40.0], [45.0, -40.0], [45.0, -45.0], [20.0, -45.0]]))
    lanelet_map.add(near)
    lanelet_map.add(far)
    ids["near_parking"], ids["far_parking"] = near.id, far.id
    return save(lanelet_map, path), ids
