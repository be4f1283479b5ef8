"""Sweep machinery: streaming, resume without duplicates or loss, process pool and Dask."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import EpisodeSpec, read_records, run_sweep
from preempt_base import InvalidInputError
from tests.conftest import require_extra


def toy_episode(spec: EpisodeSpec) -> dict:
    """A deterministic stand-in episode: a seeded random walk."""
    rng = np.random.default_rng([spec.seed, spec.variation])
    return {"value": float(rng.standard_normal(50).cumsum()[-1]), "wall_time_s": 0.0}


class InterruptError(RuntimeError):
    pass


def interrupting_episode(spec: EpisodeSpec) -> dict:
    if spec.seed == 7:
        raise InterruptError("simulated crash")
    return toy_episode(spec)


def _specs(n: int) -> list[EpisodeSpec]:
    return [EpisodeSpec("fam", i % 3, "p", i) for i in range(n)]


def test_spec_key_round_trip_and_validation():
    spec = EpisodeSpec("van-near-uni", 2, "learned", 11)
    assert EpisodeSpec.from_key(spec.key) == spec
    with pytest.raises(InvalidInputError, match=r"EpisodeSpec\.seed must be a non-negative integer"):
        EpisodeSpec("f", 0, "p", -1)
    with pytest.raises(InvalidInputError, match=r"EpisodeSpec\.family"):
        EpisodeSpec("a/b", 0, "p", 1)


def test_resume_after_crash_neither_duplicates_nor_loses(tmp_path):
    out = tmp_path / "sweep.jsonl"
    specs = _specs(12)
    with pytest.raises(InterruptError):
        run_sweep(specs, out, interrupting_episode, workers=1, progress=False)
    partial = [r["key"] for r in read_records(out)]
    assert partial == [s.key for s in specs[:7]]
    # a crash in the middle of writing leaves a torn line; it is cut off on resume
    with out.open("a") as handle:
        handle.write('{"key": "fam/1/p/7", "val')
    summary = run_sweep(specs, out, toy_episode, workers=1, progress=False)
    assert (summary.n_run, summary.n_skipped) == (5, 7)
    keys = [r["key"] for r in read_records(out)]
    assert sorted(keys) == sorted(s.key for s in specs) and len(keys) == len(set(keys))
    again = run_sweep(specs + specs, out, toy_episode, workers=1, progress=False)
    assert (again.n_requested, again.n_run) == (12, 0)
    for line in out.read_text().splitlines():
        json.loads(line)


def test_process_pool_equals_in_process(tmp_path):
    specs = _specs(20)
    run_sweep(specs, tmp_path / "a.jsonl", toy_episode, workers=1, progress=False)
    run_sweep(specs, tmp_path / "b.jsonl", toy_episode, workers=2, progress=False, max_in_flight=3)
    a = {r["key"]: r for r in read_records(tmp_path / "a.jsonl")}
    b = {r["key"]: r for r in read_records(tmp_path / "b.jsonl")}
    assert a == b and len(a) == 20


def test_bad_executor_arguments(tmp_path):
    with pytest.raises(InvalidInputError, match="executor must be 'local' or 'dask'"):
        run_sweep([], tmp_path / "x.jsonl", toy_episode, executor="spark")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="workers must be a positive integer"):
        run_sweep([], tmp_path / "x.jsonl", toy_episode, workers=0)
    with pytest.raises(InvalidInputError, match="needs --address"):
        run_sweep(_specs(1), tmp_path / "x.jsonl", toy_episode, executor="dask")


@require_extra('distributed')
def test_dask_cluster_run_equals_local_run(tmp_path):
    """The same benchmark episodes on a real distributed.LocalCluster give the local records."""
    from distributed import LocalCluster

    from benchmarks import TIMING_FIELDS, run_benchmark_episode

    # Human-driven episodes: the planner's determinism is covered by the closed-loop tests, and
    # a planner episode would make the worker build (JIT-compile) the MPC first.
    specs = [EpisodeSpec("van-near-uni", 0, "human", 2), EpisodeSpec("random", 5, "human", 5),
             EpisodeSpec("two-hazards-gap", 0, "human", 1), EpisodeSpec("network", 3, "human", 4),
             EpisodeSpec("truck-far-bi", 0, "human", 9)]
    run_sweep(specs, tmp_path / "local.jsonl", run_benchmark_episode, workers=1, progress=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        summary = run_sweep(specs, tmp_path / "dask.jsonl", run_benchmark_episode, executor="dask",
                            address=cluster.scheduler_address, progress=False)
    assert summary.n_run == 5

    def strip(path):
        # compared as JSON text, so NaN fields compare equal
        return {r["key"]: json.dumps({k: v for k, v in r.items() if k not in TIMING_FIELDS}, sort_keys=True)
                for r in read_records(path)}

    local, dask = strip(tmp_path / "local.jsonl"), strip(tmp_path / "dask.jsonl")
    assert local == dask and len(local) == 5
    assert {json.loads(r)["outcome"] for r in local.values()} <= {"goal", "collision", "timeout"}


def bulky_episode(spec: EpisodeSpec) -> dict:
    """A record a few times larger than a real one (~7 kB)."""
    return {"payload": [float(spec.seed)] * 1000}


def test_sweep_memory_does_not_grow_with_episodes(tmp_path):
    import tracemalloc

    specs = [EpisodeSpec("fam", 0, "p", i) for i in range(400)]
    tracemalloc.start()
    run_sweep(specs, tmp_path / "big.jsonl", bulky_episode, workers=1, progress=False)
    _current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    size = (tmp_path / "big.jsonl").stat().st_size
    assert size > 2_500_000  # megabytes written ...
    # Held in memory, 400 such records would take over 12 MB (a list of 1000 floats is ~32 kB).
    assert peak < 3_000_000
