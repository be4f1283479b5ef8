"""Streamed, resumable sweeps of closed-loop episodes, locally or on a Dask cluster.

An episode is named by an :class:`EpisodeSpec` (scenario family, variation, policy, seed) and
produces one JSON-serialisable record. :func:`run_sweep` runs every episode not yet on disk and
appends each record to a JSON Lines file as soon as it arrives (one line per episode, flushed and
``fsync``-ed), so

* memory stays bounded: records are never accumulated, and at most a fixed number of episodes
  is in flight at a time;
* an interrupted sweep resumes where it stopped: on start the file is scanned, a torn last
  line (a crash mid-write) is cut off, and every episode whose key is already recorded is
  skipped, so nothing is duplicated or lost.

Executors: ``"local"`` (a process pool on all cores by default, or in-process with one worker)
and ``"dask"`` (``distributed.Client(address)``). Episodes are deterministic functions of their
spec, so both give the same records apart from the fields listed in :data:`TIMING_FIELDS`.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from common import InvalidInputError, PlannerError

__all__ = [
    "TIMING_FIELDS",
    "EpisodeSpec",
    "SweepSummary",
    "read_records",
    "run_sweep",
]

TIMING_FIELDS = ("cycle_time_median_ms", "cycle_time_p99_ms", "cycle_time_max_ms",
                 "cycle_time_histogram", "wall_time_s")
"""Record fields that measure wall-clock time and therefore differ between runs."""

EpisodeFunction = Callable[["EpisodeSpec"], dict[str, Any]]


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
        """Inverse of :attr:`key`."""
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


def _scan_existing(path: Path) -> set[str]:
    """Keys already recorded; cuts a torn trailing line so appends start on a clean line."""
    done: set[str] = set()
    if not path.exists():
        return done
    good_end = 0
    with path.open("rb") as handle:
        offset = 0
        for raw in handle:
            offset += len(raw)
            if not raw.endswith(b"\n"):
                break
            try:
                record = json.loads(raw)
                key = record["key"]
            except (ValueError, KeyError, TypeError):
                break
            done.add(key)
            good_end = offset
    if good_end != path.stat().st_size:
        with path.open("r+b") as handle:
            handle.truncate(good_end)
            handle.flush()
            os.fsync(handle.fileno())
    return done


def read_records(path: str | Path) -> Iterator[dict[str, Any]]:
    """Stream the records of a sweep file (a torn last line is ignored)."""
    path = Path(path)
    if not path.exists():
        raise InvalidInputError(f"sweep file {path} does not exist")
    with path.open("rb") as handle:
        for raw in handle:
            if not raw.endswith(b"\n"):
                return
            try:
                yield json.loads(raw)
            except ValueError:
                return


def _call(run_fn: EpisodeFunction, spec: EpisodeSpec) -> dict[str, Any]:
    record = dict(run_fn(spec))
    record["key"] = spec.key
    record.update({k: v for k, v in asdict(spec).items() if k not in record})
    return record


def _iter_local(run_fn: EpisodeFunction, specs: list[EpisodeSpec], workers: int,
                in_flight: int) -> Iterator[dict[str, Any]]:
    if workers == 1:
        for spec in specs:
            yield _call(run_fn, spec)
        return
    context = multiprocessing.get_context("forkserver" if os.name == "posix" else "spawn")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        yield from _bounded(lambda spec: pool.submit(_call, run_fn, spec), specs, in_flight,
                            lambda fut: fut.result(), lambda futs: cf.wait(
                                futs, return_when=cf.FIRST_COMPLETED).done)


def _iter_dask(run_fn: EpisodeFunction, specs: list[EpisodeSpec], address: str | None,
               in_flight: int) -> Iterator[dict[str, Any]]:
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


def _bounded(submit: Callable[[EpisodeSpec], Any], specs: list[EpisodeSpec], in_flight: int,
             result: Callable[[Any], dict[str, Any]],
             wait_any: Callable[[set[Any]], set[Any]]) -> Iterator[dict[str, Any]]:
    """Keep at most ``in_flight`` episodes submitted; yield records as they complete."""
    pending: set[Any] = set()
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
    out_path.parent.mkdir(parents=True, exist_ok=True)
    unique: dict[str, EpisodeSpec] = {}
    for spec in episodes:
        unique.setdefault(spec.key, spec)
    done = _scan_existing(out_path)
    todo = [spec for key, spec in unique.items() if key not in done]
    in_flight = max_in_flight or 4 * workers
    if executor == "dask":
        stream = _iter_dask(run_fn, todo, address, in_flight)
    else:
        stream = _iter_local(run_fn, todo, workers, in_flight)

    from tqdm import tqdm

    n_run = 0
    with out_path.open("a", encoding="utf-8") as handle, tqdm(
        total=len(todo), disable=not progress, unit="episode", desc="episodes"
    ) as bar:
        for record in stream:
            handle.write(json.dumps(record, allow_nan=True, sort_keys=True) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
            n_run += 1
            bar.update(1)
    return SweepSummary(path=out_path, n_requested=len(unique), n_run=n_run,
                        n_skipped=len(unique) - len(todo))
