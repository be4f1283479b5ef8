"""The paper's hazard-centric frame (ROS convention) and its inverse.

Origin at the hazard's centre, ``+y`` forward along the road, ``+x`` to the left:
``y = s - s_hazard`` and ``x = d - d_hazard``; negative ``y`` lies before the hazard.
"""

from __future__ import annotations

import numpy as np

from scenarios.objects import Hazard

__all__ = ["from_hazard_frame", "to_hazard_frame"]


def to_hazard_frame(
    s_m: float | np.ndarray, d_m: float | np.ndarray, hazard: Hazard
) -> tuple[np.ndarray, np.ndarray]:
    """Road-frame ``(s, d)`` [m] to hazard-frame ``(x_left_m, y_forward_m)`` [m].

    Parameters
    ----------
    s_m
        Arc length along the road [m].
    d_m
        Lateral offset [m], positive left.
    hazard
        The hazard whose frame it is.
    """
    s = np.asarray(s_m, dtype=float)
    d = np.asarray(d_m, dtype=float)
    return d - hazard.d_m, s - hazard.s_m


def from_hazard_frame(
    x_left_m: float | np.ndarray, y_forward_m: float | np.ndarray, hazard: Hazard
) -> tuple[np.ndarray, np.ndarray]:
    """Hazard-frame ``(x_left_m, y_forward_m)`` [m] back to road-frame ``(s, d)`` [m].

    Parameters
    ----------
    x_left_m
        Hazard-frame lateral position ``d - d_hazard`` [m], positive left.
    y_forward_m
        Hazard-frame position ``s - s_hazard`` [m], negative before the hazard.
    hazard
        The hazard whose frame it is.
    """
    x = np.asarray(x_left_m, dtype=float)
    y = np.asarray(y_forward_m, dtype=float)
    return y + hazard.s_m, x + hazard.d_m
