"""Item 8 of the robustness issue: every model field is checked for type and range at load, with
size limits, and the error names the file."""

from __future__ import annotations

import json

import pytest

from constraints import ScenarioModelSet, default_models
from constraints.model import MAX_KEYFRAMES
from preempt_base import ModelFileError


def _document():
    return json.loads(json.dumps(default_models().to_dict()))


NON_NEGATIVE = r"n_demonstrations of model .* must be a non-negative integer"


def _span(model, value):
    model["keyframe_y_m"][-1] = value


@pytest.mark.parametrize(("edit", "match"), [
    (lambda m: _span(m, 1e12), r"keyframe_y_m of model .* must lie in \[-1000, 1000\] m"),
    (lambda m: m.update(n_demonstrations="many"), NON_NEGATIVE),
    (lambda m: m.update(n_demonstrations=-3), NON_NEGATIVE),
    (lambda m: m.update(n_demonstrations=True), NON_NEGATIVE),
    (lambda m: m.update(driver_ids="abc"), r"driver_ids of model .* must be a list"),
    (lambda m: m.update(driver_ids=[[1]]), r"driver_ids of model .* must be a list of ids"),
    (lambda m: m.update(speed_mean_mps=[-50.0] * len(m["speed_mean_mps"])),
     r"speed_mean_mps of model .* must lie in \[0, 70\] m/s; entry 0 is -50"),
    (lambda m: m.update(lateral_mean_m=[0.0] * MAX_KEYFRAMES * 2),
     rf"has {MAX_KEYFRAMES * 2} entries; at most"),
    (lambda m: m.update(name=7), "name of a model must be a string"),
    (lambda m: m.update(lateral_stdd_m=[0.1]), r"unknown fields \['lateral_stdd_m'\]"),
])
def test_bad_fields_fail_at_load_naming_the_file(tmp_path, edit, match):
    document = _document()
    edit(document["models"][0])
    path = tmp_path / "hostile.json"
    path.write_text(json.dumps(document))
    with pytest.raises(ModelFileError, match=match) as info:
        ScenarioModelSet.load(path)
    assert str(path) in str(info.value)


def test_the_shipped_models_record_no_machine_path():
    """The shipped file's provenance names the data set, not a folder of the machine it was made on."""
    def strings(value):
        if isinstance(value, dict):
            for v in value.values():
                yield from strings(v)
        elif isinstance(value, list):
            for v in value:
                yield from strings(v)
        elif isinstance(value, str):
            yield value

    metadata = default_models().metadata
    assert "data_dir" not in metadata
    assert not [s for s in strings(metadata) if s.startswith(("/", "~")) or ":\\" in s]
