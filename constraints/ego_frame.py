"""Envelopes seen from the ego car, and sub-lane indices.

The ego frame (ROS convention, like the hazard frame) has its origin at the ego's reference
point, ``+x`` along its heading and ``+y`` to its left. Over the short horizon of one envelope
the road is treated as locally straight: a road-frame point ``(s, d)`` is first taken relative
to the ego, ``(s - s_ego, d - d_ego)``, and then rotated by the ego's heading relative to the
road.

Sub-lanes are 0.2 m strips across the road, index 0 at the right road edge
(``floor((d - right_edge) / 0.2)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from constraints.envelope import Envelope
from preempt_base.validation import require_finite, require_range
from scenarios import SUB_LANE_WIDTH_M

__all__ = ["EgoFrameEnvelope", "envelope_in_ego_frame", "sub_lane_index", "sub_lane_offset_m"]

def sub_lane_index(d_m: float | np.ndarray, right_edge_d_m: float = -1.75) -> np.ndarray:
    """Sub-lane index of lateral offset(s) ``d_m`` (0 at the right road edge).

    Parameters
    ----------
    d_m
        Lateral offsets [m], positive left.
    right_edge_d_m
        Lateral offset of the road's right edge [m].
    """
    return np.floor((np.asarray(d_m, dtype=float) - right_edge_d_m) / SUB_LANE_WIDTH_M).astype(int)


def sub_lane_offset_m(index: int | np.ndarray, right_edge_d_m: float = -1.75) -> np.ndarray:
    """Lateral offset of the middle of sub-lane ``index`` [m].

    Parameters
    ----------
    index
        Sub-lane indices, 0 at the right road edge.
    right_edge_d_m
        Lateral offset of the road's right edge [m].
    """
    return right_edge_d_m + (np.asarray(index, dtype=float) + 0.5) * SUB_LANE_WIDTH_M


@dataclass(frozen=True)
class EgoFrameEnvelope:
    """The lateral edges of an envelope as ego-frame polylines, and its speed bounds."""

    lower_x_m: np.ndarray
    """Forward coordinate of the right-edge points, shape (K,) [m]."""
    lower_y_m: np.ndarray
    """Leftward coordinate of the right-edge points, shape (K,) [m]."""
    upper_x_m: np.ndarray
    """Forward coordinate of the left-edge points, shape (K,) [m]."""
    upper_y_m: np.ndarray
    """Leftward coordinate of the left-edge points, shape (K,) [m]."""
    speed_lower_mps: np.ndarray
    """Lowest admissible speed at each knot, shape (K,) [m/s]."""
    speed_upper_mps: np.ndarray
    """Highest admissible speed at each knot, shape (K,) [m/s]."""


def envelope_in_ego_frame(envelope: Envelope, ego_s_m: float, ego_d_m: float,
                          ego_heading_rad: float = 0.0) -> EgoFrameEnvelope:
    """The envelope's edges in the ego frame (see the module docstring).

    Parameters
    ----------
    envelope
        A road-frame envelope.
    ego_s_m, ego_d_m
        Ego position in the road frame [m].
    ego_heading_rad
        Ego heading relative to the road [rad], in [-pi, pi].

    Returns
    -------
    EgoFrameEnvelope
        Edge points; where an edge is unbounded (infinite) its points are NaN, so plots leave
        a gap there.
    """
    s0 = require_finite("ego_s_m", ego_s_m)
    d0 = require_finite("ego_d_m", ego_d_m)
    heading = require_range("ego_heading_rad", ego_heading_rad, -np.pi, np.pi, low_inclusive=True)
    cos, sin = np.cos(heading), np.sin(heading)
    ds = envelope.s_m - s0

    def rotate(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dd = np.where(np.isfinite(d), d - d0, np.nan)
        return cos * ds + sin * dd, -sin * ds + cos * dd

    lower_x, lower_y = rotate(envelope.lateral_lower_m)
    upper_x, upper_y = rotate(envelope.lateral_upper_m)
    return EgoFrameEnvelope(lower_x, lower_y, upper_x, upper_y, envelope.speed_lower_mps.copy(),
                            envelope.speed_upper_mps.copy())
