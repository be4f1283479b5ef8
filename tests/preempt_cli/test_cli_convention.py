"""One CLI convention: version, verbosity, seeds, JSON, overwrite policy before any work, exit codes,
fast help, list style, and the demo's data safety (item 1 of the robustness issue)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import preempt_cli
from preempt_cli import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, main

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("casadi", "scipy", "control", "matplotlib", "osqp", "shapely", "numpy")


@pytest.fixture(scope="module")
def small_study_path(tmp_path_factory):
    from study import run_study

    return run_study(tmp_path_factory.mktemp("cli") / "data", n_drivers=2, seed=0).path


def test_version(capsys):
    assert main(["--version"]) == EXIT_OK
    assert capsys.readouterr().out.strip() == f"preempt {preempt_cli.version()}"


@pytest.mark.parametrize("argv", [["--help"], ["drive", "--help"], ["bench", "solver", "--help"],
                                  ["demo", "--help"]])
def test_help_loads_no_numerical_library(argv):
    """`preempt --help` is fast because it imports none of the heavy libraries (measured, not timed)."""
    code = ("import sys, contextlib, io\n"
            "from preempt_cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    assert main({argv!r}) == 0\n"
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                            env={"PYTHONPATH": str(ROOT), "PATH": ""}, check=True)
    assert result.stdout.strip() == "[]"


def test_defaults_are_shown_in_help(capsys):
    assert main(["bench", "closed-loop", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 500)" in text and "(default: 0.3)" in text and "(default: None)" not in text


@pytest.mark.parametrize("argv", [
    ["study", "--out", "x", "--seed", "-5"],
    ["demo", "--seed", "-1"],
    ["drive", "--scenario", "van-near-uni", "--out", "x", "--seed", "-2"],
    ["bench", "closed-loop", "--seed", "-3"],
    ["bench", "study", "--seed", "-4"],
    ["bench", "envelope-eval", "--seed", "-4"],
])
def test_negative_seeds_are_usage_errors(argv, capsys):
    assert main(argv) == EXIT_USAGE
    assert "argument --seed: must be a non-negative integer" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["bench", "solver", "--horizons", "25,x"],
    ["bench", "solver", "--block-cycles", "0"],
    ["bench", "closed-loop", "--episodes", "0"],
    ["bench", "closed-loop", "--policies", ","],
    ["demo", "--drivers", "0"],
    ["drive", "--scenario", "van-near-uni", "--out", "x", "--perception-latency", "-1"],
])
def test_bad_arguments_name_the_flag(argv, capsys):
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "argument --" in err


def test_unknown_policy_is_checked_against_the_registry(tmp_path, capsys):
    drive = ["drive", "--scenario", "van-near-uni", "--out", str(tmp_path / "d")]
    assert main([*drive, "--policy", "nope"]) == 2
    assert "unknown policy 'nope'; choose one of ['lane-keeping', 'rule', 'learned', 'human'," in \
        capsys.readouterr().err
    assert main(["bench", "closed-loop", "--out", str(tmp_path / "b"), "--policies", "rule,nope"]) == 2
    assert "--policies: unknown ['nope']" in capsys.readouterr().err


def _explode(*_args, **_kwargs):
    raise AssertionError("work started before the output was checked")


@pytest.mark.parametrize(("argv", "kind", "patch"), [
    (["study", "--out", "{out}"], "dir", "study.run_study"),
    (["analyze", "{data}", "--out", "{out}"], "dir", "study.load_demonstrations"),
    (["train", "{data}", "--out", "{out}"], "file", "study.load_demonstrations"),
    (["envelope", "--scenario", "van-near-uni", "--out", "{out}"], "file",
     "constraints.plot_envelope_figure"),
    (["drive", "--scenario", "van-near-uni", "--out", "{out}"], "dir", "scenarios.resolve_scenario"),
    (["demo", "--out", "{out}"], "dir", "study.run_study"),
    (["bench", "solver", "--out", "{out}"], "solver", "benchmarks.solver_timing.run_solver_timing"),
    (["bench", "closed-loop", "--out", "{out}"], "dir",
     "benchmarks.closed_loop_benchmark.run_closed_loop_benchmark"),
])
def test_existing_outputs_are_refused_before_any_work(tmp_path, monkeypatch, capsys, argv, kind, patch):
    out = tmp_path / "out"
    if kind == "file":
        out.write_text("user data")
    else:
        out.mkdir()
        name = "solver_timing.csv" if kind == "solver" else "precious.txt"
        (out / name).write_text("user data")
    module, attr = patch.rsplit(".", 1)
    monkeypatch.setattr(__import__(module, fromlist=[attr]), attr, _explode)
    code = main([a.format(out=out, data=tmp_path) for a in argv])
    assert code == EXIT_USAGE
    assert "pass --overwrite" in capsys.readouterr().err
    assert (out.read_text() if kind == "file" else "user data") == "user data"


def test_demo_never_deletes_a_users_files(tmp_path, capsys):
    """The issue's reproduction: `mkdir -p X/study && echo data > X/study/f && preempt demo --out X`."""
    (tmp_path / "X" / "study").mkdir(parents=True)
    (tmp_path / "X" / "study" / "f").write_text("data\n")
    assert main(["demo", "--out", str(tmp_path / "X"), "--drivers", "1", "--episodes", "1"]) == EXIT_USAGE
    assert (tmp_path / "X" / "study" / "f").read_text() == "data\n"
    assert "exists and is not empty; pass --overwrite" in capsys.readouterr().err


def test_out_is_a_file_and_read_only_folders_are_reported(tmp_path, capsys):
    (tmp_path / "plain").write_text("")
    assert main(["study", "--out", str(tmp_path / "plain")]) == EXIT_USAGE
    assert "--out" in capsys.readouterr().err
    assert main(["train", str(tmp_path), "--out", str(tmp_path / "plain" / "m.json")]) == EXIT_FAILURE
    assert "is a file, not a folder" in capsys.readouterr().err


def test_json_summary_and_no_machine_path_in_trained_models(small_study_path, tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["train", str(small_study_path), "--out", str(out), "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["command"] == "train" and summary["path"] == str(out) and summary["models"]
    metadata = json.loads(out.read_text())["metadata"]
    assert metadata["dataset"]["name"] == "data" and "data_dir" not in metadata
    assert str(small_study_path) not in out.read_text()
    assert main(["train", str(small_study_path), "--out", str(out), "--quiet"]) == EXIT_USAGE
    assert main(["train", str(small_study_path), "--out", str(out), "--quiet", "--overwrite"]) == 0
    assert capsys.readouterr().out == ""


def test_analyze_json_and_every_report_file(small_study_path, tmp_path, capsys):
    report = tmp_path / "r"
    assert main(["analyze", str(small_study_path), "--out", str(report), "--json", "--no-plots"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary["files"]) == {p.name for p in report.iterdir()} >= {"table1.md", "table1.csv"}


def test_an_internal_error_is_exit_1_without_a_traceback(monkeypatch, tmp_path, capsys):
    def broken(*_args, **_kwargs):
        raise KeyError("bug")
    monkeypatch.setattr("scenarios.resolve_scenario", broken)
    assert main(["drive", "--scenario", "x", "--out", str(tmp_path / "d")]) == EXIT_FAILURE
    err = capsys.readouterr().err
    assert "internal error: KeyError" in err and "Traceback" not in err


def test_bench_solver_falls_back_when_piqp_is_missing(monkeypatch, capsys):
    import qpsolvers

    from preempt_cli._common import Console
    from preempt_cli.bench_solver import choose_reference

    console = Console(type("A", (), {"quiet": False, "json": False})())
    monkeypatch.setattr(qpsolvers, "available_solvers", ["osqp"])
    assert choose_reference("auto", console) is None
    assert "exact-QP check is skipped" in capsys.readouterr().err
    monkeypatch.setattr(qpsolvers, "available_solvers", ["osqp", "clarabel"])
    assert choose_reference("auto", console) == "clarabel"
    with pytest.raises(Exception, match=r"--reference piqp: not installed"):
        choose_reference("piqp", console)
    assert choose_reference("none", console) is None


@pytest.mark.parametrize(("argv", "flag"), [
    (["envelope", "--scenario", "van-near-uni", "--out", "{tmp}/e.png", "--k-sigma", "-1"], "--k-sigma: "),
    (["train", "{tmp}", "--out", "{tmp}/m.json", "--lateral-tolerance", "-1"], "--lateral-tolerance: "),
    (["drive", "--scenario", "van-near-uni", "--out", "{tmp}/d", "--input-delay", "99"], "--input-delay"),
])
def test_library_range_errors_name_the_flag(tmp_path, capsys, argv, flag):
    assert main([a.format(tmp=tmp_path) for a in argv]) == EXIT_USAGE
    assert f"error: {flag}" in capsys.readouterr().err


def test_bench_tables_have_a_json_summary(capsys):
    assert main(["bench", "vehicle", "--calls", "20", "--seed", "3", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["command"] == "bench vehicle" and summary["result"]["calls"] == 20
