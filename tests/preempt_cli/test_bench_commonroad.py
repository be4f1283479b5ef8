"""`preempt bench commonroad`: bad files get an error row, and the CLI's output convention.

Rows 5 and 6 of issue 34: one file with an obstacle of NaN, zero or huge size is refused as a
``ScenarioFileError`` in its row while the others run; two runs into one ``--out`` (real
processes, one after the other and at the same time) never mix or silently replace outputs.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("commonroad.geometry.shape",
                    reason="needs commonroad-io 2024.x, the range the 'commonroad' extra pins")
pytest.importorskip("commonroad_dc", reason="CommonRoad checks need commonroad-drivability-checker")

from preempt_base import ScenarioFileError
from preempt_cli import main
from scenarios import load_scenario
from tests.scenarios import commonroad_files as cr

ROOT = Path(__file__).resolve().parents[2]


def _van_file(path: Path, length: float = 5.2, width: float = 2.0) -> Path:
    # One second of driving (goal window 0-10 steps): cheap enough for several processes.
    van = cr.parked(5, 60.0, -2.55, length=length, width=width)
    return cr.write(path, [cr.lane(cr.straight(), 1)], [van], cr.initial(20.0, 0.0), goal_steps=(0, 10))


def _strict(text: str) -> object:
    return json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in the JSON output"))


@pytest.mark.parametrize("case,length,width,shown", [
    ("nan", float("nan"), 2.0, "'shape/rectangle/length': nan m"),
    ("zero", 5.2, 0.0, "'shape/rectangle/width': 0 m"),
    ("negative", -4.0, 2.0, "'shape/rectangle/length': -4 m"),
    ("huge", 1e9, 2.0, "'shape/rectangle/length': 1e+09 m"),
])
def test_an_obstacle_of_bad_size_is_a_scenario_file_error_naming_file_and_element(tmp_path, case, length,
                                                                                  width, shown):
    path = _van_file(tmp_path / f"{case}.xml", length, width)
    # The file guard's wording, the same for every file the project reads (preempt_base.file_limits).
    expected = rf"{case}\.xml: element staticObstacle id=5: field {re.escape(shown)}; allowed \(0, 100\] m"
    with pytest.raises(ScenarioFileError, match=expected):
        load_scenario(path)
    # `drive` on it: exit 2, nothing written.
    out = tmp_path / "run"
    assert main(["drive", "--scenario", str(path), "--policy", "human", "--out", str(out), "--no-plots",
                 "--no-progress"]) == 2
    assert not out.exists()


def test_one_bad_file_gets_an_error_row_and_the_others_run(tmp_path, capsys):
    folder = tmp_path / "files"
    folder.mkdir()
    _van_file(folder / "good.xml")
    _van_file(folder / "huge.xml", length=1e9)
    # A van over the ego's start: a one-state trajectory, on which the checker raises.
    cr.write(folder / "start-in-van.xml", [cr.lane(cr.straight(), 1)], [cr.parked(5, 22.0, 0.0)],
             cr.initial(20.0, 0.0), goal_steps=(0, 10))
    out = tmp_path / "out"
    code = main(["bench", "commonroad", str(folder), "--out", str(out), "--policies", "human",
                 "--no-progress", "--json"])
    assert code == 2  # a file was refused as bad input; the other still ran
    summary = _strict(capsys.readouterr().out)
    rows = {r["scenario"]: r for r in summary["rows"]}
    assert summary["failed"] == 1
    assert rows["huge"]["error"].startswith("ScenarioFileError: ") and rows["huge"]["error_kind"] == "input"
    assert rows["good"]["error"] == "" and rows["good"]["cr_collision"] is False
    assert rows["good"]["goal_reached"] is True and rows["good"]["cycle_median_ms"] is None  # no planner
    # The checker's own failure is a verdict in its row, not an error of the row.
    inside = rows["start-in-van"]
    assert inside["error"] == "" and inside["cr_collision"] is True and inside["ks_feasible"] is None
    assert inside["checker_error"].startswith("checker error: ks feasibility: Exception: ")
    assert sorted(p.name for p in (out / "solutions").iterdir()) == ["good__human.xml",
                                                                      "start-in-van__human.xml"]
    table = (out / "commonroad.md").read_text(encoding="utf-8")
    assert "| huge | human |" in table and "ScenarioFileError" in table
    assert "checker error: ks feasibility" in table


def _bench(folder: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "preempt_cli", "bench", "commonroad", str(folder),
                             "--out", str(out), "--policies", "human", "--no-progress", *extra],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(process: subprocess.Popen[str]) -> tuple[int, str, str]:
    stdout, stderr = process.communicate(timeout=600)
    return process.returncode, stdout, stderr


def _files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def test_two_runs_into_one_out_never_mix_or_silently_replace(tmp_path):
    folder = tmp_path / "files"
    folder.mkdir()
    _van_file(folder / "a.xml")
    out = tmp_path / "out"
    # Two processes at once: exactly one writes the folder; the other is refused (the lock:
    # exit 1; or, when the first has finished, the folder exists: exit 2).
    first, second = _bench(folder, out), _bench(folder, out)
    results = [_finish(p) for p in (first, second)]
    codes = sorted(code for code, _out, _err in results)
    assert codes[0] == 0 and codes[1] in (1, 2), results
    loser = next(err for code, _out, err in results if code != 0)
    assert "being written by another process" in loser or "exists and is not empty" in loser
    before = _files(out)
    assert set(before) == {"commonroad.csv", "commonroad.md", "solutions/a__human.xml"}
    assert not list(tmp_path.glob(".out.*"))  # no lock file, no partial folder left

    # Again without --overwrite: refused before any work, nothing changed.
    code, stdout, stderr = _finish(_bench(folder, out, "--json"))
    assert code == 2 and "--out" in stderr and "pass --overwrite" in stderr
    assert _files(out) == before

    # With --overwrite, after the folder list changed: only the new run's files remain.
    (folder / "a.xml").rename(folder / "b.xml")
    (out / "solutions" / "stale.xml").write_text("<old/>", encoding="utf-8")
    code, stdout, stderr = _finish(_bench(folder, out, "--overwrite", "--json"))
    assert code == 0, stderr
    assert set(_files(out)) == {"commonroad.csv", "commonroad.md", "solutions/b__human.xml"}
    summary = _strict(stdout)
    assert summary["command"] == "bench commonroad" and summary["failed"] == 0
    assert [r["scenario"] for r in summary["rows"]] == ["b"]


def test_an_episode_that_fails_at_run_time_is_exit_1(tmp_path, monkeypatch, capsys):
    import benchmarks.commonroad_benchmark as bench
    from preempt_base import InvalidInputError

    folder = tmp_path / "files"
    folder.mkdir()
    _van_file(folder / "good.xml")

    def refused_by_the_planner(*args, **kwargs):
        # What the planner boundary raises today for a road user it has no rule for.
        raise InvalidInputError("perceived_objects[0]: kind 'car'")

    monkeypatch.setattr(bench, "run_episode", refused_by_the_planner)
    out = tmp_path / "out"
    assert main(["bench", "commonroad", str(folder), "--out", str(out), "--policies", "human",
                 "--no-progress", "--json"]) == 1
    (row,) = _strict(capsys.readouterr().out)["rows"]
    assert row["error_kind"] == "run"
    assert row["error"] == "InvalidInputError: perceived_objects[0]: kind 'car'"


@pytest.mark.parametrize("vertices,shown", [
    ([[0.0, 0.0], [2.0, 2.0], [4.0, 4.0]], "area root 0 m"),  # on one slanted line
    ([[0.0, 0.0], [300.0, 0.0], [300.0, 2.0]], "extent 300 m"),
])
def test_a_polygon_obstacle_of_bad_size_is_refused(tmp_path, vertices, shown):
    import numpy as np

    path = cr.write(tmp_path / "poly.xml", [cr.lane(cr.straight(), 1)],
                    [cr.polygon_obstacle(5, np.array(vertices))], cr.initial(20.0, 0.0), goal_steps=(0, 10))
    with pytest.raises(ScenarioFileError, match=rf"<staticObstacle id=5>: polygon {re.escape(shown)}; "):
        load_scenario(path)
