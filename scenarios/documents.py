"""Reading the project's TOML and JSON files with errors that name the file.

Scenario files, population configs, bag indexes, dataset manifests, model files and road
networks are all read the same way; this is the one place that does it.
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path
from typing import Any

from common import PlannerError, ScenarioFileError

__all__ = ["MAX_DEPTH", "MAX_DOCUMENT_BYTES", "read_document"]

_PARSERS = {"toml": tomllib.loads, "json": json.loads}

MAX_DOCUMENT_BYTES = 32 * 1024 * 1024
"""Largest file :func:`read_document` parses (the project's own files are kilobytes; a dataset
manifest with many scenarios stays well below a megabyte)."""
MAX_DEPTH = 64
"""Deepest nesting of tables/arrays accepted (the project's files nest at most 5 deep; a
100 000-deep JSON file otherwise ends in a RecursionError)."""


def _depth_exceeds(document: Any, limit: int) -> bool:
    """Whether tables/arrays nest deeper than ``limit`` (iterative: no recursion to overflow)."""
    stack = [(document, 1)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, dict):
            children: list[Any] = list(value.values())
        elif isinstance(value, list):
            children = value
        else:
            continue
        if depth > limit:
            return True
        stack.extend((child, depth + 1) for child in children if isinstance(child, dict | list))
    return False


def read_document(
    path: str | os.PathLike,
    what: str,
    error: type[PlannerError] = ScenarioFileError,
    fmt: str | None = None,
    max_bytes: int = MAX_DOCUMENT_BYTES,
) -> Any:
    """The parsed contents of a TOML or JSON file.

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
    max_bytes
        Largest file accepted.

    Raises
    ------
    error
        When the format is not TOML or JSON, the file cannot be read, is larger than
        ``max_bytes``, nests deeper than :data:`MAX_DEPTH`, or does not parse; the message
        names the file.
    """
    path = Path(path)
    fmt = fmt if fmt is not None else path.suffix.lower().lstrip(".")
    if fmt not in _PARSERS:
        raise error(f"{path}: a {what} must end in .toml or .json, got {path.suffix!r}")
    try:
        with path.open("rb") as handle:
            raw = handle.read(max_bytes + 1)
    except OSError as failure:
        raise error(f"{path}: cannot read {what}: {failure.strerror or failure}") from None
    if len(raw) > max_bytes:
        raise error(f"{path}: a {what} may be at most {max_bytes} bytes; this one is larger")
    try:
        # Decoding belongs to parsing: a truncated or binary file is "not valid", not unreadable.
        document = _PARSERS[fmt](raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as failure:
        raise error(f"{path}: not valid {fmt.upper()}: {failure}") from None
    except RecursionError:
        raise error(f"{path}: a {what} may nest tables/arrays at most {MAX_DEPTH} deep") from None
    if _depth_exceeds(document, MAX_DEPTH):
        raise error(f"{path}: a {what} may nest tables/arrays at most {MAX_DEPTH} deep")
    return document
