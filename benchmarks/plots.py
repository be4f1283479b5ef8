"""Figures of episodes and benchmarks: map views with envelopes, speed profiles, metrics, a GIF.

matplotlib (and pillow for the GIF) are optional: they are imported inside the functions and
a missing one raises a :class:`PlannerError` naming the extra to install.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from benchmarks.episode_log import EpisodeLog
from preempt_base import InvalidInputError, JsonValue, PlannerError
from preempt_base.atomic import atomic_save
from scenarios import ScenarioSpec

__all__ = ["animate_episode", "benchmark_plots", "plot_episode", "plot_min_distance",
           "plot_policy_comparison", "plot_rule_pareto", "plot_tradeoff"]


def _colour(policy: str, default: str = "0.5") -> str:
    from benchmarks.policies import POLICIES

    entry = POLICIES.get(policy)
    return entry.colour if entry is not None else default


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise PlannerError('plots need matplotlib: pip install "preemptive-planner[plot]"') from error
    return plt


def _save(fig: Any, path: str | Path) -> Path:
    """Lay out, write as PNG (atomically) and close a figure; returns its path."""
    fig.tight_layout()
    try:
        return atomic_save(path, lambda tmp: fig.savefig(tmp, dpi=110))
    finally:
        _pyplot().close(fig)


SPEED_PANEL_MIN_SPAN_MPS = 2.0
"""The smallest speed range a speed panel shows [m/s]: a speed held within noise (1e-7 m/s on
a CommonRoad replay) is drawn as the flat line it is, not blown up to the panel's height."""


def _min_span(ax: Any, span: float, floor: float | None = None) -> None:
    """Widen the y limits of ``ax`` to at least ``span`` around their middle.

    matplotlib's autoscaling fits the data however little they vary, so below ``span`` a flat
    line would fill the panel as a zigzag. With ``floor`` (0 for speeds) the widened range
    starts no lower than it when the data's middle lies above it.
    """
    lo, hi = ax.get_ylim()
    if hi - lo >= span:
        return
    middle = 0.5 * (lo + hi)
    lo, hi = middle - 0.5 * span, middle + 0.5 * span
    if floor is not None and lo < floor <= middle:
        lo, hi = floor, floor + span
    ax.set_ylim(lo, hi)


def _road_outline(ax: Any, spec: ScenarioSpec, s_lo: float, s_hi: float) -> np.ndarray:
    """Road edges, lane line, hazards and the pedestrians' start points on a map axis.

    Each gets a legend entry; returns the outline's points (rows x, y) for fitting the axes.
    """
    road = spec.road
    path = road.reference_path
    s = np.linspace(max(s_lo, 0.0), min(s_hi, path.length_m), 200)
    lines = ((road.right_edge_at(s), "k-", "road edge"), (road.left_edge_at(s), "k-", None),
             (road.own_lane_left_at(s), "k--", "lane line"))
    points = []
    for d, style, label in lines:
        x, y = path.to_cartesian(s, d)
        ax.plot(x, y, style, lw=0.8, label=label)
        points.append(np.column_stack([x, y]))
    for index, hazard in enumerate(spec.hazards):
        poly = np.asarray(hazard.footprint(road).exterior.coords)
        ax.fill(poly[:, 0], poly[:, 1], color="0.55", zorder=2, label="parked hazard" if index == 0 else None)
        points.append(poly[:, :2])
    for index, ped in enumerate(spec.pedestrians):
        ps, pd = ped.start_position(spec.hazards[ped.hazard_index])
        px, py = path.to_cartesian(ps, pd)
        ax.plot(px, py, "mo", ms=4, zorder=3, label="pedestrian start" if index == 0 else None)
    return np.vstack(points)


def _fit_map(ax: Any, points: np.ndarray, margin_m: float = 1.5) -> None:
    """Axes limits that fit the road.

    Equal scales when the road's extent allows a readable panel; a long straight road (much longer than
    wide) is drawn with the lateral scale
    stretched, said in the axis label, instead of a thin strip in a mostly empty panel.
    """
    x_lo, y_lo = points.min(axis=0) - margin_m
    x_hi, y_hi = points.max(axis=0) + margin_m
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    if (y_hi - y_lo) / max(x_hi - x_lo, 1e-9) >= 0.2:
        ax.set_aspect("equal", adjustable="box")
    else:
        ax.set_ylabel("y [m] (stretched)")


def _envelope_lines(ax: Any, spec: ScenarioSpec, log: EpisodeLog, colour: str,
                    label: str | None = "envelope (at the ego)") -> None:
    """The aggregated body corridor at the ego's position, step by step, on the map."""
    path = spec.road.reference_path
    s = log.ego_s_m
    for column in (0, 1):
        d = log.envelope_bounds[:, column]
        ok = np.isfinite(d)
        if ok.any():
            x, y = path.to_cartesian(s[ok], d[ok])
            ax.plot(x, y, ls=":", color=colour, lw=1.0, label=label if column == 0 else None)


def plot_episode(log: EpisodeLog, spec: ScenarioSpec, path: str | Path) -> Path:
    """Map view (trajectory, footprint at the end, envelope) and speed profile of one episode."""
    plt = _pyplot()
    fig, (ax_map, ax_speed) = plt.subplots(2, 1, figsize=(10, 7))
    s = log.ego_s_m
    ax_map.set_ylabel("y [m]")
    outline = _road_outline(ax_map, spec, s.min() - 5, s.max() + 10)
    colour = _colour(log.policy, "tab:blue")
    ax_map.plot(log.ego_states[:, 0], log.ego_states[:, 1], color=colour, lw=1.5, label=f"ego ({log.policy})")
    _envelope_lines(ax_map, spec, log, colour)
    peds = log.objects["kind"] == "pedestrian"
    if peds.any():
        ax_map.plot(log.objects["x_m"][peds], log.objects["y_m"][peds], "m.", ms=2, label="pedestrian track")
    _fit_map(ax_map, np.vstack([outline, log.ego_states[:, :2]]))
    ax_map.set_xlabel("x [m]")
    ax_map.legend(loc="upper left", fontsize=7, ncols=3)
    ax_map.set_title(f"{log.scenario} / {log.policy} / seed {log.seed}: {log.outcome}"
                     + (f" ({log.collision})" if log.collision else ""))
    ax_speed.plot(s, log.ego_states[:, 3], color=colour, label="speed")
    vmax = log.envelope_bounds[:, 2]
    ok = np.isfinite(vmax)
    if ok.any():
        ax_speed.plot(s[ok], vmax[ok], ls=":", color="k", label="envelope speed bound")
    for index, hs in enumerate(log.hazard_s_m):
        ax_speed.axvline(hs, color="0.6", lw=0.8, label="hazard centre" if index == 0 else None)
    ax_speed.set_xlabel("s [m]")
    ax_speed.set_ylabel("speed [m/s]")
    _min_span(ax_speed, SPEED_PANEL_MIN_SPAN_MPS, floor=0.0)
    ax_speed.legend(fontsize=8)
    return _save(fig, path)


GIF_MAX_FRAMES = 300
"""Frames of an episode's GIF at most: a longer episode is subsampled (and plays faster), so a
600 s scenario renders as quickly, and in as little memory, as a 60 s one."""


def animate_episode(log: EpisodeLog, spec: ScenarioSpec, path: str | Path, every: int = 2, fps: int = 10,
                    max_frames: int = GIF_MAX_FRAMES,
                    progress: Callable[[int, int], None] | None = None) -> Path:
    """An animated GIF of the episode (ego footprint, objects, visibility) [matplotlib + pillow].

    Parameters
    ----------
    every
        Control steps per frame at least (2: every 0.2 s of the episode).
    fps
        Frames per second of playback.
    max_frames
        Frames at most; a longer episode takes every ``ceil(n_steps / max_frames)``-th step.
    progress
        Called as ``progress(frame_index, n_frames)`` after each frame is written.

    The frames are streamed to the file as they are drawn (:class:`benchmarks.gif.StreamingGifWriter`),
    so memory holds one frame, not the whole animation.
    """
    if not isinstance(max_frames, int) or max_frames < 1:
        raise InvalidInputError(f"max_frames must be a positive integer, got {max_frames!r}")
    plt = _pyplot()
    try:
        from matplotlib.animation import FuncAnimation
        from matplotlib.patches import Polygon

        from benchmarks.gif import StreamingGifWriter
    except ImportError as error:  # pragma: no cover
        raise PlannerError('the GIF needs matplotlib and pillow: pip install "preemptive-planner[plot]"'
                           ) from error
    from scenarios import ego_footprint
    from vehicle import VehicleParams

    params = VehicleParams(length_m=log.ego_length_m, width_m=log.ego_width_m,
                           rear_overhang_m=log.ego_rear_overhang_m,
                           lf_m=log.wheelbase_m / 2, lr_m=log.wheelbase_m / 2)
    # A camera that follows the ego over a fixed window with equal scales: the whole road in one
    # frame made a thin strip in a mostly white image.
    window_m = (60.0, 16.0)
    fig, ax = plt.subplots(figsize=(9, 3.4))
    s = log.ego_s_m
    _road_outline(ax, spec, s.min() - 5, s.max() + 10)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ego_patch = Polygon(np.zeros((4, 2)), closed=True, color=_colour(log.policy, "tab:blue"), zorder=4,
                        label=f"ego ({log.policy})")
    ax.add_patch(ego_patch)
    (trail,) = ax.plot([], [], color=ego_patch.get_facecolor(), lw=1)
    (ped_dots,) = ax.plot([], [], "o", color="m", ms=5, zorder=5, label="pedestrian")
    (car_dots,) = ax.plot([], [], "s", color="0.2", ms=6, zorder=5, label="oncoming car")
    ax.legend(loc="upper right", fontsize=6, ncols=3)
    title = ax.set_title("", fontsize=9)
    stride = max(1, every, -(-log.n_steps // max_frames))
    frames = list(range(0, log.n_steps, stride))
    step_col = log.objects["step"]

    def draw(k: int) -> tuple[Any, ...]:
        poly = np.asarray(ego_footprint(log.ego_states[k], params).exterior.coords)[:-1]
        ego_patch.set_xy(poly)
        trail.set_data(log.ego_states[: k + 1, 0], log.ego_states[: k + 1, 1])
        here = step_col == k
        for artist, kind in ((ped_dots, "pedestrian"), (car_dots, "oncoming")):
            sel = here & (log.objects["kind"] == kind)
            artist.set_data(log.objects["x_m"][sel], log.objects["y_m"][sel])
        visible = bool(np.any(here & (log.objects["kind"] == "pedestrian") & (log.objects["visible"] == 1)))
        title.set_text(f"{log.scenario} / {log.policy}  t = {log.times_s[k]:.1f} s  "
                       f"v = {log.ego_states[k, 3]:.1f} m/s  pedestrian {'visible' if visible else 'hidden'}")
        cx, cy = log.ego_states[k, 0], log.ego_states[k, 1]
        ax.set_xlim(cx - 0.3 * window_m[0], cx + 0.7 * window_m[0])
        ax.set_ylim(cy - 0.5 * window_m[1], cy + 0.5 * window_m[1])
        return ego_patch, trail, ped_dots, car_dots, title

    draw(frames[0])
    fig.tight_layout()
    # cache_frame_data=False: FuncAnimation would otherwise keep every frame's index and artists.
    animation = FuncAnimation(fig, draw, frames=frames, blit=False, cache_frame_data=False)
    try:
        return atomic_save(path, lambda tmp: animation.save(
            tmp, writer=StreamingGifWriter(fps=fps), dpi=72, progress_callback=progress))
    finally:
        plt.close(fig)


def plot_policy_comparison(logs: Sequence[EpisodeLog], spec: ScenarioSpec, path: str | Path,
                           note: str = "") -> Path:
    """Trajectories of several policies on one episode over the map, and their speed profiles.

    With their envelopes; ``note`` (e.g. the run's settings) is added to the title.
    """
    plt = _pyplot()
    fig, (ax_map, ax_speed) = plt.subplots(2, 1, figsize=(10, 7))
    s_lo = min(log.ego_s_m.min() for log in logs)
    s_hi = max(log.ego_s_m.max() for log in logs)
    ax_map.set_ylabel("y [m]")
    outline = _road_outline(ax_map, spec, s_lo - 5, s_hi + 10)
    for log in logs:
        colour = _colour(log.policy)
        label = f"{log.policy}: {log.outcome}" + (f" ({log.collision})" if log.collision else "")
        ax_map.plot(log.ego_states[:, 0], log.ego_states[:, 1], color=colour, lw=1.5, label=label)
        _envelope_lines(ax_map, spec, log, colour or "k", label=None)
        ax_speed.plot(log.ego_s_m, log.ego_states[:, 3], color=colour, label=log.policy)
    for hs in logs[0].hazard_s_m:
        ax_speed.axvline(hs, color="0.6", lw=0.8)
    _fit_map(ax_map, np.vstack([outline, *(log.ego_states[:, :2] for log in logs)]))
    ax_map.legend(fontsize=7, loc="upper left", ncols=3)
    ax_map.set_title(f"{logs[0].scenario}, seed {logs[0].seed}" + (f", {note}" if note else "")
                     + " (dotted: each policy's envelope at its position)")
    ax_map.set_xlabel("x [m]")
    ax_speed.set_xlabel("s [m]")
    ax_speed.set_ylabel("speed [m/s]")
    _min_span(ax_speed, SPEED_PANEL_MIN_SPAN_MPS, floor=0.0)
    ax_speed.legend(fontsize=8)
    return _save(fig, path)


def benchmark_plots(records_path: str | Path, wanted: set[str] | None, out_dir: str | Path,
                    title: str = "") -> dict[str, Path]:
    """Metrics per policy as one PNG; ``title`` (the run's settings) goes above it.

    Collision rate with its interval, travel time, passing speed, peak deceleration, cycle time.
    """
    from benchmarks.metrics import summarize_by_policy
    from benchmarks.sweep import read_records

    plt = _pyplot()
    from benchmarks.policies import POLICIES

    summaries = summarize_by_policy((r for r in read_records(records_path)
                                     if wanted is None or r["key"] in wanted), order=tuple(POLICIES))
    names = list(summaries)
    colours = [_colour(n) for n in names]
    fig, axes = plt.subplots(1, 5, figsize=(17, 3.6))
    rates = np.array([summaries[n].pedestrian_collision_rate for n in names])
    ci = np.array([summaries[n].pedestrian_collision_interval for n in names])
    err = np.vstack([np.nan_to_num(rates - ci[:, 0]), np.nan_to_num(ci[:, 1] - rates)])
    axes[0].bar(names, np.nan_to_num(rates), yerr=err, color=colours, capsize=4)
    axes[0].set_title("pedestrian collision rate\n(per emerged pedestrian, 95 % CI)")
    panels = [("travel_time_s", "mean travel time [s]"),
              ("hazard_passing_speed_mps", "speed at hazard [m/s]"),
              ("peak_decel_mps2", "mean peak deceleration [m/s^2]")]
    for ax, (field, panel_title) in zip(axes[1:4], panels, strict=True):
        ax.bar(names, [summaries[n].mean(field) for n in names], color=colours)
        ax.set_title(panel_title)
    planner_names = [n for n in names if np.isfinite(summaries[n].cycle_time_ms(0.5))]
    x = np.arange(len(planner_names))
    axes[4].bar(x - 0.2, [summaries[n].cycle_time_ms(0.5) for n in planner_names], 0.4, label="median")
    axes[4].bar(x + 0.2, [summaries[n].cycle_time_ms(0.99) for n in planner_names], 0.4, label="p99")
    axes[4].set_xticks(x, planner_names)
    axes[4].set_title("planner cycle time [ms]")
    axes[4].legend(fontsize=8)
    for ax in axes:
        ax.tick_params(axis="x", labelrotation=30, labelsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return {"metrics_plot": _save(fig, Path(out_dir) / "metrics_per_policy.png")}


def plot_min_distance(records: Sequence[Mapping[str, JsonValue]], policies: Sequence[str], path: str | Path,
                      labels: dict[str, str] | None = None) -> Path:
    """Distribution of the closest body-to-pedestrian distance per policy.

    Over the episodes in which the pedestrian walked out: an empirical CDF (collisions at 0) with the 0.5 m
    near-miss
    line, and a histogram of the first 2 m.
    """
    from benchmarks.statistics import NEAR_MISS_M

    plt = _pyplot()
    labels = labels or {}
    fig, (ax_cdf, ax_hist) = plt.subplots(1, 2, figsize=(12, 4))
    bins = np.linspace(0.0, 2.0, 21)
    for name in policies:
        d = np.array([r["min_pedestrian_distance_m"] for r in records
                      if r["policy"] == name and r.get("pedestrian_emerged")
                      and r.get("min_pedestrian_distance_m") is not None], dtype=float)
        d = d[np.isfinite(d)]
        if d.size == 0:
            continue
        colour = _colour(name)
        x = np.sort(d)
        ax_cdf.step(x, np.arange(1, x.size + 1) / x.size, where="post", color=colour,
                    label=f"{labels.get(name, name)} (n = {x.size})")
        ax_hist.hist(np.clip(d, 0.0, 2.0), bins=bins, histtype="step", color=colour, lw=1.5,
                     label=labels.get(name, name))
    for ax in (ax_cdf, ax_hist):
        ax.axvline(NEAR_MISS_M, color="k", ls=":", lw=1)
        ax.set_xlabel("closest distance body to pedestrian [m] (0 = collision)")
    ax_cdf.set_xlim(0.0, 4.0)
    ax_cdf.set_ylabel("share of emerged-pedestrian episodes")
    ax_cdf.set_title("empirical CDF (dotted: near-miss threshold)")
    ax_hist.set_ylabel("episodes")
    ax_hist.set_title("histogram, 0-2 m (last bin: 2 m and more)")
    ax_cdf.legend(fontsize=7)
    return _save(fig, path)


class ParetoPointLike(Protocol):
    """What the Pareto figure reads of a parameter point (``benchmarks.ParetoPoint``)."""

    @property
    def policy(self) -> str:
        """Policy name."""

    @property
    def travel_time_s(self) -> float:
        """Mean travel time to the goal [s]."""

    @property
    def collision_rate(self) -> float:
        """Pedestrian collisions per emerged pedestrian."""

    @property
    def on_front(self) -> bool:
        """True on the Pareto front."""


def plot_rule_pareto(points: Sequence[ParetoPointLike], best: str, path: str | Path) -> Path:
    """Collision rate against travel time of the rule's parameter points, the front joined."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for p in points:
        ax.plot(p.travel_time_s, p.collision_rate, "o", color="tab:orange" if p.on_front else "0.6")
        ax.annotate(p.policy[-3:], (p.travel_time_s, p.collision_rate), fontsize=7,
                    xytext=(3, 3), textcoords="offset points")
    front = sorted((p for p in points if p.on_front), key=lambda p: p.travel_time_s)
    ax.plot([p.travel_time_s for p in front], [p.collision_rate for p in front], "-", color="tab:orange")
    chosen = next(p for p in points if p.policy == best)
    ax.plot(chosen.travel_time_s, chosen.collision_rate, "*", ms=14, color="tab:red", label=f"best: {best}")
    ax.set_xlabel("mean travel time [s]")
    ax.set_ylabel("pedestrian collision rate")
    ax.set_title("rule baseline: collision rate vs travel time")
    ax.legend(fontsize=8)
    return _save(fig, path)


_TRADEOFF_STYLE = {"lane keeping, speed scaled": ("tab:red", "s"), "move over": ("tab:olive", "^"),
                   "move over and slow": ("tab:gray", "v"), "rule": ("tab:orange", "o"),
                   "learned": ("tab:blue", "*")}
"""Colour and marker of each trade-off group."""


def plot_tradeoff(points: Mapping[str, Sequence[Any]], tuned: Mapping[str, tuple[str, str]],
                  path: str | Path) -> Path:
    """Collision and near-miss rate against paired travel time, per trigger; each baseline's front joined.

    Parameters
    ----------
    points
        Per trigger the :class:`benchmarks.tradeoff.TradeoffPoint` of every policy.
    tuned
        Per trigger the rule's (lowest-risk, matched-time) points, ringed.
    path
        PNG to write.

    Returns
    -------
    Path
        The file written.
    """
    from benchmarks.statistics import lower_left_front

    plt = _pyplot()
    triggers = list(points)
    fig, axes = plt.subplots(2, len(triggers), figsize=(6.2 * len(triggers), 8.4), squeeze=False)
    for col, trigger in enumerate(triggers):
        for row, (event, name) in enumerate((("collision", "collision rate (any kind)"),
                                              ("near_miss", "collision or < 0.5 m from the pedestrian"))):
            ax = axes[row][col]
            for group, (colour, marker) in _TRADEOFF_STYLE.items():
                mine = [p for p in points[trigger] if p.group == group]
                if not mine:
                    continue
                x = [p.time.difference_s for p in mine]
                y = [p.rate(event) for p in mine]
                ends = [(p.collision_low, p.collision_high) if event == "collision"
                        else (p.near_miss_low, p.near_miss_high) for p in mine]
                low = [v - lo for v, (lo, _hi) in zip(y, ends, strict=True)]
                high = [hi - v for v, (_lo, hi) in zip(y, ends, strict=True)]
                ax.errorbar(x, y, yerr=[low, high], fmt=marker, color=colour,
                            ms=9 if group == "learned" else 6, capsize=2, lw=0.8, label=group)
                if group != "learned":
                    def rate(p: Any, e: str = event) -> float:
                        return float(p.rate(e))

                    hull = lower_left_front(mine, lambda p: p.time.difference_s, rate)
                    ax.plot([p.time.difference_s for p in hull], [p.rate(event) for p in hull], "-",
                            color=colour, lw=1.2)
                for p in mine:
                    short = (p.policy.replace("lane-keeping-speed-", "lk x").replace("move-over-", "mo ")
                             .replace("learned-", "").replace("-slow-", " v"))
                    ax.annotate(short, (p.time.difference_s, p.rate(event)), fontsize=6.5, xytext=(3, 3),
                                textcoords="offset points")
            for policy in dict.fromkeys(tuned.get(trigger, ())):
                p = next((q for q in points[trigger] if q.policy == policy), None)
                if p is not None:
                    ax.plot(p.time.difference_s, p.rate(event), "o", ms=14, mfc="none", mec="tab:red",
                            mew=1.5)
            ax.set_ylim(bottom=-0.02)  # rates start at 0; a panel without events is not centred on it
            ax.set_xlabel("travel time minus lane keeping's, paired [s]")
            ax.set_ylabel(name)
            ax.set_title(f"trigger {trigger}: {name}", fontsize=10)
            ax.grid(alpha=0.3)
            if row == 0 and col == 0:
                ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path)
