"""An episode's MCAP file read back with mcap's reader and checked against its CSV log."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

from benchmarks.closed_loop import ClosedLoopSettings, run_episode
from benchmarks.episode_log import EGO_COLUMNS, write_episode_log
from benchmarks.episode_mcap import EGO_STATE_FIELDS, INSTALL_HINT, TOPICS, read_episode_mcap
from benchmarks.policies import make_policy
from preempt_base import InvalidInputError, PlannerError
from preempt_cli import main
from scenarios import World, study_scenario
from tests.conftest import require_extra

SCENARIO = "van-near-bi"
SEED = 2
"""A seed on which the pedestrian walks out: hidden behind the van, then seen."""

SCHEMAS = {"/tf": "foxglove.FrameTransform", "/ego/pose": "foxglove.PoseInFrame",
           "/ego/footprint": "foxglove.SceneUpdate", "/ego/state": "preempt.EgoState",
           "/road": "foxglove.SceneUpdate", "/road_users": "foxglove.SceneUpdate",
           "/planner/trajectory": "foxglove.PosesInFrame", "/planner/envelope": "foxglove.SceneUpdate",
           "/visibility": "foxglove.SceneUpdate"}


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """One learned-policy episode of van-near-bi written as CSV and as MCAP from the same log."""
    pytest.importorskip("foxglove", reason=INSTALL_HINT)
    pytest.importorskip("mcap", reason=INSTALL_HINT)
    spec = study_scenario(SCENARIO)
    assert World(spec, seed=SEED).pedestrian_will_emerge
    # 7.5 s: the pedestrian is seen from 6.6 s on.
    settings = ClosedLoopSettings(max_duration_s=7.5, keep_details=True)
    log = run_episode(spec, make_policy("learned"), SEED, settings)
    folder = tmp_path_factory.mktemp("episode")
    write_episode_log(log, folder / "csv")
    files = write_episode_log(log, folder / "mcap", "mcap", road=spec.road)
    with (folder / "csv" / "ego.csv").open() as handle:
        rows = list(csv.reader(handle))[1:]
    ego = {name: np.array([float(row[i]) for row in rows]) for i, name in enumerate(EGO_COLUMNS)}
    with (folder / "csv" / "objects.csv").open() as handle:
        objects = list(csv.DictReader(handle))
    return spec, log, folder, files, ego, objects


@pytest.fixture(scope="module")
def messages(episode):
    by_topic: dict[str, list] = {}
    for message in read_episode_mcap(episode[2] / "mcap" / "episode.mcap"):
        by_topic.setdefault(message.topic, []).append(message)
    return by_topic


def test_the_file_holds_foxglove_schemas_and_one_message_per_step(episode):
    from mcap.reader import make_reader

    _spec, log, folder, files, ego, _objects = episode
    assert [f.name for f in files] == ["episode.mcap", "episode.json"]
    assert not (folder / "mcap" / "ego.csv").exists()
    with (folder / "mcap" / "episode.mcap").open("rb") as handle:
        summary = make_reader(handle).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == set(TOPICS) == set(SCHEMAS)
    for topic, channel in channels.items():
        schema = summary.schemas[channel.schema_id]
        assert schema.name == SCHEMAS[topic]
        assert (schema.encoding, channel.message_encoding) == (
            ("jsonschema", "json") if topic == "/ego/state" else ("protobuf", "protobuf"))
    counts = {topic: summary.statistics.channel_message_counts[c.id] for topic, c in channels.items()}
    cycles = int(np.isfinite(ego["cycle_time_s"]).sum())  # every step but the last ran the planner
    assert cycles == log.n_steps - 1
    assert counts == {**{topic: log.n_steps for topic in TOPICS}, "/road": 1,
                      "/planner/trajectory": cycles, "/planner/envelope": cycles}
    assert summary.statistics.message_start_time == 0
    assert summary.statistics.message_end_time == round(ego["t_s"][-1] * 1e9)


def test_ego_pose_and_state_are_the_csv_rows(episode, messages):
    _spec, log, _folder, _files, ego, _objects = episode
    poses = messages["/ego/pose"]
    assert [m.log_time_ns for m in poses] == [round(t * 1e9) for t in ego["t_s"]]
    x = np.array([m.message.pose.position.x for m in poses])
    y = np.array([m.message.pose.position.y for m in poses])
    q = [m.message.pose.orientation for m in poses]
    yaw = np.array([2.0 * math.atan2(o.z, o.w) for o in q])
    assert np.array_equal(x, ego["x_m"]) and np.array_equal(y, ego["y_m"])
    assert np.allclose(np.angle(np.exp(1j * (yaw - ego["heading_rad"]))), 0.0, atol=1e-12)
    assert all(o.x == 0.0 and o.y == 0.0 for o in q)  # a yaw about +z (the world is flat)
    for k, message in enumerate(messages["/ego/state"]):
        for name in EGO_STATE_FIELDS:
            expected = ego[name][k]
            assert message.message[name] == (expected if math.isfinite(expected) else None), (k, name)
    transform = messages["/tf"][7].message
    assert (transform.parent_frame_id, transform.child_frame_id) == ("world", "ego")
    assert transform.translation.x == ego["x_m"][7]
    # The box of the body: centred between the bumpers, of the car's size.
    box = messages["/ego/footprint"][7].message.entities[0].cubes[0]
    centre = 0.5 * (log.ego_body_front_m - log.ego_rear_overhang_m)
    assert box.pose.position.x == pytest.approx(ego["x_m"][7] + centre * math.cos(ego["heading_rad"][7]))
    assert (box.size.x, box.size.y) == (log.ego_length_m, log.ego_width_m)


def test_every_road_user_is_a_box_and_the_hidden_ones_are_marked(episode, messages):
    _spec, _log, _folder, _files, _ego, objects = episode
    updates = messages["/road_users"]
    rows_by_step: dict[int, list[dict]] = {}
    for row in objects:
        rows_by_step.setdefault(int(row["step"]), []).append(row)
    hidden_then_seen = []
    for k, update in enumerate(updates):
        rows = rows_by_step[k]
        entities = update.message.entities
        assert [e.id for e in entities] == [r["object_id"] for r in rows]
        assert len(update.message.deletions) == 1  # the previous step's users are replaced
        for entity, row in zip(entities, rows, strict=True):
            meta = {kv.key: kv.value for kv in entity.metadata}
            assert meta == {"kind": row["kind"], "visible": "true" if row["visible"] == "1" else "false"}
            cube = entity.cubes[0]
            assert (cube.pose.position.x, cube.pose.position.y) == (float(row["x_m"]), float(row["y_m"]))
            assert (cube.size.x, cube.size.y) == (float(row["length_m"]), float(row["width_m"]))
            assert (cube.color.a < 0.5) == (row["visible"] == "0")  # hidden: translucent
            outline = np.array([[p.x, p.y] for p in entity.lines[0].points])
            expected = np.array([[float(v) for v in p.split()] for p in row["outline_xy_m"].split(";")])
            assert np.array_equal(outline, expected)
            if row["kind"] == "pedestrian":
                hidden_then_seen.append(row["visible"] == "1")
    # The pedestrian starts hidden behind the van and is seen once it walks out.
    assert not hidden_then_seen[0] and any(hidden_then_seen)


def test_plans_and_envelope_lines_are_the_cycles_own_in_the_world_frame(episode, messages):
    spec, log, _folder, _files, ego, _objects = episode
    path = spec.road.reference_path
    steps = log.extra["steps"]
    pairs = zip(messages["/planner/trajectory"], messages["/planner/envelope"], strict=True)
    for k, (plan_msg, envelope_msg) in enumerate(pairs):
        assert plan_msg.log_time_ns == envelope_msg.log_time_ns == round(ego["t_s"][k] * 1e9)
        poses = plan_msg.message.poses
        knots = steps[k].plan.states
        assert len(poses) == len(knots)
        xy = np.array([[p.position.x, p.position.y] for p in poses])
        s, d = path.to_frenet(xy[:, 0], xy[:, 1])
        assert np.allclose(s, knots[:, 0], atol=1e-6) and np.allclose(d, knots[:, 1], atol=1e-6)
        # Knot 0 is the measured state: the ego's rear axle of the step.
        assert poses[0].position.x == pytest.approx(ego["x_m"][k], abs=1e-4)
        lines = envelope_msg.message.entities[0].lines
        for line, column in zip(lines, ("envelope_lower_m", "envelope_upper_m"), strict=True):
            xy = np.array([[p.x, p.y] for p in line.points])
            ls, ld = path.to_frenet(xy[:, 0], xy[:, 1])
            if math.isfinite(ego[column][k]):
                assert np.interp(ego["s_m"][k], ls, ld) == pytest.approx(ego[column][k], abs=1e-6)
        assert len(lines) == 2  # both edges bounded over the whole horizon on this street


def test_the_visible_area_is_the_worlds_and_hides_the_hidden_pedestrian(episode, messages):
    _spec, log, _folder, _files, _ego, objects = episode
    updates = messages["/visibility"]
    assert len(updates) == len(log.extra["visible_area"])
    pedestrians = {int(r["step"]): r for r in objects if r["kind"] == "pedestrian"}
    n_hidden = 0
    for k, update in enumerate(updates):
        entity = update.message.entities[0]
        rings = [np.array([[p.x, p.y] for p in line.points]) for line in entity.lines]
        area = log.extra["visible_area"][k]
        expected = [np.asarray(r.coords) for p in getattr(area, "geoms", [area])
                    for r in (p.exterior, *p.interiors)]
        assert len(rings) == len(expected)
        assert all(np.array_equal(a, b) for a, b in zip(rings, expected, strict=True))
        triangles = entity.triangles[0]
        assert len(triangles.indices) % 3 == 0 and max(triangles.indices) < len(triangles.points)
        corners = np.array([[triangles.points[i].x, triangles.points[i].y] for i in triangles.indices])
        filled = sum(shapely.Polygon(corners[j:j + 3]).area for j in range(0, len(corners), 3))
        assert filled == pytest.approx(area.area, rel=1e-9)  # the fill covers the area, once
        row = pedestrians[k]
        if row["visible"] == "0":
            n_hidden += 1
            assert not area.contains(shapely.Point(float(row["x_m"]), float(row["y_m"])))
    assert n_hidden > 10


def test_the_header_is_the_files_metadata(episode):
    from mcap.reader import make_reader

    _spec, _log, folder, _files, _ego, _objects = episode
    with (folder / "mcap" / "episode.mcap").open("rb") as handle:
        records = list(make_reader(handle).iter_metadata())
    assert [r.name for r in records] == ["episode"]
    header = json.loads((folder / "csv" / "episode.json").read_text())
    assert {k: json.loads(v) for k, v in records[0].metadata.items()} == header


@require_extra("foxglove")
def test_the_layout_file_opens_the_files_topics():
    from benchmarks.episode_mcap import foxglove_layout

    shipped = json.loads((Path(__file__).parents[2] / "docs" / "foxglove-layout.json").read_text())
    assert shipped == json.loads(foxglove_layout())
    text = json.dumps(shipped)
    panels = [p for p in ("ThreeDee", "Plot", "RawMessages") if f'"panelType": "{p}"' in text]
    assert panels == ["ThreeDee", "Plot", "RawMessages"]
    scene = shipped["content"]["items"][0]["content"]["config"]
    assert set(scene["topics"]) == set(TOPICS) - {"/tf", "/ego/state"}
    assert (scene["followTf"], scene["fixedFrame"]) == ("ego", "world")
    plotted = {p["value"].split(".", 1)[1] for item in shipped["content"]["items"][1]["content"]["items"]
               if item["content"]["panelType"] == "Plot" for p in item["content"]["config"]["paths"]}
    assert plotted <= set(EGO_STATE_FIELDS) and {"speed_mps", "envelope_speed_upper_mps"} <= plotted


@require_extra("foxglove", "mcap")
def test_drive_writes_the_mcap_file(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["drive", "--scenario", SCENARIO, "--format", "mcap", "--no-plots", "--no-progress",
                 "--out", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    names = sorted(Path(f).name for f in summary["files"])
    assert names == ["episode.json", "episode.mcap", "metrics.json"]
    read = read_episode_mcap(out / "episode.mcap", topics=["/planner/trajectory", "/road"])
    topics = {m.topic for m in read}
    assert topics == {"/planner/trajectory", "/road"}


def test_without_the_extra_the_install_hint_comes_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "foxglove", None)  # as if foxglove-sdk were not installed
    out = tmp_path / "run"
    code = main(["drive", "--scenario", SCENARIO, "--format", "mcap", "--no-plots", "--out", str(out)])
    assert code == 1 and 'pip install "preemptive-planner[mcap]"' in capsys.readouterr().err
    assert not out.exists()


def test_an_mcap_log_needs_the_extra_and_the_road(tmp_path, monkeypatch):
    spec = study_scenario(SCENARIO)
    log = run_episode(spec, make_policy("human"), 0, ClosedLoopSettings(max_duration_s=0.3))
    with pytest.raises(InvalidInputError, match="an MCAP log needs the episode's road"):
        write_episode_log(log, tmp_path, "mcap")
    monkeypatch.setitem(sys.modules, "foxglove", None)
    with pytest.raises(PlannerError, match=r"MCAP logs need foxglove-sdk and mcap: pip install"):
        write_episode_log(log, tmp_path, "mcap", road=spec.road)
    assert list(tmp_path.iterdir()) == []


@require_extra("matplotlib")
def test_the_figure_is_drawn_from_the_files_messages(episode, tmp_path, capsys):
    from benchmarks.mcap_figure import _first_sighting_s, main, plot_episode_mcap

    _spec, _log, folder, _files, ego, objects = episode
    mcap_file = folder / "mcap" / "episode.mcap"
    seen = [int(r["step"]) for r in objects if r["kind"] == "pedestrian" and r["visible"] == "1"]
    assert _first_sighting_s(read_episode_mcap(mcap_file, topics=["/road_users"])) == pytest.approx(
        ego["t_s"][seen[0]])
    png = plot_episode_mcap(mcap_file, tmp_path / "episode.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(InvalidInputError, match=r"time_s must lie in \[0, 7\.5\] s \(the episode\), got 99"):
        plot_episode_mcap(mcap_file, tmp_path / "late.png", time_s=99.0)
    before = png.read_bytes()
    assert main([str(mcap_file), str(png), "--time", "3"]) == 2
    assert "exists; pass --overwrite" in capsys.readouterr().err and png.read_bytes() == before


@pytest.mark.parametrize(("range_m", "message"), [
    (0.0, r"must lie in \(0, 10000\] m"), (-5.0, r"must lie in \(0, 10000\] m"),
    (20_000.0, r"must lie in \(0, 10000\] m"), (math.inf, "must be a finite number, got inf")])
def test_the_visible_areas_range_is_checked(range_m, message):
    with pytest.raises(InvalidInputError, match=f"visible_area_range_m {message}"):
        ClosedLoopSettings(visible_area_range_m=range_m)


def test_details_and_visible_areas_are_kept_only_when_asked():
    spec = study_scenario(SCENARIO)
    plain = run_episode(spec, make_policy("human"), 0, ClosedLoopSettings(max_duration_s=0.3))
    settings = ClosedLoopSettings(max_duration_s=0.3, keep_details=True, visible_area_range_m=30.0)
    kept = run_episode(spec, make_policy("human"), 0, settings)
    assert plain.extra == {}
    areas = kept.extra["visible_area"]
    assert len(areas) == kept.n_steps
    assert all(area.area <= math.pi * 30.0**2 + 1e-6 for area in areas)
    assert np.array_equal(plain.ego_states, kept.ego_states)  # keeping them changes nothing
