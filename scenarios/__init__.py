"""Scenario tier: roads, hazards, pedestrians, traffic, visibility, simulated drivers, the study."""

import importlib
from typing import TYPE_CHECKING

from scenarios.demonstrations import DemonstrationSet, Run, load_demonstrations, write_demonstrations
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
from scenarios.scripted import ScriptedScenarioSpec, ScriptedUser
from scenarios.spec import (
    STUDY_SCENARIO_NAMES,
    ScenarioSpec,
    load_scenario,
    save_scenario,
    scenario_from_dict,
    study_scenario,
)
from scenarios.world import ObservedObject, PedestrianState, World, ego_footprint

# The study and its analysis (simulated drivers, population, study runner, SciPy's statistics,
# the report, ROS bag import) load on first use: planning needs none of them, and they were
# most of the cost of `import planner`. Name -> module, imported on first use.
_LAZY = {
    "AnalysisSettings": "analysis",
    "DriverParams": "driver",
    "EpisodeRecord": "episode",
    "GroupResult": "analysis",
    "ParameterDistribution": "population",
    "PopulationConfig": "population",
    "RosTopics": "rosbag_import",
    "SIMULATED_NOTE": "study",
    "SimulatedDriver": "driver",
    "StudyAnalysis": "analysis",
    "StudyProtocol": "study",
    "StudyResult": "study",
    "TestResult": "analysis",
    "analyze_demonstrations": "analysis",
    "bin_run": "analysis",
    "default_population_config": "population",
    "draw_population": "population",
    "drive_episode": "episode",
    "estimate_onset_distance_m": "analysis",
    "import_rosbag": "rosbag_import",
    "import_rosbag_index": "rosbag_import",
    "load_population_config": "population",
    "max_curvature_point_m": "analysis",
    "paper_table1": "analysis",
    "plot_profiles": "report",
    "run_from_record": "study",
    "run_study": "study",
    "simulate_runs": "study",
    "write_report": "report",
}

if TYPE_CHECKING:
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
    from scenarios.driver import DriverParams, SimulatedDriver
    from scenarios.episode import EpisodeRecord, drive_episode
    from scenarios.population import (
        ParameterDistribution,
        PopulationConfig,
        default_population_config,
        draw_population,
        load_population_config,
    )
    from scenarios.report import plot_profiles, write_report
    from scenarios.rosbag_import import RosTopics, import_rosbag, import_rosbag_index
    from scenarios.study import (
        SIMULATED_NOTE,
        StudyProtocol,
        StudyResult,
        run_from_record,
        run_study,
        simulate_runs,
    )


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'scenarios' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"scenarios.{module}"), name)
    globals()[name] = value  # looked up once
    return value


__all__ = [
    "FAMILIES",
    "HAZARD_SIZES_M",
    "JITTER_RANGES",
    "OOTD_FAMILIES",
    "PEDESTRIAN_TRIGGERS",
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
    "RosTopics",
    "RouteSegment",
    "Run",
    "ScenarioSpec",
    "ScriptedScenarioSpec",
    "ScriptedUser",
    "SimulatedDriver",
    "Street",
    "StudyAnalysis",
    "StudyProtocol",
    "StudyResult",
    "TestResult",
    "World",
    "analyze_demonstrations",
    "bin_run",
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
    "load_scenario",
    "max_curvature_point_m",
    "paper_table1",
    "plot_profiles",
    "read_document",
    "register_family",
    "resolve_scenario",
    "run_from_record",
    "run_study",
    "save_scenario",
    "scenario_from_dict",
    "simulate_runs",
    "study_scenario",
    "to_hazard_frame",
    "write_demonstrations",
    "write_report",
]
