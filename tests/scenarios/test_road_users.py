"""The one table of road-user kinds."""

from __future__ import annotations

import pytest

from preempt_base import InvalidInputError
from scenarios import ROAD_USER_KINDS, Mobility, RoadUserKind, RoadUserKindInfo, road_user_kind


def test_every_commonroad_obstacle_type_is_a_kind() -> None:
    obstacle = pytest.importorskip("commonroad.scenario.obstacle",
                                   reason="needs the 'commonroad' extra: pip install '.[commonroad]'")
    missing = sorted(t.value for t in obstacle.ObstacleType if t.value not in ROAD_USER_KINDS)
    assert not missing, f"CommonRoad obstacle types without a kind: {missing}"
    exported = {info.commonroad_type for info in ROAD_USER_KINDS.values()}
    assert exported <= {t.value for t in obstacle.ObstacleType}


def test_the_enum_and_the_table_list_the_same_names() -> None:
    assert {k.value for k in RoadUserKind} == set(ROAD_USER_KINDS)
    assert all(info.name == name for name, info in ROAD_USER_KINDS.items())


@pytest.mark.parametrize("name", ["spaceship", "", None, 3, "Car"])
def test_an_unlisted_kind_is_an_unknown_obstacle_not_an_error(name: object) -> None:
    assert road_user_kind(name).name == "unknown"


def test_lookup_by_enum_and_by_string_agree() -> None:
    assert road_user_kind(RoadUserKind.BUS) is road_user_kind("bus")
    assert road_user_kind("bicycle").is_vulnerable
    assert road_user_kind("parkedVehicle").is_vehicle and road_user_kind("hazard").is_vehicle
    assert road_user_kind("pedestrian").mobility is Mobility.VULNERABLE
    # Every vehicle blocks the line of sight, moving or parked.
    assert all(info.blocks_sight for info in ROAD_USER_KINDS.values() if info.is_vehicle)


def test_a_row_with_no_size_is_refused() -> None:
    with pytest.raises(InvalidInputError, match="length_m and width_m must be positive"):
        RoadUserKindInfo("thing", Mobility.STATIC, 0.0, 1.0, True, False, None, "x")
