"""Small validation helpers that raise :class:`InvalidInputError` with a helpful message."""

from __future__ import annotations

import math

import numpy as np

from preempt_base.errors import InvalidInputError


def require_finite(name: str, value: float) -> float:
    """Return ``value`` as float if it is a finite number, else raise naming ``name``.

    A string is not a number here even when it reads as one (``"0.5"`` in a file is a typing
    mistake to report, not to guess at).

    Parameters
    ----------
    name
        The field's name, used in the error message.
    value
        The value to check.
    """
    if isinstance(value, str | bytes):
        raise InvalidInputError(f"{name} must be a number, got the string {value!r}")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number, got {type(value).__name__} {value!r}") from None
    if not math.isfinite(value):
        raise InvalidInputError(f"{name} must be a finite number, got {value!r}")
    return value


def require_range(
    name: str,
    value: float,
    low: float | None = None,
    high: float | None = None,
    *,
    low_inclusive: bool = False,
    high_inclusive: bool = True,
    unit: str = "",
) -> float:
    """Return ``value`` if it lies in the interval, else raise naming the field and the range.

    Parameters
    ----------
    name
        The field's name, used in the error message.
    value
        The number to check.
    low
        Lower end of the interval; unbounded below when None.
    high
        Upper end of the interval; unbounded above when None.
    low_inclusive
        Whether ``value == low`` is allowed.
    high_inclusive
        Whether ``value == high`` is allowed.
    unit
        Unit written after the numbers in the message (``"m"``, ``"s"`` ...).
    """
    value = require_finite(name, value)
    too_low = low is not None and (value < low if low_inclusive else value <= low)
    too_high = high is not None and (value > high if high_inclusive else value >= high)
    if too_low or too_high:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        interval = f"{'[' if low_inclusive else '('}{lo}, {hi}{']' if high_inclusive else ')'}"
        suffix = f" {unit}" if unit else ""
        raise InvalidInputError(f"{name} must lie in {interval}{suffix}, got {value:g}{suffix}")
    return value


def require_finite_array(name: str, value: object, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float array, checking its shape and that every entry is finite.

    Parameters
    ----------
    name
        The field's name, used in the error message.
    value
        Anything NumPy turns into a float array.
    shape
        The required shape; any shape when None.
    """
    array = np.asarray(value, dtype=float)
    if shape is not None and array.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():  # the method, not np.all: 1 us less a call
        bad = np.flatnonzero(~np.isfinite(array.ravel()))
        raise InvalidInputError(
            f"{name} must be finite; entries {bad.tolist()[:5]} are NaN or infinite"
        )
    return array
