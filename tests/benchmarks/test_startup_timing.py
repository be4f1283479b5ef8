"""`preempt bench startup`: its arguments, its table and its fresh-process runner."""

from __future__ import annotations

from pathlib import Path

import pytest

import benchmarks.startup_timing as startup
from benchmarks import StartupRow, StartupTiming, format_startup_timing, time_startup
from benchmarks.baseline_checkout import package_in
from preempt_base import InvalidInputError, PlannerError
from preempt_cli import EXIT_USAGE, main


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"repeats": 0}, "repeats must be a positive integer"),
    ({"baseline": "/nonexistent/checkout"}, "must be a source folder holding planner/__init__.py"),
])
def test_bad_arguments_are_the_projects_error(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        time_startup(**kwargs)  # type: ignore[arg-type]


def test_a_baseline_without_a_command_package_is_refused_before_any_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "planner").mkdir()
    (tmp_path / "planner" / "__init__.py").write_text("")
    monkeypatch.setattr(startup, "_measure", lambda *args: pytest.fail("nothing may run"))
    with pytest.raises(InvalidInputError, match=r"holding preempt_cli/ \(or cli/, its earlier name\)"):
        time_startup(baseline=tmp_path)


def test_a_bad_baseline_is_a_usage_error_naming_the_flag(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "startup", "--baseline", str(tmp_path)]) == EXIT_USAGE
    assert "--baseline" in capsys.readouterr().err


@pytest.mark.parametrize(("current", "baseline", "speedup"),
                         [(0.5, 20.0, 40.0), (2.0, 1.0, 0.5), (1.0, None, None)])
def test_the_speedup_is_the_ratio_of_the_medians(current: float, baseline: float | None,
                                                 speedup: float | None) -> None:
    row = StartupRow("first Planner(...), warm cache", current, baseline)
    assert row.speedup == (None if speedup is None else pytest.approx(speedup))
    table = format_startup_timing(StartupTiming((row,), 3, "/now", None if baseline is None else "/before"))
    assert "median of 3" in table
    if baseline is None:
        assert table.splitlines()[-1] == f"| first Planner(...), warm cache | {current:.3f} |"
    else:
        assert table.splitlines()[-1].endswith(f"| {baseline:.3f} | {speedup:.1f}x |")


def test_a_failing_subprocess_names_the_code_and_the_error(tmp_path: Path) -> None:
    env = {"TMPDIR": str(tmp_path)}
    with pytest.raises(PlannerError, match=r"exited with 1: ZeroDivisionError"):
        startup._run(["-c", "1 / 0"], tmp_path, env, timeout_s=60)
    wall, out = startup._run(["-c", "import os; print(os.environ['TMPDIR'])"], tmp_path, env, timeout_s=60)
    assert out.strip() == str(tmp_path) and wall > 0.0


def test_every_package_timed_is_one_of_this_checkout() -> None:
    root = Path(startup.__file__).resolve().parents[1]
    assert [package_in(root, package) for package in startup.PACKAGES] == list(startup.PACKAGES)
