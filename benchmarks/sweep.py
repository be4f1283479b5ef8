"""Streamed, resumable sweeps of closed-loop episodes, locally or on a Dask cluster.

An episode is named by an :class:`EpisodeSpec` (scenario family, variation, policy, seed) and
produces one JSON-serialisable record. :func:`run_sweep` runs every episode not yet on disk and
appends each record to a JSON Lines file as soon as it arrives (one line per episode, flushed and
``fsync``-ed), so

* memory stays bounded: records are never accumulated, and at most a fixed number of episodes
  is in flight at a time;
* an interrupted sweep resumes where it stopped: on start the file is scanned, a torn last
  line (a crash mid-write: no line end) is cut off, and every episode whose key is already
  recorded is skipped, so nothing is duplicated or lost;
* nothing else is ever deleted: a corrupt line anywhere else (an edit, a disk error) is moved
  to a side file ``<name>.quarantine.jsonl`` next to the records, reported in the summary and
  the log, and its episode is run again;
* a sweep folder records its settings (``<name>.settings.json``, e.g. the perception latency and
  the model file's checksum); resuming with other settings is refused with a message naming
  them, so records of different experiments are never mixed;
* worker processes exit when the sweep's process dies, even after ``kill -9`` (a parent-death
  signal on Linux and a watchdog thread everywhere), so no worker, forkserver or resource
  tracker is left behind.

Executors: ``"local"`` (a process pool on all cores by default, or in-process with one worker)
and ``"dask"`` (``distributed.Client(address)``). Episodes are deterministic functions of their
spec, so both give the same records apart from the fields listed in :data:`TIMING_FIELDS`.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Hashable, Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal, TypeVar

from preempt_base import InvalidInputError, PlannerError
from preempt_base.atomic import atomic_open, atomic_write_text, output_error
from preempt_base.json_output import JsonObject, JsonValue, to_json
from preempt_base.scratch import process_alive

_LOG = logging.getLogger(__name__)

__all__ = [
    "TIMING_FIELDS",
    "EpisodeSpec",
    "SettingsMismatchError",
    "SweepSummary",
    "quarantine_path",
    "read_records",
    "run_sweep",
    "settings_path",
]

TIMING_FIELDS = ("cycle_time_median_ms", "cycle_time_p99_ms", "cycle_time_max_ms",
                 "cycle_time_histogram", "wall_time_s")
"""Record fields that measure wall-clock time and therefore differ between runs."""

EpisodeFunction = Callable[["EpisodeSpec"], Mapping[str, JsonValue]]
"""Runs one episode and returns its record, a JSON object (:func:`run_sweep`)."""

# An executor's handle of one submitted episode: a concurrent.futures or a Dask future.
_Future = TypeVar("_Future", bound=Hashable)


class SettingsMismatchError(InvalidInputError):
    """A sweep was asked to resume records made with other settings."""

    def __init__(self, folder: Path, differences: list[str]) -> None:
        self.folder = folder
        """The folder holding the records."""
        self.differences = differences
        """One ``"name: on disk X, asked Y"`` per setting that differs."""
        super().__init__(
            f"{folder} holds a sweep run with other settings ({'; '.join(differences)}); resume it "
            "with the same settings, choose another output folder, or pass overwrite=True to "
            "discard its records")


@dataclass(frozen=True)
class EpisodeSpec:
    """The identity of one episode; everything about it follows from these four fields."""

    family: str
    """Scenario family, e.g. a study scenario name, ``"two-hazards-overlap"`` or ``"random"``."""
    variation: int
    """Index of the variation within the family (which random variation, which layout)."""
    policy: str
    """Driving policy: ``"lane-keeping"``, ``"rule"``, ``"learned"`` or ``"human"``."""
    seed: int
    """Seed of the episode's random draws (pedestrian emergence, driver, traffic)."""

    def __post_init__(self) -> None:
        for name in ("family", "policy"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value or "/" in value:
                raise InvalidInputError(f"EpisodeSpec.{name} must be a non-empty string without '/', "
                                        f"got {value!r}")
        for name in ("variation", "seed"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise InvalidInputError(f"EpisodeSpec.{name} must be a non-negative integer, "
                                        f"got {value!r}")

    @property
    def key(self) -> str:
        """Unique text key of the episode, stored in its record."""
        return f"{self.family}/{self.variation}/{self.policy}/{self.seed}"

    @classmethod
    def from_key(cls, key: str) -> EpisodeSpec:
        """Inverse of :attr:`key`.

        Parameters
        ----------
        key
            A key as :attr:`key` writes it.
        """
        parts = key.split("/")
        if len(parts) != 4:
            raise InvalidInputError(f"episode key must be 'family/variation/policy/seed', got {key!r}")
        return cls(parts[0], int(parts[1]), parts[2], int(parts[3]))


@dataclass(frozen=True)
class SweepSummary:
    """What a call of :func:`run_sweep` did."""

    path: Path
    """The JSON Lines file holding every record."""
    n_requested: int
    """Distinct episodes asked for."""
    n_run: int
    """Episodes run by this call."""
    n_skipped: int
    """Episodes already recorded by an earlier call, not run again."""
    n_quarantined: int = 0
    """Corrupt lines found in the records by this call and moved to :attr:`quarantine`."""
    quarantine: Path | None = None
    """The side file holding every corrupt line ever found (None when there never was one)."""
    n_torn: int = 0
    """Torn last lines (an interrupted write) cut off by this call: 0 or 1."""


def settings_path(records_path: str | Path) -> Path:
    """The file recording a sweep's settings, next to its records."""
    records_path = Path(records_path)
    return records_path.with_name(f"{records_path.stem}.settings.json")


def quarantine_path(records_path: str | Path) -> Path:
    """The side file that keeps the corrupt lines found in a sweep's records."""
    records_path = Path(records_path)
    return records_path.with_name(f"{records_path.stem}.quarantine.jsonl")


def _parse(raw: bytes) -> JsonObject | None:
    """The record of one line, or None when it is not a JSON object with a string ``key``."""
    try:
        record = json.loads(raw)
    except ValueError:
        return None
    if not isinstance(record, dict) or not isinstance(record.get("key"), str):
        return None
    return record


def _scan_existing(path: Path) -> tuple[set[str], int, int]:
    """Keys already recorded, corrupt lines quarantined, torn lines cut.

    Only a torn last line (no line end: the process died while appending it) is cut. Any other
    line that does not parse is moved to :func:`quarantine_path` and the records file is
    rewritten atomically without it, so appends continue on clean lines and nothing is lost.
    """
    done: set[str] = set()
    if not path.exists():
        return done, 0, 0
    # Streamed twice at most (scan, then rewrite only if something was wrong), so memory stays
    # bounded by one line however long the sweep.
    bad: list[int] = []
    torn = 0
    try:
        with path.open("rb") as handle:
            for number, raw in enumerate(handle, start=1):
                if not raw.endswith(b"\n"):
                    torn = 1  # only the last line can lack its line end
                    _LOG.warning("%s: cut a torn last line of %d bytes (an interrupted write)",
                                 path, len(raw))
                    break
                record = _parse(raw) if raw.strip() else None
                if record is not None:
                    done.add(str(record["key"]))  # a string: _parse checked it
                elif raw.strip():
                    bad.append(number)
        if not bad and not torn:
            return done, 0, 0
        side = quarantine_path(path)
        bad_lines = set(bad)
        with path.open("rb") as source, atomic_open(path, "wb") as clean:
            quarantined = side.open("ab") if bad else None
            try:
                for number, raw in enumerate(source, start=1):
                    if not raw.endswith(b"\n"):
                        break
                    if number in bad_lines:
                        quarantined.write(raw)  # type: ignore[union-attr]
                    else:
                        clean.write(raw)
                if quarantined is not None:
                    quarantined.flush()
                    os.fsync(quarantined.fileno())
            finally:
                if quarantined is not None:
                    quarantined.close()
    except OSError as error:
        if isinstance(error, PlannerError):
            raise
        raise output_error(path, error, "repair") from None
    if bad:
        _LOG.warning("%s: %d corrupt line(s) (line %s) moved to %s; their episodes run again",
                     path, len(bad), ", ".join(str(n) for n in bad[:10]), side)
    return done, len(bad), torn


def _check_settings(records: Path, settings: Mapping[str, object], overwrite: bool) -> None:
    """Refuse to resume a sweep whose recorded settings differ; record them for a new one."""
    stored_path = settings_path(records)
    wanted: JsonObject = json.loads(to_json(dict(settings), sort_keys=True))
    has_records = records.exists() and records.stat().st_size > 0
    if overwrite:
        for stale in (records, quarantine_path(records)):
            try:
                stale.unlink()
            except FileNotFoundError:
                pass
            except OSError as error:
                raise output_error(stale, error, "remove") from None
    elif stored_path.exists() or has_records:
        stored: JsonValue = {}
        if stored_path.exists():
            try:
                stored = json.loads(stored_path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as error:
                raise InvalidInputError(
                    f"{stored_path}: the sweep's settings cannot be read ({error}); "
                    "pass overwrite=True (--overwrite) to start the sweep again") from None
        if stored != wanted:
            keys = sorted(set(stored) | set(wanted)) if isinstance(stored, dict) else sorted(wanted)
            diff = [f"{k}: on disk {stored.get(k, 'unset') if isinstance(stored, dict) else '?'}, "
                    f"asked {wanted.get(k, 'unset')}" for k in keys
                    if not isinstance(stored, dict) or stored.get(k) != wanted.get(k)]
            raise SettingsMismatchError(records.parent, diff)
        if stored_path.exists():
            return
    atomic_write_text(stored_path, to_json(wanted, indent=2, sort_keys=True) + "\n")


def read_records(path: str | Path) -> Iterator[JsonObject]:
    """Stream the records of a sweep file (a torn last line and corrupt lines are skipped).

    Parameters
    ----------
    path
        A sweep's ``episodes.jsonl`` file.
    """
    path = Path(path)
    if not path.exists():
        raise InvalidInputError(f"sweep file {path} does not exist")
    with path.open("rb") as handle:
        for raw in handle:
            if not raw.endswith(b"\n"):
                return
            record = _parse(raw)
            if record is not None:
                yield record


def _exit_with_parent(parent_pid: int) -> None:
    """Worker initializer: end this worker when the sweep's process is gone.

    Without it, a ``kill -9`` of the sweep leaves the pool's workers (and, through them, the
    resource tracker) running forever. On Linux the kernel sends SIGTERM when our parent (the
    forkserver, which itself exits when the sweep's process dies) exits; a daemon thread also
    polls, for other systems and for the moment before ``prctl`` took effect.
    """
    original_ppid = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            libc.prctl(pr_set_pdeathsig, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl: the thread remains
            pass

    def watch() -> None:
        while True:
            if os.getppid() != original_ppid or not process_alive(parent_pid):
                os._exit(1)
            time.sleep(0.5)

    if os.getppid() != original_ppid or not process_alive(parent_pid):  # pragma: no cover - died already
        os._exit(1)
    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _call(run_fn: EpisodeFunction, spec: EpisodeSpec) -> JsonObject:
    record = dict(run_fn(spec))
    record["key"] = spec.key
    record.update({k: v for k, v in asdict(spec).items() if k not in record})
    return record


def _iter_local(run_fn: EpisodeFunction, specs: list[EpisodeSpec], workers: int,
                in_flight: int) -> Iterator[JsonObject]:
    if workers == 1:
        for spec in specs:
            yield _call(run_fn, spec)
        return
    context = multiprocessing.get_context("forkserver" if os.name == "posix" else "spawn")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_exit_with_parent,
                                initargs=(os.getpid(),)) as pool:
        def submit(spec: EpisodeSpec) -> cf.Future[JsonObject]:
            return pool.submit(_call, run_fn, spec)

        def wait_any(futures: set[cf.Future[JsonObject]]) -> set[cf.Future[JsonObject]]:
            return cf.wait(futures, return_when=cf.FIRST_COMPLETED).done

        yield from _bounded(submit, specs, in_flight, lambda fut: fut.result(), wait_any)


def _iter_dask(run_fn: EpisodeFunction, specs: list[EpisodeSpec], address: str | None,
               in_flight: int) -> Iterator[JsonObject]:
    try:
        from distributed import Client, wait
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise PlannerError('the dask executor needs dask.distributed: '
                           'pip install "preemptive-planner[distributed]"') from error
    if not address:
        raise InvalidInputError("the dask executor needs --address HOST:PORT of a running scheduler")
    with Client(address) as client:
        yield from _bounded(
            lambda spec: client.submit(_call, run_fn, spec, pure=False, key=f"episode-{spec.key}"),
            specs, in_flight, lambda fut: fut.result(),
            lambda futs: wait(list(futs), return_when="FIRST_COMPLETED").done,
        )


def _bounded(submit: Callable[[EpisodeSpec], _Future], specs: list[EpisodeSpec], in_flight: int,
             result: Callable[[_Future], JsonObject],
             wait_any: Callable[[set[_Future]], set[_Future]]) -> Iterator[JsonObject]:
    """Keep at most ``in_flight`` episodes submitted; yield records as they complete."""
    pending: set[_Future] = set()
    queue = iter(specs)
    for spec in queue:
        pending.add(submit(spec))
        if len(pending) >= in_flight:
            break
    while pending:
        done = wait_any(pending)
        for fut in done:
            pending.discard(fut)
            yield result(fut)
            nxt = next(queue, None)
            if nxt is not None:
                pending.add(submit(nxt))


def run_sweep(
    episodes: Iterable[EpisodeSpec],
    out_path: str | Path,
    run_fn: EpisodeFunction,
    *,
    executor: Literal["local", "dask"] = "local",
    address: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    max_in_flight: int | None = None,
    settings: Mapping[str, object] | None = None,
    overwrite: bool = False,
) -> SweepSummary:
    """Run every episode not yet recorded in ``out_path`` and append its record there.

    Parameters
    ----------
    episodes
        The episodes of the sweep (duplicates are run once).
    out_path
        JSON Lines file; created if missing, appended to (resumed) if present.
    run_fn
        ``run_fn(spec) -> dict``, a picklable module-level function (or instance). The record
        gets the spec's fields and ``key`` added. Worker processes are started with
        ``forkserver``, so a calling script needs the usual ``if __name__ == "__main__":`` guard.
    executor
        ``"local"`` (process pool) or ``"dask"`` (needs ``address``).
    address
        ``HOST:PORT`` of a Dask scheduler for ``executor="dask"``.
    workers
        Local worker processes; default all cores; 1 runs in this process.
    progress
        Show a tqdm progress bar.
    max_in_flight
        Most episodes submitted at once (bounds memory); default 4 per worker.
    settings
        Everything besides the episode keys that the records depend on (JSON-serialisable), kept
        in :func:`settings_path`. Resuming with different settings raises
        :class:`InvalidInputError`; None means no settings.
    overwrite
        Discard the records on disk and start again (with ``settings``).

    Returns
    -------
    SweepSummary
    """
    if executor not in ("local", "dask"):
        raise InvalidInputError(f"executor must be 'local' or 'dask', got {executor!r}")
    workers = workers if workers is not None else (os.cpu_count() or 1)
    if not isinstance(workers, int) or workers < 1:
        raise InvalidInputError(f"workers must be a positive integer, got {workers!r}")
    out_path = Path(out_path)
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise output_error(out_path.parent, error, "create") from None
    unique: dict[str, EpisodeSpec] = {}
    for spec in episodes:
        unique.setdefault(spec.key, spec)
    _check_settings(out_path, settings or {}, overwrite)
    done, n_bad, n_torn = _scan_existing(out_path)
    todo = [spec for key, spec in unique.items() if key not in done]
    in_flight = max_in_flight or 4 * workers
    if executor == "dask":
        stream = _iter_dask(run_fn, todo, address, in_flight)
    else:
        stream = _iter_local(run_fn, todo, workers, in_flight)

    from tqdm import tqdm

    n_run = 0
    try:
        with out_path.open("ab") as handle, tqdm(
            total=len(todo), disable=not progress, unit="episode", desc="episodes"
        ) as bar:
            for record in stream:
                # One write per record: a crash leaves at most a torn last line, never a mix.
                handle.write((to_json(record, sort_keys=True) + "\n").encode("utf-8"))
                handle.flush()
                os.fsync(handle.fileno())
                n_run += 1
                bar.update(1)
    except OSError as error:
        raise output_error(out_path, error, "append to") from None
    side = quarantine_path(out_path)
    return SweepSummary(path=out_path, n_requested=len(unique), n_run=n_run,
                        n_skipped=len(unique) - len(todo), n_quarantined=n_bad,
                        quarantine=side if side.exists() else None, n_torn=n_torn)
