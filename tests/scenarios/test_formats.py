"""The format registry: every reader by suffix, and a new format in one module's worth of code."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from preempt_base import InvalidInputError, ScenarioFileError
from scenarios import FORMATS, ReferencePath, Road, ScenarioFormat, load_road, load_scenario, register_format
from scenarios.families import resolve_scenario
from scenarios.io import format_for, scenario_suffixes, unregister_format


def _read_polyline_road(path: Path) -> Road:
    # What a map-only format's module holds: a road from a map, no traffic.
    points = np.loadtxt(path, delimiter=",", ndmin=2)
    return Road(ReferencePath.from_polyline(points), n_lanes=1, traffic="uni")


@pytest.fixture()
def polyline_format():
    fmt = register_format(ScenarioFormat("polyline", (".polyline",), "a centre line as x,y rows",
                                         read_road=_read_polyline_road))
    yield fmt
    unregister_format("polyline")


def test_the_project_formats_are_registered_by_suffix():
    assert {".toml", ".json", ".xml"} <= set(scenario_suffixes())
    assert format_for("a/b.TOML").name == "toml" and format_for("x.xml").name == "commonroad"
    assert [FORMATS[name].suffixes for name in ("toml", "json")] == [(".toml",), (".json",)]


def test_a_new_map_only_format_is_one_registration(tmp_path, polyline_format):
    path = tmp_path / "street.polyline"
    path.write_text("0,0\n40,0\n80,2\n120,8\n")
    road = load_road(path)
    assert road.reference_path.length_m == pytest.approx(121.5, abs=1.0)
    assert ".polyline" in scenario_suffixes()
    # A map is no whole scenario: loading one says so, naming the file.
    with pytest.raises(ScenarioFileError, match=r"street\.polyline: a polyline file holds no whole scenario"):
        load_scenario(path)
    with pytest.raises(ScenarioFileError, match="holds no whole scenario"):
        resolve_scenario(str(path))


def test_a_suffix_belongs_to_one_format(polyline_format):
    with pytest.raises(InvalidInputError, match=r"suffix '\.polyline' already belongs to format 'polyline'"):
        register_format(ScenarioFormat("other", (".polyline",), "x", read_road=_read_polyline_road))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"name": "", "suffixes": (".a",)}, "non-empty name"),
    ({"name": "a", "suffixes": ("a",)}, "start with '.'"),
    ({"name": "a", "suffixes": (".A",)}, "lower-case"),
])
def test_a_malformed_format_is_refused(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        ScenarioFormat(description="x", read_road=_read_polyline_road, **kwargs)


def test_a_format_that_does_nothing_is_refused():
    with pytest.raises(InvalidInputError, match="reads and writes nothing"):
        ScenarioFormat("empty", (".empty",), "x")
