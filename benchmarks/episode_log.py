"""The log of one closed-loop episode and its on-disk schema (CSV, Parquet or MCAP).

An episode is written as two tables plus a small JSON header:

``ego.csv`` / ``ego.parquet`` — one row per control step (10 Hz):

=========================  =====  ===========================================================
column                     unit   meaning
=========================  =====  ===========================================================
``step``                   --     control step index, 0 at the start
``t_s``                    s      time since the start
``x_m``, ``y_m``           m      rear-axle position, world frame (x east, y north)
``heading_rad``            rad    heading, counter-clockwise from +x
``speed_mps``              m/s    speed
``steer_rad``              rad    front-wheel steering angle, positive left
``s_m``, ``d_m``           m      rear-axle position in the road frame (``d`` positive left)
``heading_error_rad``      rad    heading relative to the reference path
``accel_mps2``             m/s^2  acceleration applied during the step (after saturation)
``steer_rate_radps``       rad/s  steering rate applied during the step
``envelope_lower_m``       m      right edge of the aggregated body corridor at ``s_m`` (-inf = none)
``envelope_upper_m``       m      left edge of the aggregated body corridor at ``s_m`` (+inf = none)
``envelope_speed_upper_mps`` m/s  speed bound of the aggregated envelope at ``s_m`` (inf = none)
``cycle_time_s``           s      wall time of the planner call of this step (NaN: no planner)
``fallback``               --     1 when the low level returned its fallback plan
=========================  =====  ===========================================================

``objects.csv`` / ``objects.parquet`` — one row per object per step:

=================  =====  ===================================================================
column             unit   meaning
=================  =====  ===================================================================
``step``           --     control step index (joins ``ego``)
``object_id``      --     stable id, e.g. ``hazard-0``, ``pedestrian-0``, ``oncoming-0``
``kind``           --     ``van``/``truck``/... for hazards, ``pedestrian``, ``oncoming``
``x_m``, ``y_m``   m      centre of the footprint, world frame
``heading_rad``    rad    heading of the footprint's length axis
``length_m``       m      footprint length (a pedestrian's disc: its diameter)
``width_m``        m      footprint width
``visible``        --     1 when the ego could see it at that step
``outline_xy_m``   m      the outline the world checks collisions against, ``"x y;x y;..."``
                          (a hazard's box bent along the road; a pedestrian's disc as a polygon;
                          a replayed user's footprint or occupancy set)
=================  =====  ===================================================================

``episode.mcap`` — instead of the two tables, the episode for Foxglove: the same rows as
Foxglove messages plus each cycle's plan, envelope and the driver's visible area
(:mod:`benchmarks.episode_mcap`, the extra ``mcap``).

``episode.json`` — ``scenario``, ``policy``, ``seed``, ``outcome`` (``goal``, ``collision``,
``timeout``), ``collision`` (kind or null), ``pedestrian_emerged``, the ego's footprint
(``ego_length_m``, ``ego_width_m``, ``ego_rear_overhang_m``, ``wheelbase_m``; the rear axle is
``ego_rear_overhang_m`` ahead of the rear bumper) and the hazards' road-frame centres.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from preempt_base import InvalidInputError, JsonObject, PlannerError
from preempt_base.atomic import atomic_open, atomic_save, atomic_write_text
from preempt_base.json_output import to_json

if TYPE_CHECKING:
    from scenarios import Road

__all__ = ["EGO_COLUMNS", "LOG_FORMATS", "OBJECT_COLUMNS", "EpisodeLog", "write_episode_log"]

EGO_COLUMNS = ("step", "t_s", "x_m", "y_m", "heading_rad", "speed_mps", "steer_rad", "s_m", "d_m",
               "heading_error_rad", "accel_mps2", "steer_rate_radps", "envelope_lower_m",
               "envelope_upper_m", "envelope_speed_upper_mps", "cycle_time_s", "fallback")
"""Columns of the ego table, in order."""
OBJECT_COLUMNS = ("step", "object_id", "kind", "x_m", "y_m", "heading_rad", "length_m", "width_m",
                  "visible", "outline_xy_m")
"""Columns of the object table, in order."""


@dataclass(frozen=True)
class EpisodeLog:
    """Everything that happened in one episode (see the module docstring for the columns)."""

    scenario: str
    """Scenario name."""
    policy: str
    """Policy name."""
    seed: int
    """Episode seed."""
    times_s: np.ndarray
    """Sample times, shape (T,) [s]."""
    ego_states: np.ndarray
    """Cartesian ego states (x, y, heading, speed, steer), shape (T, 5)."""
    ego_frenet: np.ndarray
    """Road-frame ego states (s, d, heading error, speed, steer), shape (T, 5)."""
    applied_inputs: np.ndarray
    """Inputs applied after each sample (accel, steer rate), shape (T, 2); the last row is zero."""
    envelope_bounds: np.ndarray
    """Aggregated envelope at the ego's s per step (lower, upper, speed upper), shape (T, 3)."""
    cycle_times_s: np.ndarray
    """Planner wall time per step, shape (T,) [s]; NaN where no planner ran."""
    fallback_flags: np.ndarray
    """True where the low level fell back, shape (T,)."""
    objects: dict[str, np.ndarray]
    """Object table as columns (:data:`OBJECT_COLUMNS`), all of equal length."""
    outcome: str
    """``"goal"``, ``"collision"`` or ``"timeout"``."""
    collision: str | None
    """Kind of object hit (``"pedestrian"``, ``"hazard"``, ``"oncoming"``, ``"road_boundary"``)."""
    pedestrian_emerged: bool
    """Whether a pedestrian walked out in this episode."""
    ego_length_m: float
    """Ego body length [m]."""
    ego_width_m: float
    """Ego body width [m]."""
    ego_rear_overhang_m: float
    """Rear axle to rear bumper [m]."""
    wheelbase_m: float
    """Ego wheelbase [m]."""
    hazard_s_m: np.ndarray
    """Road-frame s of every hazard centre, shape (H,) [m]."""
    hazard_d_m: np.ndarray
    """Road-frame d of every hazard centre, shape (H,) [m]."""
    min_pedestrian_distance_m: float = float("inf")
    """Smallest distance between the ego body and a pedestrian's disc [m] (inf: none)."""
    min_ttc_s: float = float("inf")
    """Smallest time to collision with a visible pedestrian in the ego's path [s] (inf: none)."""
    goal_time_s: float = float("nan")
    """Time at which the goal was first reached [s] (NaN: not reached); on a CommonRoad
    scenario a time of the file's grid, and the run may go on after it."""
    cycle_cpu_times_s: np.ndarray = field(default_factory=lambda: np.empty(0))
    """CPU time of the planner call of each step [s] (``time.process_time``; NaN: no planner;
    empty when not measured)."""
    extra: JsonObject = field(default_factory=dict)
    """Free-form details (e.g. which generator envelopes were active)."""

    @property
    def n_steps(self) -> int:
        """Number of samples."""
        return int(self.times_s.size)

    @property
    def ego_s_m(self) -> np.ndarray:
        """Road-frame s of the rear axle per step [m]."""
        return self.ego_frenet[:, 0]

    @property
    def ego_d_m(self) -> np.ndarray:
        """Road-frame d of the rear axle per step [m]."""
        return self.ego_frenet[:, 1]

    @property
    def ego_heading_error_rad(self) -> np.ndarray:
        """Heading relative to the path per step [rad]."""
        return self.ego_frenet[:, 2]

    @property
    def ego_body_front_m(self) -> float:
        """Rear axle to front bumper [m]."""
        return self.ego_length_m - self.ego_rear_overhang_m

    @property
    def envelope_lower_m(self) -> np.ndarray:
        """Right edge of the aggregated body corridor at the ego's s [m]."""
        return self.envelope_bounds[:, 0]

    @property
    def envelope_upper_m(self) -> np.ndarray:
        """Left edge of the aggregated body corridor at the ego's s [m]."""
        return self.envelope_bounds[:, 1]

    @property
    def envelope_speed_upper_mps(self) -> np.ndarray:
        """Speed bound of the aggregated envelope at the ego's s [m/s]."""
        return self.envelope_bounds[:, 2]

    @property
    def fallbacks(self) -> int:
        """Number of steps on which the low level fell back."""
        return int(np.count_nonzero(self.fallback_flags))

    def ego_table(self) -> dict[str, np.ndarray]:
        """The ego table as columns."""
        t = self.n_steps
        return {
            "step": np.arange(t), "t_s": self.times_s,
            "x_m": self.ego_states[:, 0], "y_m": self.ego_states[:, 1],
            "heading_rad": self.ego_states[:, 2], "speed_mps": self.ego_states[:, 3],
            "steer_rad": self.ego_states[:, 4], "s_m": self.ego_frenet[:, 0],
            "d_m": self.ego_frenet[:, 1], "heading_error_rad": self.ego_frenet[:, 2],
            "accel_mps2": self.applied_inputs[:, 0], "steer_rate_radps": self.applied_inputs[:, 1],
            "envelope_lower_m": self.envelope_bounds[:, 0], "envelope_upper_m": self.envelope_bounds[:, 1],
            "envelope_speed_upper_mps": self.envelope_bounds[:, 2], "cycle_time_s": self.cycle_times_s,
            "fallback": self.fallback_flags.astype(int),
        }

    def header(self) -> JsonObject:
        """The JSON header (``episode.json``)."""
        return {
            "scenario": self.scenario, "policy": self.policy, "seed": self.seed,
            "outcome": self.outcome, "collision": self.collision, "goal_time_s": self.goal_time_s,
            "pedestrian_emerged": bool(self.pedestrian_emerged),
            "ego_length_m": self.ego_length_m, "ego_width_m": self.ego_width_m,
            "ego_rear_overhang_m": self.ego_rear_overhang_m, "wheelbase_m": self.wheelbase_m,
            "hazard_s_m": self.hazard_s_m.tolist(), "hazard_d_m": self.hazard_d_m.tolist(),
            "ego_columns": list(EGO_COLUMNS), "object_columns": list(OBJECT_COLUMNS),
        }


def _write_csv(path: Path, columns: dict[str, np.ndarray], order: tuple[str, ...]) -> None:
    with atomic_open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(order)
        arrays = [np.asarray(columns[name]) for name in order]
        for row in zip(*arrays, strict=True):
            writer.writerow([repr(float(v)) if isinstance(v, np.floating | float) else
                             (int(v) if isinstance(v, np.integer | np.bool_ | bool) else v) for v in row])


LOG_FORMATS = ("csv", "parquet", "mcap")
"""The formats :func:`write_episode_log` writes."""


def write_episode_log(log: EpisodeLog, out_dir: str | Path, fmt: str = "csv", *,
                      road: Road | None = None) -> list[Path]:
    """Write the log's tables (or MCAP file) and header into ``out_dir``; returns the files written.

    Parameters
    ----------
    log
        The episode.
    out_dir
        Directory (created if missing). Every file is written atomically
        (:mod:`preempt_base.atomic`).
    fmt
        ``"csv"`` (standard library), ``"parquet"`` (needs pyarrow) or ``"mcap"`` (needs the
        extra ``mcap``; :func:`benchmarks.episode_mcap.write_episode_mcap`).
    road
        The episode's road; needed for ``"mcap"``, which draws plans and envelopes (road
        frame) in the world frame.

    Returns
    -------
    list of Path
        The files written.
    """
    if fmt not in LOG_FORMATS:
        raise InvalidInputError(f"fmt must be one of {list(LOG_FORMATS)}, got {fmt!r}")
    out = Path(out_dir)
    ego = log.ego_table()
    files = []
    if fmt == "mcap":
        from benchmarks.episode_mcap import write_episode_mcap

        if road is None:
            raise InvalidInputError("an MCAP log needs the episode's road (road=spec.road): it draws the "
                                    "plans and envelopes in the world frame")
        files.append(write_episode_mcap(log, out / "episode.mcap", road))
    elif fmt == "csv":
        _write_csv(out / "ego.csv", ego, EGO_COLUMNS)
        _write_csv(out / "objects.csv", log.objects, OBJECT_COLUMNS)
        files += [out / "ego.csv", out / "objects.csv"]
    else:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError as error:  # pragma: no cover - depends on the installation
            raise PlannerError('Parquet logs need pyarrow: pip install "preemptive-planner[parquet]"'
                               ) from error
        atomic_save(out / "ego.parquet", lambda tmp: pq.write_table(
            pa.table({k: np.asarray(ego[k]) for k in EGO_COLUMNS}), tmp))
        atomic_save(out / "objects.parquet", lambda tmp: pq.write_table(
            pa.table({k: np.asarray(log.objects[k]) for k in OBJECT_COLUMNS}), tmp))
        files += [out / "ego.parquet", out / "objects.parquet"]
    atomic_write_text(out / "episode.json", to_json(log.header(), indent=2))
    files.append(out / "episode.json")
    return files
