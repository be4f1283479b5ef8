"""Strict JSON for every file and summary the project writes: an undefined figure is ``null``.

Python's ``json`` writes ``NaN`` and ``Infinity`` by default, which are not JSON (RFC 8259):
``jq``, JavaScript's ``JSON.parse`` and most other readers reject the whole document. The
project's figures use NaN for "not defined" (no pedestrian, no planner cycle) and inf for
"never" (no time to collision), so every writer goes through :func:`to_json`, which turns each
non-finite float into ``null`` and then lets ``json.dumps(..., allow_nan=False)`` guarantee that
nothing non-finite is left.

Only the standard library is imported, so the command line's help stays fast.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping
from typing import TypeAlias

__all__ = ["JsonObject", "JsonValue", "finite_or_null", "to_json"]

# A string alias because it refers to itself: typing evaluates it lazily, mypy reads it as the
# recursive type it is.
JsonValue: TypeAlias = "bool | int | float | str | list[JsonValue] | dict[str, JsonValue] | None"
"""A value of a parsed or to-be-written JSON document (``json.loads``'s result types)."""

JsonObject: TypeAlias = "dict[str, JsonValue]"
"""A JSON object: the top level of every document the project writes or reads."""

def finite_or_null(data: object) -> object:
    """``data`` with every non-finite float (NaN, +-inf) replaced by None, recursively.

    Mappings (keys as strings), lists and tuples are walked; NumPy arrays and scalars become
    lists and Python numbers first (``tolist``), dataclasses their ``asdict``. Anything else is
    returned as it is (``json.dumps`` then decides, e.g. with its ``default``).
    """
    if isinstance(data, bool) or data is None or isinstance(data, int | str):
        return data
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, Mapping):
        return {str(k): finite_or_null(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [finite_or_null(v) for v in data]
    tolist = getattr(data, "tolist", None)
    if callable(tolist):  # NumPy arrays and scalars, without importing NumPy here
        return finite_or_null(tolist())
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        return finite_or_null(dataclasses.asdict(data))
    return data


def to_json(data: object, *, indent: int | None = None, sort_keys: bool = False,
            default: Callable[[object], object] | None = None) -> str:
    """Strict JSON text of ``data``: non-finite floats written as ``null`` (module docstring).

    Parameters
    ----------
    data
        Mappings, sequences, numbers, strings, booleans, None, NumPy values or dataclasses.
    indent, sort_keys
        As for ``json.dumps``.
    default
        Called for an object ``json`` cannot write (as ``json.dumps``'s ``default``); what it
        returns is made strict as well.

    Raises
    ------
    TypeError
        An object JSON cannot write and ``default`` does not convert.
    """
    hook = None if default is None else (lambda value: finite_or_null(default(value)))
    return json.dumps(finite_or_null(data), indent=indent, sort_keys=sort_keys, default=hook,
                      allow_nan=False)
