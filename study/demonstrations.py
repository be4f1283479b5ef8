"""Demonstration datasets: the on-disk schema, an atomic writer and a validating loader.

On-disk schema, version 1
-------------------------
A dataset is a directory with three files::

    DIR/manifest.json   what the dataset is, and how to check the other two files
    DIR/runs.csv        one row per run (drive through one scenario)
    DIR/samples.csv     one row per 10 Hz sample of the ego, all runs concatenated

``runs.csv`` columns (one header line, comma separated):

=====================  ======  ===============================================================
column                 unit    meaning
=====================  ======  ===============================================================
run_id                 --      unique integer id of the run
driver_id              --      id of the person (or simulated driver) who drove it
scenario               --      scenario name (one of the study's 8, or listed in the manifest)
road_type              --      ``uni`` (one-way) or ``bi`` (two-way with opposing traffic)
good                   --      1 = no collision and inside the road limits, else 0
collision              --      ``pedestrian``, ``hazard``, ``oncoming``, ``road_boundary`` or empty
pedestrian_emerged     --      1 if a pedestrian walked out during the run, else 0
hazard_x_m, hazard_y_m m       world position of the hazard's centre
hazard_s_m, hazard_d_m m       road-frame position of the hazard's centre
hazard_length_m        m       hazard length along the road
hazard_width_m         m       hazard width across the road
hazard_kind            --      e.g. ``van``, ``truck``
hazard_closeness       --      ``near`` or ``far``
hazard_side            --      ``right`` or ``left``
lane_right_m           m       lateral offset d of the right road edge
lane_left_m            m       lateral offset d of the left edge of the ego lane
=====================  ======  ===============================================================

``samples.csv`` columns:

===========  =====  =======================================================================
column       unit   meaning
===========  =====  =======================================================================
run_id       --     run the sample belongs to
t_s          s      time since the run's start; strictly increasing within a run
x_m, y_m     m      world position of the ego's rear-axle centre (x east, y north)
heading_rad  rad    heading, counter-clockwise from +x
speed_mps    m/s    forward speed
s_m, d_m     m      road frame: arc length along the ego lane's centre line, offset positive left
ped_x_m      m      world x of the pedestrian (empty when the scenario has none)
ped_y_m      m      world y of the pedestrian (empty when the scenario has none)
ped_walking  --     1 while the pedestrian walks, 0 otherwise (empty when none)
===========  =====  =======================================================================

No ego column may be empty or NaN. The hazard-centric frame of the analysis (ROS convention:
origin at the hazard's centre, +y forward, +x left) is ``y = s - hazard_s_m``,
``x = d - hazard_d_m``.

``manifest.json`` fields: ``format`` (``"preemptive-planner-demonstrations"``), ``version`` (1),
``sample_rate_hz``, ``units`` (column -> unit; must match the table above), ``frames`` (text),
``files`` (file name -> ``{"sha256", "rows"}``), ``scenarios`` (name -> scenario description as
:meth:`ScenarioSpec.to_dict` writes it), ``source`` (``"simulated"`` or ``"recorded"``), ``note``,
and free-form ``protocol`` and ``population`` tables.

Writing is atomic and exclusive: the files are written to a temporary sibling directory,
flushed to disk, and the directory is renamed into place (:func:`preempt_base.atomic.atomic_directory`)
while holding a lock on the target (:func:`preempt_base.atomic.output_lock`), so of two writers of one
directory only one succeeds; the manifest's checksums make a truncated or edited
file fail to load. Replacing a dataset (``overwrite=True``) swaps the whole folder, so it is
refused while the folder holds anything besides :data:`DATASET_FILES` (a merged dataset or a
screenshot put inside it would be deleted with the old version).
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from preempt_base import InvalidInputError, ModelFileError
from preempt_base.atomic import atomic_directory, output_error, output_lock, recover_directory
from preempt_base.file_limits import check_row_count, read_limited_bytes
from preempt_base.json_output import to_json
from scenarios.documents import read_document
from scenarios.objects import Closeness, Hazard, Side
from scenarios.spec import STUDY_SCENARIO_NAMES

__all__ = [
    "DATASET_FILES",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "RUN_COLUMNS",
    "SAMPLE_COLUMNS",
    "UNITS",
    "DemonstrationSet",
    "Run",
    "load_demonstrations",
    "write_demonstrations",
]

DATASET_FILES = ("manifest.json", "runs.csv", "samples.csv")
"""Every entry of a dataset folder: the writer replaces only a folder holding nothing else."""
FORMAT_NAME = "preemptive-planner-demonstrations"
FORMAT_VERSION = 1
RUN_COLUMNS: tuple[str, ...] = (
    "run_id",
    "driver_id",
    "scenario",
    "road_type",
    "good",
    "collision",
    "pedestrian_emerged",
    "hazard_x_m",
    "hazard_y_m",
    "hazard_s_m",
    "hazard_d_m",
    "hazard_length_m",
    "hazard_width_m",
    "hazard_kind",
    "hazard_closeness",
    "hazard_side",
    "lane_right_m",
    "lane_left_m",
)
SAMPLE_COLUMNS: tuple[str, ...] = (
    "run_id",
    "t_s",
    "x_m",
    "y_m",
    "heading_rad",
    "speed_mps",
    "s_m",
    "d_m",
    "ped_x_m",
    "ped_y_m",
    "ped_walking",
)
_EGO_COLUMNS = ("t_s", "x_m", "y_m", "heading_rad", "speed_mps", "s_m", "d_m")
UNITS: dict[str, str] = {
    "t_s": "s",
    "x_m": "m",
    "y_m": "m",
    "heading_rad": "rad",
    "speed_mps": "m/s",
    "s_m": "m",
    "d_m": "m",
    "ped_x_m": "m",
    "ped_y_m": "m",
    "hazard_x_m": "m",
    "hazard_y_m": "m",
    "hazard_s_m": "m",
    "hazard_d_m": "m",
    "hazard_length_m": "m",
    "hazard_width_m": "m",
    "lane_right_m": "m",
    "lane_left_m": "m",
}
"""Unit of every dimensioned column."""
FRAMES_TEXT = (
    "world: x east, y north, heading counter-clockwise from +x; road: s along the centre line of "
    "the ego lane, d lateral offset positive left; hazard-centric (ROS): origin at the hazard "
    "centre, +y forward (y = s - hazard_s_m), +x left (x = d - hazard_d_m); ego position is the "
    "rear-axle centre"
)
_COLLISIONS = ("pedestrian", "hazard", "oncoming", "road_boundary")


@dataclass(frozen=True)
class Run:
    """One drive through one scenario, sampled at 10 Hz."""

    run_id: int
    """Unique id within the dataset."""
    driver_id: int
    """Id of the driver."""
    scenario: str
    """Scenario name."""
    road_type: str
    """``"uni"`` or ``"bi"``."""
    good: bool
    """No collision and inside the road limits."""
    collision: str | None
    """What was hit, or ``None``."""
    pedestrian_emerged: bool
    """Whether a pedestrian walked out."""
    hazard: Hazard
    """The hazard (road-frame centre, size, kind, closeness, side)."""
    hazard_xy_m: tuple[float, float]
    """World position of the hazard's centre [m]."""
    lane_right_m: float
    """Lateral offset of the right road edge [m]."""
    lane_left_m: float
    """Lateral offset of the left edge of the ego lane [m]."""
    t_s: np.ndarray
    """Sample times [s]."""
    x_m: np.ndarray
    """World x of the rear-axle centre [m]."""
    y_m: np.ndarray
    """World y of the rear-axle centre [m]."""
    heading_rad: np.ndarray
    """Heading [rad]."""
    speed_mps: np.ndarray
    """Forward speed [m/s]."""
    s_m: np.ndarray
    """Arc length along the road [m]."""
    d_m: np.ndarray
    """Lateral offset [m], positive left."""
    ped_x_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Pedestrian world x [m] per sample (NaN or empty when none)."""
    ped_y_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Pedestrian world y [m] per sample (NaN or empty when none)."""
    ped_walking: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """1.0 while the pedestrian walks, 0.0 otherwise, NaN when none."""

    def __post_init__(self) -> None:
        n = len(self.t_s)
        for name in _EGO_COLUMNS:
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n,):
                raise InvalidInputError(f"run {self.run_id}: {name} must have shape ({n},), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ("ped_x_m", "ped_y_m", "ped_walking"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.size == 0:
                arr = np.full(n, np.nan)
            if arr.shape != (n,):
                raise InvalidInputError(f"run {self.run_id}: {name} must have shape ({n},), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.road_type not in ("uni", "bi"):
            raise InvalidInputError(
                f"run {self.run_id}: road_type must be 'uni' or 'bi', got {self.road_type!r}"
            )
        if self.collision is not None and self.collision not in _COLLISIONS:
            raise InvalidInputError(
                f"run {self.run_id}: collision must be one of {list(_COLLISIONS)} or None, "
                f"got {self.collision!r}"
            )

    @property
    def size(self) -> str:
        """``"small"`` for a van-sized hazard, ``"large"`` otherwise (the paper's labels)."""
        return "large" if self.hazard.length_m > 7.0 else "small"

    def hazard_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """Ego ``(x_left_m, y_forward_m)`` in the hazard-centric frame [m]."""
        return self.d_m - self.hazard.d_m, self.s_m - self.hazard.s_m


@dataclass(frozen=True)
class DemonstrationSet:
    """A loaded dataset: its runs and its manifest."""

    runs: tuple[Run, ...]
    """Every run, in file order."""
    manifest: dict
    """The parsed ``manifest.json``."""
    path: Path | None = None
    """Directory it was loaded from."""

    def good_runs(self) -> list[Run]:
        """Runs without collision that stayed on the road."""
        return [r for r in self.runs if r.good]

    def by_scenario(self) -> dict[str, list[Run]]:
        """Runs grouped by scenario name (insertion order of first appearance)."""
        out: dict[str, list[Run]] = {}
        for r in self.runs:
            out.setdefault(r.scenario, []).append(r)
        return out

    def driver_ids(self) -> list[int]:
        """Sorted ids of every driver."""
        return sorted({r.driver_id for r in self.runs})


# Writing ----------------------------------------------------------------------------------
def _fmt(value: float) -> str:
    return "" if not math.isfinite(value) else f"{value:.10g}"


def _runs_csv(runs: Sequence[Run]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(RUN_COLUMNS)
    for r in runs:
        h = r.hazard
        w.writerow(
            [
                r.run_id,
                r.driver_id,
                r.scenario,
                r.road_type,
                int(r.good),
                r.collision or "",
                int(r.pedestrian_emerged),
                _fmt(r.hazard_xy_m[0]),
                _fmt(r.hazard_xy_m[1]),
                _fmt(h.s_m),
                _fmt(h.d_m),
                _fmt(h.length_m),
                _fmt(h.width_m),
                h.kind,
                h.closeness,
                h.side,
                _fmt(r.lane_right_m),
                _fmt(r.lane_left_m),
            ]
        )
    return buf.getvalue()


def _samples_csv(runs: Sequence[Run]) -> tuple[str, int]:
    lines = [",".join(SAMPLE_COLUMNS)]
    for r in runs:
        cols = (r.t_s, r.x_m, r.y_m, r.heading_rad, r.speed_mps, r.s_m, r.d_m, r.ped_x_m, r.ped_y_m)
        walk = r.ped_walking
        for k in range(len(r.t_s)):
            w = "" if not math.isfinite(walk[k]) else str(int(walk[k]))
            lines.append(f"{r.run_id}," + ",".join(_fmt(float(c[k])) for c in cols) + f",{w}")
    return "\n".join(lines) + "\n", len(lines) - 1


def _write_synced(path: Path, text: str) -> str:
    data = text.encode("utf-8")
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    return hashlib.sha256(data).hexdigest()


def write_demonstrations(
    runs: Iterable[Run],
    out_dir: str | os.PathLike,
    *,
    scenarios: dict | None = None,
    source: str = "simulated",
    note: str = "",
    protocol: dict | None = None,
    population: dict | None = None,
    overwrite: bool = False,
) -> Path:
    """Write a dataset atomically; returns the directory.

    Parameters
    ----------
    runs
        The runs; run ids must be unique.
    out_dir
        Target directory. It must not exist unless ``overwrite`` (then it is replaced whole,
        and only when it holds nothing but a dataset's own files: another dataset or a file
        someone put inside is never deleted with it).
    scenarios
        Scenario name -> description dict, stored in the manifest (needed for names outside the
        study's 8).
    source, note, protocol, population
        Provenance stored in the manifest.
    overwrite
        Replace ``out_dir`` if it exists (as a whole, atomically).
    """
    runs = list(runs)
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        raise InvalidInputError("run ids must be unique within a dataset")
    out = Path(out_dir)
    # The lock makes two writers of the same dataset exclusive: the loser fails at once (or,
    # arriving after the winner committed, finds the directory and refuses), so two runs can
    # never both report success for one directory.
    with output_lock(out):
        # What a writer killed earlier left (kill -9): only the lock holder creates it, so
        # holding the lock makes cleaning up safe.
        recover_directory(out)
        if out.exists() and not overwrite and (not out.is_dir() or any(out.iterdir())):
            raise InvalidInputError(f"{out} exists; pass overwrite=True (--overwrite) to replace it")
        samples_text, n_samples = _samples_csv(runs)
        with atomic_directory(out, replace=True, owned=DATASET_FILES, what="the dataset writer") as tmp:
            try:
                files = {
                    "runs.csv": {"sha256": _write_synced(tmp / "runs.csv", _runs_csv(runs)),
                                 "rows": len(runs)},
                    "samples.csv": {"sha256": _write_synced(tmp / "samples.csv", samples_text),
                                    "rows": n_samples},
                }
                manifest = {
                    "format": FORMAT_NAME,
                    "version": FORMAT_VERSION,
                    "sample_rate_hz": 10.0,
                    "units": UNITS,
                    "frames": FRAMES_TEXT,
                    "files": files,
                    "scenarios": scenarios or {},
                    "source": source,
                    "note": note,
                    "protocol": protocol or {},
                    "population": population or {},
                }
                _write_synced(tmp / "manifest.json", to_json(manifest, indent=2) + "\n")
            except OSError as error:
                raise output_error(out, error) from None
    return out


# Loading ----------------------------------------------------------------------------------
def _read_checked(directory: Path, name: str, manifest: dict) -> list[list[str]]:
    path = directory / name
    entry = manifest.get("files", {}).get(name)
    if not isinstance(entry, dict) or "sha256" not in entry or "rows" not in entry:
        raise ModelFileError(f"{directory / 'manifest.json'}: files.{name} must give sha256 and rows")
    data = read_limited_bytes(path, "dataset table", ModelFileError)
    check_row_count(data, path, "dataset table", ModelFileError)
    if hashlib.sha256(data).hexdigest() != entry["sha256"]:
        raise ModelFileError(f"{path}: checksum does not match the manifest (file truncated or modified)")
    try:
        rows = list(csv.reader(io.StringIO(data.decode("utf-8"))))
    except (UnicodeDecodeError, csv.Error) as error:
        raise ModelFileError(f"{path}: not a valid UTF-8 CSV file: {error}") from None
    if not rows:
        raise ModelFileError(f"{path}: empty file, expected a header line")
    if len(rows) - 1 != entry["rows"]:
        raise ModelFileError(f"{path}: {len(rows) - 1} data rows, manifest says {entry['rows']}")
    return rows


def _columns(path: Path, header: list[str], required: Sequence[str]) -> dict[str, int]:
    missing = [c for c in required if c not in header]
    if missing:
        raise ModelFileError(f"{path}: missing columns {missing}; required {list(required)}")
    return {c: header.index(c) for c in required}


def _number(path: Path, line: int, column: str, text: str, allow_empty: bool = False) -> float:
    if text.strip() == "":
        if allow_empty:
            return math.nan
        raise ModelFileError(f"{path} row {line}: column {column!r} is empty")
    try:
        value = float(text)
    except ValueError:
        raise ModelFileError(f"{path} row {line}: column {column!r} is not a number: {text!r}") from None
    if not math.isfinite(value) and not allow_empty:
        raise ModelFileError(f"{path} row {line}: column {column!r} is {text!r}; NaN/inf not allowed")
    return value


_MANIFEST_TYPES: dict[str, tuple[type, ...]] = {
    "units": (dict,), "files": (dict,), "scenarios": (dict,), "protocol": (dict,), "population": (dict,),
    "source": (str,), "note": (str,), "frames": (str,), "sample_rate_hz": (int, float),
}
"""The JSON type of every optional manifest field (a list or number where an object belongs
gave a raw TypeError or AttributeError deep in the loader)."""


def _check_manifest_types(manifest_path: Path, manifest: dict) -> None:
    names = {dict: "an object", str: "a string", int: "a number", float: "a number"}
    for key, kinds in _MANIFEST_TYPES.items():
        if key not in manifest:
            continue
        value = manifest[key]
        if isinstance(value, bool) or not isinstance(value, kinds):
            raise ModelFileError(f"{manifest_path}: field {key!r} must be {names[kinds[0]]}, "
                                 f"got {type(value).__name__} {value!r:.60}")
    for name, entry in manifest.get("files", {}).items():
        if not isinstance(entry, dict):
            raise ModelFileError(f"{manifest_path}: files.{name} must be an object with sha256 and rows")
        if not isinstance(entry.get("sha256"), str) or isinstance(entry.get("rows"), bool) \
                or not isinstance(entry.get("rows"), int) or entry["rows"] < 0:
            raise ModelFileError(f"{manifest_path}: files.{name} must give sha256 (a string) and rows "
                                 f"(a non-negative integer), got {entry!r:.80}")


def load_demonstrations(path: str | os.PathLike) -> DemonstrationSet:
    """Load and validate a dataset directory (see the module docstring for the schema).

    Parameters
    ----------
    path
        A dataset folder.

    Raises
    ------
    ModelFileError
        Missing manifest or files, wrong format/version/units, checksum mismatch (truncated or
        modified), missing columns, empty/NaN ego values, non-monotonic time, unknown scenario,
        samples of unknown runs; the message names the file and the row (rows count from 1 at
        the first data line).
    """
    directory = Path(path)
    manifest_path = directory / "manifest.json"
    manifest = read_document(manifest_path, "manifest", ModelFileError, fmt="json")
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT_NAME:
        raise ModelFileError(f"{manifest_path}: format must be {FORMAT_NAME!r}")
    if manifest.get("version") != FORMAT_VERSION:
        raise ModelFileError(
            f"{manifest_path}: unsupported version {manifest.get('version')!r}; "
            f"this build reads version {FORMAT_VERSION}"
        )
    _check_manifest_types(manifest_path, manifest)
    units = manifest.get("units", {})
    for column, unit in UNITS.items():
        if units.get(column) != unit:
            raise ModelFileError(
                f"{manifest_path}: units.{column} must be {unit!r}, got {units.get(column)!r}"
            )
    known = set(STUDY_SCENARIO_NAMES) | set(manifest.get("scenarios", {}) or {})

    runs_path = directory / "runs.csv"
    rows = _read_checked(directory, "runs.csv", manifest)
    col = _columns(runs_path, rows[0], RUN_COLUMNS)
    meta: dict[int, dict[str, Any]] = {}  # the Run fields read from runs.csv, checked above
    for line, row in enumerate(rows[1:], start=1):
        if len(row) != len(rows[0]):
            raise ModelFileError(f"{runs_path} row {line}: {len(row)} fields, header has {len(rows[0])}")

        def num(c: str, row: list[str] = row, line: int = line) -> float:
            return _number(runs_path, line, c, row[col[c]])

        scenario = row[col["scenario"]]
        if scenario not in known:
            raise ModelFileError(
                f"{runs_path} row {line}: unknown scenario {scenario!r}; known: {sorted(known)}"
            )
        collision = row[col["collision"]] or None
        if collision is not None and collision not in _COLLISIONS:
            raise ModelFileError(
                f"{runs_path} row {line}: collision must be one of {list(_COLLISIONS)} "
                f"or empty, got {collision!r}"
            )
        road_type = row[col["road_type"]]
        if road_type not in ("uni", "bi"):
            raise ModelFileError(
                f"{runs_path} row {line}: road_type must be 'uni' or 'bi', got {road_type!r}"
            )
        try:
            hazard = Hazard(
                num("hazard_s_m"),
                num("hazard_d_m"),
                num("hazard_length_m"),
                num("hazard_width_m"),
                row[col["hazard_kind"]],
                cast(Closeness, row[col["hazard_closeness"]]),  # checked by Hazard itself
                cast(Side, row[col["hazard_side"]]),
            )
            run_id, driver_id = int(row[col["run_id"]]), int(row[col["driver_id"]])
            good, emerged = int(row[col["good"]]), int(row[col["pedestrian_emerged"]])
        except (InvalidInputError, ValueError) as error:
            raise ModelFileError(f"{runs_path} row {line}: {error}") from None
        if run_id in meta:
            raise ModelFileError(f"{runs_path} row {line}: duplicate run_id {run_id}")
        meta[run_id] = {
            "run_id": run_id,
            "driver_id": driver_id,
            "scenario": scenario,
            "road_type": road_type,
            "good": bool(good),
            "collision": collision,
            "pedestrian_emerged": bool(emerged),
            "hazard": hazard,
            "hazard_xy_m": (num("hazard_x_m"), num("hazard_y_m")),
            "lane_right_m": num("lane_right_m"),
            "lane_left_m": num("lane_left_m"),
        }

    samples_path = directory / "samples.csv"
    rows = _read_checked(directory, "samples.csv", manifest)
    col = _columns(samples_path, rows[0], SAMPLE_COLUMNS)
    width = len(rows[0])
    values: dict[int, list[list[float]]] = {rid: [] for rid in meta}
    last_t: dict[int, float] = {}
    for line, row in enumerate(rows[1:], start=1):
        if len(row) != width:
            raise ModelFileError(f"{samples_path} row {line}: {len(row)} fields, header has {width}")
        try:
            run_id = int(row[col["run_id"]])
        except ValueError:
            raise ModelFileError(
                f"{samples_path} row {line}: run_id is not an integer: {row[col['run_id']]!r}"
            ) from None
        if run_id not in values:
            raise ModelFileError(f"{samples_path} row {line}: run_id {run_id} is not in runs.csv")
        sample = [_number(samples_path, line, c, row[col[c]]) for c in _EGO_COLUMNS]
        sample += [
            _number(samples_path, line, c, row[col[c]], allow_empty=True)
            for c in ("ped_x_m", "ped_y_m", "ped_walking")
        ]
        if run_id in last_t and not sample[0] > last_t[run_id]:
            raise ModelFileError(
                f"{samples_path} row {line}: t_s {sample[0]:g} is not after the run's "
                f"previous sample ({last_t[run_id]:g}); time must increase"
            )
        last_t[run_id] = sample[0]
        values[run_id].append(sample)
    runs = []
    for run_id, m in meta.items():
        data = np.asarray(values[run_id], dtype=float).reshape(-1, len(_EGO_COLUMNS) + 3)
        if len(data) == 0:
            raise ModelFileError(f"{samples_path}: run {run_id} has no samples")
        arrays: dict[str, Any] = {c: data[:, i] for i, c in enumerate(_EGO_COLUMNS)}
        runs.append(Run(**m, **arrays, ped_x_m=data[:, 7], ped_y_m=data[:, 8], ped_walking=data[:, 9]))
    return DemonstrationSet(tuple(runs), manifest, directory)
