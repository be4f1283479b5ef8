"""The peers' environment and runners, with fake interpreters: every failure on the peer's side is a result.

A fake "interpreter" is a small executable Python script standing in for the peers' Python: it
is handed the runner script's path and arguments exactly as the real one would be, and writes
what the case asks for (nothing, a malformed result, a valid one) or exits non-zero, or sleeps
past the timeout. None of this needs the peers' environment; the tests that drive the real
reactive planner are in ``test_peers_installed.py`` and skip without it.
"""

from __future__ import annotations

import json
import os
import re
import stat
import sys
from pathlib import Path

import pytest

from benchmarks.peers import PEERS, CrimeMeasures, PeerRun, peer_environment, run_crime, run_peer
from benchmarks.peers.environment import MARKER, install_hint, install_peers, require_peers, requirements_path
from preempt_base import InvalidInputError

_GOOD_RUN = {"format": "preempt-peer-run/1", "status": "goal", "message": "", "planner_version": "2025.1",
             "dt_s": 0.1, "initial_time_step": 0, "steps": 2,
             "cycles": [{"time_step": 0, "cpu_s": 0.25, "wall_s": 0.5}, {"time_step": 3, "cpu_s": 0.35,
                                                                          "wall_s": 0.45}]}
_GOOD_CRIME = {"format": "preempt-crime/1", "crime_version": "0.4.5", "steps": 2, "min_ttc_s": 1.5,
               "min_thw_s": None, "max_required_deceleration_mps2": 2.0, "dce_m": 3.25, "ttce_s": 0.4,
               "errors": {"time headway": "ValueError: no lanelet"}}


def _fake_python(folder: Path, body: str) -> Path:
    """An executable standing in for the peers' interpreter; ``body`` runs with ``argv`` = the script's."""
    path = folder / "fake-python"
    path.write_text(f"#!{sys.executable}\nimport json, os, sys, time\nargv = sys.argv[1:]\n{body}\n",
                    encoding="utf-8")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def _peer(tmp_path: Path, body: str, timeout_s: float = 30.0) -> PeerRun:
    python = _fake_python(tmp_path, body)
    return run_peer("reactive-planner", tmp_path / "scene.xml", 900, tmp_path / "kept.xml", python,
                    ignored_obstacle_ids=(9,), timeout_s=timeout_s)


# argv of the peer script: [script, scene, out_dir, --planning-problem, 900, --ignore-obstacle, 9]
_WRITE_SOLUTION = "open(os.path.join(argv[2], 'solution.xml'), 'w').write('<CommonRoadSolution/>')"


@pytest.mark.parametrize("body,reason", [
    ("sys.stderr.write('Traceback\\nKeyError: 7\\n'); sys.exit(3)", r"exited with code 3: KeyError: 7"),
    ("pass", r"result\.json was not written"),
    ("open(os.path.join(argv[2], 'result.json'), 'w').write('{\"format\": \"preempt-peer-run/1\", "
     "\"status\": NaN}')", r"unusable: NaN in result\.json"),
    ("open(os.path.join(argv[2], 'result.json'), 'w').write('[1, 2')", r"unusable: "),
    ("json.dump({'format': 'other'}, open(os.path.join(argv[2], 'result.json'), 'w'))",
     r"not a preempt-peer-run/1 result"),
    (f"d = {_GOOD_RUN!r}; d['status'] = 'won'\njson.dump(d, open(os.path.join(argv[2], 'result.json'), 'w'))",
     r"status 'won'"),
    (f"d = {_GOOD_RUN!r}; d['cycles'][0]['cpu_s'] = -1.0\n"
     "json.dump(d, open(os.path.join(argv[2], 'result.json'), 'w'))", r"negative or non-finite"),
    (f"json.dump({_GOOD_RUN!r}, open(os.path.join(argv[2], 'result.json'), 'w'))", r"wrote no solution\.xml"),
])
def test_a_peer_that_fails_is_a_run_saying_why(tmp_path, body, reason):
    run = _peer(tmp_path, body)
    assert run.status == "error" and run.solution_path is None
    assert re.search(reason, run.error), run.error
    assert not (tmp_path / "kept.xml").exists()


def test_a_peer_past_its_timeout_is_stopped(tmp_path):
    run = _peer(tmp_path, "time.sleep(30)", timeout_s=0.5)
    assert run.status == "error" and "overran its timeout of 0.5 s" in run.error


def test_a_missing_interpreter_is_a_run_saying_why(tmp_path):
    run = run_peer("reactive-planner", tmp_path / "scene.xml", 1, tmp_path / "kept.xml", tmp_path / "none")
    assert run.status == "error" and "does not exist" in run.error


def test_a_good_run_is_read_and_its_solution_kept(tmp_path):
    body = (f"assert argv[0].endswith('reactive_planner_run.py') and argv[3:] == "
            f"['--planning-problem', '900', '--ignore-obstacle', '9'], argv\n{_WRITE_SOLUTION}\n"
            f"json.dump({_GOOD_RUN!r}, open(os.path.join(argv[2], 'result.json'), 'w'))")
    run = _peer(tmp_path, body)
    assert run.error == "" and run.status == "goal" and run.version == "2025.1"
    assert run.cycle_cpu_s == (0.25, 0.35) and run.cycle_wall_s == (0.5, 0.45)
    assert run.solution_path == tmp_path / "kept.xml"
    assert (tmp_path / "kept.xml").read_text() == "<CommonRoadSolution/>"


def test_the_scratch_folder_is_gone_afterwards(tmp_path):
    import tempfile

    before = set(Path(tempfile.gettempdir()).glob(f"preempt-peer-{os.getpid()}-*"))
    _peer(tmp_path, "pass")
    assert set(Path(tempfile.gettempdir()).glob(f"preempt-peer-{os.getpid()}-*")) == before


def test_unknown_peer_and_bad_timeout_are_refused(tmp_path):
    with pytest.raises(InvalidInputError, match=r"unknown peer 'ghost'; registered: reactive-planner"):
        run_peer("ghost", tmp_path / "s.xml", 1, tmp_path / "k.xml", tmp_path / "python")
    with pytest.raises(InvalidInputError, match=r"timeout_s must be a positive number"):
        run_peer("reactive-planner", tmp_path / "s.xml", 1, tmp_path / "k.xml", tmp_path / "python",
                 timeout_s=0.0)
    with pytest.raises(InvalidInputError, match=r"status: 'won'; allowed: goal"):
        PeerRun("reactive-planner", "won")


# argv of the CriMe script: [script, scene, solution, out_json, --ignore-obstacle, 9]
@pytest.mark.parametrize("body,reason", [
    ("sys.exit(1)", r"CriMe: crime_measures\.py exited with code 1"),
    ("pass", r"CriMe: its result is unusable: crime\.json was not written"),
    (f"d = {_GOOD_CRIME!r}; del d['dce_m']\njson.dump(d, open(argv[3], 'w'))", r"unusable: 'dce_m'"),
])
def test_crime_that_fails_says_why(tmp_path, body, reason):
    (tmp_path / "solution.xml").write_text("<x/>")
    measures = run_crime(tmp_path / "scene.xml", tmp_path / "solution.xml", _fake_python(tmp_path, body))
    assert measures.min_ttc_s is None and measures.dce_m is None
    assert re.search(reason, measures.error), measures.error


def test_crime_measures_are_read(tmp_path):
    (tmp_path / "solution.xml").write_text("<x/>")
    body = ("assert open(argv[2]).read() == '<x/>' and argv[4:] == ['--ignore-obstacle', '9'], argv\n"
            f"json.dump({_GOOD_CRIME!r}, open(argv[3], 'w'))")
    measures = run_crime(tmp_path / "scene.xml", tmp_path / "solution.xml", _fake_python(tmp_path, body),
                         ignored_obstacle_ids=(9,))
    assert measures == CrimeMeasures(min_ttc_s=1.5, min_thw_s=None, max_required_deceleration_mps2=2.0,
                                     dce_m=3.25, ttce_s=0.4,
                                     error="CriMe time headway: ValueError: no lanelet")


def test_an_environment_is_installed_only_with_its_record_and_interpreter(tmp_path):
    venv = tmp_path / "venv"
    assert not peer_environment(venv).installed
    with pytest.raises(InvalidInputError, match=rf"not installed at {venv}; run `preempt peers install "
                                                rf"--venv {venv}`"):
        require_peers(venv)
    (venv / "bin").mkdir(parents=True)
    record = {"packages": {"commonroad-crime": "0.4.5"}, "python_version": "3.11.7"}
    (venv / MARKER).write_text(json.dumps(record))
    assert not peer_environment(venv).installed  # no interpreter
    (venv / "bin" / "python").write_text("")
    environment = require_peers(venv)
    assert environment.installed and environment.packages == {"commonroad-crime": "0.4.5"}
    assert environment.summary()["python"] == str(venv / "bin" / "python")
    (venv / MARKER).write_text("{not json")
    assert not peer_environment(venv).installed


def test_the_default_place_follows_the_environment_variable(tmp_path, monkeypatch):
    monkeypatch.setenv("PREEMPT_PEERS_VENV", str(tmp_path / "here"))
    assert peer_environment().venv == tmp_path / "here"
    assert "`preempt peers install`" in install_hint()
    monkeypatch.delenv("PREEMPT_PEERS_VENV")
    import platformdirs

    assert peer_environment().venv == Path(platformdirs.user_data_dir("preemptive-planner")) / "peers-venv"


def test_install_refuses_an_existing_folder_and_a_wrong_python(tmp_path):
    existing = tmp_path / "venv"
    existing.mkdir()
    (existing / "mine.txt").write_text("keep")
    with pytest.raises(InvalidInputError, match=r"--venv"):
        install_peers(existing)
    assert (existing / "mine.txt").read_text() == "keep"
    other = _fake_python(tmp_path, "print('3.12.1')")
    with pytest.raises(InvalidInputError, match=r"pins are for CPython 3.11, .* is 3.12.1"):
        install_peers(tmp_path / "new", python=other)
    assert not (tmp_path / "new").exists()


def test_the_requirements_pin_every_package_exactly():
    lines = [ln.strip() for ln in requirements_path().read_text().splitlines()
             if ln.strip() and not ln.startswith("#")]
    assert lines and all("==" in ln and not any(op in ln for op in (">", "<", "~", "*")) for ln in lines)
    names = {ln.split("==")[0].lower() for ln in lines}
    assert {"commonroad-reactive-planner", "commonroad-crime", "commonroad-clcs"} <= names
    osqp = next(ln for ln in lines if ln.lower().startswith("osqp=="))
    assert osqp.startswith("osqp==0.6")  # why the peers need an environment of their own


def test_every_peer_has_its_script_shipped():
    from benchmarks.peers.environment import CRIME_SCRIPT, script_path

    for script in [*PEERS.values(), CRIME_SCRIPT]:
        assert script_path(script).is_file()
