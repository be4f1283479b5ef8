"""World tier: roads, road users, hazards, pedestrians, traffic, visibility, scenario files and families."""

from scenarios.centre_line import SmoothedPath, centre_line_path, smooth_reference_path
from scenarios.documents import read_document
from scenarios.families import (
    FAMILIES,
    JITTER_RANGES,
    OOTD_FAMILIES,
    family_names,
    family_scenario,
    jitter_scenario,
    register_family,
    resolve_scenario,
)
from scenarios.frames import from_hazard_frame, to_hazard_frame
from scenarios.io import FORMATS, ScenarioFormat, load_road, load_scenario, register_format, save_scenario
from scenarios.kerbside import ParkingArea
from scenarios.lane_width import LaneWidthProfile
from scenarios.network import NetworkHazard, RoadNetwork, RouteSegment, Street, default_network, load_network
from scenarios.objects import (
    HAZARD_SIZES_M,
    PEDESTRIAN_TRIGGERS,
    Hazard,
    OncomingVehicle,
    Pedestrian,
    hazard_lateral_offset_m,
)
from scenarios.road import SUB_LANE_WIDTH_M, LaneGeometry, PathSegment, ReferencePath, Road
from scenarios.road_users import ROAD_USER_KINDS, Mobility, RoadUserKind, RoadUserKindInfo, road_user_kind
from scenarios.scripted import ScriptedScenarioSpec, ScriptedUser
from scenarios.spec import (
    STUDY_SCENARIO_NAMES,
    ScenarioSpec,
    scenario_from_dict,
    study_scenario,
)
from scenarios.visibility import visible_area
from scenarios.world import ObservedObject, PedestrianState, World, ego_footprint

__all__ = [
    "FAMILIES",
    "FORMATS",
    "HAZARD_SIZES_M",
    "JITTER_RANGES",
    "OOTD_FAMILIES",
    "PEDESTRIAN_TRIGGERS",
    "ROAD_USER_KINDS",
    "STUDY_SCENARIO_NAMES",
    "SUB_LANE_WIDTH_M",
    "Hazard",
    "LaneGeometry",
    "LaneWidthProfile",
    "Mobility",
    "NetworkHazard",
    "ObservedObject",
    "OncomingVehicle",
    "ParkingArea",
    "PathSegment",
    "Pedestrian",
    "PedestrianState",
    "ReferencePath",
    "Road",
    "RoadNetwork",
    "RoadUserKind",
    "RoadUserKindInfo",
    "RouteSegment",
    "ScenarioFormat",
    "ScenarioSpec",
    "ScriptedScenarioSpec",
    "ScriptedUser",
    "SmoothedPath",
    "Street",
    "World",
    "centre_line_path",
    "default_network",
    "ego_footprint",
    "family_names",
    "family_scenario",
    "from_hazard_frame",
    "hazard_lateral_offset_m",
    "jitter_scenario",
    "load_network",
    "load_road",
    "load_scenario",
    "read_document",
    "register_family",
    "register_format",
    "resolve_scenario",
    "road_user_kind",
    "save_scenario",
    "scenario_from_dict",
    "smooth_reference_path",
    "study_scenario",
    "to_hazard_frame",
    "visible_area",
]
