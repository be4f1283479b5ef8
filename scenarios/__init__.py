"""Scenario tier: roads, hazards, pedestrians, traffic, visibility, simulated drivers, the study."""

from scenarios.analysis import (
    AnalysisSettings,
    GroupResult,
    StudyAnalysis,
    TestResult,
    analyze_demonstrations,
    bin_run,
    estimate_onset_distance_m,
    max_curvature_point_m,
    paper_table1,
)
from scenarios.centre_line import SmoothedPath, centre_line_path, smooth_reference_path
from scenarios.demonstrations import DemonstrationSet, Run, load_demonstrations, write_demonstrations
from scenarios.documents import read_document
from scenarios.driver import DriverParams, SimulatedDriver
from scenarios.episode import EpisodeRecord, drive_episode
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
from scenarios.network import NetworkHazard, RoadNetwork, RouteSegment, Street, default_network, load_network
from scenarios.objects import (
    HAZARD_SIZES_M,
    PEDESTRIAN_TRIGGERS,
    Hazard,
    OncomingVehicle,
    Pedestrian,
    hazard_lateral_offset_m,
)
from scenarios.population import (
    ParameterDistribution,
    PopulationConfig,
    default_population_config,
    draw_population,
    load_population_config,
)
from scenarios.report import plot_profiles, write_report
from scenarios.road import SUB_LANE_WIDTH_M, LaneGeometry, PathSegment, ReferencePath, Road
from scenarios.road_users import ROAD_USER_KINDS, Mobility, RoadUserKind, RoadUserKindInfo, road_user_kind
from scenarios.rosbag_import import RosTopics, import_rosbag, import_rosbag_index
from scenarios.scripted import ScriptedScenarioSpec, ScriptedUser
from scenarios.spec import (
    STUDY_SCENARIO_NAMES,
    ScenarioSpec,
    scenario_from_dict,
    study_scenario,
)
from scenarios.study import (
    SIMULATED_NOTE,
    StudyProtocol,
    StudyResult,
    run_from_record,
    run_study,
    simulate_runs,
)
from scenarios.world import ObservedObject, PedestrianState, World, ego_footprint

__all__ = [
    "FAMILIES",
    "FORMATS",
    "HAZARD_SIZES_M",
    "JITTER_RANGES",
    "OOTD_FAMILIES",
    "PEDESTRIAN_TRIGGERS",
    "ROAD_USER_KINDS",
    "SIMULATED_NOTE",
    "STUDY_SCENARIO_NAMES",
    "SUB_LANE_WIDTH_M",
    "AnalysisSettings",
    "DemonstrationSet",
    "DriverParams",
    "EpisodeRecord",
    "GroupResult",
    "Hazard",
    "LaneGeometry",
    "Mobility",
    "NetworkHazard",
    "ObservedObject",
    "OncomingVehicle",
    "ParameterDistribution",
    "PathSegment",
    "Pedestrian",
    "PedestrianState",
    "PopulationConfig",
    "ReferencePath",
    "Road",
    "RoadNetwork",
    "RoadUserKind",
    "RoadUserKindInfo",
    "RosTopics",
    "RouteSegment",
    "Run",
    "ScenarioFormat",
    "ScenarioSpec",
    "ScriptedScenarioSpec",
    "ScriptedUser",
    "SimulatedDriver",
    "SmoothedPath",
    "Street",
    "StudyAnalysis",
    "StudyProtocol",
    "StudyResult",
    "TestResult",
    "World",
    "analyze_demonstrations",
    "bin_run",
    "centre_line_path",
    "default_network",
    "default_population_config",
    "draw_population",
    "drive_episode",
    "ego_footprint",
    "estimate_onset_distance_m",
    "family_names",
    "family_scenario",
    "from_hazard_frame",
    "hazard_lateral_offset_m",
    "import_rosbag",
    "import_rosbag_index",
    "jitter_scenario",
    "load_demonstrations",
    "load_network",
    "load_population_config",
    "load_road",
    "load_scenario",
    "max_curvature_point_m",
    "paper_table1",
    "plot_profiles",
    "read_document",
    "register_family",
    "register_format",
    "resolve_scenario",
    "road_user_kind",
    "run_from_record",
    "run_study",
    "save_scenario",
    "scenario_from_dict",
    "simulate_runs",
    "smooth_reference_path",
    "study_scenario",
    "to_hazard_frame",
    "write_demonstrations",
    "write_report",
]
