"""Rows of parked vehicles at one kerb taken as one long occluder.

Shared by the learned constraints (:class:`constraints.GeneratorSettings`, ``row_merge_gap_m``)
and the simulated driver (:class:`study.SimulatedDriver`), so that a driver in the study world
and the planner treat a row of parked cars by the same rule: a run of at least
:data:`ROW_MIN_VEHICLES` vehicles at one kerb at most :data:`ROW_MERGE_GAP_M` apart is one
occluder from the first one's rear to the last one's front.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

__all__ = ["ROW_MERGE_GAP_M", "ROW_MIN_VEHICLES", "RowOccluder", "merge_rows"]

ROW_MERGE_GAP_M = 4.0
"""Largest gap between consecutive vehicles of a row taken as one occluder [m] (chosen by
measurement on parked-row episodes: see :class:`constraints.GeneratorSettings`)."""
ROW_MIN_VEHICLES = 3
"""Fewest vehicles of a row taken as one occluder: two hazards keep the paper's rule."""


class _Box(Protocol):
    """What :func:`merge_rows` reads of a hazard."""

    @property
    def s_m(self) -> float: ...
    @property
    def d_m(self) -> float: ...
    @property
    def length_m(self) -> float: ...
    @property
    def width_m(self) -> float: ...
    @property
    def side(self) -> str: ...


@dataclass(frozen=True)
class RowOccluder:
    """Several parked vehicles at one kerb taken as one long occluder (:func:`merge_rows`)."""

    s_m: float
    """Centre of the row along the road [m]."""
    d_m: float
    """Lateral offset of its centre [m]: its lane-side flank is the flank reaching furthest
    towards the lane."""
    length_m: float
    """From the first vehicle's rear to the last one's front [m]."""
    width_m: float
    """Width of the widest vehicle [m]."""
    side: str
    """``"right"`` or ``"left"``."""
    count: int
    """Vehicles in the row."""


def merge_rows(hazards: Sequence[_Box], max_gap_m: float, min_count: int = 2
               ) -> tuple[_Box | RowOccluder, ...]:
    """Hazards ordered along the road, with runs at one kerb at most ``max_gap_m`` apart merged.

    A run of at least ``min_count`` consecutive hazards (in the order given, which must be
    along the road) on the same side whose boxes are at most ``max_gap_m`` apart becomes one
    :class:`RowOccluder`; the hazards of shorter runs stay as they are.

    Parameters
    ----------
    hazards
        Parked vehicles in the order the ego reaches them (anything with ``s_m``, ``d_m``,
        ``length_m``, ``width_m`` and ``side``).
    max_gap_m
        Largest gap between one vehicle's front and the next one's rear within a row [m].
    min_count
        Fewest vehicles of a run taken as one occluder (at least 2).

    Returns
    -------
    tuple
        The hazards and occluders, in the order given.
    """
    runs: list[list[_Box]] = []
    for hazard in hazards:
        last = runs[-1][-1] if runs else None
        if (last is not None and last.side == hazard.side
                and (hazard.s_m - 0.5 * hazard.length_m) - max(h.s_m + 0.5 * h.length_m for h in runs[-1])
                <= max_gap_m):
            runs[-1].append(hazard)
        else:
            runs.append([hazard])
    out: list[_Box | RowOccluder] = []
    for run in runs:
        if len(run) < max(min_count, 2):
            out.extend(run)
            continue
        sign = -1.0 if run[0].side == "left" else 1.0
        rear = min(h.s_m - 0.5 * h.length_m for h in run)
        front = max(h.s_m + 0.5 * h.length_m for h in run)
        width = max(h.width_m for h in run)
        flank = max(sign * (h.d_m + sign * 0.5 * h.width_m) for h in run) * sign
        out.append(RowOccluder(0.5 * (rear + front), flank - sign * 0.5 * width, front - rear, width,
                               run[0].side, len(run)))
    return tuple(out)
