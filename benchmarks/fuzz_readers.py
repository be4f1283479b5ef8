"""Fuzzing every file reader: mutated copies of the project's own valid files.

Each :class:`FuzzTarget` writes one valid file (or dataset folder) the way the project does,
and loads it with the reader a user calls. :func:`mutate` turns the file's bytes into a
hostile variant -- truncated, bytes flipped or inserted, re-encoded, a number replaced by a
huge, negative, non-finite or 5000-digit one, a value's type changed, lines repeated or
dropped, a parsed value replaced deep inside the structure -- and :func:`fuzz_file` loads it.
The contract: the reader either loads the file or raises the project's error
(:class:`preempt_base.PlannerError`), within a time bound. Anything else is a *crash*: its input is
kept, and it becomes a fixed test case (``tests/test_fuzz_readers.py``).

``preempt bench fuzz`` is the long run; the test suite runs a few examples per reader.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import random
import re
import shutil
import signal
import threading
import time
import tomllib
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

from preempt_base import InvalidInputError, ModelFileError, PlannerError, ScenarioFileError, require_range

__all__ = ["FUZZ_TARGETS", "FuzzFinding", "FuzzReport", "FuzzTarget", "format_fuzz_report", "fuzz_file",
           "mutate", "run_fuzz"]


@dataclass(frozen=True)
class FuzzTarget:
    """One reader and the valid file its mutations start from."""

    name: str
    """Name of the reader (``scenario-json``...)."""
    error: type[PlannerError]
    """The project error the reader raises for a bad file."""
    seed: Callable[[Path], Path]
    """Writes the valid file into a folder; returns the file to mutate."""
    load: Callable[[Path], object]
    """Reads the mutated file (given the mutated file's path)."""
    after_mutation: Callable[[Path], None] | None = None
    """Run on the mutated file before loading (a dataset's manifest gets its checksums back, so
    that the mutations reach the CSV reader behind the checksum check)."""
    needs: str | None = None
    """An optional module the reader needs (the target is skipped without it)."""


def _scenario(suffix: str) -> Callable[[Path], Path]:
    def seed(folder: Path) -> Path:
        from scenarios import save_scenario, study_scenario

        return save_scenario(study_scenario("truck-near-bi"), folder / f"scenario.{suffix}")
    return seed


def _load_scenario(path: Path) -> object:
    from scenarios import load_scenario

    return load_scenario(path)


def _packaged(package: str, resource: str, name: str) -> Callable[[Path], Path]:
    """A seed that copies a file shipped in ``package`` (``resource``, a path inside it) as ``name``."""

    def seed(folder: Path) -> Path:
        from importlib import resources

        target = folder / name
        target.write_bytes(resources.files(package).joinpath(resource).read_bytes())
        return target
    return seed


def _load_network(path: Path) -> object:
    from scenarios import load_network

    return load_network(path)


def _load_population(path: Path) -> object:
    from study.population import load_population_config

    return load_population_config(path)


def _calibration(folder: Path) -> Path:
    from study.recorder import default_calibration, save_calibration

    return save_calibration(default_calibration(), folder / "calibration.toml")


def _load_calibration(path: Path) -> object:
    from study.recorder import load_calibration

    return load_calibration(path)


def _script(folder: Path) -> Path:
    target = folder / "commands.csv"
    target.write_text("# a recorder command script\nt_s,steer,throttle,brake\n0.0,0.0,0.3,0.0\n"
                      "2.5,-0.1,0.2,0.0\n4.0,0.0,0.0,0.6\n", encoding="utf-8")
    return target


def _load_script(path: Path) -> object:
    from study.recorder import ScriptedSource

    return ScriptedSource(path)


def _load_models(path: Path) -> object:
    from constraints import ScenarioModelSet

    return ScenarioModelSet.load(path)


_DATASETS: dict[Path, Path] = {}  # seed folder -> its dataset, written once per run


def _dataset(name: str) -> Callable[[Path], Path]:
    def seed(folder: Path) -> Path:
        from study import run_study

        if folder not in _DATASETS:
            run_study(folder / "data", n_drivers=1, seed=3)
            _DATASETS[folder] = folder / "data"
        return _DATASETS[folder] / name
    return seed


def _refresh_checksums(mutated: Path) -> None:
    """Give the manifest the mutated table's checksum and row count (see FuzzTarget)."""
    manifest_path = mutated.parent / "manifest.json"
    manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    raw = mutated.read_bytes()
    manifest["files"][mutated.name] = {"sha256": hashlib.sha256(raw).hexdigest(),
                                       "rows": max(raw.count(b"\n") - 1, 0)}
    manifest_path.write_text(json.dumps(manifest), encoding="utf-8")


def _load_dataset(path: Path) -> object:
    from study import load_demonstrations

    return load_demonstrations(path.parent)


FUZZ_TARGETS: dict[str, FuzzTarget] = {t.name: t for t in (
    FuzzTarget("scenario-json", ScenarioFileError, _scenario("json"), _load_scenario),
    FuzzTarget("scenario-toml", ScenarioFileError, _scenario("toml"), _load_scenario),
    FuzzTarget("scenario-xml", ScenarioFileError, _scenario("xml"), _load_scenario, needs="commonroad"),
    FuzzTarget("network", ScenarioFileError, _packaged("scenarios", "default_network.json", "network.json"),
               _load_network),
    FuzzTarget("population", ScenarioFileError,
               _packaged("study", "default_population.toml", "population.toml"), _load_population),
    FuzzTarget("calibration", ScenarioFileError, _calibration, _load_calibration),
    FuzzTarget("command-script", ScenarioFileError, _script, _load_script),
    FuzzTarget("models", ModelFileError, _packaged("constraints", "data/default_models.json", "models.json"),
               _load_models),
    FuzzTarget("dataset-manifest", ModelFileError, _dataset("manifest.json"), _load_dataset),
    FuzzTarget("dataset-runs", ModelFileError, _dataset("runs.csv"), _load_dataset, _refresh_checksums),
    FuzzTarget("dataset-samples", ModelFileError, _dataset("samples.csv"), _load_dataset,
               _refresh_checksums),
)}
"""Every reader fuzzed, by name."""


# Mutations -----------------------------------------------------------------------------------
_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
_STRING = re.compile(rb'"[^"\n]{0,40}"')
_HOSTILE_NUMBERS = (b"1e308", b"-1e308", b"1e999", b"nan", b"inf", b"-inf", b"-0", b"0", b"-1",
                    b"1e-320", b"3.5e7", b"-20", b"1e12", b"9" * 25, b"9" * 400, b"9" * 5000,
                    b'"7"', b"[1, 2]", b"{}", b"true", b'""', b"0x10", b"1_000")
_HOSTILE_VALUES: tuple[object, ...] = (None, True, -1, 0, 10**40, -1e308, 1e308, float("nan"), "",
                                       "middle", "x" * 5000, [], [1, 2], {}, {"a": 1}, [[[[[]]]]],
                                       2.5, "9" * 5000)


def _truncate(r: random.Random, data: bytes) -> bytes:
    return data[:r.randrange(len(data) + 1)]


def _flip(r: random.Random, data: bytes) -> bytes:
    out = bytearray(data)
    for _ in range(r.randint(1, 8)):
        if out:
            out[r.randrange(len(out))] = r.randrange(256)
    return bytes(out)


def _insert(r: random.Random, data: bytes) -> bytes:
    at = r.randrange(len(data) + 1)
    junk = r.choice([b"\x00", b"\xff\xfe", b"\xed\xa0\x80", b"<!-- x -->", b"]]>", b"&lt;", b"{",
                     b"[", b"=", b",", b"\n", b'"', bytes(r.randrange(256) for _ in range(16))])
    return data[:at] + junk + data[at:]


def _encoding(r: random.Random, data: bytes) -> bytes:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return data
    choice = r.randrange(4)
    if choice == 0:
        return text.encode("utf-16")
    if choice == 1:
        return b"\xef\xbb\xbf" + data
    if choice == 2:
        return (text + "é").encode("latin-1", errors="replace")
    return text.replace("\n", "\r\n").encode("utf-8")


def _number(r: random.Random, data: bytes) -> bytes:
    matches = list(_NUMBER.finditer(data))
    if not matches:
        return data
    m = r.choice(matches)
    return data[:m.start()] + r.choice(_HOSTILE_NUMBERS) + data[m.end():]


def _string(r: random.Random, data: bytes) -> bytes:
    matches = list(_STRING.finditer(data))
    if not matches:
        return data
    m = r.choice(matches)
    return data[:m.start()] + r.choice([b"1.5", b'"middle"', b"[]", b'"' + b"x" * 3000 + b'"', b"{}",
                                        b'"\\u0000"', b'"\\ud800"']) + data[m.end():]


def _lines(r: random.Random, data: bytes) -> bytes:
    lines = data.split(b"\n")
    if len(lines) < 2:
        return data
    i = r.randrange(len(lines))
    j = min(len(lines), i + r.randint(1, 12))
    if r.random() < 0.5:
        return b"\n".join(lines[:i] + lines[j:])
    return b"\n".join(lines[:j] + lines[i:j] * r.choice([2, 10, 1500]) + lines[j:])


def _leaves(value: object, trail: tuple = ()) -> Iterator[tuple]:
    if isinstance(value, dict):
        for key, child in value.items():
            yield (*trail, key)
            yield from _leaves(child, (*trail, key))
    elif isinstance(value, list):
        for index, child in enumerate(value[:50]):
            yield (*trail, index)
            yield from _leaves(child, (*trail, index))


def _structure(r: random.Random, data: bytes, fmt: str) -> bytes:
    """Replace one value deep inside a parsed JSON/TOML document, and write it back."""
    try:
        document = json.loads(data) if fmt == "json" else tomllib.loads(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError):  # an earlier mutation nested it deep
        return data
    places = list(_leaves(document))
    if not places:
        return data
    trail = r.choice(places)
    holder = document
    for key in trail[:-1]:
        holder = holder[key]
    value = r.choice(_HOSTILE_VALUES)
    if r.random() < 0.2 and isinstance(holder, dict):
        holder.pop(trail[-1])  # a field that is missing
    else:
        holder[trail[-1]] = value
    if fmt == "json":
        return json.dumps(document).encode("utf-8")
    from scenarios import _toml

    try:
        return _toml.dumps(cast(dict, _without_none(document))).encode("utf-8")
    except TypeError:
        return data


def _without_none(value: object) -> object:
    if isinstance(value, dict):
        return {k: _without_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_without_none(v) for v in value if v is not None]
    return value


_BYTE_MUTATIONS = (_truncate, _flip, _insert, _encoding, _number, _string, _lines)


def mutate(r: random.Random, data: bytes, fmt: str) -> bytes:
    """One hostile variant of ``data`` (a file of format ``fmt``): one to three mutations."""
    for _ in range(r.randint(1, 3)):
        if fmt in ("json", "toml") and r.random() < 0.35:
            data = _structure(r, data, fmt)
        else:
            data = r.choice(_BYTE_MUTATIONS)(r, data)
    return data


# Running -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FuzzFinding:
    """A mutated file a reader did not handle by the contract."""

    reader: str
    """The reader."""
    kind: str
    """``"crash"`` (an exception that is not the project's) or ``"slow"`` (over the time bound)."""
    error: str
    """The exception's type and message, or the time taken."""
    where: str
    """The innermost frame of the traceback (file:line function)."""
    data: bytes = field(repr=False)
    """The mutated file's bytes."""


@dataclass(frozen=True)
class FuzzReport:
    """What a fuzzing run tried and found."""

    readers: tuple[str, ...]
    """Readers fuzzed."""
    files_tried: dict[str, int]
    """Mutated files loaded per reader."""
    loaded: dict[str, int]
    """Of those, how many loaded (the rest raised the project's error)."""
    slowest_s: dict[str, float]
    """Longest load per reader [s]."""
    findings: tuple[FuzzFinding, ...]
    """Crashes and slow files."""
    skipped: tuple[str, ...]
    """Readers not fuzzed (their optional module is missing)."""

    @property
    def crashes(self) -> int:
        """Number of findings of kind ``crash``."""
        return sum(f.kind == "crash" for f in self.findings)


class _TimeBoundError(Exception):
    """Raised inside a load that ran past its time bound."""


@contextlib.contextmanager
def _time_bound(seconds: float) -> Iterator[None]:
    """Interrupt the block after ``seconds`` (main thread only; elsewhere it only measures)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def expire(signum: int, frame: object) -> None:
        raise _TimeBoundError

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def fuzz_file(target: FuzzTarget, data: bytes, original: Path, time_bound_s: float
              ) -> tuple[bool, float, FuzzFinding | None]:
    """Load ``data`` in place of ``original`` with ``target``'s reader.

    Returns (loaded, seconds, finding): ``finding`` is None when the reader loaded the file or
    raised the project's error within ``time_bound_s``. ``original`` is restored afterwards.
    """
    keep = original.read_bytes()
    manifest = original.parent / "manifest.json"
    keep_manifest = manifest.read_bytes() if target.after_mutation is not None else None
    try:
        original.write_bytes(data)
        if target.after_mutation is not None:
            target.after_mutation(original)
        start = time.perf_counter()
        loaded, finding = False, None
        try:
            with _time_bound(time_bound_s):
                target.load(original)
            loaded = True
        except PlannerError:
            pass
        except _TimeBoundError:
            finding = FuzzFinding(target.name, "slow", f"over {time_bound_s:g} s", "", data)
        except Exception as error:  # the contract is broken: record what and where
            frame = traceback.extract_tb(error.__traceback__)[-1]
            finding = FuzzFinding(target.name, "crash", f"{type(error).__name__}: {error}"[:300],
                                  f"{Path(frame.filename).name}:{frame.lineno} {frame.name}", data)
        elapsed = time.perf_counter() - start
        if finding is None and elapsed > time_bound_s:
            finding = FuzzFinding(target.name, "slow", f"{elapsed:.2f} s", "", data)
        return loaded, elapsed, finding
    finally:
        original.write_bytes(keep)
        if keep_manifest is not None:
            manifest.write_bytes(keep_manifest)


def _format_of(path: Path) -> str:
    return path.suffix.lower().lstrip(".")


def available_targets(names: list[str] | None = None) -> tuple[list[FuzzTarget], list[str]]:
    """The targets named (all by default) whose optional modules are present, and the others."""
    import importlib.util

    if names is not None:
        unknown = sorted(set(names) - set(FUZZ_TARGETS))
        if unknown:
            raise InvalidInputError(f"unknown readers {unknown}; known: {sorted(FUZZ_TARGETS)}")
    chosen = [FUZZ_TARGETS[n] for n in (names or FUZZ_TARGETS)]
    present = [t for t in chosen if t.needs is None or importlib.util.find_spec(t.needs) is not None]
    return present, [t.name for t in chosen if t not in present]


def run_fuzz(workdir: Path, examples: int, seed: int = 0, readers: list[str] | None = None,
             time_bound_s: float = 10.0, progress: Callable[[int], None] | None = None) -> FuzzReport:
    """Fuzz every reader with ``examples`` mutated files each, in ``workdir`` (a scratch folder).

    Raises
    ------
    InvalidInputError
        ``examples`` or ``time_bound_s`` out of range, or an unknown reader name.
    """
    require_range("examples", examples, 0, 10_000_000)
    require_range("time_bound_s", time_bound_s, 0.0, 3600.0, unit="s")
    targets, skipped = available_targets(readers)
    r = random.Random(seed)
    tried: dict[str, int] = {}
    loaded: dict[str, int] = {}
    slowest: dict[str, float] = {}
    findings: list[FuzzFinding] = []
    for target in targets:
        folder = workdir / target.name
        folder.mkdir(parents=True, exist_ok=True)
        original = target.seed(folder)
        valid = original.read_bytes()
        fmt = _format_of(original)
        tried[target.name] = loaded[target.name] = 0
        slowest[target.name] = 0.0
        for _ in range(int(examples)):
            ok, seconds, finding = fuzz_file(target, mutate(r, valid, fmt), original, time_bound_s)
            tried[target.name] += 1
            loaded[target.name] += ok
            slowest[target.name] = max(slowest[target.name], seconds)
            if finding is not None:
                findings.append(finding)
            if progress is not None:
                progress(1)
        shutil.rmtree(folder, ignore_errors=True)
    return FuzzReport(tuple(t.name for t in targets), tried, loaded, slowest, tuple(findings),
                      tuple(skipped))


def format_fuzz_report(report: FuzzReport) -> str:
    """The run as a table, then one line per finding."""
    lines = [f"{'reader':<18}{'files':>8}{'loaded':>8}{'refused':>9}{'slowest [s]':>13}"]
    for name in report.readers:
        n, ok = report.files_tried[name], report.loaded[name]
        lines.append(f"{name:<18}{n:>8}{ok:>8}{n - ok:>9}{report.slowest_s[name]:>13.3f}")
    total = sum(report.files_tried.values())
    lines.append(f"readers covered: {len(report.readers)}; files tried: {total}; crashes found: "
                 f"{report.crashes}; slow files: {len(report.findings) - report.crashes}")
    if report.skipped:
        lines.append(f"skipped (optional module missing): {', '.join(report.skipped)}")
    lines.extend(f"  {f.kind} {f.reader}: {f.error} at {f.where}" for f in report.findings)
    return "\n".join(lines)
