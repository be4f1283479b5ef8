"""Items 2, 3 and 10 of the robustness issue: a sweep folder keeps its settings, corrupt lines are
quarantined rather than deleted, and workers do not outlive a killed sweep."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchmarks import EpisodeSpec, read_records, run_sweep
from benchmarks.sweep import quarantine_path, settings_path
from preempt_base import InvalidInputError
from preempt_cli import main

ROOT = Path(__file__).resolve().parents[2]


def toy_episode(spec: EpisodeSpec) -> dict:
    return {"value": spec.seed * 2.0, "pid": os.getpid()}


def slow_episode(spec: EpisodeSpec) -> dict:
    time.sleep(0.2)
    return {"value": spec.seed * 2.0, "pid": os.getpid()}


def _specs(n: int) -> list[EpisodeSpec]:
    return [EpisodeSpec("fam", 0, "p", i) for i in range(n)]


def test_resuming_with_other_settings_is_refused(tmp_path):
    out = tmp_path / "episodes.jsonl"
    run_sweep(_specs(4), out, toy_episode, workers=1, progress=False, settings={"latency_s": 0.3})
    assert json.loads(settings_path(out).read_text()) == {"latency_s": 0.3}
    again = run_sweep(_specs(6), out, toy_episode, workers=1, progress=False, settings={"latency_s": 0.3})
    assert (again.n_run, again.n_skipped) == (2, 4)
    with pytest.raises(InvalidInputError, match=r"other settings \(latency_s: on disk 0\.3, asked 0\.0\)"):
        run_sweep(_specs(6), out, toy_episode, workers=1, progress=False, settings={"latency_s": 0.0})
    assert len(list(read_records(out))) == 6  # nothing was touched
    fresh = run_sweep(_specs(6), out, toy_episode, workers=1, progress=False, settings={"latency_s": 0.0},
                      overwrite=True)
    assert (fresh.n_run, fresh.n_skipped) == (6, 0)
    assert json.loads(settings_path(out).read_text()) == {"latency_s": 0.0}


def test_records_without_settings_are_not_mixed_with_new_settings(tmp_path):
    out = tmp_path / "episodes.jsonl"
    run_sweep(_specs(2), out, toy_episode, workers=1, progress=False)
    settings_path(out).unlink()
    with pytest.raises(InvalidInputError, match="other settings"):
        run_sweep(_specs(2), out, toy_episode, workers=1, progress=False, settings={"latency_s": 0.3})


def test_the_bench_command_refuses_a_different_latency(tmp_path, capsys):
    out = tmp_path / "B"
    common = ["bench", "closed-loop", "--out", str(out), "--episodes", "1", "--policies", "lane-keeping",
              "--workers", "1", "--no-plots", "--no-progress"]
    assert main(common) == 0
    capsys.readouterr()
    assert main([*common, "--perception-latency", "0"]) == 2
    err = capsys.readouterr().err
    assert "--perception-latency: on disk 0.3, asked 0.0" in err and "pass --overwrite" in err
    assert "overwrite=True" not in err
    assert "Perception latency 0.3 s" in (out / "summary.md").read_text()
    assert main([*common, "--perception-latency", "0", "--overwrite"]) == 0
    assert "Perception latency 0 s" in (out / "summary.md").read_text()


def test_a_corrupt_middle_line_is_quarantined_and_reported(tmp_path, caplog):
    out = tmp_path / "episodes.jsonl"
    specs = _specs(30)
    run_sweep(specs, out, toy_episode, workers=1, progress=False)
    lines = out.read_bytes().splitlines(keepends=True)
    lines[3] = b'{"key": "fam/0/p/3", "value": 6.0, oops\n'
    out.write_bytes(b"".join(lines))
    summary = run_sweep(specs, out, toy_episode, workers=1, progress=False)
    # Only the one broken episode runs again; the 29 good records after it are kept.
    assert (summary.n_run, summary.n_skipped, summary.n_quarantined) == (1, 29, 1)
    assert summary.quarantine == quarantine_path(out)
    assert quarantine_path(out).read_bytes() == b'{"key": "fam/0/p/3", "value": 6.0, oops\n'
    assert sorted(r["key"] for r in read_records(out)) == sorted(s.key for s in specs)
    assert "1 corrupt line(s) (line 4) moved to" in caplog.text


def test_only_a_torn_last_line_is_cut(tmp_path):
    out = tmp_path / "episodes.jsonl"
    run_sweep(_specs(5), out, toy_episode, workers=1, progress=False)
    with out.open("ab") as handle:
        handle.write(b'{"key": "fam/0/p/9", "va')
    summary = run_sweep(_specs(5), out, toy_episode, workers=1, progress=False)
    assert (summary.n_torn, summary.n_quarantined, summary.quarantine) == (1, 0, None)
    assert len(out.read_bytes().splitlines()) == 5


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.add(child)
            todo.append(child)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc to find the pool's processes")
def test_workers_forkserver_and_resource_tracker_exit_after_kill_9(tmp_path):
    out = tmp_path / "episodes.jsonl"
    script = ("from benchmarks import run_sweep\n"
              "from tests.benchmarks.test_sweep_faults import _specs, slow_episode\n"
              "if __name__ == '__main__':\n"
              f"    run_sweep(_specs(400), {str(out)!r}, slow_episode, workers=2, progress=False)\n")
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 120
        while (not out.exists() or len(out.read_bytes().splitlines()) < 4) and time.monotonic() < deadline:
            time.sleep(0.1)
        family = _descendants(proc.pid)
        assert len(family) >= 3, "expected a forkserver/resource tracker and two workers"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 30
    while any(_alive(p) for p in family) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [p for p in family if _alive(p)]
    for pid in left:  # do not leak them into the rest of the test run
        os.kill(pid, signal.SIGKILL)
    assert left == []
