"""The context's readers of the planner's ``extras`` keys."""
from __future__ import annotations

from constraints import ConstraintContext, RoadUserTrack
from scenarios import Hazard, ObservedObject, road_user_kind


def test_without_the_planner_keys_all_hazards_are_the_hazards_and_nothing_else_is_there() -> None:
    van = Hazard(s_m=30.0, d_m=2.6, length_m=5.5, width_m=2.0)
    context = ConstraintContext(0.0, 0.0, 0.0, 10.0, hazards=(van,))
    assert tuple(context.all_hazards) == (van,)
    assert tuple(context.oncoming) == ()
    assert tuple(context.road_users) == ()


def test_the_readers_return_what_the_producer_put_in_extras() -> None:
    beside, behind = Hazard(s_m=30.0, d_m=2.6, length_m=5.5, width_m=2.0), Hazard(s_m=60.0, d_m=-4.0)
    car = ObservedObject(kind="oncoming", index=0, x_m=80.0, y_m=3.5, s_m=80.0, d_m=3.5, speed_mps=10.0,
                         vs_mps=-10.0, vd_mps=0.0, length_m=4.5, width_m=1.8)
    track = RoadUserTrack(kind=road_user_kind("bicycle"), s_m=40.0, d_m=0.0, vs_mps=5.0, length_m=1.8,
                          width_m=0.6)
    context = ConstraintContext(0.0, 0.0, 0.0, 10.0, hazards=(beside,),
                                extras={"all_hazards": (beside, behind), "oncoming": (car,),
                                        "road_users": (track,)})
    assert tuple(context.all_hazards) == (beside, behind)
    assert tuple(context.oncoming) == (car,)
    assert tuple(context.road_users) == (track,)
