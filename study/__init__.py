"""The study: simulated drivers, their population and the study runner, and what it records.

Episodes, demonstrations, the paper's analysis and report, ROS-bag import and the recorder of
real drivers. It stands on the world (``scenarios``) and is read by ``constraints``.
"""

from study.analysis import (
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
from study.demonstrations import DemonstrationSet, Run, load_demonstrations, write_demonstrations
from study.driver import DriverParams, SimulatedDriver
from study.episode import EpisodeRecord, drive_episode
from study.population import (
    ParameterDistribution,
    PopulationConfig,
    default_population_config,
    draw_population,
    load_population_config,
)
from study.report import plot_profiles, write_report
from study.rosbag_import import RosTopics, import_rosbag, import_rosbag_index
from study.runner import (
    SIMULATED_NOTE,
    StudyProtocol,
    StudyResult,
    run_from_record,
    run_study,
    simulate_runs,
)

__all__ = [
    "SIMULATED_NOTE",
    "AnalysisSettings",
    "DemonstrationSet",
    "DriverParams",
    "EpisodeRecord",
    "GroupResult",
    "ParameterDistribution",
    "PopulationConfig",
    "RosTopics",
    "Run",
    "SimulatedDriver",
    "StudyAnalysis",
    "StudyProtocol",
    "StudyResult",
    "TestResult",
    "analyze_demonstrations",
    "bin_run",
    "default_population_config",
    "draw_population",
    "drive_episode",
    "estimate_onset_distance_m",
    "import_rosbag",
    "import_rosbag_index",
    "load_demonstrations",
    "load_population_config",
    "max_curvature_point_m",
    "paper_table1",
    "plot_profiles",
    "run_from_record",
    "run_study",
    "simulate_runs",
    "write_demonstrations",
    "write_report",
]
