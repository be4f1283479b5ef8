"""The demonstration schema: round trip, validation, atomic writing."""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest

from preempt_base import InvalidInputError, ModelFileError
from study import demonstrations as demo_module
from study import load_demonstrations, write_demonstrations


def test_round_trip_keeps_every_run(small_study):
    data = load_demonstrations(small_study.path)
    assert len(data.runs) == len(small_study.runs) == 3 * 8
    for original, loaded in zip(small_study.runs, data.runs, strict=True):
        assert (loaded.run_id, loaded.driver_id, loaded.scenario, loaded.good, loaded.collision) == (
            original.run_id,
            original.driver_id,
            original.scenario,
            original.good,
            original.collision,
        )
        assert loaded.hazard == original.hazard
        np.testing.assert_allclose(loaded.x_m, original.x_m, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(loaded.d_m, original.d_m, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(np.diff(loaded.t_s), 0.1, atol=1e-9)  # 10 Hz
    assert {r.scenario for r in data.runs} == set(data.by_scenario())
    assert all(r.good and r.collision is None for r in data.good_runs())
    assert data.manifest["source"] == "simulated" and "not recorded people" in data.manifest["note"]
    assert data.manifest["protocol"]["pilot_recorded"] is False


def _copy(small_study, tmp_path):
    target = tmp_path / "copy"
    shutil.copytree(small_study.path, target)
    return target


def _rewrite(path, name, mutate_text, fix_checksum=True):
    """Change a data file; optionally refresh its checksum so later checks are reached."""
    text = mutate_text((path / name).read_text())
    (path / name).write_text(text)
    if fix_checksum:
        manifest = json.loads((path / "manifest.json").read_text())
        manifest["files"][name]["sha256"] = hashlib.sha256(text.encode()).hexdigest()
        manifest["files"][name]["rows"] = len(text.splitlines()) - 1
        (path / "manifest.json").write_text(json.dumps(manifest))


def _replace_field(line_no, column, value):
    def mutate(text):
        lines = text.splitlines()
        header = lines[0].split(",")
        fields = lines[line_no].split(",")
        fields[header.index(column)] = value
        lines[line_no] = ",".join(fields)
        return "\n".join(lines) + "\n"

    return mutate


def test_truncated_file_never_loads(small_study, tmp_path):
    path = _copy(small_study, tmp_path)
    data = (path / "samples.csv").read_bytes()
    (path / "samples.csv").write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match=r"samples\.csv.*checksum"):
        load_demonstrations(path)


def test_edited_file_never_loads(small_study, tmp_path):
    path = _copy(small_study, tmp_path)
    _rewrite(path, "samples.csv", _replace_field(5, "x_m", "123.0"), fix_checksum=False)
    with pytest.raises(ModelFileError, match="checksum"):
        load_demonstrations(path)


@pytest.mark.parametrize(
    ("name", "mutate", "match"),
    [
        ("samples.csv", _replace_field(7, "d_m", "nan"), r"samples.csv row 7: column 'd_m'.*NaN"),
        (
            "samples.csv",
            _replace_field(3, "speed_mps", ""),
            r"samples.csv row 3: column 'speed_mps' is empty",
        ),
        ("samples.csv", _replace_field(4, "t_s", "0.1"), r"samples.csv row 4: t_s 0.1 is not after"),
        (
            "samples.csv",
            _replace_field(2, "run_id", "999"),
            r"samples.csv row 2: run_id 999 is not in runs.csv",
        ),
        (
            "samples.csv",
            _replace_field(2, "heading_rad", "east"),
            r"row 2: column 'heading_rad' is not a number",
        ),
        ("runs.csv", _replace_field(1, "scenario", "van-close-uni"), r"runs.csv row 1: unknown scenario"),
        ("runs.csv", _replace_field(2, "road_type", "one-way"), r"runs.csv row 2: road_type"),
        ("runs.csv", _replace_field(3, "collision", "tree"), r"runs.csv row 3: collision"),
        ("runs.csv", _replace_field(1, "hazard_closeness", "close"), r"runs.csv row 1: closeness"),
        ("runs.csv", lambda t: t.replace("hazard_width_m,", "hazard_breadth_m,", 1), r"missing columns"),
    ],
)
def test_invalid_content_raises_naming_file_and_row(small_study, tmp_path, name, mutate, match):
    path = _copy(small_study, tmp_path)
    _rewrite(path, name, mutate)
    with pytest.raises(ModelFileError, match=match):
        load_demonstrations(path)


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda m: m["units"].update(speed_mps="km/h"), r"units.speed_mps must be 'm/s'"),
        (lambda m: m.update(version=7), "unsupported version 7"),
        (lambda m: m.update(format="other"), "format must be"),
        (lambda m: m["files"].pop("runs.csv"), "files.runs.csv"),
    ],
)
def test_bad_manifest_raises(small_study, tmp_path, mutate, match):
    path = _copy(small_study, tmp_path)
    manifest = json.loads((path / "manifest.json").read_text())
    mutate(manifest)
    (path / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ModelFileError, match=match):
        load_demonstrations(path)


def test_missing_manifest_or_directory_raises(small_study, tmp_path):
    path = _copy(small_study, tmp_path)
    (path / "manifest.json").unlink()
    with pytest.raises(ModelFileError, match="manifest"):
        load_demonstrations(path)
    with pytest.raises(ModelFileError, match="manifest"):
        load_demonstrations(tmp_path / "nothing-here")


def test_interrupted_write_leaves_nothing_that_loads(small_study, tmp_path, monkeypatch):
    target = tmp_path / "new"
    calls = {"n": 0}
    original = demo_module._write_synced

    def failing(path, text):
        calls["n"] += 1
        if calls["n"] == 2:  # die while writing the second file
            raise KeyboardInterrupt
        return original(path, text)

    monkeypatch.setattr(demo_module, "_write_synced", failing)
    with pytest.raises(KeyboardInterrupt):
        write_demonstrations(small_study.runs, target)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []  # the partial directory was removed too
    with pytest.raises(ModelFileError):
        load_demonstrations(target)


def test_existing_directory_needs_overwrite(small_study, tmp_path):
    target = tmp_path / "d"
    write_demonstrations(small_study.runs[:2], target)
    with pytest.raises(InvalidInputError, match="exists"):
        write_demonstrations(small_study.runs[:3], target)
    write_demonstrations(small_study.runs[:3], target, overwrite=True)
    assert len(load_demonstrations(target).runs) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


def test_duplicate_run_ids_are_rejected(small_study, tmp_path):
    with pytest.raises(InvalidInputError, match="unique"):
        write_demonstrations([small_study.runs[0], small_study.runs[0]], tmp_path / "dup")
