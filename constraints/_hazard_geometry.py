"""Side and lane intrusion of a parked hazard, shared by training, generation and evaluation."""

from __future__ import annotations

from typing import Any

__all__ = ["hazard_intrusion_m", "hazard_side_sign"]


def hazard_side_sign(hazard: Any) -> float:
    """+1 for a hazard on the right (evasion to the left), -1 for one on the left."""
    return -1.0 if getattr(hazard, "side", "right") == "left" else 1.0


def hazard_intrusion_m(hazard: Any, lane_right_m: float = -1.75, lane_left_m: float = 1.75) -> float:
    """How far the hazard's lane-side flank reaches past the ego lane's edge on its side [m].

    Negative when the hazard stands clear of the lane (on the curb). ``lane_right_m`` and
    ``lane_left_m`` are the ego lane's edges; a hazard on the left is measured from the left
    edge (the conventions mirror left-side hazards about the lane's centre line).
    """
    sign = hazard_side_sign(hazard)
    inner = hazard.d_m + sign * 0.5 * hazard.width_m
    return float(inner - lane_right_m) if sign > 0 else float(lane_left_m - inner)
