"""The JSON files the benchmarks write are strict JSON: an undefined figure is null."""

from __future__ import annotations

import json
import math

import pytest

from benchmarks import EpisodeSpec, read_records, run_sweep
from benchmarks.closed_loop import run_episode
from benchmarks.episode_log import write_episode_log
from benchmarks.policies import make_policy
from scenarios import study_scenario


def _strict(text: str) -> object:
    return json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in a JSON file"))


def undefined_figures(spec: EpisodeSpec) -> dict:
    """A record with every kind of undefined figure."""
    return {"travel_time_s": math.nan, "min_ttc_s": math.inf, "low": -math.inf, "outcome": "timeout",
            "collision": None, "seed_echo": spec.seed}


def test_sweep_records_and_settings_write_null_and_read_back(tmp_path):
    out = tmp_path / "episodes.jsonl"
    run_sweep([EpisodeSpec("fam", 0, "p", 3)], out, undefined_figures, workers=1, progress=False,
              settings={"perception_latency_s": math.nan})
    (line,) = out.read_text(encoding="utf-8").splitlines()
    record = _strict(line)
    assert record["travel_time_s"] is None and record["min_ttc_s"] is None and record["low"] is None
    assert [r["seed_echo"] for r in read_records(out)] == [3]
    settings = _strict((tmp_path / "episodes.settings.json").read_text(encoding="utf-8"))
    assert settings == {"perception_latency_s": None}
    # Resuming with the same settings is not refused (the stored null equals the asked NaN).
    run_sweep([EpisodeSpec("fam", 0, "p", 3)], out, undefined_figures, workers=1, progress=False,
              settings={"perception_latency_s": math.nan})


def test_the_episode_header_is_strict(tmp_path):
    log = run_episode(study_scenario("van-near-uni"), make_policy("human"), 0)
    assert math.isnan(log.goal_time_s) or log.outcome == "goal"
    write_episode_log(log, tmp_path)
    header = _strict((tmp_path / "episode.json").read_text(encoding="utf-8"))
    assert header["outcome"] == log.outcome
    assert header["goal_time_s"] == (None if math.isnan(log.goal_time_s) else log.goal_time_s)
