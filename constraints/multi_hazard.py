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

from dataclasses import dataclass

# Rows live in scenarios so the simulated driver (study) can use the same rule; re-exported.
from scenarios.rows import RowOccluder, merge_rows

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
