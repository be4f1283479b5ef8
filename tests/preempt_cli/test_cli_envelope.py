"""`preempt train`, `preempt envelope` and the envelope benchmarks on a small simulated study."""

from __future__ import annotations

import json

import pytest

from constraints import ScenarioModelSet
from preempt_cli import main
from scenarios import Hazard, save_scenario, study_scenario


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    from study import run_study

    out = tmp_path_factory.mktemp("study") / "data"
    run_study(out, n_drivers=3, seed=3)
    return out


def test_train_writes_a_loadable_model_file(small_study, tmp_path, capsys):
    out = tmp_path / "models.json"
    assert main(["train", str(small_study), "--out", str(out)]) == 0
    models = ScenarioModelSet.load(out)
    assert len(models) >= 1
    assert "scenario models" in capsys.readouterr().out
    assert json.loads(out.read_text())["version"] == 1


def test_train_reports_a_missing_directory(tmp_path, capsys):
    assert main(["train", str(tmp_path / "absent"), "--out", str(tmp_path / "m.json")]) == 2
    assert "error" in capsys.readouterr().err


@pytest.mark.parametrize("scenario", ["van-near-uni", "truck-far-bi"])
def test_envelope_figure_for_a_study_scenario(small_study, tmp_path, scenario):
    out = tmp_path / f"{scenario}.png"
    assert main(["envelope", "--scenario", scenario, "--data", str(small_study), "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_envelope_figure_for_a_multi_hazard_file(tmp_path):
    spec = study_scenario("van-near-bi")
    first = spec.hazards[0]
    hazards = (
        first,
        Hazard.parked(spec.road, first.s_m + 14.0, "truck", "far"),
        Hazard.parked(spec.road, first.s_m + 40.0, "van", "near", side="left"),
    )
    import dataclasses

    path = save_scenario(
        dataclasses.replace(spec, name="three-hazards", hazards=hazards, pedestrians=()),
        tmp_path / "three.json",
    )
    out = tmp_path / "three.png"
    assert main(["envelope", "--scenario", str(path), "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_bench_targets_run_on_a_data_directory(small_study, capsys):
    assert main(["bench", "envelope-eval", "--data", str(small_study), "--folds", "1"]) == 0
    assert "per-bin baseline" in capsys.readouterr().out
    assert main(["bench", "envelope-timing", "--data", str(small_study), "--calls", "20"]) == 0
    assert "median ms" in capsys.readouterr().out


def test_envelope_invariants_command_checks_random_layouts(capsys):
    assert main(["bench", "envelope-invariants", "--examples", "12", "--seed", "2", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)["result"]
    assert result["layouts"] == 12 and result["failing"] == []


def test_closed_loop_refuses_an_unknown_family(tmp_path, capsys):
    assert main(["bench", "closed-loop", "--families", "parked-row,nope", "--out", str(tmp_path / "b"),
                 "--episodes", "1"]) == 2
    assert "--families: unknown ['nope']" in capsys.readouterr().err


def test_closed_loop_timing_runs_the_families_asked_for(capsys):
    assert main(["bench", "closed-loop-timing", "--families", "parked-row", "--seeds", "1",
                 "--policies", "lane-keeping", "--json"]) == 0
    (timing,) = json.loads(capsys.readouterr().out)["timings"]
    assert timing["policy"] == "lane-keeping" and timing["episodes"] == 1


@pytest.mark.parametrize(("extra", "message"), [
    (["--families", "parked-row,nope"], "--families: unknown ['nope']"),
    (["--families", "parked-row", "--baseline", "."], "leave out --variant and --families"),
    (["--families", "parked-row", "--crowd", "2"], "leave out --families"),
])
def test_closed_loop_timing_refuses_families_it_cannot_use(extra, message, capsys):
    assert main(["bench", "closed-loop-timing", "--policies", "lane-keeping", *extra]) == 2
    assert message in capsys.readouterr().err
