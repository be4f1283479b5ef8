"""The experiment harness.

Closed loop, policies, sweeps, metrics, episode logs, plots, solver and pipeline timing, and the envelope
evaluation.

It may import every tier; no tier imports it. ``preempt bench ...`` runs these functions.
:mod:`benchmarks.plots` needs the ``plot`` extra and is imported only when used.
"""

from benchmarks.closed_loop import (
    ClosedLoopSettings,
    Policy,
    PolicyStep,
    run_episode,
)
from benchmarks.closed_loop_benchmark import (
    EPISODE_RECORDS,
    PERCEPTION_LATENCY_S,
    TUNING_RECORDS,
    BenchmarkEpisodeRunner,
    BenchmarkReport,
    CycleTiming,
    benchmark_episodes,
    format_cycle_timing,
    holds_benchmark_records,
    run_benchmark_episode,
    run_closed_loop_benchmark,
    time_planner_cycles,
)
from benchmarks.envelope_evaluation import (
    BinnedEnvelopeModel,
    EnvelopeScore,
    LeaveOneDriverOutResult,
    format_evaluation,
    leave_one_driver_out,
)
from benchmarks.envelope_timing import (
    EnvelopeTiming,
    benchmark_hazards,
    format_envelope_timing,
    time_envelope_pipeline,
)
from benchmarks.episode_hash import EpisodeHash, format_episode_hash, study_episode_hash
from benchmarks.episode_log import (
    EGO_COLUMNS,
    OBJECT_COLUMNS,
    EpisodeLog,
    write_episode_log,
)
from benchmarks.metrics import (
    CYCLE_HISTOGRAM_EDGES_MS,
    PolicySummary,
    cycle_time_histogram,
    episode_metrics,
    format_summary_table,
    histogram_quantile_ms,
    summarize_by_policy,
    wilson_interval,
)
from benchmarks.policies import (
    POLICIES,
    HumanPolicy,
    PlannerPolicy,
    PolicyEntry,
    make_policy,
    policy_names,
    register_policy,
)
from benchmarks.record_fps import (
    RecordFpsTiming,
    format_record_fps,
    time_record_fps,
)
from benchmarks.solver_timing import (
    NMPC_VARIANT,
    SolverTimingRow,
    benchmark_curvature,
    format_solver_timing,
    hazard_envelope,
    run_solver_timing,
    time_variant,
    time_variants,
    write_solver_timing_csv,
    write_solver_timing_plot,
)
from benchmarks.startup_timing import (
    StartupRow,
    StartupTiming,
    format_startup_timing,
    time_startup,
)
from benchmarks.study_timing import (
    StudyTiming,
    format_study_timing,
    time_study,
)
from benchmarks.sweep import (
    TIMING_FIELDS,
    EpisodeSpec,
    SweepSummary,
    read_records,
    run_sweep,
)
from benchmarks.vehicle_timing import (
    VehicleTiming,
    format_vehicle_timing,
    time_vehicle_model,
)

__all__ = [
    "CYCLE_HISTOGRAM_EDGES_MS",
    "EGO_COLUMNS",
    "EPISODE_RECORDS",
    "NMPC_VARIANT",
    "OBJECT_COLUMNS",
    "PERCEPTION_LATENCY_S",
    "POLICIES",
    "TIMING_FIELDS",
    "TUNING_RECORDS",
    "BenchmarkEpisodeRunner",
    "BenchmarkReport",
    "BinnedEnvelopeModel",
    "ClosedLoopSettings",
    "CycleTiming",
    "EnvelopeScore",
    "EnvelopeTiming",
    "EpisodeHash",
    "EpisodeLog",
    "EpisodeSpec",
    "HumanPolicy",
    "LeaveOneDriverOutResult",
    "PlannerPolicy",
    "Policy",
    "PolicyEntry",
    "PolicyStep",
    "PolicySummary",
    "RecordFpsTiming",
    "SolverTimingRow",
    "StartupRow",
    "StartupTiming",
    "StudyTiming",
    "SweepSummary",
    "VehicleTiming",
    "benchmark_curvature",
    "benchmark_episodes",
    "benchmark_hazards",
    "cycle_time_histogram",
    "episode_metrics",
    "format_cycle_timing",
    "format_envelope_timing",
    "format_episode_hash",
    "format_evaluation",
    "format_record_fps",
    "format_solver_timing",
    "format_startup_timing",
    "format_study_timing",
    "format_summary_table",
    "format_vehicle_timing",
    "hazard_envelope",
    "histogram_quantile_ms",
    "holds_benchmark_records",
    "leave_one_driver_out",
    "make_policy",
    "policy_names",
    "read_records",
    "register_policy",
    "run_benchmark_episode",
    "run_closed_loop_benchmark",
    "run_episode",
    "run_solver_timing",
    "run_sweep",
    "study_episode_hash",
    "summarize_by_policy",
    "time_envelope_pipeline",
    "time_planner_cycles",
    "time_record_fps",
    "time_startup",
    "time_study",
    "time_variant",
    "time_variants",
    "time_vehicle_model",
    "wilson_interval",
    "write_episode_log",
    "write_solver_timing_csv",
    "write_solver_timing_plot",
]
