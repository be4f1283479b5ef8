"""Kerbside context a map gives beside the road: parking areas, in the road frame.

A parked car can hide a pedestrian (the hazard the project is about); a map that marks where
cars park tells the planner where such cars may stand before it sees them. A
:class:`ParkingArea` is the road-frame box around a map's parking polygon that lies beside the
route (Lanelet2's ``parking`` areas). The road carries them (:attr:`scenarios.Road.parking_areas`)
for generators and reports; no standard generator bounds the ego by them yet: a parked car
itself, when perceived, is a hazard like any other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from preempt_base import InvalidInputError
from preempt_base.validation import require_finite

__all__ = ["ParkingArea", "Side"]

Side = Literal["right", "left"]


@dataclass(frozen=True)
class ParkingArea:
    """Where vehicles may park beside the road: a box in the road frame."""

    s_start_m: float
    """Arc length where the area begins [m]."""
    s_end_m: float
    """Arc length where it ends [m], greater than ``s_start_m``."""
    d_min_m: float
    """Lateral offset of its right side [m] (positive left, like every road-frame ``d``)."""
    d_max_m: float
    """Lateral offset of its left side [m], greater than ``d_min_m``."""
    side: Side
    """The road edge it lies beside: ``"right"`` or ``"left"``."""
    source_id: int = 0
    """The map's id for the area (a Lanelet2 area id), for messages and reports."""

    def __post_init__(self) -> None:
        for name in ("s_start_m", "s_end_m", "d_min_m", "d_max_m"):
            object.__setattr__(self, name, require_finite(name, getattr(self, name)))
        if not self.s_end_m > self.s_start_m:
            raise InvalidInputError(f"parking area {self.source_id}: s_end_m ({self.s_end_m:g} m) must be "
                                    f"greater than s_start_m ({self.s_start_m:g} m)")
        if not self.d_max_m > self.d_min_m:
            raise InvalidInputError(f"parking area {self.source_id}: d_max_m ({self.d_max_m:g} m) must be "
                                    f"greater than d_min_m ({self.d_min_m:g} m)")
        if self.side not in ("right", "left"):
            raise InvalidInputError(f"parking area {self.source_id}: side must be 'right' or 'left', "
                                    f"got {self.side!r}")
        if isinstance(self.source_id, bool) or not isinstance(self.source_id, int):
            raise InvalidInputError(f"parking area source_id must be an integer, got {self.source_id!r}")

    @property
    def length_m(self) -> float:
        """Its extent along the road [m]."""
        return self.s_end_m - self.s_start_m

    def overlaps(self, s_lo_m: float, s_hi_m: float) -> bool:
        """Whether the area reaches into the stretch ``[s_lo_m, s_hi_m]`` of road.

        Parameters
        ----------
        s_lo_m, s_hi_m
            The stretch [m].

        Returns
        -------
        bool
            True when the two ranges of ``s`` overlap.
        """
        return self.s_start_m <= s_hi_m and self.s_end_m >= s_lo_m and math.isfinite(s_lo_m + s_hi_m)

    def to_dict(self) -> dict:
        """A JSON/TOML-friendly description.

        Returns
        -------
        dict
            The fields by name, what an entry of ``road.parking_areas`` holds in a scenario file.
        """
        return {"s_start_m": self.s_start_m, "s_end_m": self.s_end_m, "d_min_m": self.d_min_m,
                "d_max_m": self.d_max_m, "side": self.side, "source_id": self.source_id}
