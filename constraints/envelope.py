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

import math
from dataclasses import dataclass, field, replace

import numpy as np

from preempt_base import InvalidInputError

__all__ = ["Envelope", "EnvelopeFlag"]

_FIELDS = ("s_m", "lateral_lower_m", "lateral_upper_m", "speed_lower_mps", "speed_upper_mps")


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
    _data: np.ndarray = field(init=False, repr=False, compare=False)
    """The five arrays above as the rows of one read-only (5, K) array (they are its views)."""
    _finite: bool = field(init=False, repr=False, compare=False)
    """True when no bound is infinite (the look-up then needs no rule for infinities)."""

    def __post_init__(self) -> None:
        # One (5, K) array holds all five fields (each a read-only row view): one conversion and
        # one NaN scan per envelope, which generators and the aggregator build every cycle.
        try:
            data = np.array([getattr(self, name) for name in _FIELDS], dtype=float)
        except (ValueError, TypeError):
            data = None  # ragged or not numeric: the field-by-field check below says which
        if data is None or data.ndim != 2:
            data = self._stack_checked()
        self._adopt(data, self._check(data))
        object.__setattr__(self, "flags", frozenset(self.flags))

    @classmethod
    def _check(cls, data: np.ndarray, knots_checked: bool = False) -> bool:
        """Check a (5, K) float array of the fields; True when no value in it is infinite.

        Raises :class:`InvalidInputError` for no knots, a NaN, or knots that are not finite and
        strictly increasing. One scan answers the usual case (an aggregate is finite
        everywhere); only an array with infinities needs the NaN scan and the knots' own check.
        ``knots_checked`` says that the caller knows its knots to be finite and strictly
        increasing: then only the bounds are scanned.
        """
        if data.shape[1] == 0:
            raise InvalidInputError("an envelope needs at least one knot (s_m is empty)")
        s = data[0]
        scanned = data[1:] if knots_checked else data
        finite = bool(np.isfinite(scanned).all())
        if not finite and np.isnan(scanned).any():
            cls._raise_for_nan(data)
        if knots_checked:
            return finite
        if (not finite and not np.isfinite(s).all()) or (s[1:] <= s[:-1]).any():
            raise InvalidInputError("s_m must be finite and strictly increasing")
        return finite

    def _adopt(self, data: np.ndarray, finite: bool) -> None:
        """Make the checked (5, K) ``data`` read-only and the five fields its rows."""
        data.setflags(write=False)
        # Straight into the instance dict, which is what object.__setattr__ does for these
        # plain fields of a frozen dataclass, without a call per field.
        fields = self.__dict__
        for index, name in enumerate(_FIELDS):
            fields[name] = data[index]
        fields["_data"], fields["_finite"] = data, finite

    def _stack_checked(self) -> np.ndarray:
        """The five fields as one (5, K) array, or the error naming the field that does not fit."""
        arrays = [np.array(getattr(self, name), dtype=float).reshape(-1) for name in _FIELDS]
        k = arrays[0].size
        if k == 0:
            raise InvalidInputError("an envelope needs at least one knot (s_m is empty)")
        for name, value in zip(_FIELDS, arrays, strict=True):
            if value.size != k:
                raise InvalidInputError(f"{name} has {value.size} knots, s_m has {k}")
        return np.vstack(arrays)

    @staticmethod
    def _raise_for_nan(data: np.ndarray) -> None:
        for name, value in zip(_FIELDS, data, strict=True):
            bad = np.flatnonzero(np.isnan(value))
            if bad.size:
                raise InvalidInputError(f"{name} contains NaN at knots {bad[:5].tolist()}")

    # Queries -------------------------------------------------------------------------------
    @property
    def n_knots(self) -> int:
        """Number of knots."""
        return int(self.s_m.size)

    @property
    def finite(self) -> bool:
        """True when no bound is infinite anywhere (known since the envelope was built)."""
        return self._finite

    def crossed(self) -> np.ndarray:
        """Boolean mask of knots where a lower bound exceeds its upper bound."""
        return (self.lateral_lower_m > self.lateral_upper_m) | (
            self.speed_lower_mps > self.speed_upper_mps
        )

    def is_valid(self) -> bool:
        """True when no bound is crossed anywhere.

        Worked out once per envelope (its bounds are read-only): the aggregator asks for it of
        every aggregate, and the controller again of the same envelope in the same cycle.
        """
        valid = self.__dict__.get("_valid")
        if valid is None:
            # crossed()'s rule in one comparison: the lower bounds (rows 1 and 3 of the data)
            # against the upper ones (rows 2 and 4).
            data = self._data
            valid = self.__dict__["_valid"] = not bool((data[1::2] > data[2::2]).any())
        return valid

    @property
    def stacked_bounds(self) -> np.ndarray:
        """The four bounds stacked, shape (4, K).

        Lateral lower, lateral upper, speed lower, speed upper (read-only).
        """
        return self._data[1:]

    def bounds_at(self, s_m: float | np.ndarray) -> np.ndarray:
        """All four bounds at positions ``s_m`` at once, shape (4, len(s_m)).

        Linear between knots, constant beyond the first and last knot; a position between two
        knots takes an infinite bound if either knot has one (infinite bounds stay infinite; a
        segment between ``-inf`` and ``+inf`` takes ``-inf``). A NaN position gives NaN bounds.

        Parameters
        ----------
        s_m
            Positions along the road [m], a number or an array.
        """
        return self._rows_at(1, 5, s_m)

    def lateral_at(self, s_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The corridor (lateral lower, lateral upper) at positions ``s_m``, as :meth:`bounds_at`.

        Parameters
        ----------
        s_m
            Positions along the road [m], a number or an array.
        """
        out = self._rows_at(1, 3, s_m)
        return out[0], out[1]

    def centre_at(self, s_m: float | np.ndarray, unbounded_m: float = math.nan) -> np.ndarray:
        """The corridor's centre line at positions ``s_m``, where both of its sides are bounded.

        Parameters
        ----------
        s_m
            Positions along the road [m], a number or an array of any shape (read flat).
        unbounded_m
            The value at a position where either side of the corridor is infinite [m]; NaN
            unless given (a planner gives its preferred lateral offset there).

        Returns
        -------
        numpy.ndarray
            Shape (n,) for n positions: ``(lower + upper) / 2`` of :meth:`lateral_at` where the
            corridor's width is finite, ``unbounded_m`` elsewhere [m]. A crossed corridor
            (lower > upper) still has its midpoint as centre.
        """
        lower, upper = self.lateral_at(s_m)
        # where= keeps the infinities out of the sum (no warning, no NaN to clean up).
        bounded = np.isfinite(lower) & np.isfinite(upper)
        centre = np.full(lower.shape, float(unbounded_m))
        np.add(lower, upper, out=centre, where=bounded)
        np.multiply(centre, 0.5, out=centre, where=bounded)
        return centre

    def at(self, s_m: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Bounds at positions ``s_m``: (lateral lower, lateral upper, speed lower, speed upper).

        The rows of :meth:`bounds_at`.

        Parameters
        ----------
        s_m
            Positions along the road [m], a number or an array.
        """
        out = self.bounds_at(s_m)
        return out[0], out[1], out[2], out[3]

    def constant_bounds(self) -> np.ndarray | None:
        """The four bounds as a (4, 1) column when they are the same at every knot, else None.

        Road edges and speed limits are such envelopes; the aggregator then needs no look-up.
        """
        cached = self.__dict__.get("_constant_column", False)
        if cached is False:
            values = self._data[1:]
            cached = values[:, :1] if (values[:, 1:] == values[:, :-1]).all() else None
            # A cache, not state: the dataclass is frozen and its arrays read-only.
            object.__setattr__(self, "_constant_column", cached)
        return cached

    def _rows_at(self, first: int, stop: int, s_m: float | np.ndarray) -> np.ndarray:
        """Rows ``first..stop-1`` of :attr:`_data` (bounds at the knots) at ``s_m``, shape (rows, n).

        One ``np.interp`` per row. For a segment with one infinite end it returns that end's
        infinity inside the segment and a finite knot's own value on the knot (NumPy takes a
        knot's value on the knot, and when the slope from one end gives NaN it interpolates from
        the other end, and from equal infinite ends it keeps their value), which is the rule of
        :meth:`bounds_at`; only a segment between ``-inf`` and ``+inf`` gives NaN, set to
        ``-inf`` afterwards. NumPy's own tests hold its interpolation to both (the cases with
        one infinite end, and NaN between opposite ones), and ``tests/test_envelope_type.py``
        checks the look-up against a plain-Python reference with infinities of both signs.
        Measured on a learned envelope (51 knots, ten infinite), the corridor at 51 positions:
        11 us, against 50 us for one search over the knots' indices followed by the rule for
        infinities in NumPy (about twenty array calls). A scalar position takes the same path,
        so that both give the same bits.
        """
        knots = self._data[0]
        s = np.asarray(s_m, dtype=float).reshape(-1)
        out = np.empty((stop - first, s.size))
        for index in range(first, stop):
            out[index - first] = np.interp(s, knots, self._data[index])
        if not self._finite:
            # NaN at a position that is not NaN: strictly inside a -inf/+inf segment.
            inside = np.isnan(out)
            if inside.any():
                inside &= ~np.isnan(s)
                out[inside] = -np.inf
        return out

    def resample(self, s_m: np.ndarray) -> Envelope:
        """The same envelope evaluated on new knots.

        Parameters
        ----------
        s_m
            The new knots, finite and strictly increasing [m].
        """
        lo, hi, vlo, vhi = self.at(s_m)
        return replace(self, s_m=np.asarray(s_m, float), lateral_lower_m=lo, lateral_upper_m=hi,
                       speed_lower_mps=vlo, speed_upper_mps=vhi)

    def intersect(self, other: Envelope, source: str | None = None) -> Envelope:
        """Pointwise intersection on the union of both knot sets (may be crossed).

        Parameters
        ----------
        other
            The envelope to intersect with.
        source
            Source of the result; both sources joined by ``&`` when None.
        """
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
        """A copy with extra flags.

        Parameters
        ----------
        *flags
            Flag names to add (:class:`EnvelopeFlag` or your own).
        """
        return replace(self, flags=self.flags | set(flags))

    @classmethod
    def _from_checked(cls, data: np.ndarray, source: str, flags: frozenset[str],
                      finite: bool | None = None, valid: bool | None = None) -> Envelope:
        """An envelope of a (5, K) float array that its maker has already checked.

        For the per-cycle path only: the caller guarantees what ``__post_init__`` would check
        (K >= 1, knots finite and strictly increasing, no NaN), and this skips the checks and
        the copy into one array (about 9 us of the 12 an envelope of two knots costs).
        ``finite`` is whether no value is infinite, and ``valid`` whether no bound is crossed
        (:meth:`is_valid`), when the caller knows it.
        """
        envelope = object.__new__(cls)
        envelope.__dict__["source"], envelope.__dict__["flags"] = source, flags
        envelope._adopt(data, bool(np.isfinite(data).all()) if finite is None else finite)
        if valid is not None:
            envelope.__dict__["_valid"] = valid
        return envelope

    @classmethod
    def _from_rows(cls, s_m: np.ndarray, bounds: np.ndarray, source: str,
                   flags: frozenset[str] = frozenset(), knots_checked: bool = False) -> Envelope:
        """An envelope of knots ``s_m`` (K,) and ``bounds`` (4, K) that a generator computed.

        For the per-cycle path: the caller guarantees float arrays of these shapes; this makes
        the constructor's own checks (:meth:`_check`, with its messages) on the one array,
        without the dataclass machinery around them. ``knots_checked`` says that the caller
        knows its knots to be finite and strictly increasing (sorted, each once, out of finite
        numbers): then only the bounds are scanned for NaN.
        """
        data = np.empty((5, s_m.size))
        data[0], data[1:] = s_m, bounds
        return cls._from_checked(data, source, flags, cls._check(data, knots_checked))

    @classmethod
    def constant(cls, s_start_m: float, s_end_m: float, lateral_lower_m: float, lateral_upper_m: float,
                 speed_lower_mps: float = 0.0, speed_upper_mps: float = np.inf,
                 source: str = "constant") -> Envelope:
        """The same bounds everywhere between two positions (two knots).

        Parameters
        ----------
        s_start_m
            First knot [m].
        s_end_m
            Last knot [m], after ``s_start_m``.
        lateral_lower_m
            Right edge of the corridor [m].
        lateral_upper_m
            Left edge of the corridor [m].
        speed_lower_mps
            Lowest speed [m/s].
        speed_upper_mps
            Highest speed [m/s].
        source
            Which generator made it.
        """
        # Six numbers are checked as floats; anything wrong goes through the full check, which
        # says what (generators build two or three of these every cycle).
        bounds: tuple[float, ...]
        try:
            start, end = float(s_start_m), float(s_end_m)
            bounds = (float(lateral_lower_m), float(lateral_upper_m), float(speed_lower_mps),
                      float(speed_upper_mps))
        except (TypeError, ValueError):
            start = end = math.nan
            bounds = (math.nan,) * 4
        if math.isfinite(start) and math.isfinite(end) and start < end:
            lower, upper, speed_lower, speed_upper = bounds
            finite = (math.isfinite(lower) and math.isfinite(upper) and math.isfinite(speed_lower)
                      and math.isfinite(speed_upper))
            if finite or not (math.isnan(lower) or math.isnan(upper) or math.isnan(speed_lower)
                              or math.isnan(speed_upper)):
                # One array from nested lists (one NumPy call, where filling an empty one by
                # column took four; these are built two or three times a cycle).
                data = np.array([[start, end], [lower, lower], [upper, upper],
                                 [speed_lower, speed_lower], [speed_upper, speed_upper]])
                envelope = cls._from_checked(data, source, frozenset(), finite)
                # Its bounds are one column by construction: the aggregator asks for it every cycle.
                envelope.__dict__["_constant_column"] = data[1:, :1]
                return envelope
        data = np.array([[s_start_m, s_end_m], [lateral_lower_m] * 2, [lateral_upper_m] * 2,
                         [speed_lower_mps] * 2, [speed_upper_mps] * 2], dtype=float)
        return cls(data[0], data[1], data[2], data[3], data[4], source=source)

    @classmethod
    def unbounded(cls, s_start_m: float, s_end_m: float, source: str = "unbounded") -> Envelope:
        """An envelope that restricts nothing between two positions.

        Parameters
        ----------
        s_start_m
            First knot [m].
        s_end_m
            Last knot [m].
        source
            Which generator made it.
        """
        inf = np.inf
        return cls(s_m=np.array([s_start_m, s_end_m]), lateral_lower_m=np.array([-inf, -inf]),
                   lateral_upper_m=np.array([inf, inf]), speed_lower_mps=np.zeros(2),
                   speed_upper_mps=np.array([inf, inf]), source=source)
