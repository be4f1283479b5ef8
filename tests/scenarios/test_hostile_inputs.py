"""Items 8 and 9 of the robustness issue: hostile or mistyped scenario, manifest and document files
fail at load with the project's error naming the file (and, for typos, the likely key)."""

from __future__ import annotations

import json
import re
import shutil

import pytest

from preempt_base import ModelFileError, ScenarioFileError
from preempt_base.file_limits import FILE_LIMITS, FileLimits
from scenarios import load_scenario, read_document, save_scenario, study_scenario
from scenarios.spec import MAX_PATH_SEGMENTS
from study import load_demonstrations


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
    ("json", '{"a":' * (FILE_LIMITS.max_depth + 1) + "1" + "}" * (FILE_LIMITS.max_depth + 1)),
    ("toml", "a = " + "[" * 100_000 + "]" * 100_000),
])
def test_deep_nesting_is_the_projects_error_not_recursion(tmp_path, suffix, text):
    path = tmp_path / f"deep.{suffix}"
    path.write_text(text)
    match = (rf"deep\.{suffix}: scenario file: more than {FILE_LIMITS.max_depth} levels of nesting; "
             rf"at most {FILE_LIMITS.max_depth} are allowed")
    with pytest.raises(ScenarioFileError, match=match):
        read_document(path, "scenario file")


def test_oversized_documents_are_refused(tmp_path):
    path = _write(tmp_path, {"name": "x" * 2000})
    match = r"s\.json: scenario file: 2\d\d\d bytes; at most 1000 are allowed"
    with pytest.raises(ScenarioFileError, match=match):
        read_document(path, "scenario file", limits=FileLimits(max_bytes=1000))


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


# One size-and-shape guard for every reader (issue 33, rows 2-6; issue 34, row 7) --------------
def _sparse(path, size):
    """A file of ``size`` bytes that takes no disk space and no time to make."""
    with open(path, "wb") as handle:
        handle.truncate(size)
    return path


def _readers():
    from constraints import ScenarioModelSet
    from scenarios import load_network
    from study.recorder import ScriptedSource, load_calibration

    return [
        ("scenario.json", load_scenario, ScenarioFileError, "scenario file"),
        ("scenario.toml", load_scenario, ScenarioFileError, "scenario file"),
        ("scenario.xml", load_scenario, ScenarioFileError, "CommonRoad file"),
        ("network.json", load_network, ScenarioFileError, "network file"),
        ("calibration.toml", load_calibration, ScenarioFileError, "calibration file"),
        ("commands.csv", ScriptedSource, ScenarioFileError, "command file"),
        ("models.json", ScenarioModelSet.load, ModelFileError, "model file"),
    ]


@pytest.mark.parametrize("index", range(7))
def test_every_reader_refuses_an_oversized_file_before_reading_it(tmp_path, index):
    pytest.importorskip("commonroad", reason="needs commonroad: pip install 'preemptive-planner[commonroad]'")
    name, reader, error, what = _readers()[index]
    size = FILE_LIMITS.max_bytes + 8 * 1024 * 1024  # 40 MiB: a parser would take minutes on an XML one
    path = _sparse(tmp_path / name, size)
    match = rf"{name}: {what}: {size} bytes; at most {FILE_LIMITS.max_bytes} are allowed"
    with pytest.raises(error, match=match):
        reader(path)


def test_an_oversized_dataset_table_is_the_model_error(small_study, tmp_path):
    copy = tmp_path / "data"
    shutil.copytree(small_study.path, copy)
    size = FILE_LIMITS.max_bytes + 1
    _sparse(copy / "runs.csv", size)
    with pytest.raises(ModelFileError, match=rf"runs\.csv: dataset table: {size} bytes; at most"):
        load_demonstrations(copy)


@pytest.mark.parametrize("suffix", ["json", "toml"])
@pytest.mark.parametrize("digits", [40, 5000])
def test_huge_integers_name_their_field(tmp_path, suffix, digits):
    path = save_scenario(study_scenario("van-near-uni"), tmp_path / f"s.{suffix}")
    text = path.read_text().replace("n_lanes = 2", f"n_lanes = {'9' * digits}").replace(
        '"n_lanes": 2', f'"n_lanes": {"9" * digits}')
    path.write_text(text)
    # tomllib cannot convert more than 4300 digits: the key is then found on its line
    field = r"n_lanes' \(line \d+\)" if suffix == "toml" and digits > 4300 else r"road\.n_lanes"
    with pytest.raises(ScenarioFileError, match=rf"s\.{suffix}: field '{field}'?: {digits} digits; at most "
                                                rf"{FILE_LIMITS.max_integer_digits} are allowed"):
        load_scenario(path)


def test_an_overlong_string_is_refused_by_field(tmp_path):
    data = _scenario_dict()
    data["description"] = "x" * (FILE_LIMITS.max_text_chars + 1)
    with pytest.raises(ScenarioFileError, match=rf"field 'description': {FILE_LIMITS.max_text_chars + 1} "
                                                "characters; at most"):
        load_scenario(_write(tmp_path, data))


@pytest.mark.parametrize(("text", "match"), [
    ("[" + ",".join(["1"] * 2000) + "]", r"more than 1000 values; at most 1000 are allowed"),
    ('{"a": [[[[1]]]]}', r"more than 3 levels of nesting; at most 3 are allowed"),
])
def test_document_shape_limits(tmp_path, text, match):
    path = tmp_path / "d.json"
    path.write_text(text)
    with pytest.raises(ScenarioFileError, match=rf"d\.json: scenario file: {match}"):
        read_document(path, "scenario file", limits=FileLimits(max_values=1000, max_depth=3))


@pytest.mark.parametrize(("field", "value"), [
    ("max_bytes", 0), ("max_depth", -1), ("max_rows", 1.5), ("max_objects", True),
    ("max_shape_size_m", float("nan")), ("max_coordinate_m", 0.0),
])
def test_file_limits_are_validated(field, value):
    from preempt_base import InvalidInputError

    with pytest.raises(InvalidInputError, match=rf"{field} must be a positive"):
        FileLimits(**{field: value})


# CommonRoad files: the same limits, checked on the raw bytes before commonroad-io parses them
cr = pytest.importorskip("tests.scenarios.commonroad_files",
                         reason="needs commonroad: pip install 'preemptive-planner[commonroad]'")


def _van_file(tmp_path, **size):
    return cr.write(tmp_path / "van.xml", [cr.lane(cr.straight(), 1)],
                    [cr.parked(5, 80.0, -2.55, **size)], cr.initial(20.0, 0.0))


@pytest.mark.parametrize(("size", "shown"), [
    ({"length": 1e12}, "1e+12"), ({"width": 0.0}, "0"), ({"length": float("nan")}, "nan"),
    ({"width": 150.0}, "150"),
])
def test_a_commonroad_obstacle_of_absurd_size_is_named(tmp_path, size, shown):
    field = "length" if "length" in size else "width"
    match = (rf"van\.xml: element staticObstacle id=5: field 'shape/rectangle/{field}': "
             rf"{re.escape(shown)} m; allowed \(0, 100\] m")
    with pytest.raises(ScenarioFileError, match=match):
        load_scenario(_van_file(tmp_path, **size))


def test_commonroad_obstacles_stop_at_the_scenario_files_limit(tmp_path):
    path = _van_file(tmp_path)
    text = path.read_text()
    start = text.index("  <staticObstacle")
    end = text.index("</staticObstacle>") + len("</staticObstacle>\n")
    block = text[start:end]
    many = "".join(block.replace('id="5"', f'id="{1000 + i}"') for i in range(10_000))
    path.write_text(text[:start] + many + text[end:])
    limit = FILE_LIMITS.max_objects
    with pytest.raises(ScenarioFileError, match=rf"van\.xml: element <commonRoad>: more than {limit} "
                                                rf"<staticObstacle> elements; at most {limit} are allowed"):
        load_scenario(path)
    # the TOML/JSON limit is the same number
    data = _scenario_dict()
    data["hazards"] = data["hazards"] * (limit + 1)
    with pytest.raises(ScenarioFileError, match=rf"{limit + 1} entries; at most {limit} are allowed"):
        load_scenario(_write(tmp_path, data))


@pytest.mark.parametrize(("edit", "match"), [
    (lambda t: t.replace("<commonRoad", f"<!-- {'x' * (FILE_LIMITS.max_text_chars + 1)} -->\n<commonRoad", 1),
     rf"comment in <document>: {FILE_LIMITS.max_text_chars + 3} characters; at most"),
    (lambda t: t.replace("<x>20.0</x>", "<x>1e300</x>", 1),
     r"field '.*x': 1e\+300 m; allowed \[-1e\+07, 1e\+07\] m"),
    (lambda t: t.replace('<staticObstacle id="5">', f'<staticObstacle id="{"7" * 5000}">', 1) .replace(
        "<type>parkedVehicle</type>", f"<type>parkedVehicle</type><time>{'1' * 5000}</time>", 1),
     r"element staticObstacle id=7+: <time>: 5000 digits; at most 30 are allowed"),
    (lambda t: t.replace("<?xml version='1.0' encoding='UTF-8'?>",
                         '<?xml version="1.0"?><!DOCTYPE x [<!ENTITY a "aaaa">]>', 1),
     r"a DOCTYPE or ENTITY declaration; none is allowed"),
    (lambda t: t[: len(t) // 2], r"element <commonRoad>: not well-formed XML"),
])
def test_hostile_commonroad_text_is_refused_before_parsing(tmp_path, edit, match):
    path = _van_file(tmp_path)
    path.write_text(edit(path.read_text()))
    with pytest.raises(ScenarioFileError, match=rf"van\.xml: .*{match}"):
        load_scenario(path)


def test_xml_point_element_and_depth_limits(tmp_path):
    from preempt_base.file_limits import check_xml

    raw = _van_file(tmp_path).read_bytes()
    for limits, match in [(FileLimits(max_points=10), r"more than 10 <point> elements"),
                          (FileLimits(max_values=50), r"more than 50 elements"),
                          (FileLimits(max_depth=4), r"more than 4 levels of nesting")]:
        with pytest.raises(ScenarioFileError, match=rf"van\.xml: .*{match}; at most"):
            check_xml(raw, tmp_path / "van.xml", "CommonRoad file", ScenarioFileError, limits)
    check_xml(raw, tmp_path / "van.xml", "CommonRoad file", ScenarioFileError)  # the real file passes


# Recorder calibration files: the project's error naming file, field and the allowed type
@pytest.mark.parametrize(("line", "match"), [
    ('centre = "middle"', r"field 'steering': centre must be a number, got the string 'middle'"),
    ("centre = [1, 2]", r"field 'steering': centre must be a number, got list \[1, 2\]"),
    ("deadzone = {a = 1}", r"field 'steering': deadzone must be a number, got dict"),
])
def test_calibration_field_types(tmp_path, line, match):
    from study.recorder import default_calibration, load_calibration, save_calibration

    path = save_calibration(default_calibration(), tmp_path / "cal.toml")
    text = path.read_text()
    key = line.split(" =")[0]
    start = text.index("[steering]")
    old = next(ln for ln in text[start:].splitlines() if ln.startswith(f"{key} ="))
    path.write_text(text[:start] + text[start:].replace(old, line, 1))
    with pytest.raises(ScenarioFileError, match=rf"cal\.toml: {match}"):
        load_calibration(path)


def test_calibration_table_of_the_wrong_type(tmp_path):
    from study.recorder import load_calibration

    path = tmp_path / "cal.toml"
    path.write_text('steering = "left"\n')
    with pytest.raises(ScenarioFileError, match=r"cal\.toml: field 'steering': must be a table, got str"):
        load_calibration(path)


def test_row_count_limit_wording(tmp_path):
    from preempt_base.file_limits import check_row_count

    with pytest.raises(ModelFileError, match=r"t\.csv: dataset table: 4 rows; at most 3 are allowed"):
        check_row_count(b"a\nb\nc\nd", tmp_path / "t.csv", "dataset table", ModelFileError,
                        FileLimits(max_rows=3))
    check_row_count(b"a\nb\nc\n", tmp_path / "t.csv", "dataset table", ModelFileError, FileLimits(max_rows=3))
