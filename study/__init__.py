"""The study: simulated drivers, their population and the study runner, and what it records.

Episodes, demonstrations, the paper's analysis and report, ROS-bag import and the recorder of
real drivers. It stands on the world (``scenarios``) and is read by ``constraints``.
"""

import importlib
from typing import TYPE_CHECKING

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
from study.rosbag_import import RosTopics, import_rosbag, import_rosbag_index
from study.runner import (
    SIMULATED_NOTE,
    StudyProtocol,
    StudyResult,
    run_from_record,
    run_study,
    simulate_runs,
)

if TYPE_CHECKING:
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
    from study.report import plot_profiles, write_report

# The analysis and the report built on it load on first use: they bring SciPy's statistics
# (about 0.4 s of a fresh process), which the drivers, the population and the runner do not
# need, and every closed loop imports the drivers (the human policy).
_LAZY = {name: "study.analysis" for name in (
    "AnalysisSettings", "GroupResult", "StudyAnalysis", "TestResult", "analyze_demonstrations", "bin_run",
    "estimate_onset_distance_m", "max_curvature_point_m", "paper_table1")}
_LAZY.update({"plot_profiles": "study.report", "write_report": "study.report"})


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'study' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next look-up is an ordinary one
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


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
