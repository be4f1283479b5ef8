"""One meaning per word in the scenario API: hazard side, pedestrian trigger, logged outlines."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely

from scenarios import (
    Hazard,
    PathSegment,
    Pedestrian,
    ReferencePath,
    Road,
    World,
    family_scenario,
    scenario_from_dict,
    study_scenario,
)


def test_a_file_without_a_trigger_gets_the_constructor_default():
    data = study_scenario("van-near-uni").to_dict()
    for ped in data["pedestrians"]:
        ped.pop("trigger_tta_s", None)
        ped.pop("trigger_distance_m", None)
    (ped,) = scenario_from_dict(data).pedestrians
    assert ped.trigger_tta_s == Pedestrian().trigger_tta_s == 2.0


def test_a_distance_only_trigger_round_trips():
    spec = study_scenario("van-near-uni")
    ped = Pedestrian(0, trigger_tta_s=None, trigger_distance_m=12.0)
    spec = dataclasses.replace(spec, pedestrians=(ped,))
    (ped,) = scenario_from_dict(spec.to_dict()).pedestrians
    assert (ped.trigger_tta_s, ped.trigger_distance_m) == (None, 12.0)


def test_the_world_reports_the_scene_side_and_the_planner_uses_it():
    from planner import Planner, default_generators
    from vehicle import VehicleParams

    road = Road(ReferencePath.straight(200.0), n_lanes=2)
    # A van in the middle of the ego lane, slightly left of its centre, is parked "right" (the
    # right curb is nearer); the sign of d alone would say "left".
    hazard = Hazard(100.0, 0.3, 5.2, 2.0, "van", "near", "right")
    spec = dataclasses.replace(study_scenario("van-near-uni"), road=road, hazards=(hazard,), pedestrians=())
    (seen,) = [o for o in World(spec).visible_objects(np.array([50.0, 0.0, 0.0, 10.0, 0.0]))
               if o.kind == "hazard"]
    assert seen.side == "right"
    params = VehicleParams()
    planner = Planner(road, default_generators(params, "lane-keeping"), params)
    context = planner.context(np.array([50.0, 0.0, 0.0, 10.0, 0.0]), [seen])
    assert [h.side for h in context.extras["all_hazards"]] == ["right"]


def test_random_family_left_hazards_stand_at_the_left_edge():
    lefts = [(spec, h) for spec in (family_scenario("random", i) for i in range(60)) for h in spec.hazards
             if h.side == "left"]
    assert lefts, "the random family draws left hazards"
    for spec, h in lefts:
        expected = Hazard.parked(spec.road, h.s_m, h.kind, h.closeness, "left")
        assert h.d_m == pytest.approx(expected.d_m)
        assert h.inner_edge_d_m >= spec.road.left_edge_d_m - 0.1 * h.width_m - 1e-9


def test_logged_outlines_are_the_shapes_the_world_checks_on_a_curve():
    from benchmarks.closed_loop import ClosedLoopSettings, run_episode
    from benchmarks.policies import make_policy

    road = Road(ReferencePath([PathSegment(60.0, 0.0), PathSegment(80.0, 0.02), PathSegment(40.0, 0.0)]))
    truck = Hazard.parked(road, 100.0, "truck", "far")
    spec = dataclasses.replace(study_scenario("truck-far-uni"), road=road, hazards=(truck,), pedestrians=(),
                               ego_start_s_m=60.0, end_s_m=70.0)
    log = run_episode(spec, make_policy("lane-keeping"), 0, ClosedLoopSettings(max_duration_s=1.0))
    row = int(np.flatnonzero(log.objects["object_id"] == "hazard-0")[0])
    xy = np.array([[float(v) for v in p.split()] for p in log.objects["outline_xy_m"][row].split(";")])
    logged = shapely.Polygon(xy)
    checked = World(spec).hazard_polygons[0]
    # Bent along the road: the logged outline is the world's, to the logged millimetre...
    assert shapely.hausdorff_distance(logged, checked) < 2e-3
    # ...while the box from the logged centre, length and width misses it by centimetres.
    x, y, h = (float(log.objects[k][row]) for k in ("x_m", "y_m", "heading_rad"))
    box = shapely.affinity.rotate(shapely.box(x - 4.5, y - 1.25, x + 4.5, y + 1.25), h, origin=(x, y),
                                  use_radians=True)
    assert shapely.hausdorff_distance(box, checked) > 0.05
