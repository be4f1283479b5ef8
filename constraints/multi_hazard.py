"""Where one hazard's learned behaviour hands over to the next (the paper's multi-hazard rule).

Hazards are taken in the order the ego reaches them. Each is treated as an isolated hazard
once its D_thresh is reached. For consecutive hazards A (first) and B:

* **separate**: B's behaviour starts (``s_B - D_thresh_B``) no earlier than A's active
  behaviour ends (``s_A + active_end_A``): the hand-over is at B's D_thresh point;
* **box end**: the two overlap in time but their bounding boxes do not overlap along the road:
  the adapted D_thresh is the end of A's bounding box (``s_A + L_A / 2``);
* **centre average**: the bounding boxes overlap along the road: the adapted D_thresh is the
  average of the two centres (``(s_A + s_B) / 2``).

Key-frames of A before the hand-over and of B after it are joined by one cubic spline (see
:mod:`constraints.learned_envelope`). When the boxes overlap by more than ``overlap_limit`` of the
shorter one, the demonstrations say nothing about the case (the paper's stated limitation) and
the result is flagged :attr:`~constraints.envelope.EnvelopeFlag.OVERLAP_LIMIT`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

__all__ = ["HandOver", "HandOverRule", "RowOccluder", "hand_over", "merge_rows"]


class HandOverRule:
    """Names of the three cases of :func:`hand_over`."""

    SEPARATE = "separate"
    """Behaviours do not collide: hand over at the next hazard's D_thresh point."""
    BOX_END = "box-end"
    """Behaviours collide, boxes apart: adapted D_thresh at the end of the first box."""
    CENTRE_AVERAGE = "centre-average"
    """Boxes overlap: adapted D_thresh at the average of the two centres."""


@dataclass(frozen=True)
class HandOver:
    """Result of :func:`hand_over` for one pair of consecutive hazards."""

    s_m: float
    """Road position where the next hazard's key-frames take over [m]."""
    rule: str
    """Which case applied (a :class:`HandOverRule` name)."""
    box_overlap_fraction: float
    """Overlap of the two bounding boxes along the road, as a fraction of the shorter box."""


def hand_over(
    first_s_m: float, first_length_m: float, first_active_end_m: float,
    next_s_m: float, next_length_m: float, next_d_thresh_m: float,
) -> HandOver:
    """The hand-over point between two consecutive hazards (see the module docstring).

    Parameters
    ----------
    first_s_m, first_length_m, first_active_end_m
        Centre [m], length [m] and hazard-relative end of the active behaviour [m] of the first
        hazard.
    next_s_m, next_length_m, next_d_thresh_m
        Centre [m], length [m] and D_thresh [m] of the next hazard; ``next_s_m >= first_s_m``.
    """
    first_end = first_s_m + 0.5 * first_length_m
    next_start = next_s_m - 0.5 * next_length_m
    overlap = max(0.0, min(first_end, next_s_m + 0.5 * next_length_m) - max(first_s_m - 0.5 * first_length_m,
                                                                              next_start))
    fraction = overlap / max(min(first_length_m, next_length_m), 1e-9)
    behaviour_start = next_s_m - next_d_thresh_m
    if behaviour_start >= first_s_m + first_active_end_m:
        return HandOver(behaviour_start, HandOverRule.SEPARATE, fraction)
    if first_end <= next_start:
        return HandOver(first_end, HandOverRule.BOX_END, fraction)
    return HandOver(0.5 * (first_s_m + next_s_m), HandOverRule.CENTRE_AVERAGE, fraction)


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
