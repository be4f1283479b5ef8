"""The envelope figure (the paper's Figure 3): hazard-centric model, ego-frame constraints, road view.

Needs matplotlib (``pip install "preemptive-planner[plot]"``), imported only when a figure is
drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from constraints._hazard_geometry import hazard_side_sign
from constraints.aggregator import standard_aggregator
from constraints.context import ConstraintContext, RoadLayout
from constraints.ego_frame import envelope_in_ego_frame
from constraints.learned_envelope import EnvelopeGenerator, GeneratorSettings
from constraints.model import ScenarioModelSet
from preempt_base import InvalidInputError
from preempt_base.atomic import atomic_save
from scenarios import ScenarioSpec, to_hazard_frame

if TYPE_CHECKING:  # only a type here; the study is not loaded with the planner
    from study import Run

__all__ = ["plot_envelope_figure"]


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise InvalidInputError(
            'drawing figures needs matplotlib: pip install "preemptive-planner[plot]"') from error
    return plt


def _draw_box(ax: Any, centre_x: float, centre_y: float, along: float, across: float, **style: Any) -> None:
    from matplotlib.patches import Rectangle

    ax.add_patch(Rectangle((centre_x - 0.5 * along, centre_y - 0.5 * across), along, across, **style))


def plot_envelope_figure(
    models: ScenarioModelSet, spec: ScenarioSpec, out: str | Path, demonstrations: Sequence[Run] = (),
    k_sigma: float = 1.0,
) -> Path:
    """Draw the envelope figure for a scenario and save it.

    Parameters
    ----------
    models
        Scenario models.
    spec
        A ``scenarios.ScenarioSpec`` (road and hazards).
    out
        Image file to write (format from the suffix).
    demonstrations
        Runs of this scenario to draw behind the envelope (hazard frame), optional.
    k_sigma
        Envelope spread in standard deviations.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    if not spec.hazards:
        raise InvalidInputError(f"scenario {spec.name!r} has no hazards, so there is no envelope to draw")
    plt = _pyplot()
    road = spec.road
    layout = RoadLayout.from_road(road)
    generator = EnvelopeGenerator(models, GeneratorSettings(k_sigma=k_sigma))
    hazards = sorted(spec.hazards, key=lambda h: h.s_m)
    first = generator.choose_model(hazards[0], layout.road_type, layout.lane_width_m)
    speed = float(first.model.speed_mean_mps[0])
    ego_s = hazards[0].s_m - first.model.d_thresh_m - 5.0
    ego_d = float(spec.ego_start_d_m)
    multi = len(hazards) > 1
    fig = plt.figure(figsize=(17 if multi else 12, 5.2))
    grid = fig.add_gridspec(2, 3 if multi else 2)
    axes = [fig.add_subplot(grid[:, 0])]
    # The ego-frame corridor and the speed band get stacked panels sharing the distance axis:
    # on twin axes their lines crossed and read as one band.
    ego_lateral = fig.add_subplot(grid[0, 1])
    ego_speed = fig.add_subplot(grid[1, 1], sharex=ego_lateral)
    if multi:
        axes.append(fig.add_subplot(grid[:, 2]))
    _hazard_panel(axes[0], first.model, hazards[0], demonstrations, k_sigma)
    envelope = generator.generate(ego_s, ego_d, 0.0, speed, hazards, layout.road_type, road=road)
    _ego_panel(ego_lateral, ego_speed, envelope, ego_s, ego_d, generator.settings.horizon_s, speed)
    if multi:
        last = generator.choose_model(hazards[-1], layout.road_type, layout.lane_width_m).model
        long_generator = EnvelopeGenerator(models, replace(generator.settings, grid_points=301,
                                                           min_horizon_m=hazards[-1].s_m
                                                           + last.keyframe_y_m[-1] - ego_s + 5.0))
        context = ConstraintContext(ego_s, ego_d, 0.0, speed, layout, tuple(hazards), road=road,
                                    min_horizon_m=long_generator.settings.min_horizon_m)
        combined = standard_aggregator(generator=long_generator).aggregate(context)
        _road_panel(axes[1], combined, hazards, layout)
    flags = sorted(envelope.flags)
    fig.suptitle(f"{spec.name}: learned envelope (mean +/- {k_sigma:g} std)"
                 + (f"  [flags: {', '.join(flags)}]" if flags else ""))
    fig.tight_layout()
    out = Path(out)
    try:
        atomic_save(out, lambda tmp: fig.savefig(tmp, dpi=120))
    finally:
        plt.close(fig)
    return out


def _hazard_panel(ax: Any, model: Any, hazard: Any, demonstrations: Sequence[Any], k: float) -> None:
    """(a) Hazard-centric frame: demonstrations, mean key-frames, the band and the body bounds."""
    for run in demonstrations:
        x, y = to_hazard_frame(run.s_m, run.d_m, run.hazard)
        ax.plot(y, hazard_side_sign(run.hazard) * x, color="0.75", lw=0.7, zorder=1)
    y0, y1 = model.y_range_m
    y = np.linspace(y0, y1, 400)
    mean, std, _, _ = model.evaluate(y)
    ax.fill_between(y, mean - k * std, mean + k * std, color="tab:blue", alpha=0.3, zorder=2,
                    label=f"centre band (+/- {k:g} std)")
    ax.plot(y, mean, color="tab:blue", lw=1.5, zorder=3, label="mean")
    half = model.demo_half_width_m
    ax.plot(y, mean - k * std - half, "b--", lw=0.8, zorder=3, label="body bounds")
    ax.plot(y, mean + k * std + half, "b--", lw=0.8, zorder=3)
    ax.plot(model.keyframe_y_m, model.lateral_mean_m, "o", color="tab:red", ms=4, zorder=4,
            label="mean key-frames")
    _draw_box(ax, 0.0, 0.0, model.hazard_length_m, model.hazard_width_m, color="0.3", zorder=4,
              label="hazard (model's mean size)")
    ax.axvline(-model.d_thresh_m, color="tab:green", lw=0.8, ls=":",
               label=f"D_thresh {model.d_thresh_m:.1f} m")
    ax.set_xlabel("y: distance along the road from the hazard [m]")
    ax.set_ylabel("x: lateral offset from the hazard (left +) [m]")
    ax.set_title(f"(a) hazard-centric model {model.name} ({model.n_demonstrations} demos)")
    ax.legend(fontsize=7, loc="upper left")


def _ego_panel(ax: Any, speed_ax: Any, envelope: Any, ego_s: float, ego_d: float, horizon_s: float,
               speed_mps: float) -> None:
    """(b) Ego frame: the lateral corridor ahead (top) and the speed band (bottom)."""
    ego = envelope_in_ego_frame(envelope, ego_s, ego_d, 0.0)
    ax.plot(ego.lower_x_m, ego.lower_y_m, color="tab:orange", label="body corridor")
    ax.plot(ego.upper_x_m, ego.upper_y_m, color="tab:orange")
    ax.fill_between(ego.lower_x_m, ego.lower_y_m, ego.upper_y_m, color="tab:orange", alpha=0.2)
    ax.plot([0.0], [0.0], "k>", ms=6, label="ego")
    ax.set_ylabel("left of the ego [m]")
    ax.tick_params(labelbottom=False)
    ax.set_title(f"(b) constraints in the ego frame ({horizon_s:g} s horizon at {speed_mps:.1f} m/s)")
    ax.legend(fontsize=7, loc="upper left")
    finite = np.isfinite(ego.speed_upper_mps)
    if finite.any():
        speed_ax.fill_between(ego.lower_x_m[finite], ego.speed_lower_mps[finite], ego.speed_upper_mps[finite],
                              color="tab:purple", alpha=0.2)
        speed_ax.plot(ego.lower_x_m[finite], ego.speed_lower_mps[finite], color="tab:purple", lw=0.8,
                      ls="--", label="speed lower bound")
        speed_ax.plot(ego.lower_x_m[finite], ego.speed_upper_mps[finite], color="tab:purple", lw=0.8,
                      label="speed upper bound")
        speed_ax.legend(fontsize=7, loc="lower left")
    speed_ax.set_xlabel("forward of the ego [m]")
    speed_ax.set_ylabel("speed [m/s]")


def _road_panel(ax: Any, envelope: Any, hazards: Sequence[Any], layout: RoadLayout) -> None:
    """(c) Road frame: the aggregated envelope over every hazard."""
    ax.axhline(layout.right_edge_d_m, color="k", lw=1)
    ax.axhline(layout.left_edge_d_m, color="k", lw=1)
    ax.axhline(layout.own_lane_left_d_m, color="k", lw=0.6, ls="--")
    for index, hazard in enumerate(hazards):
        _draw_box(ax, hazard.s_m, hazard.d_m, hazard.length_m, hazard.width_m, color="0.3",
                  label="parked hazards" if index == 0 else None)
    lo = np.where(np.isfinite(envelope.lateral_lower_m), envelope.lateral_lower_m, np.nan)
    hi = np.where(np.isfinite(envelope.lateral_upper_m), envelope.lateral_upper_m, np.nan)
    ax.fill_between(envelope.s_m, lo, hi, color="tab:orange", alpha=0.3, label="aggregated body corridor")
    ax.plot(envelope.s_m, lo, color="tab:orange", lw=1)
    ax.plot(envelope.s_m, hi, color="tab:orange", lw=1)
    ax.set_xlabel("s along the road [m]")
    ax.set_ylabel("d lateral offset [m]")
    flags = ", ".join(sorted(envelope.flags)) or "none"
    ax.set_title(f"(c) combined envelope over the road (flags: {flags})")
    ax.legend(fontsize=7, loc="upper left")
