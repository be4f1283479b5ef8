"""The first-person view: occlusion follows the visibility model (draw list and pixels), the
projection matches the pinhole formula, and the street's parts are all drawn."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scenarios import World, study_scenario
from study.recorder import PEDESTRIAN_COLOR, Crowd, CrowdSettings, FirstPersonView, ViewSettings
from study.recorder.view import _Camera
from tests.study.recorder.conftest import pygame

SMALL = ViewSettings(320, 180)


def pose_at(world: World, s: float, d: float = 0.0, heading: float = 0.0) -> np.ndarray:
    x, y = world.road.reference_path.to_cartesian(s, d)
    return np.array([float(x), float(y), heading, 10.0, 0.0])


def pedestrian_kinds(items) -> list[tuple[str, int]]:
    return [(i.kind, i.index) for i in items if i.kind == "pedestrian"]


def shirt_pixels(surface) -> int:
    pixels = pygame.surfarray.array3d(surface)
    return int(np.all(pixels == np.array(PEDESTRIAN_COLOR), axis=-1).sum())


@pytest.fixture
def surface():
    pygame.display.init()
    yield pygame.Surface((SMALL.width_px, SMALL.height_px))


@pytest.mark.parametrize("name", ["van-near-uni", "van-far-bi", "truck-near-bi", "truck-far-uni"])
def test_a_pedestrian_hidden_behind_the_hazard_is_not_drawn(name, surface):
    world = World(study_scenario(name, 1.0), seed=0)
    pose = pose_at(world, 70.0)
    assert not world.pedestrian_visible(0, pose)  # the model hides it from here
    view = FirstPersonView(world, SMALL)
    items = view.render(surface, pose)
    assert pedestrian_kinds(items) == []
    assert shirt_pixels(surface) == 0
    assert any(i.kind == "hazard" for i in items)  # the van or truck itself is drawn


def test_the_same_pedestrian_is_drawn_once_in_sight(surface):
    world = World(study_scenario("van-near-uni", 1.0), seed=0)
    pose = pose_at(world, 70.0)
    world.pedestrians[0].d_m = 0.0  # walked out onto the lane
    assert world.pedestrian_visible(0, pose)
    items = FirstPersonView(world, SMALL).render(surface, pose)
    assert pedestrian_kinds(items) == [("pedestrian", 0)] * 3  # trousers, shirt, head
    assert shirt_pixels(surface) > 0


def test_a_partly_visible_pedestrian_is_painted_before_the_nearer_van(surface):
    world = World(study_scenario("van-near-uni", 1.0), seed=0)
    pose = pose_at(world, 70.0)
    world.pedestrians[0].d_m = -1.4  # stepping past the van's flank
    assert world.pedestrian_visible(0, pose)
    items = FirstPersonView(world, SMALL).draw_list(pose)
    kinds = [i.kind for i in items]
    last_pedestrian = max(k for k, kind in enumerate(kinds) if kind == "pedestrian")
    first_hazard = min(k for k, kind in enumerate(kinds) if kind == "hazard")
    assert last_pedestrian < first_hazard


@given(
    ego_s=st.floats(10.0, 106.0),
    ego_d=st.floats(-1.0, 3.0),
    ped_s=st.floats(100.0, 125.0),
    ped_d=st.floats(-4.0, 4.0),
)
def test_drawn_pedestrians_are_always_visible_in_the_model(ego_s, ego_d, ped_s, ped_d):
    world = World(study_scenario("truck-near-bi", 1.0), seed=0)
    world.pedestrians[0].s_m, world.pedestrians[0].d_m = ped_s, ped_d
    pose = pose_at(world, ego_s, ego_d)
    drawn = bool(pedestrian_kinds(FirstPersonView(world, SMALL).draw_list(pose)))
    visible = world.pedestrian_visible(0, pose)
    assert drawn <= visible  # never drawn while hidden
    ahead = ped_s - (ego_s + world.eye_offset_m)  # distance in front of the driver's eye
    if visible and ahead > 1.0 and abs(ped_d - ego_d) < 0.3 * ahead:
        assert drawn  # in sight and inside the field of view: drawn


def test_people_on_the_pathway_behind_the_van_are_hidden():
    world = World(study_scenario("van-near-uni", 0.0), seed=0)
    crowd = Crowd(world.road, (0.0, 220.0), seed=1, settings=CrowdSettings(walkers_per_100m=1.0))
    pose = pose_at(world, 70.0)
    hidden, seen = crowd.walkers[0], crowd.walkers[1]
    hidden.s_m, hidden.d_m = 120.0, -3.0
    seen.s_m, seen.d_m = 100.0, 3.0
    eye = world.eye_xy(pose)
    xy = crowd.positions_xy()
    assert not world.line_of_sight(eye, xy[:1]).any()
    assert world.line_of_sight(eye, xy[1:2]).all()
    items = FirstPersonView(world, SMALL, crowd).draw_list(pose)
    drawn = {i.index for i in items if i.kind == "crowd"}
    assert 0 not in drawn and 1 in drawn
    assert drawn <= set(np.flatnonzero(crowd.visible(world, pose)).tolist())


@pytest.mark.parametrize(("ego_s", "ego_d", "in_sight"), [(60.0, 0.0, True), (100.0, -4.5, False)])
def test_an_oncoming_car_is_drawn_only_when_in_sight(ego_s, ego_d, in_sight):
    world = World(study_scenario("truck-near-bi", 0.0), seed=0)
    pose = pose_at(world, ego_s, ego_d)  # (100, -4.5): tucked behind the truck's tail
    assert ("oncoming" in {o.kind for o in world.visible_objects(pose)}) == in_sight
    drawn = {i.kind for i in FirstPersonView(world, SMALL).draw_list(pose)}
    assert ("oncoming" in drawn) == in_sight


def test_every_part_of_the_street_is_drawn():
    world = World(study_scenario("van-near-bi", 0.3), seed=0)
    crowd = Crowd(world.road, (0.0, 220.0), seed=0)
    items = FirstPersonView(world, SMALL, crowd).draw_list(pose_at(world, 60.0))
    kinds = {i.kind for i in items}
    expected = {"sky", "ground", "road", "marking", "kerb", "curb", "pathway", "building", "hazard", "crowd"}
    assert expected <= kinds
    assert "oncoming" in kinds  # the oncoming car is in plain sight down the road


def test_projection_matches_the_pinhole_formula():
    settings = ViewSettings(640, 360, fov_deg=90.0, eye_height_m=1.2, horizon_fraction=0.5)
    cam = _Camera(settings, (0.0, 0.0), 0.0)
    f = 320.0  # half width / tan(45 deg)
    quad = np.array([[10.0, 1.0, 0.0], [10.0, -1.0, 0.0], [10.0, -1.0, 2.0], [10.0, 1.0, 2.0]])
    (item,) = cam.project_all([("hazard", 0, 10.0, quad, (1, 2, 3))])
    expected = [
        [320 - f * 1.0 / 10, 180 + f * 1.2 / 10],
        [320 + f * 1.0 / 10, 180 + f * 1.2 / 10],
        [320 + f * 1.0 / 10, 180 - f * 0.8 / 10],
        [320 - f * 1.0 / 10, 180 - f * 0.8 / 10],
    ]
    np.testing.assert_allclose(item.points_px, expected)


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.0])
def test_projection_turns_with_the_heading(heading):
    settings = ViewSettings(640, 360)
    cam = _Camera(settings, (3.0, -2.0), heading)
    ahead = np.array([3.0 + 20 * math.cos(heading), -2.0 + 20 * math.sin(heading)])
    left = np.array([-math.sin(heading), math.cos(heading)])
    quad = np.array(
        [[*(ahead + left), 1.2], [*(ahead - left), 1.2], [*(ahead - left), 2.2], [*(ahead + left), 2.2]]
    )
    (item,) = cam.project_all([("hazard", 0, 20.0, quad, (1, 2, 3))])
    # Symmetric about the screen's centre column; the bottom edge on the horizon.
    assert item.points_px[:, 0].mean() == pytest.approx(320.0)
    assert item.points_px[0, 1] == pytest.approx(settings.horizon_fraction * 360)


def test_polygons_reaching_behind_the_eye_are_clipped_at_the_near_plane():
    settings = ViewSettings(640, 360, near_m=0.3)
    cam = _Camera(settings, (0.0, 0.0), 0.0)
    ground = np.array([[-10.0, -2.0, 0.0], [50.0, -2.0, 0.0], [50.0, 2.0, 0.0], [-10.0, 2.0, 0.0]])
    (item,) = cam.project_all([("road", -1, math.inf, ground, (1, 2, 3))])
    assert np.all(np.isfinite(item.points_px)) and len(item.points_px) == 4
    # The near edge lies on the plane forward = near: v = cy + f * h / near.
    assert item.points_px[:, 1].max() == pytest.approx(
        settings.horizon_fraction * 360 + settings.focal_px * 1.2 / 0.3
    )
    behind = ground - np.array([60.0, 0.0, 0.0])
    assert cam.project_all([("road", -1, math.inf, behind, (1, 2, 3))]) == []


@settings(max_examples=60, deadline=None)
@given(
    length=st.floats(0.5, 12.0),
    width=st.floats(0.5, 4.0),
    angle=st.floats(-math.pi, math.pi),
    eye_angle=st.floats(-math.pi, math.pi),
    eye_distance=st.floats(1.0, 80.0),
)
def test_a_prism_built_once_shows_the_faces_a_line_of_sight_reaches(length, width, angle, eye_angle,
                                                                     eye_distance):
    """The faces a prism shows from an eye, against shapely: a face shows exactly when the sight
    line from the eye to its middle does not pass through the footprint first."""
    from shapely.geometry import LineString, Polygon

    from study.recorder.view import _Prism

    c, s = math.cos(angle), math.sin(angle)
    box = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * [length, width]
    corners = box @ np.array([[c, s], [-s, c]])
    footprint = Polygon(corners)
    reach = 0.5 * math.hypot(length, width) + eye_distance
    eye = (reach * math.cos(eye_angle), reach * math.sin(eye_angle))
    prism = _Prism("building", -1, corners, 0.0, 3.0, (100, 100, 100))
    depth, parts = prism.seen_from(eye, 1.2)
    assert depth == pytest.approx(math.hypot(*eye))
    shown = {tuple(np.round(part[3][:2, :2].mean(axis=0), 6)) for part in parts}
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        middle = 0.5 * (a + b)
        sight = LineString([eye, middle + 1e-6 * (np.asarray(eye) - middle)])
        edge, to_eye = b - a, np.asarray(eye) - a
        grazing = abs(edge[0] * to_eye[1] - edge[1] * to_eye[0]) < 1e-6 * np.linalg.norm(edge) * reach
        if not grazing:
            assert (tuple(np.round(middle, 6)) in shown) == (not sight.intersects(footprint))
    assert len(parts) in (1, 2)  # a rectangle shows one or two faces to an eye at its height
