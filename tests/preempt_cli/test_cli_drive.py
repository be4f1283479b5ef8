"""`preempt drive` and `preempt bench closed-loop` end to end."""

from __future__ import annotations

import json

import pytest

from preempt_cli import main
from scenarios import save_scenario, study_scenario
from tests.conftest import require_extra


@require_extra("matplotlib", "PIL")
def test_drive_writes_metrics_log_plot_and_gif(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["drive", "--scenario", "van-near-uni", "--policy", "human", "--seed", "2",
                 "--out", str(out)])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["policy"] == "human" and metrics["outcome"] in ("goal", "collision", "timeout")
    for name in ("ego.csv", "objects.csv", "episode.json", "episode.png", "episode.gif"):
        assert (out / name).stat().st_size > 0, name
    from PIL import Image

    with Image.open(out / "episode.gif") as gif:
        assert gif.n_frames > 10
    assert "van-near-uni / human / seed 2" in capsys.readouterr().out


def test_drive_reads_a_scenario_file(tmp_path):
    path = save_scenario(study_scenario("truck-far-bi"), tmp_path / "street.toml")
    out = tmp_path / "run"
    assert main(["drive", "--scenario", str(path), "--policy", "human", "--out", str(out), "--no-plots",
                 "--format", "parquet"]) == 0
    assert (out / "ego.parquet").exists() and not (out / "episode.gif").exists()


@pytest.mark.parametrize("prediction", ["constant-velocity", "file"])
def test_drive_names_the_prediction_it_gave_the_policy(tmp_path, prediction):
    out = tmp_path / "run"
    assert main(["drive", "--scenario", "van-near-uni", "--policy", "human", "--out", str(out), "--no-plots",
                 "--prediction", prediction]) == 0
    assert json.loads((out / "metrics.json").read_text())["prediction"] == prediction


def test_drive_refuses_an_unknown_prediction(tmp_path, capsys):
    code = main(["drive", "--scenario", "van-near-uni", "--out", str(tmp_path / "run"),
                 "--prediction", "oracle"])
    assert code == 2 and "invalid choice: 'oracle'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("content", "field"), [
    ('format_version = 1\nname = "x"\n[road]\nlane_width_m = 3.5\n', "road.reference_path"),
    ('format_version = 7\nname = "x"\n', "format_version"),
])
def test_bad_scenario_file_names_file_and_field(tmp_path, capsys, content, field):
    bad = tmp_path / "bad.toml"
    bad.write_text(content)
    assert main(["drive", "--scenario", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and field in err


def test_unknown_scenario_name_is_an_error(tmp_path, capsys):
    assert main(["drive", "--scenario", "moon-base", "--out", str(tmp_path)]) == 2
    assert "neither a file nor a scenario family" in capsys.readouterr().err


def test_bench_closed_loop_streams_and_resumes(tmp_path, capsys):
    out = tmp_path / "bench"
    args = ["bench", "closed-loop", "--episodes", "2", "--policies", "human", "--out", str(out),
            "--workers", "1", "--no-plots", "--no-progress"]
    assert main(args) == 0
    first = capsys.readouterr().out
    assert "| human | 2 |" in first and "2 episodes run, 0 already on disk" in first
    assert main(args) == 0
    assert "0 episodes run, 2 already on disk" in capsys.readouterr().out
    lines = (out / "tta" / "episodes.jsonl").read_text().splitlines()  # one folder per trigger
    assert len(lines) == 2
    rows = (out / "tta" / "episodes.csv").read_text().splitlines()
    assert len(rows) == 3 and "pedestrian_collision" in rows[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tta"]["policies"]["human"]["episodes"] == 2
    # The human has no planner: an undefined figure, null in strict JSON.
    assert summary["tta"]["details"]["human"]["cycle_time_median_ms"] is None
