"""Reading the project's TOML and JSON files with errors that name the file.

Scenario files, population configs, bag indexes, dataset manifests, model files, calibration
files and road networks are all read the same way; this is the one place that does it, on the
limits of :mod:`preempt_base.file_limits` (size before reading; depth, value count, string and
integer sizes of what was parsed).
"""

from __future__ import annotations

import functools
import json
import os
import tomllib
from pathlib import Path
from typing import Any, Literal, overload

from preempt_base import PlannerError, ScenarioFileError
from preempt_base.file_limits import (
    FILE_LIMITS,
    FileLimits,
    check_document,
    json_integer,
    limit_error,
    long_integer_in_text,
    read_limited_bytes,
)

__all__ = ["read_document"]


def _parse(fmt: str, text: str, limits: FileLimits) -> Any:
    if fmt == "json":
        # Long integers become markers (check_document names their field) instead of the
        # ValueError Python's conversion limit raises mid-parse, which names nothing.
        return json.loads(text, parse_int=functools.partial(json_integer, limits=limits))
    return tomllib.loads(text)


@overload
def read_document(path: str | os.PathLike, what: str, error: type[PlannerError] = ...,
                  *, fmt: Literal["toml"], limits: FileLimits = ...) -> dict[str, object]: ...
@overload
def read_document(path: str | os.PathLike, what: str, error: type[PlannerError] = ...,
                  fmt: str | None = None, limits: FileLimits = ...) -> object: ...
def read_document(
    path: str | os.PathLike,
    what: str,
    error: type[PlannerError] = ScenarioFileError,
    fmt: str | None = None,
    limits: FileLimits = FILE_LIMITS,
) -> object:
    """The parsed contents of a TOML or JSON file.

    A TOML file is always a table (``dict[str, object]``); a JSON document may be any JSON
    value, so its caller checks what it got.

    Parameters
    ----------
    path
        The file.
    what
        What the file is, for messages ("scenario file", "model file", ...).
    error
        The project error to raise (:class:`ScenarioFileError` by default).
    fmt
        ``"toml"`` or ``"json"``; taken from the file's suffix when None.
    limits
        The size and shape limits (:data:`preempt_base.file_limits.FILE_LIMITS` by default).

    Raises
    ------
    error
        When the format is not TOML or JSON, the file cannot be read, exceeds a limit, or does
        not parse; the message names the file (and, for a value too large, the field).
    """
    path = Path(path)
    fmt = fmt if fmt is not None else path.suffix.lower().lstrip(".")
    if fmt not in ("toml", "json"):
        raise error(f"{path}: a {what} must end in .toml or .json, got {path.suffix!r}")
    raw = read_limited_bytes(path, what, error, limits)
    try:
        # Decoding belongs to parsing: a truncated or binary file is "not valid", not unreadable.
        text = raw.decode("utf-8")
        document = _parse(fmt, text, limits)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as failure:
        raise error(f"{path}: not valid {fmt.upper()}: {failure}") from None
    except RecursionError:
        raise limit_error(error, path, what, f"more than {limits.max_depth}", limits.max_depth,
                          "levels of nesting") from None
    except ValueError as failure:  # tomllib's integer conversion: more than 4300 digits
        found = long_integer_in_text(text, limits)
        if found is None:
            raise error(f"{path}: not valid {fmt.upper()}: {failure}") from None
        line, key, digits = found
        raise limit_error(error, path, f"field {key!r} (line {line})", digits,
                          limits.max_integer_digits, "digits") from None
    check_document(document, path, what, error, limits)
    return document
