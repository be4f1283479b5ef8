"""Model files: save -> load round trip, validation of corrupt and wrong-version files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from constraints import (
    MODEL_FILE_VERSION,
    EnvelopeGenerator,
    ScenarioModelSet,
    default_models,
)
from preempt_base import ModelFileError
from scenarios import Hazard

HAZARDS = {
    "one": [Hazard(s_m=100.0, d_m=-2.55)],
    "three": [
        Hazard(s_m=100.0, d_m=-2.55),
        Hazard(s_m=112.0, d_m=-2.55),
        Hazard(s_m=140.0, d_m=2.55, side="left"),
    ],
}


@pytest.mark.parametrize("case", sorted(HAZARDS))
@pytest.mark.parametrize("road_type", ["uni", "bi"])
def test_save_then_load_gives_identical_envelopes(tmp_path, trained, case, road_type):
    path = trained.save(tmp_path / "models.json")
    loaded = ScenarioModelSet.load(path)
    assert loaded.names == trained.names
    for ego_s in (50.0, 80.0, 101.0):
        a = EnvelopeGenerator(trained).generate(ego_s, 0.1, 0.02, 9.0, HAZARDS[case], road_type)
        b = EnvelopeGenerator(loaded).generate(ego_s, 0.1, 0.02, 9.0, HAZARDS[case], road_type)
        for name in ("s_m", "lateral_lower_m", "lateral_upper_m", "speed_lower_mps", "speed_upper_mps"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert a.flags == b.flags


def _document(trained):
    return json.loads(json.dumps(trained.to_dict()))


@pytest.mark.parametrize(
    ("corrupt", "match"),
    [
        (lambda doc: doc.update(version=MODEL_FILE_VERSION + 1), "version"),
        (lambda doc: doc.update(version="1"), "version"),
        (lambda doc: doc.update(format="something-else"), "format"),
        (lambda doc: doc.update(models=[]), "models"),
        (lambda doc: doc["models"][0].pop("lateral_std_m"), "lacks fields"),
        (
            lambda doc: doc["models"][0].update(
                lateral_std_m=[-1.0] * len(doc["models"][0]["lateral_std_m"])
            ),
            r"must lie in \[0, ",
        ),
        (
            lambda doc: doc["models"][0].update(keyframe_y_m=doc["models"][0]["keyframe_y_m"][::-1]),
            "strictly increasing",
        ),
        (lambda doc: doc["models"][0].update(speed_mean_mps=["fast"]), "list of numbers"),
        (lambda doc: doc["models"][0].update(road_type="gravel"), "road_type"),
        (lambda doc: doc["models"].append(dict(doc["models"][0])), "unique"),
    ],
)
def test_bad_model_files_raise_model_file_error(tmp_path, trained, corrupt, match):
    document = _document(trained)
    corrupt(document)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(document))
    with pytest.raises(ModelFileError, match=match):
        ScenarioModelSet.load(path)


def test_truncated_json_raises_model_file_error(tmp_path, trained):
    text = json.dumps(trained.to_dict())
    path = tmp_path / "truncated.json"
    path.write_text(text[: len(text) // 2])
    with pytest.raises(ModelFileError, match="not valid JSON"):
        ScenarioModelSet.load(path)


def test_missing_file_raises_model_file_error(tmp_path):
    with pytest.raises(ModelFileError, match="cannot read"):
        ScenarioModelSet.load(tmp_path / "absent.json")


def test_shipped_default_models_load_and_cover_the_study():
    models = default_models()
    assert {m.road_type for m in models} == {"uni", "bi"}
    for model in models:
        assert model.n_demonstrations >= 2
        assert model.demo_vehicle_width_m > 0


@pytest.mark.parametrize("y", [np.linspace(-80.0, 80.0, 161), 3.7], ids=["array", "scalar"])
def test_the_speed_half_of_a_model_is_what_evaluate_gives(y):
    for model in default_models():
        _, _, v_mu, v_sd = model.evaluate(y)
        speed_mu, speed_sd = model.evaluate_speed(y)
        np.testing.assert_array_equal(speed_mu, v_mu)
        np.testing.assert_array_equal(speed_sd, v_sd)
