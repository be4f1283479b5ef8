"""`preempt bench commonroad --peers`: the install hint before any work, and a peer that fails says why.

The peers' environment here is a fake one (its record and an "interpreter" script that fails
in the way each case asks), so these tests run on a fresh clone; the real reactive planner is
driven in ``tests/benchmarks/test_peers_installed.py`` when the environment is installed.
"""

from __future__ import annotations

import json
import stat
import sys
from pathlib import Path

import pytest

pytest.importorskip("commonroad.geometry.shape",
                    reason="needs commonroad-io 2024.x, the range the 'commonroad' extra pins")
pytest.importorskip("commonroad_dc", reason="CommonRoad checks need commonroad-drivability-checker")

from benchmarks.peers.environment import MARKER
from preempt_cli import main
from tests.scenarios import commonroad_files as cr


def _files(tmp_path: Path) -> Path:
    folder = tmp_path / "files"
    folder.mkdir()
    van = cr.parked(5, 60.0, -2.55)
    cr.write(folder / "van.xml", [cr.lane(cr.straight(), 1)], [van], cr.initial(20.0, 0.0),
             goal_steps=(0, 10))
    return folder


def _fake_venv(tmp_path: Path, body: str) -> Path:
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    python = venv / "bin" / "python"
    python.write_text(f"#!{sys.executable}\nimport json, os, sys\nargv = sys.argv[1:]\n{body}\n",
                      encoding="utf-8")
    python.chmod(python.stat().st_mode | stat.S_IXUSR)
    (venv / MARKER).write_text(json.dumps({"packages": {}, "python_version": "3.11.7"}), encoding="utf-8")
    return venv


def _strict(text: str) -> dict:
    return json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in the JSON output"))


def test_peers_without_the_environment_is_exit_2_with_the_hint_before_any_work(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["bench", "commonroad", str(_files(tmp_path)), "--out", str(out), "--peers",
                 "reactive-planner", "--peers-venv", str(tmp_path / "absent"), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert f"not installed at {tmp_path / 'absent'}; run `preempt peers install --venv" in err
    assert not out.exists()


@pytest.mark.parametrize("argv,shown", [
    (["--peers", "ghost"], "unknown ['ghost']; registered: reactive-planner"),
    (["--peer-timeout", "0"], "must be a finite number > 0"),
])
def test_bad_peer_arguments_are_exit_2(tmp_path, capsys, argv, shown):
    out = tmp_path / "out"
    assert main(["bench", "commonroad", str(_files(tmp_path)), "--out", str(out), *argv]) == 2
    assert shown in capsys.readouterr().err and not out.exists()


def test_without_peers_and_without_the_environment_the_table_is_as_before(tmp_path, monkeypatch):
    monkeypatch.setenv("PREEMPT_PEERS_VENV", str(tmp_path / "absent"))
    out = tmp_path / "out"
    assert main(["bench", "commonroad", str(_files(tmp_path)), "--out", str(out), "--policies", "human",
                 "--no-progress", "--quiet"]) == 0
    from benchmarks.commonroad_benchmark import COLUMNS

    header = (out / "commonroad.csv").read_text().splitlines()[0]
    assert header == ",".join(COLUMNS) and "CriMe" not in (out / "commonroad.md").read_text()


# The peer's script: argv = [script, scene, out_dir, ...]; CriMe's: [script, scene, solution, out_json, ...].
@pytest.mark.parametrize("body,peer_reason,crime_reason", [
    ("sys.stderr.write('boom\\n'); sys.exit(4)", "reactive_planner_run.py exited with code 4: boom",
     "CriMe: crime_measures.py exited with code 4: boom"),
    ("pass", "result.json was not written", "CriMe: its result is unusable: crime.json was not written"),
])
def test_a_failing_peer_and_crime_say_why_in_their_rows(tmp_path, capsys, body, peer_reason, crime_reason):
    venv = _fake_venv(tmp_path, body)
    out = tmp_path / "out"
    code = main(["bench", "commonroad", str(_files(tmp_path)), "--out", str(out), "--policies", "human",
                 "--peers", "reactive-planner", "--peers-venv", str(venv), "--no-progress", "--json"])
    assert code == 1  # a row without a result: a run-time failure, and every row was still written
    rows = {r["policy"]: r for r in _strict(capsys.readouterr().out)["rows"]}
    peer, human = rows["reactive-planner"], rows["human"]
    assert peer["error_kind"] == "peer" and peer_reason in peer["error"]
    assert peer["cr_collision"] is None and peer["crime_min_ttc_s"] is None
    # The policy's own episode is judged as always; only CriMe's measures are missing, saying why.
    assert human["error"] == "" and human["cr_collision"] is False and human["goal_reached"] is True
    assert human["crime_error"] == crime_reason and human["crime_dce_m"] is None
    table = (out / "commonroad.md").read_text()
    assert "| van | reactive-planner |" in table and peer_reason in table and "CriMe DCE [m]" in table
    header = (out / "commonroad.csv").read_text().splitlines()[0]
    assert header.endswith("crime_ttce_s,crime_error")
    assert sorted(p.name for p in (out / "solutions").iterdir()) == ["van__human.xml"]
