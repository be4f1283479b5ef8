"""Scenario file formats: one reader/writer per format, registered by file suffix.

Every ``--scenario FILE`` and every :func:`load_scenario` / :func:`save_scenario` call looks the
file's suffix up in :data:`FORMATS`. A format is one module in this package that registers a
:class:`ScenarioFormat` with :func:`register_format`; the package finds its modules on the first
look-up, so a new format is one file (and its tests), and `import scenarios` loads none of them.

A format may supply a whole scenario (``read``), only a road (``read_road``: a map-only format
such as a Lanelet2 map without traffic), a writer (``write``), or any of these.

================  ==============  ==================================================
format            suffixes        module
================  ==============  ==================================================
``toml``          ``.toml``       :mod:`scenarios.io.document` (the project's own)
``json``          ``.json``       :mod:`scenarios.io.document`
``commonroad``    ``.xml``        :mod:`scenarios.io.commonroad` (extra ``commonroad``)
``lanelet2``      ``.osm``        :mod:`scenarios.io.lanelet2` (extra ``lanelet2``; map and route)
================  ==============  ==================================================
"""

from __future__ import annotations

import importlib
import os
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from preempt_base import InvalidInputError, Registry, ScenarioFileError

if TYPE_CHECKING:
    from scenarios.road import Road
    from scenarios.spec import ScenarioSpec

__all__ = ["FORMATS", "ScenarioFormat", "format_for", "load_road", "load_scenario", "register_format",
           "save_scenario", "scenario_suffixes", "unregister_format"]

ScenarioReader = Callable[[Path], "ScenarioSpec"]
RoadReader = Callable[[Path], "Road"]
ScenarioWriter = Callable[["ScenarioSpec", Path], Path]


@dataclass(frozen=True)
class ScenarioFormat:
    """One registered scenario file format."""

    name: str
    """Name of the format (``"toml"``, ``"commonroad"``)."""
    suffixes: tuple[str, ...]
    """File suffixes it owns, lower case with the dot (``(".xml",)``)."""
    description: str
    """What the format is, in a few words (for messages and ``--help``)."""
    read: ScenarioReader | None = None
    """Reads a whole scenario from a path; None for a map-only or write-only format."""
    write: ScenarioWriter | None = None
    """Writes a scenario to a path and returns it; None for a read-only format."""
    read_road: RoadReader | None = None
    """Reads only the road (a map); None reads the whole scenario and keeps its road."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInputError(f"a scenario format needs a non-empty name, got {self.name!r}")
        if not self.suffixes or not all(isinstance(s, str) and s.startswith(".") and s == s.lower()
                                        for s in self.suffixes):
            raise InvalidInputError(f"format {self.name!r}: suffixes must be lower-case strings that "
                                    f"start with '.', got {self.suffixes!r}")
        if self.read is None and self.write is None and self.read_road is None:
            raise InvalidInputError(f"format {self.name!r} reads and writes nothing: give read, "
                                    "read_road or write")


FORMATS: Registry[ScenarioFormat] = Registry("scenario format")
"""Scenario formats by name, in the order of registration."""

_BY_SUFFIX: dict[str, str] = {}
_DISCOVERED = False


def register_format(fmt: ScenarioFormat) -> ScenarioFormat:
    """Register a format under its name and suffixes; returns it.

    Parameters
    ----------
    fmt
        The format; its name and suffixes must not be taken.

    Raises
    ------
    InvalidInputError
        For a name or a suffix that another format already owns.
    """
    taken = [s for s in fmt.suffixes if s in _BY_SUFFIX]
    if taken:
        raise InvalidInputError(f"format {fmt.name!r}: suffix {taken[0]!r} already belongs to "
                                f"format {_BY_SUFFIX[taken[0]]!r}")
    FORMATS.add(fmt.name, fmt)
    for suffix in fmt.suffixes:
        _BY_SUFFIX[suffix] = fmt.name
    return fmt


def unregister_format(name: str) -> ScenarioFormat:
    """Take a format out of the registry (and its suffixes); returns it.

    Parameters
    ----------
    name
        A registered format's name.

    Raises
    ------
    InvalidInputError
        For a name that is not registered.
    """
    fmt = FORMATS.remove(name)
    for suffix in fmt.suffixes:
        _BY_SUFFIX.pop(suffix, None)
    return fmt


def _discover() -> None:
    """Import every module of this package once (each registers its formats)."""
    global _DISCOVERED
    if _DISCOVERED:
        return
    _DISCOVERED = True
    names = sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))
    # The project's own formats first: they are listed first in messages.
    for module in sorted(names, key=lambda name: name != "document"):
        importlib.import_module(f"{__name__}.{module}")


def scenario_suffixes() -> tuple[str, ...]:
    """Every suffix a registered format reads or writes, in registration order."""
    _discover()
    return tuple(_BY_SUFFIX)


def format_for(path: str | os.PathLike) -> ScenarioFormat:
    """The format that owns ``path``'s suffix.

    Parameters
    ----------
    path
        A file path; only its suffix is read.

    Raises
    ------
    InvalidInputError
        For a suffix no format owns; the message lists the suffixes that are.
    """
    _discover()
    suffix = Path(path).suffix.lower()
    name = _BY_SUFFIX.get(suffix)
    if name is None:
        what = suffix or "files without a suffix"
        raise InvalidInputError(f"{Path(path).name!r}: no scenario format reads {what}; "
                                f"the formats are {', '.join(f'{n} ({s})' for s, n in _BY_SUFFIX.items())}")
    return FORMATS.lookup(name)


def _readable_format(path: Path) -> ScenarioFormat:
    try:
        return format_for(path)
    except InvalidInputError as error:  # a file the project cannot read is a bad input file
        raise ScenarioFileError(f"{path}: {error}") from None


def load_scenario(path: str | os.PathLike) -> ScenarioSpec:
    """Read a scenario file in the format its suffix names (:data:`FORMATS`).

    Parameters
    ----------
    path
        A scenario file with a registered suffix.

    Raises
    ------
    ScenarioFileError
        If no format reads the suffix, the file is missing or malformed (the message names the
        file and the field), or its format supplies only a road.
    """
    path = Path(path)
    fmt = _readable_format(path)
    if fmt.read is None:
        raise ScenarioFileError(f"{path}: a {fmt.name} file holds no whole scenario "
                                "(a map only: give it a route, see scenarios.io.load_road)")
    return fmt.read(path)


def load_road(path: str | os.PathLike) -> Road:
    """Read only the road of a scenario or map file (a map-only format's ``read_road``).

    Parameters
    ----------
    path
        A scenario or map file with a registered suffix.

    Raises
    ------
    ScenarioFileError
        As :func:`load_scenario`.
    """
    path = Path(path)
    fmt = _readable_format(path)
    if fmt.read_road is not None:
        return fmt.read_road(path)
    return load_scenario(path).road


def save_scenario(spec: ScenarioSpec, path: str | os.PathLike) -> Path:
    """Write a scenario in the format its suffix names; returns the path.

    Parameters
    ----------
    spec
        The scenario to write.
    path
        Where to write it; its suffix chooses the format.

    Raises
    ------
    InvalidInputError
        For a suffix no format writes.
    """
    path = Path(path)
    fmt = format_for(path)
    if fmt.write is None:
        raise InvalidInputError(f"{path.name!r}: the {fmt.name} format is read-only")
    return fmt.write(spec, path)
