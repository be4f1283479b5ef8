"""The ``Envelope``: lateral and speed bounds sampled along the road.

An envelope is what every constraint generator returns and what the low level obeys. It is a
set of knots ``s_m`` along the road frame's arc length, and at each knot

* ``lateral_lower_m`` / ``lateral_upper_m``: the corridor that the vehicle's **body**
  (its whole footprint, not its reference point) must stay inside, as lateral offsets ``d``
  in the road frame (positive to the left) [m];
* ``speed_lower_mps`` / ``speed_upper_mps``: the admissible speed band [m/s].

Between knots the bounds are linear; outside the knots they are held constant. A generator
that does not restrict a quantity uses infinite bounds there.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from common import InvalidInputError

__all__ = ["Envelope", "EnvelopeFlag"]


class EnvelopeFlag:
    """Names of the flags an envelope can carry (plain strings, so users may add their own)."""

    OUT_OF_DISTRIBUTION = "out-of-distribution"
    """A learned model was used for a hazard unlike any it was trained on."""
    REPAIRED = "repaired"
    """Crossed bounds (lower > upper) were repaired to the narrowest safe corridor."""
    OVERLAP_LIMIT = "overlap-limit"
    """Hazards overlap more than the multi-hazard rule handles (the paper's stated limit)."""
    NARROWER_THAN_CAR = "narrower-than-car"
    """Somewhere the lateral corridor is narrower than the car that has to fit in it (e.g. a
    learned swerve clipped by the road's edge): the low level can only meet it with slack."""


@dataclass(frozen=True)
class Envelope:
    """Lateral and speed bounds at knots along the road (see the module docstring)."""

    s_m: np.ndarray
    """Knot positions along the road, strictly increasing, shape (K,) [m]."""
    lateral_lower_m: np.ndarray
    """Right edge of the corridor for the vehicle body at each knot, shape (K,) [m]."""
    lateral_upper_m: np.ndarray
    """Left edge of the corridor for the vehicle body at each knot, shape (K,) [m]."""
    speed_lower_mps: np.ndarray
    """Lowest admissible speed at each knot, shape (K,) [m/s]."""
    speed_upper_mps: np.ndarray
    """Highest admissible speed at each knot, shape (K,) [m/s]."""
    source: str = "unnamed"
    """Which generator (or combination) made it."""
    flags: frozenset[str] = field(default_factory=frozenset)
    """Diagnostics such as :attr:`EnvelopeFlag.REPAIRED`."""

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("s_m", "lateral_lower_m", "lateral_upper_m", "speed_lower_mps",
                     "speed_upper_mps"):
            value = np.array(getattr(self, name), dtype=float, copy=True).reshape(-1)
            value.setflags(write=False)
            arrays[name] = value
            object.__setattr__(self, name, value)
        k = arrays["s_m"].size
        if k == 0:
            raise InvalidInputError("an envelope needs at least one knot (s_m is empty)")
        for name, value in arrays.items():
            if value.size != k:
                raise InvalidInputError(f"{name} has {value.size} knots, s_m has {k}")
            if np.isnan(value).any():
                raise InvalidInputError(
                    f"{name} contains NaN at knots {np.flatnonzero(np.isnan(value))[:5].tolist()}"
                )
        if not np.isfinite(arrays["s_m"]).all() or (np.diff(arrays["s_m"]) <= 0).any():
            raise InvalidInputError("s_m must be finite and strictly increasing")
        object.__setattr__(self, "flags", frozenset(self.flags))

    # Queries -------------------------------------------------------------------------------
    @property
    def n_knots(self) -> int:
        """Number of knots."""
        return int(self.s_m.size)

    def crossed(self) -> np.ndarray:
        """Boolean mask of knots where a lower bound exceeds its upper bound."""
        return (self.lateral_lower_m > self.lateral_upper_m) | (
            self.speed_lower_mps > self.speed_upper_mps
        )

    def is_valid(self) -> bool:
        """True when no bound is crossed anywhere."""
        return not bool(self.crossed().any())

    @property
    def stacked_bounds(self) -> np.ndarray:
        """The four bounds stacked, shape (4, K).

        Lateral lower, lateral upper, speed lower, speed upper (read-only).
        """
        return self._lookup()[0]

    def bounds_at(self, s_m: float | np.ndarray) -> np.ndarray:
        """All four bounds at positions ``s_m`` at once, shape (4, len(s_m)).

        Linear between knots, constant beyond the first and last knot; a position between two
        knots takes an infinite bound if either knot has one (infinite bounds stay infinite).
        One index search serves all four bounds; the per-envelope tables are built on first use.
        """
        values, finite, slope, infinite_rows = self._lookup()
        knots = self.s_m
        s = np.atleast_1d(np.asarray(s_m, dtype=float))
        if knots.size == 1:
            return np.repeat(values, s.size, axis=1)
        idx = np.clip(np.searchsorted(knots, s, side="right") - 1, 0, knots.size - 2)
        t = np.clip((s - knots[idx]) / (knots[idx + 1] - knots[idx]), 0.0, 1.0)
        out = finite[:, idx] + t * slope[:, idx]
        for row in infinite_rows:
            left, right = values[row, idx], values[row, idx + 1]
            for sign in (np.inf, -np.inf):
                out[row] = np.where(((left == sign) & (t < 1.0)) | ((right == sign) & (t > 0.0)),
                                    sign, out[row])
        return out

    def at(self, s_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Bounds at positions ``s_m``: (lateral lower, lateral upper, speed lower, speed upper).

        The rows of :meth:`bounds_at`.
        """
        out = self.bounds_at(s_m)
        return out[0], out[1], out[2], out[3]

    def _lookup(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
        """(stacked values, values with infinities as 0, per-segment slopes, rows with an infinity)."""
        cached = self.__dict__.get("_lookup_tables")
        if cached is None:
            values = np.vstack([self.lateral_lower_m, self.lateral_upper_m, self.speed_lower_mps,
                                self.speed_upper_mps])
            values.setflags(write=False)
            finite = np.where(np.isfinite(values), values, 0.0)
            slope = np.diff(finite, axis=1) if values.shape[1] > 1 else np.zeros((4, 1))
            rows = tuple(int(i) for i in np.flatnonzero(~np.isfinite(values).all(axis=1)))
            cached = (values, finite, slope, rows)
            # A cache, not state: the dataclass is frozen and its arrays read-only.
            object.__setattr__(self, "_lookup_tables", cached)
        return cached

    def resample(self, s_m: np.ndarray) -> Envelope:
        """The same envelope evaluated on new knots."""
        lo, hi, vlo, vhi = self.at(s_m)
        return replace(self, s_m=np.asarray(s_m, float), lateral_lower_m=lo, lateral_upper_m=hi,
                       speed_lower_mps=vlo, speed_upper_mps=vhi)

    def intersect(self, other: Envelope, source: str | None = None) -> Envelope:
        """Pointwise intersection on the union of both knot sets (may be crossed)."""
        s = np.union1d(self.s_m, other.s_m)
        a, b = self.at(s), other.at(s)
        return Envelope(
            s_m=s,
            lateral_lower_m=np.maximum(a[0], b[0]),
            lateral_upper_m=np.minimum(a[1], b[1]),
            speed_lower_mps=np.maximum(a[2], b[2]),
            speed_upper_mps=np.minimum(a[3], b[3]),
            source=source or f"{self.source}&{other.source}",
            flags=self.flags | other.flags,
        )

    def with_flags(self, *flags: str) -> Envelope:
        """A copy with extra flags."""
        return replace(self, flags=self.flags | set(flags))

    @classmethod
    def unbounded(cls, s_start_m: float, s_end_m: float, source: str = "unbounded") -> Envelope:
        """An envelope that restricts nothing between two positions."""
        inf = np.inf
        return cls(s_m=np.array([s_start_m, s_end_m]), lateral_lower_m=np.array([-inf, -inf]),
                   lateral_upper_m=np.array([inf, inf]), speed_lower_mps=np.zeros(2),
                   speed_upper_mps=np.array([inf, inf]), source=source)
