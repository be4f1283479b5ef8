"""The study scenarios and their TOML/JSON files."""

from __future__ import annotations

import dataclasses
import json

import pytest

from preempt_base import InvalidInputError, ScenarioFileError
from scenarios import STUDY_SCENARIO_NAMES, ScenarioSpec, load_scenario, save_scenario, study_scenario
from scenarios.spec import parse_study_name


def test_eight_names_cover_the_design():
    assert len(STUDY_SCENARIO_NAMES) == 8 == len(set(STUDY_SCENARIO_NAMES))
    combos = {parse_study_name(n) for n in STUDY_SCENARIO_NAMES}
    assert combos == {(s, c, t) for s in ("van", "truck") for c in ("near", "far") for t in ("uni", "bi")}


@pytest.mark.parametrize("name", STUDY_SCENARIO_NAMES)
def test_study_scenario_matches_its_name(name):
    size, closeness, traffic = name.split("-")
    spec = study_scenario(name)
    hazard = spec.hazards[0]
    assert (hazard.kind, hazard.closeness, spec.traffic) == (size, closeness, traffic)
    assert hazard.length_m == {"van": 5.2, "truck": 9.0}[size]
    assert spec.pedestrians[0].emergence_probability == 0.3
    assert bool(spec.oncoming) == (traffic == "bi")
    assert spec.ego_start_s_m < hazard.rear_s_m - 60.0 < hazard.front_s_m < spec.end_s_m


@pytest.mark.parametrize("suffix", [".toml", ".json"])
@pytest.mark.parametrize("name", ["van-near-uni", "truck-far-bi"])
def test_round_trip(tmp_path, name, suffix):
    spec = study_scenario(name)
    path = save_scenario(spec, tmp_path / f"scenario{suffix}")
    assert load_scenario(path) == spec


def test_user_scenario_with_curves_and_two_hazards_round_trips(tmp_path):
    from scenarios import Hazard, Pedestrian, ReferencePath, Road

    road = Road(ReferencePath([(50.0, 0.0), (60.0, 0.01), (80.0, 0.0)]), traffic="uni")
    spec = ScenarioSpec(
        "two-vans",
        road,
        (Hazard.parked(road, 80.0), Hazard.parked(road, 130.0, "truck", "far")),
        (Pedestrian(1, trigger_tta_s=None, trigger_distance_m=15.0),),
        end_s_m=180.0,
    )
    assert load_scenario(save_scenario(spec, tmp_path / "s.toml")) == spec


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_the_pedestrian_trigger_round_trips(tmp_path, suffix):
    """An aimed pedestrian stays aimed (and where); a tta file holds no trigger keys."""
    from scenarios import family_scenario

    aimed = family_scenario("van-near-bi", trigger="aimed")
    aimed = dataclasses.replace(aimed, pedestrians=tuple(
        dataclasses.replace(p, aim_fraction=0.25) for p in aimed.pedestrians))
    back = load_scenario(save_scenario(aimed, tmp_path / f"aimed{suffix}"))
    assert back == aimed and back.pedestrians[0].trigger == "aimed"
    assert back.pedestrians[0].aim_fraction == 0.25
    tta = study_scenario("van-near-bi").to_dict()
    assert not {"trigger", "aim_fraction"} & set(tta["pedestrians"][0])


def _broken(tmp_path, mutate):
    data = study_scenario("van-near-bi").to_dict()
    mutate(data)
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d.pop("name"), "name"),
        (lambda d: d["hazards"][0].update(s_m="far away"), "hazards[0].s_m"),
        (lambda d: d["hazards"][0].update(closeness="close"), "hazards[0]"),
        (lambda d: d["road"].update(lane_width_m=-3.5), "road"),
        (
            lambda d: d["road"]["reference_path"]["segments"][0].update(length_m=0.0),
            "road.reference_path.segments[0]",
        ),
        (lambda d: d["pedestrians"][0].update(emergence_probability=2.0), "pedestrians[0]"),
        (lambda d: d["oncoming"][0].update(lane=0), "oncoming"),
        (lambda d: d.update(format_version=99), "format_version"),
        (lambda d: d["road"].update(n_lanes=True), "road.n_lanes"),
    ],
)
def test_bad_fields_raise_naming_file_and_field(tmp_path, mutate, field):
    path = _broken(tmp_path, mutate)
    with pytest.raises(ScenarioFileError, match=r"broken\.json") as info:
        load_scenario(path)
    assert field in str(info.value)


def test_unparsable_and_missing_files_raise(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed")
    with pytest.raises(ScenarioFileError, match=r"bad\.toml.*not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioFileError, match="cannot read"):
        load_scenario(tmp_path / "missing.json")
    formats = r"toml \(\.toml\), json \(\.json\), commonroad \(\.xml\)"
    expected = rf"scenario\.yaml.*no scenario format reads \.yaml; the formats are {formats}"
    with pytest.raises(ScenarioFileError, match=expected):
        load_scenario(tmp_path / "scenario.yaml")


def test_unknown_study_name_and_bad_save_suffix_raise(tmp_path):
    with pytest.raises(InvalidInputError, match="unknown study scenario"):
        study_scenario("van-close-uni")
    with pytest.raises(InvalidInputError, match=r"no scenario format reads \.txt"):
        save_scenario(study_scenario("van-near-uni"), tmp_path / "x.txt")


def test_oncoming_on_a_one_way_road_is_rejected():
    spec = study_scenario("van-near-bi")
    uni = study_scenario("van-near-uni")
    with pytest.raises(InvalidInputError, match="two-way"):
        ScenarioSpec("x", uni.road, spec.hazards, oncoming=spec.oncoming)
