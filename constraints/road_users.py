"""Road users as the behaviour generators see them, and where they will be.

:class:`RoadUserTrack` is one perceived road user that is not a parked hazard (a car, truck,
bus, cyclist, pedestrian or an unknown moving thing) in the planner road's frame. The planner
(:meth:`planner.Planner.context`) hands every one of them to the generators as
``context.extras["road_users"]``; the following, yielding and passing generators read them.

:meth:`RoadUserTrack.positions` predicts where a road user will be: from the path the source
predicted (``predicted``, e.g. a CommonRoad file's own future trajectory, only when the world is
asked for it) when there is one, and otherwise from what is perceived now, at constant velocity
in the road frame (``s + vs t``, ``d + vd t``): along the road, or across it for a pedestrian
stepping out. Constant velocity is the plainest prediction that needs nothing but the current
observation; it is what the issue asks to be the default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from preempt_base import InvalidInputError
from preempt_base.validation import require_finite
from scenarios.road_users import RoadUserKindInfo, road_user_kind

__all__ = ["RoadUserTrack", "road_user_from_object"]


@dataclass(frozen=True)
class RoadUserTrack:
    """One perceived road user in the road frame (``s`` along the road, ``d`` positive left)."""

    kind: RoadUserKindInfo
    """Its row of ``scenarios.ROAD_USER_KINDS`` (an unlisted kind is ``"unknown"``)."""
    s_m: float
    """Arc length of its centre [m]."""
    d_m: float
    """Lateral offset of its centre [m]."""
    vs_mps: float = 0.0
    """Velocity along the road [m/s] (negative against the ego's direction)."""
    vd_mps: float = 0.0
    """Velocity across the road [m/s], positive to the left."""
    length_m: float = 4.5
    """Extent along the road [m]."""
    width_m: float = 1.8
    """Extent across the road [m]."""
    heading_rad: float = 0.0
    """Heading relative to the road's tangent [rad] (informative: the footprint is a road-frame box)."""
    predicted: np.ndarray | None = None
    """Predicted path, shape (K, 3): time from now [s] (increasing, from >= 0), s [m], d [m];
    None predicts at constant velocity."""

    def __post_init__(self) -> None:
        if not isinstance(self.kind, RoadUserKindInfo):
            raise InvalidInputError(f"kind must be a RoadUserKindInfo (scenarios.road_user_kind(name)), "
                                    f"got {type(self.kind).__name__}")
        for name in ("s_m", "d_m", "vs_mps", "vd_mps", "heading_rad"):
            require_finite(name, getattr(self, name))
        for name in ("length_m", "width_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InvalidInputError(f"{name} must be a positive finite size [m], got {value!r}")
        if self.predicted is not None:
            path = np.array(self.predicted, dtype=float)
            if path.ndim != 2 or path.shape[1] != 3 or path.shape[0] < 1:
                raise InvalidInputError(f"predicted must have shape (K, 3) with K >= 1 (t_s, s_m, d_m), "
                                        f"got shape {path.shape}")
            if not np.isfinite(path).all():
                raise InvalidInputError("predicted must hold finite numbers only")
            if path[0, 0] < 0.0 or (np.diff(path[:, 0]) <= 0.0).any():
                raise InvalidInputError("predicted times must start at >= 0 s and increase strictly")
            path.setflags(write=False)
            object.__setattr__(self, "predicted", path)

    @property
    def name(self) -> str:
        """The kind's name."""
        return self.kind.name

    def positions(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted centre (s, d) at ``times_s`` from now [m].

        Along the source's ``predicted`` path (linear between its samples, held before its first
        and after its last), or at constant velocity when it has none.

        Parameters
        ----------
        times_s
            Times from now, >= 0 [s].
        """
        t = np.asarray(times_s, dtype=float)
        if self.predicted is None:
            return self.s_m + self.vs_mps * t, self.d_m + self.vd_mps * t
        path = self.predicted
        return np.interp(t, path[:, 0], path[:, 1]), np.interp(t, path[:, 0], path[:, 2])


def _number(obj: object, name: str, default: float | None) -> float | None:
    value = getattr(obj, name, None)
    if value is None:
        return default
    return float(value)


def road_user_from_object(obj: object, info: RoadUserKindInfo | None = None) -> RoadUserTrack:
    """The track of one perceived object (checked by ``planner.validate_objects`` before).

    Velocities default to 0, the size to the kind's typical footprint; a pedestrian's size may be
    given as ``radius_m`` instead of ``width_m``. ``info`` is the object's kind when the caller
    has looked it up already.

    Parameters
    ----------
    obj
        A perceived object (``kind``, ``s_m``, ``d_m``, optional velocities, size and
        ``predicted``).
    info
        Its kind's table entry, when already looked up.
    """
    if info is None:
        info = road_user_kind(getattr(obj, "kind", None))
    width = _number(obj, "width_m", None)
    if width is None:
        radius = _number(obj, "radius_m", None)
        width = 2.0 * radius if radius is not None else info.width_m
    length = _number(obj, "length_m", None)
    if length is None:
        length = width if info.name == "pedestrian" else info.length_m
    predicted = getattr(obj, "predicted", None)
    fields: dict[str, Any] = {"kind": info, "s_m": float(obj.s_m), "d_m": float(obj.d_m),  # type: ignore[attr-defined]
              "vs_mps": _number(obj, "vs_mps", 0.0) or 0.0, "vd_mps": _number(obj, "vd_mps", 0.0) or 0.0,
              "length_m": length, "width_m": width,
              "heading_rad": _number(obj, "heading_rad", 0.0) or 0.0, "predicted": None}
    if predicted is None and length > 0.0 and width > 0.0:
        # The numbers were checked finite at the planner's boundary (planner.validate_objects)
        # and the kind is the table's: the dataclass's checks would only repeat that, for every
        # road user in view every cycle.
        track = object.__new__(RoadUserTrack)
        track.__dict__.update(fields)
        return track
    fields["predicted"] = None if predicted is None else np.asarray(predicted, dtype=float)
    return RoadUserTrack(**fields)


