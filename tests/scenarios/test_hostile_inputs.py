"""Items 8 and 9 of the robustness issue: hostile or mistyped scenario, manifest and document files
fail at load with the project's error naming the file (and, for typos, the likely key)."""

from __future__ import annotations

import json
import shutil

import pytest

from common import ModelFileError, ScenarioFileError
from scenarios import load_demonstrations, load_scenario, read_document, save_scenario, study_scenario
from scenarios.documents import MAX_DEPTH
from scenarios.spec import MAX_PATH_SEGMENTS


def _scenario_dict():
    return study_scenario("van-near-uni").to_dict()


def _write(tmp_path, data, name="s.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(("edit", "match"), [
    (lambda d: d["hazards"][0].update(lenght_m=30.0),
     r"hazards\[0\]\.lenght_m': unknown key; did you mean 'length_m'"),
    (lambda d: d.update(end_sm=100.0), r"'end_sm': unknown key; did you mean 'end_s_m'"),
    (lambda d: d["road"].update(lane_widht_m=3.0),
     r"road\.lane_widht_m': unknown key; did you mean 'lane_width_m'"),
    (lambda d: d["road"]["reference_path"]["segments"][0].update(curvature=0.1),
     r"segments\[0\]\.curvature': unknown key; did you mean 'curvature_1pm'"),
    (lambda d: d.update(zzz=1), r"'zzz': unknown key; allowed: \["),
])
def test_unknown_keys_are_errors_with_a_suggestion(tmp_path, edit, match):
    data = _scenario_dict()
    edit(data)
    with pytest.raises(ScenarioFileError, match=match):
        load_scenario(_write(tmp_path, data))


def test_every_written_scenario_reads_back_without_unknown_keys(tmp_path):
    spec = study_scenario("truck-far-bi")
    for suffix in ("toml", "json"):
        assert load_scenario(save_scenario(spec, tmp_path / f"s.{suffix}")) == spec


@pytest.mark.parametrize(("edit", "match"), [
    (lambda d: d["hazards"][0].update(s_m=10_000.0), r"hazards\[0\] spans s = .* outside the road"),
    (lambda d: d["hazards"][0].update(s_m=-50.0), r"hazards\[0\] spans s = .* outside the road"),
    (lambda d: d.update(end_s_m=5_000.0), r"end_s_m is 5000 m but the road's reference path ends at"),
])
def test_hazards_and_goal_must_lie_on_the_road(tmp_path, edit, match):
    data = _scenario_dict()
    edit(data)
    path = _write(tmp_path, data)
    with pytest.raises(ScenarioFileError, match=match) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_too_many_path_segments_fail_fast(tmp_path):
    data = _scenario_dict()
    data["road"]["reference_path"]["segments"] = [{"length_m": 0.001}] * (MAX_PATH_SEGMENTS + 1)
    with pytest.raises(ScenarioFileError, match=rf"{MAX_PATH_SEGMENTS + 1} segments; at most"):
        load_scenario(_write(tmp_path, data))


@pytest.mark.parametrize(("suffix", "text"), [
    ("json", "[" * 100_000 + "]" * 100_000),
    ("json", '{"a":' * (MAX_DEPTH + 1) + "1" + "}" * (MAX_DEPTH + 1)),
    ("toml", "a = " + "[" * 100_000 + "]" * 100_000),
])
def test_deep_nesting_is_the_projects_error_not_recursion(tmp_path, suffix, text):
    path = tmp_path / f"deep.{suffix}"
    path.write_text(text)
    match = rf"deep\.{suffix}: a scenario file may nest .* at most {MAX_DEPTH}"
    with pytest.raises(ScenarioFileError, match=match):
        read_document(path, "scenario file")


def test_oversized_documents_are_refused(tmp_path):
    path = _write(tmp_path, {"name": "x" * 2000})
    with pytest.raises(ScenarioFileError, match="may be at most 1000 bytes"):
        read_document(path, "scenario file", max_bytes=1000)


@pytest.mark.parametrize(("field", "value", "match"), [
    ("units", ["m"], r"field 'units' must be an object, got list"),
    ("files", [1, 2], r"field 'files' must be an object, got list"),
    ("scenarios", "all", r"field 'scenarios' must be an object, got str"),
    ("note", ["a"], r"field 'note' must be a string, got list"),
    ("protocol", 3, r"field 'protocol' must be an object, got int"),
    ("sample_rate_hz", "fast", r"field 'sample_rate_hz' must be a number"),
])
def test_manifest_field_types(small_study, tmp_path, field, value, match):
    copy = tmp_path / "data"
    shutil.copytree(small_study.path, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    manifest[field] = value
    (copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ModelFileError, match=match) as info:
        load_demonstrations(copy)
    assert "manifest.json" in str(info.value)


def test_manifest_file_entries_are_typed(small_study, tmp_path):
    copy = tmp_path / "data"
    shutil.copytree(small_study.path, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    manifest["files"]["runs.csv"]["rows"] = "many"
    (copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ModelFileError, match=r"files\.runs\.csv must give sha256 \(a string\) and rows"):
        load_demonstrations(copy)
