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

__all__ = ["read_document"]

_PARSERS = {"toml": tomllib.loads, "json": json.loads}


def read_document(
    path: str | os.PathLike,
    what: str,
    error: type[PlannerError] = ScenarioFileError,
    fmt: str | None = None,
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

    Raises
    ------
    error
        When the format is not TOML or JSON, the file cannot be read, or it does not parse;
        the message names the file.
    """
    path = Path(path)
    fmt = fmt if fmt is not None else path.suffix.lower().lstrip(".")
    if fmt not in _PARSERS:
        raise error(f"{path}: a {what} must end in .toml or .json, got {path.suffix!r}")
    try:
        raw = path.read_bytes()
    except OSError as failure:
        raise error(f"{path}: cannot read {what}: {failure.strerror or failure}") from None
    try:
        # Decoding belongs to parsing: a truncated or binary file is "not valid", not unreadable.
        return _PARSERS[fmt](raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as failure:
        raise error(f"{path}: not valid {fmt.upper()}: {failure}") from None
