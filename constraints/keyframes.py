"""Key-frame extraction by iterative cubic-spline fitting (keyframe-based LfD, Akgun et al. 2012).

A demonstration is a sequence of samples ``values[i]`` (lateral offset [m] and speed [m/s]) at
increasing positions ``y[i]`` along the road [m]. Key-frames are the subset of samples whose
natural cubic spline reproduces every sample within a tolerance:

1. start with the first and the last sample as knots;
2. fit a natural cubic spline through the knots, evaluate it at every sample;
3. scale each dimension's error by its tolerance (``lateral_tolerance_m``,
   ``speed_tolerance_mps``), so one metre of lateral error and one m/s of speed error are
   compared in units of "tolerances"; the scaled error of a sample is the largest over
   dimensions;
4. if the largest scaled error exceeds 1, add that sample as a knot and repeat from 2.

Optionally (``prune``), knots that the fit does not need are then removed again, one at a
time, as long as every sample stays within tolerance. Greedy insertion can pick a knot that
later insertions make redundant; pruning removes those so a curve that is itself a natural
cubic spline is described by exactly its own knots.

Natural end conditions (zero second derivative) are used because they keep a spline through
two knots a straight line and do not overshoot at the ends of a demonstration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from preempt_base import InvalidInputError
from preempt_base.validation import require_finite_array, require_range

__all__ = ["KeyframeSettings", "extract_keyframes"]


@dataclass(frozen=True)
class KeyframeSettings:
    """Tolerances of the key-frame extraction."""

    lateral_tolerance_m: float = 0.05
    """Largest lateral error a key-frame spline may leave at any sample [m]."""
    speed_tolerance_mps: float = 0.15
    """Largest speed error a key-frame spline may leave at any sample [m/s]."""
    max_keyframes: int = 40
    """Upper limit on the number of key-frames per demonstration (insertion stops there)."""
    prune: bool = True
    """Remove knots the fit does not need after the insertion phase."""

    def __post_init__(self) -> None:
        require_range("lateral_tolerance_m", self.lateral_tolerance_m, 0.0, 10.0, unit="m")
        require_range("speed_tolerance_mps", self.speed_tolerance_mps, 0.0, 10.0, unit="m/s")
        if not isinstance(self.max_keyframes, int) or self.max_keyframes < 2:
            raise InvalidInputError(f"max_keyframes must be an integer >= 2, got {self.max_keyframes!r}")

    @property
    def tolerances(self) -> np.ndarray:
        """Per-dimension tolerances (lateral [m], speed [m/s]) used to scale the errors."""
        return np.array([self.lateral_tolerance_m, self.speed_tolerance_mps])


def _scaled_error(y: np.ndarray, values: np.ndarray, knots: np.ndarray, tolerances: np.ndarray) -> np.ndarray:
    """Largest per-dimension error of the knot spline at every sample, in tolerances."""
    spline = CubicSpline(y[knots], values[knots], axis=0, bc_type="natural")
    return np.max(np.abs(spline(y) - values) / tolerances, axis=1)


def extract_keyframes(
    y_m: np.ndarray, values: np.ndarray, settings: KeyframeSettings | None = None
) -> np.ndarray:
    """Indices of the key-frames of one demonstration.

    Parameters
    ----------
    y_m
        Sample positions along the road, strictly increasing, shape (N,) [m].
    values
        Sample values, shape (N, 2): lateral offset [m] and speed [m/s]; each column's error
        is divided by its tolerance (``settings.tolerances``).
    settings
        Tolerances; defaults to :class:`KeyframeSettings()`.

    Returns
    -------
    numpy.ndarray
        Sorted sample indices, always including ``0`` and ``N - 1``.
    """
    settings = settings or KeyframeSettings()
    values = require_finite_array("values", values)
    if values.ndim != 2 or values.shape[1] != 2:
        raise InvalidInputError(
            f"values must have shape (N, 2) (lateral [m], speed [m/s]), got {values.shape}"
        )
    return _extract_keyframes_scaled(y_m, values, settings.tolerances, settings.max_keyframes,
                                    settings.prune)


def _extract_keyframes_scaled(
    y_m: np.ndarray, values: np.ndarray, tolerances: np.ndarray, max_keyframes: int = 40,
    prune: bool = True,
) -> np.ndarray:
    """:func:`extract_keyframes` for any number of columns, one tolerance per column."""
    y = require_finite_array("y_m", y_m).reshape(-1)
    values = require_finite_array("values", values)
    if values.ndim == 1:
        values = values[:, None]
    tolerances = np.asarray(tolerances, dtype=float).reshape(-1)
    if values.shape[0] != y.size:
        raise InvalidInputError(f"values has {values.shape[0]} samples, y_m has {y.size}")
    if tolerances.size != values.shape[1] or (tolerances <= 0).any():
        raise InvalidInputError(
            f"tolerances must hold {values.shape[1]} positive numbers, got {tolerances.tolist()}"
        )
    if y.size < 2:
        raise InvalidInputError(f"a demonstration needs at least 2 samples, got {y.size}")
    if (np.diff(y) <= 0).any():
        raise InvalidInputError("y_m must be strictly increasing (drop samples where the car stood still)")
    knots = [0, y.size - 1]
    while len(knots) < max_keyframes:
        error = _scaled_error(y, values, np.asarray(knots), tolerances)
        worst = int(np.argmax(error))
        if error[worst] <= 1.0:
            break
        knots = sorted([*knots, worst])
    if prune:
        knots = _prune(y, values, knots, tolerances)
    return np.asarray(knots, dtype=int)


def _prune(y: np.ndarray, values: np.ndarray, knots: list[int], tolerances: np.ndarray) -> list[int]:
    """One left-to-right pass dropping each interior knot whose removal keeps every sample in tolerance.

    A single pass costs one spline fit per knot (a full best-first search costs one per knot
    pair) and already removes knots that later insertions made redundant.
    """
    limit = max(1.0, float(_scaled_error(y, values, np.asarray(knots), tolerances).max()))
    kept = list(knots)
    position = 1
    while position < len(kept) - 1:
        trial = np.asarray(kept[:position] + kept[position + 1:])
        if float(_scaled_error(y, values, trial, tolerances).max()) <= limit:
            del kept[position]
        else:
            position += 1
    return kept
