"""One size-and-shape guard for every file the project reads.

Scenario files (TOML, JSON, CommonRoad XML), road networks, population configs, calibration
files, recorder command scripts, dataset manifests and tables, and model files all pass
through here before (or, where the format does not allow it, right after) they are parsed:

* the byte size, from the file system, before a byte is read;
* for XML, one streaming pass over the raw bytes before any XML library builds objects from
  them: no DTD or entity declarations, element count, nesting depth, points, obstacles, text
  and comment sizes, integer sizes and obstacle shape sizes;
* for a parsed TOML/JSON document, one iterative walk: nesting depth, value count, string
  sizes and integer sizes (named by their field);
* for tables (CSV), the row count before the rows are split.

Every refusal has the same wording, ``"<file>: <where>: <found> <unit>; at most <limit> are
allowed"``, and the error type of the file's family (:class:`ScenarioFileError` for scenario,
network, calibration and script files, :class:`ModelFileError` for datasets and models).
The limits live in one frozen dataclass, :data:`FILE_LIMITS`, sized far above the project's
own files (kilobytes) and far below what takes a parser minutes.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from preempt_base.errors import InvalidInputError, PlannerError

__all__ = [
    "FILE_LIMITS",
    "FileLimits",
    "OversizedInteger",
    "check_document",
    "check_row_count",
    "check_xml",
    "json_integer",
    "limit_error",
    "long_integer_in_text",
    "read_limited_bytes",
]


@dataclass(frozen=True)
class FileLimits:
    """The largest file, and the largest parts of one, that the project reads."""

    max_bytes: int = 32 * 1024 * 1024
    """Largest file [bytes] (the project's own files are kilobytes; a dataset's table of a full
    study is about 10 MB)."""
    max_depth: int = 64
    """Deepest nesting of tables/arrays or XML elements (the project's files nest at most 5
    deep, CommonRoad's about 8; a 100 000-deep JSON file otherwise ends in a RecursionError)."""
    max_values: int = 2_000_000
    """Most values (numbers, strings, tables, arrays) in a TOML/JSON document, or elements in an
    XML file."""
    max_objects: int = 1_000
    """Most road users of one kind in a scenario: hazards, pedestrians or oncoming vehicles in a
    TOML/JSON file, obstacles in a CommonRoad file (166 ms a cycle at 10 000 against the
    planner's 100 ms period)."""
    max_points: int = 200_000
    """Most ``<point>`` elements in a CommonRoad file (lanelet vertices, trajectories)."""
    max_text_chars: int = 1024 * 1024
    """Longest string, XML text or XML comment [characters]."""
    max_integer_digits: int = 30
    """Most digits of an integer (a 64-bit seed has 20; Python refuses to convert more than
    4300, with a message that names no field)."""
    max_rows: int = 5_000_000
    """Most rows of a table (a dataset CSV file, a recorder command script)."""
    max_shape_size_m: float = 100.0
    """Largest length, width or radius of an obstacle's shape in a CommonRoad file [m] (an
    articulated bus is 18 m; larger is not a road user, and breaks the geometry library)."""
    max_coordinate_m: float = 1e7
    """Largest absolute coordinate in a CommonRoad file [m] (10 000 km)."""

    def __post_init__(self) -> None:
        for name in ("max_bytes", "max_depth", "max_values", "max_objects", "max_points",
                     "max_text_chars", "max_integer_digits", "max_rows"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidInputError(f"{name} must be a positive integer, got {value!r}")
        for name in ("max_shape_size_m", "max_coordinate_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name} must be a positive finite number [m], got {value!r}")


FILE_LIMITS = FileLimits()
"""The limits every reader applies."""


def limit_error(error: type[PlannerError], path: str | os.PathLike, where: str, found: str | int,
                limit: str | int | float, unit: str) -> PlannerError:
    """The one wording of a refusal: ``"<path>: <where>: <found> <unit>; at most <limit> are allowed"``."""
    return error(f"{path}: {where}: {found} {unit}; at most {limit} are allowed")


def read_limited_bytes(path: str | os.PathLike, what: str, error: type[PlannerError],
                       limits: FileLimits = FILE_LIMITS) -> bytes:
    """The bytes of a file no larger than ``limits.max_bytes``.

    The size is asked of the file system first (a 200 MB file is refused without reading it),
    and at most one byte more than the limit is read (the file may grow meanwhile).

    Raises
    ------
    error
        The file cannot be read, or is too large.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size <= limits.max_bytes:
            with path.open("rb") as handle:
                raw = handle.read(limits.max_bytes + 1)
            size = len(raw)
    except OSError as failure:
        raise error(f"{path}: cannot read {what}: {failure.strerror or failure}") from None
    if size > limits.max_bytes:
        raise limit_error(error, path, what, size, limits.max_bytes, "bytes")
    return raw


def check_row_count(raw: bytes, path: str | os.PathLike, what: str, error: type[PlannerError],
                    limits: FileLimits = FILE_LIMITS) -> None:
    """Refuse a table with more lines than ``limits.max_rows`` (counted before splitting)."""
    rows = raw.count(b"\n") + (0 if raw.endswith(b"\n") or not raw else 1)
    if rows > limits.max_rows:
        raise limit_error(error, path, what, rows, limits.max_rows, "rows")


# Documents (TOML, JSON) --------------------------------------------------------------------
class OversizedInteger:
    """Stands for an integer literal too long to convert, so that the walk can name its field."""

    __slots__ = ("digits",)

    def __init__(self, digits: int) -> None:
        self.digits = digits

    def __repr__(self) -> str:
        return f"<integer of {self.digits} digits>"


def json_integer(text: str, limits: FileLimits = FILE_LIMITS) -> int | OversizedInteger:
    """``json.loads``'s ``parse_int``: the integer, or a marker when it has too many digits."""
    digits = len(text.lstrip("-"))
    return OversizedInteger(digits) if digits > limits.max_integer_digits else int(text)


_LONG_DIGITS: dict[int, re.Pattern[str]] = {}  # max digits -> compiled pattern


def long_integer_in_text(text: str, limits: FileLimits = FILE_LIMITS) -> tuple[int, str, int] | None:
    """``(line, key, digits)`` of the first run of too many digits in a TOML text, or None.

    For the integers Python will not convert at all (more than 4300 digits), which end a TOML
    parse with a message that names nothing; ``key`` is the text left of ``=`` on that line.
    """
    limit = limits.max_integer_digits
    pattern = _LONG_DIGITS.setdefault(limit, re.compile(rf"\d{{{limit + 1},}}"))
    match = pattern.search(text)
    if match is None:
        return None
    line_start = text.rfind("\n", 0, match.start()) + 1
    line = text.count("\n", 0, match.start()) + 1
    key = text[line_start:match.start()].split("=", 1)[0].strip() or "?"
    return line, key, len(match.group())


def _field(where: str, key: object) -> str:
    return f"{where}[{key}]" if isinstance(key, int) else (f"{where}.{key}" if where else str(key))


def check_document(document: object, path: str | os.PathLike, what: str, error: type[PlannerError],
                   limits: FileLimits = FILE_LIMITS) -> None:
    """Refuse a parsed TOML/JSON document that nests too deep or holds too much.

    One iterative walk (no recursion to overflow) over tables and arrays: nesting depth, number
    of values, string lengths and integer sizes, the last two named by their field
    (``hazards[0].s_m``).
    """
    stack: list[tuple[object, str, int]] = [(document, "", 1)]
    count = 0
    while stack:
        value, where, depth = stack.pop()
        count += 1
        if count > limits.max_values:
            raise limit_error(error, path, what, f"more than {limits.max_values}", limits.max_values,
                              "values")
        if isinstance(value, dict | list):
            if depth > limits.max_depth:
                raise limit_error(error, path, what, f"more than {limits.max_depth}", limits.max_depth,
                                  "levels of nesting")
            items = value.items() if isinstance(value, dict) else enumerate(value)
            stack.extend((child, _field(where, key), depth + 1) for key, child in items)
        elif isinstance(value, OversizedInteger):
            raise limit_error(error, path, f"field {where or '<top>'!r}", value.digits,
                              limits.max_integer_digits, "digits")
        elif isinstance(value, int) and not isinstance(value, bool):
            # bit_length is exact and cheap; digits = floor(log10 |v|) + 1 follows from it.
            if value.bit_length() > 3.33 * limits.max_integer_digits:
                digits = len(str(abs(value)))  # at most 4300 digits here: Python converts it
                if digits > limits.max_integer_digits:
                    raise limit_error(error, path, f"field {where or '<top>'!r}", digits,
                                      limits.max_integer_digits, "digits")
        elif isinstance(value, str) and len(value) > limits.max_text_chars:
            raise limit_error(error, path, f"field {where or '<top>'!r}", len(value),
                              limits.max_text_chars, "characters")


# XML ------------------------------------------------------------------------------------------
_SHAPE_FIELDS = frozenset({"length", "width", "radius"})
_COORDINATES = frozenset({"x", "y"})
_INTEGER = re.compile(r"[+-]?\d+")
_CHUNK_BYTES = 1024 * 1024  # fed to the parser at a time, so that a limit stops it early


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1] if "}" in tag else tag


def check_xml(raw: bytes, path: str | os.PathLike, what: str, error: type[PlannerError],
              limits: FileLimits = FILE_LIMITS) -> None:
    """Refuse an XML file before an XML library builds objects from it.

    One streaming pass (the standard library's expat parser, fed in 1 MiB chunks, elements
    dropped as they close) checks: no DTD or entity declarations (nothing the project reads
    has them; they are how a small file expands to gigabytes), the number of elements, the
    nesting depth, ``<point>`` and obstacle counts, text and comment lengths, integer sizes,
    and -- for CommonRoad -- the length, width and radius of every obstacle's shape (the
    children of the root whose tag ends in ``Obstacle``) and every coordinate, named by
    obstacle and field. On a real 841 kB CommonRoad scene (28 744 elements) it took 0.9-1.1 s
    where commonroad-io's reader took 1.8 s (a loaded 2-core machine): about half of what the
    load costs again, for a reader that stops at the first limit instead of after minutes.

    Raises
    ------
    error
        The file is not well-formed XML or exceeds a limit; the message names the file, the
        element and the limit.
    """
    path = Path(path)
    if b"<!DOCTYPE" in raw or b"<!ENTITY" in raw:
        raise error(f"{path}: {what}: a DOCTYPE or ENTITY declaration; none is allowed "
                    "(CommonRoad files have none)")
    parser: ElementTree.XMLPullParser[ElementTree.Element] = ElementTree.XMLPullParser(
        events=("start", "end", "comment"))
    scan = _XmlScan(path, what, error, limits)
    try:
        for offset in range(0, max(len(raw), 1), _CHUNK_BYTES):
            parser.feed(raw[offset:offset + _CHUNK_BYTES])
            for queued in parser.read_events():
                # Only start, end and comment events were asked for: each carries an element.
                event, item = cast(tuple[str, ElementTree.Element], queued)
                if event == "start":
                    scan.start(item)
                elif event == "end":
                    scan.end(item)
                    item.clear()  # the pass keeps no tree: memory stays flat whatever the file
                elif len(item.text or "") > limits.max_text_chars:
                    raise limit_error(error, path, f"comment in {scan.where()}", len(item.text or ""),
                                      limits.max_text_chars, "characters")
        parser.close()
    except ElementTree.ParseError as failure:
        raise error(f"{path}: element {scan.where()}: not well-formed XML ({failure})") from None


class _XmlScan:
    """The state of :func:`check_xml`'s pass: the open elements and the counts so far."""

    def __init__(self, path: Path, what: str, error: type[PlannerError], limits: FileLimits) -> None:
        self.path, self.what, self.error, self.limits = path, what, error, limits
        self.open: list[tuple[str, str]] = []  # (tag, id) from the root down
        self.elements = self.points = 0
        self.obstacles: dict[str, int] = {}
        self.in_obstacle = False  # inside a child of the root whose tag ends in "Obstacle"
        self.shapes_open = 0  # <shape> elements open inside that obstacle

    def where(self) -> str:
        """``"staticObstacle id=5"`` inside an obstacle, else the root's tag."""
        if self.in_obstacle:
            tag, ident = self.open[1]
            return f"{tag} id={ident}"
        return f"<{self.open[0][0]}>" if self.open else "<document>"

    def _limit(self, where: str, found: str | int, limit: int, unit: str) -> PlannerError:
        return limit_error(self.error, self.path, where, found, limit, unit)

    def start(self, item: ElementTree.Element) -> None:
        limits, tag = self.limits, _local(item.tag)
        self.elements += 1
        if self.elements > limits.max_values:
            raise self._limit(self.what, f"more than {limits.max_values}", limits.max_values, "elements")
        self.open.append((tag, item.get("id", "?")))
        depth = len(self.open)
        if depth > limits.max_depth:
            raise self._limit(f"element <{tag}>", f"more than {limits.max_depth}", limits.max_depth,
                              "levels of nesting")
        if tag == "point":
            self.points += 1
            if self.points > limits.max_points:
                raise self._limit(self.what, f"more than {limits.max_points}", limits.max_points,
                                  "<point> elements")
        elif depth == 2 and tag.endswith("Obstacle"):
            self.in_obstacle = True
            count = self.obstacles[tag] = self.obstacles.get(tag, 0) + 1
            if count > limits.max_objects:
                raise self._limit(f"element <{self.open[0][0]}>", f"more than {limits.max_objects}",
                                  limits.max_objects, f"<{tag}> elements")
        elif tag == "shape" and self.in_obstacle:
            self.shapes_open += 1

    def end(self, item: ElementTree.Element) -> None:
        tag = self.open[-1][0]
        text = item.text
        if text and not text.isspace():
            self._check_text(tag, text.strip())
        self.open.pop()
        if tag == "shape" and self.shapes_open:
            self.shapes_open -= 1
        elif len(self.open) == 1 and self.in_obstacle:
            self.in_obstacle = False

    def _check_text(self, tag: str, text: str) -> None:
        limits = self.limits
        if len(text) > limits.max_integer_digits:  # only then can either limit below be exceeded
            if len(text) > limits.max_text_chars:
                raise self._limit(f"element {self.where()}: <{tag}>", len(text), limits.max_text_chars,
                                  "characters")
            if _INTEGER.fullmatch(text) and len(text.lstrip("+-")) > limits.max_integer_digits:
                raise self._limit(f"element {self.where()}: <{tag}>", len(text.lstrip("+-")),
                                  limits.max_integer_digits, "digits")
        coordinate = tag in _COORDINATES
        if not coordinate and not (self.shapes_open and tag in _SHAPE_FIELDS):
            return  # a goal region's shape may be any size: only obstacles' are checked
        try:
            value = float(text)
        except ValueError:
            return  # not a number: the CommonRoad reader says so, with its own words
        if coordinate:
            if math.isfinite(value) and abs(value) <= limits.max_coordinate_m:
                return
            allowed = f"[-{limits.max_coordinate_m:g}, {limits.max_coordinate_m:g}] m"
        else:
            if math.isfinite(value) and 0.0 < value <= limits.max_shape_size_m:
                return
            allowed = f"(0, {limits.max_shape_size_m:g}] m"
        below = 2 if self.in_obstacle else 0
        field = "/".join(t for t, _ in self.open[below:])
        raise self.error(f"{self.path}: element {self.where()}: field {field!r}: {value:g} m; "
                         f"allowed {allowed}")
