"""The defined load and the side-by-side runs of ``bench closed-loop-timing``."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest

from benchmarks import cycle_side_by_side as sbs
from preempt_base import InvalidInputError

HAS_AFFINITY = hasattr(os, "sched_getaffinity") and len(os.sched_getaffinity(0)) >= 2


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _cpu_seconds(pid: int) -> float:
    """User + system time of a process, from /proc (Linux)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process times from /proc")
def test_the_busy_load_spins_on_another_cpu_and_stops_with_the_block() -> None:
    with sbs.busy_load("busy") as load:
        assert load.pid is not None and _alive(load.pid)
        deadline = time.monotonic() + 10.0
        while _cpu_seconds(load.pid) < 0.05 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _cpu_seconds(load.pid) >= 0.05  # it is spinning
        if HAS_AFFINITY:
            assert load.cpu is not None and load.cpu not in os.sched_getaffinity(load.pid)
    assert not _alive(load.pid)  # stopped and reaped


def test_the_busy_load_stops_on_an_error_too() -> None:
    pids: list[int] = []
    with pytest.raises(RuntimeError, match="inside"), sbs.busy_load("busy") as load:
        assert load.pid is not None
        pids.append(load.pid)
        raise RuntimeError("inside")
    assert not _alive(pids[0])


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process states from /proc")
def test_the_busy_loop_ends_by_itself_when_its_parent_dies() -> None:
    import subprocess
    import sys

    # A parent that starts the loop and is killed before it can stop it.
    parent = subprocess.Popen([sys.executable, "-c", (
        "import os, subprocess, sys, time\n"
        "from benchmarks.cycle_side_by_side import _BUSY_LOOP\n"
        "child = subprocess.Popen([sys.executable, '-c', _BUSY_LOOP, str(os.getpid())])\n"
        "print(child.pid, flush=True)\n"
        "time.sleep(60)\n")], stdout=subprocess.PIPE, text=True, cwd=Path(__file__).resolve().parents[2])
    assert parent.stdout is not None
    spinner = int(parent.stdout.readline())
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 20.0
    while _alive(spinner) and _zombie_or_running(spinner) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(spinner) or not _zombie_or_running(spinner)


def _zombie_or_running(pid: int) -> bool:
    """True while ``pid`` still runs (a zombie, waiting for its reaper, has ended)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_no_load_starts_nothing() -> None:
    with sbs.busy_load("none") as load:
        assert load == sbs.RunningLoad(None, None)


def test_an_unknown_load_is_refused() -> None:
    with pytest.raises(InvalidInputError, match="load must be one of none, busy, got 'heavy'"), \
            sbs.busy_load("heavy"):  # type: ignore[arg-type]
        pass


@pytest.mark.skipif(not HAS_AFFINITY, reason="needs CPU affinity and two CPUs")
def test_pinning_is_undone_after_the_block() -> None:
    before = os.sched_getaffinity(0)
    cpu = min(before)
    with sbs.pinned(cpu):
        assert os.sched_getaffinity(0) == {cpu}
    assert os.sched_getaffinity(0) == before


def _summary(median: float, p99: float) -> list[dict[str, object]]:
    return [{"policy": "learned", "median_ms": median, "p99_ms": p99, "solver_median_ms": 0.5,
             "handovers": 3, "stage_median_ms": {"generators": 0.2, "mpc": 0.7, "perception": 0.05}}]


def test_the_versions_take_turns_and_the_ratios_are_per_round(monkeypatch: pytest.MonkeyPatch,
                                                               tmp_path: Path) -> None:
    baseline = tmp_path / "old"
    (baseline / "planner").mkdir(parents=True)
    (baseline / "planner" / "__init__.py").write_text("")
    (baseline / "preempt_cli").mkdir()
    (baseline / "preempt_cli" / "__init__.py").write_text("")
    order: list[str] = []
    figures = {"now": iter([(1.0, 2.0), (0.8, 2.4)]), "before": iter([(2.0, 3.0), (1.0, 2.0)])}

    def fake_timing(root: Path, policies: object, seeds: int, cpu: object, timeout_s: float
                    ) -> list[dict[str, object]]:
        version = "before" if root == baseline.resolve() else "now"
        order.append(version)
        return _summary(*next(figures[version]))

    monkeypatch.setattr(sbs, "_timing_in", fake_timing)
    timing = sbs.time_side_by_side(["learned"], seeds=1, baseline=baseline, rounds=2)
    assert order == ["now", "before", "before", "now"]
    # round 0: 1.0 / 2.0 = 0.5, round 1: 0.8 / 1.0 = 0.8 -> median 0.65
    assert timing.ratio("learned", "median_ms") == pytest.approx(0.65)
    # p99/median: round 0 2.0 against 1.5, round 1 3.0 against 2.0 -> (1.3333 + 1.5) / 2
    assert timing.ratio("learned", "p99_over_median") == pytest.approx((2.0 / 1.5 + 1.5) / 2)
    text = sbs.format_side_by_side(timing)
    assert "| learned | now | 0 | 1.000 | 2.000 | 2.00 |" in text
    assert "| learned | before | 1 | 1.000 | 2.000 | 2.00 |" in text
    assert "Ratios now / before" in text and "| learned | 0.650 |" in text


def test_without_a_baseline_there_is_no_ratio(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sbs, "_timing_in", lambda *args: _summary(1.0, 2.0))
    timing = sbs.time_side_by_side(["learned"], seeds=1)
    assert timing.ratio("learned", "median_ms") is None
    assert "Ratios" not in sbs.format_side_by_side(timing)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"rounds": 0}, r"rounds must be an integer of at least 1, got 0"),
    ({"baseline": "/nonexistent/checkout"}, r"baseline /nonexistent/checkout must be a source folder"),
])
def test_bad_arguments_are_refused_before_any_run(monkeypatch: pytest.MonkeyPatch, kwargs: dict[str, object],
                                                  message: str) -> None:
    monkeypatch.setattr(sbs, "_timing_in", lambda *args: pytest.fail("nothing may run"))
    with pytest.raises(InvalidInputError, match=message):
        sbs.time_side_by_side(["learned"], **kwargs)  # type: ignore[arg-type]


def _checkout(root: Path, *packages: str) -> Path:
    for package in packages:
        (root / package).mkdir(parents=True)
        (root / package / "__init__.py").write_text("")
    return root


@pytest.mark.parametrize(("cli", "module"), [("preempt_cli", "preempt_cli"), ("cli", "cli")])
def test_a_baseline_runs_its_own_command_package(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                 cli: str, module: str) -> None:
    root = _checkout(tmp_path / "old", "planner", cli)
    commands: list[list[str]] = []

    def fake_run(command: list[str], **kwargs: object) -> subprocess.CompletedProcess[str]:
        commands.append(command)
        assert kwargs["env"]["PYTHONPATH"] == str(root)  # type: ignore[index]
        return subprocess.CompletedProcess(command, 0, json.dumps({"timings": _summary(1.0, 2.0)}), "")

    monkeypatch.setattr(sbs.subprocess, "run", fake_run)
    assert sbs._timing_in(root, ["learned"], 1, None, 60.0) == _summary(1.0, 2.0)
    assert commands[0][1:4] == ["-m", module, "bench"]


def test_a_baseline_without_a_command_package_is_refused(monkeypatch: pytest.MonkeyPatch,
                                                         tmp_path: Path) -> None:
    root = _checkout(tmp_path / "old", "planner")
    monkeypatch.setattr(sbs, "_timing_in", lambda *args: pytest.fail("nothing may run"))
    with pytest.raises(InvalidInputError, match=r"must be a source folder holding preempt_cli/ \(or cli/"):
        sbs.time_side_by_side(["learned"], seeds=1, baseline=root)
