"""Figure quality items of the robustness issue: the map fits the road, hazards and pedestrians are
in the legend, the GIF has axes with units and no mostly-blank frame, the envelope figure has no
twin axes, and titles state the actual settings."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from benchmarks.closed_loop import ClosedLoopSettings, run_episode
from benchmarks.plots import animate_episode, benchmark_plots, plot_episode
from benchmarks.policies import make_policy
from benchmarks.solver_timing import SolverTimingRow, write_solver_timing_plot
from constraints import default_models, plot_envelope_figure
from scenarios import study_scenario

SPEC = study_scenario("van-near-uni")


@pytest.fixture(scope="module")
def log():
    return run_episode(SPEC, make_policy("lane-keeping"), 3, ClosedLoopSettings())


@pytest.fixture
def saved(monkeypatch):
    """Every figure saved during the test, inspected before it is closed."""
    figures: list[Figure] = []
    original = Figure.savefig

    def spy(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)
    monkeypatch.setattr(Figure, "savefig", spy)
    return figures


def test_the_map_fits_the_road_and_names_hazards_and_pedestrians(log, tmp_path, saved):
    plot_episode(log, SPEC, tmp_path / "episode.png")
    ax_map = saved[0].axes[0]
    road = SPEC.road
    y_lo, y_hi = ax_map.get_ylim()
    # Straight road along x: y is the lateral offset. The axes end within 2 m of what is drawn
    # (the road's edges, the hazard on the curb, the pedestrian), not 20 m away as before.
    corners = [np.asarray(h.footprint(road).exterior.coords)[:, 1] for h in SPEC.hazards]
    lowest = min(road.right_edge_d_m, *(c.min() for c in corners))
    highest = max(road.left_edge_d_m, *(c.max() for c in corners))
    assert lowest - 2.0 <= y_lo < lowest and highest < y_hi <= highest + 2.0
    labels = ax_map.get_legend_handles_labels()[1]
    assert {"parked hazard", "pedestrian start", "road edge"} <= set(labels)


def test_the_gif_has_axes_with_units_and_no_mostly_blank_frame(log, tmp_path, saved, monkeypatch):
    from matplotlib.animation import FuncAnimation
    from PIL import Image

    seen = {}
    original = FuncAnimation.save

    def spy(self, *args, **kwargs):
        ax = self._fig.axes[0]
        seen.update(x=ax.get_xlabel(), y=ax.get_ylabel(), legend=ax.get_legend_handles_labels()[1])
        return original(self, *args, **kwargs)
    monkeypatch.setattr(FuncAnimation, "save", spy)
    path = animate_episode(log, SPEC, tmp_path / "episode.gif", every=10)
    assert seen["x"] == "x [m]" and seen["y"] == "y [m]"
    assert {"parked hazard", "pedestrian", "ego (lane-keeping)"} <= set(seen["legend"])
    with Image.open(path) as gif:
        assert gif.n_frames > 3
        for index in range(gif.n_frames):
            gif.seek(index)
            pixels = np.asarray(gif.convert("L"))
            blank_rows = np.mean(np.all(pixels > 250, axis=1))
            assert blank_rows < 0.35, f"frame {index}: {blank_rows:.0%} of its rows are blank"


@pytest.mark.parametrize("scenario", ["van-near-uni", "three-hazards"])
def test_the_envelope_figure_has_no_twin_axes(tmp_path, saved, scenario):
    from scenarios import resolve_scenario

    plot_envelope_figure(default_models(), resolve_scenario(scenario), tmp_path / "e.png")
    boxes = [tuple(np.round(ax.get_position().bounds, 4)) for ax in saved[0].axes]
    assert len(boxes) == len(set(boxes)), "two axes drawn on top of each other"
    titles = [ax.get_title() for ax in saved[0].axes]
    assert any("5 s horizon at" in t for t in titles)


def test_titles_state_the_run_settings(tmp_path, saved):
    import dataclasses

    values = {f.name: (1 if f.type in ("int",) else 1.0) for f in dataclasses.fields(SolverTimingRow)
              if f.name not in ("variant", "horizon_steps")}
    row = SolverTimingRow(**values, variant="osqp", horizon_steps=25)
    write_solver_timing_plot([row], tmp_path / "s.png", steps=37)
    assert "37-step closed loop" in saved[-1].axes[0].get_title()


def test_benchmark_metrics_title(tmp_path, saved):
    import json

    from benchmarks.closed_loop_benchmark import benchmark_episodes, run_benchmark_episode

    spec = benchmark_episodes(1, ["lane-keeping"])[0]
    record = {**run_benchmark_episode(spec), "key": spec.key, "policy": spec.policy}
    (tmp_path / "r.jsonl").write_text(json.dumps(record) + "\n")
    benchmark_plots(tmp_path / "r.jsonl", None, tmp_path, title="1 episodes per policy, latency 0.3 s")
    assert saved[-1].get_suptitle() == "1 episodes per policy, latency 0.3 s"


def with_speed(log, speed_mps: np.ndarray):
    from dataclasses import replace

    states, bounds = log.ego_states.copy(), log.envelope_bounds.copy()
    states[:, 3] = speed_mps
    bounds[:, 2] = np.nan  # no speed bound drawn: the panel holds only the speed itself
    return replace(log, ego_states=states, envelope_bounds=bounds)


@pytest.mark.parametrize("plot", ["episode", "comparison"])
@pytest.mark.parametrize(("base_mps", "noise_mps"), [(9.5, 1e-7), (9.5, 1e-3), (0.0, 1e-7)])
def test_a_speed_held_within_noise_is_drawn_flat(log, tmp_path, saved, plot, base_mps, noise_mps):
    from benchmarks.plots import SPEED_PANEL_MIN_SPAN_MPS, plot_policy_comparison

    rng = np.random.default_rng(7)
    speed = base_mps + noise_mps * np.abs(rng.standard_normal(log.n_steps))
    noisy = with_speed(log, speed)
    if plot == "episode":
        plot_episode(noisy, SPEC, tmp_path / "episode.png")
    else:
        plot_policy_comparison([noisy], SPEC, tmp_path / "compare.png")
    lo, hi = saved[0].axes[1].get_ylim()
    assert hi - lo == pytest.approx(SPEED_PANEL_MIN_SPAN_MPS)
    assert lo <= speed.min() and speed.max() <= hi
    assert lo >= 0.0  # a speed panel of a car that never reversed does not go below 0
    # The noise takes a sliver of the panel's height, not all of it.
    assert (speed.max() - speed.min()) / (hi - lo) < 0.01


def test_a_varying_speed_keeps_matplotlibs_limits(log, tmp_path, saved):
    import matplotlib.pyplot as plt

    plot_episode(log, SPEC, tmp_path / "episode.png")
    lo, hi = saved[0].axes[1].get_ylim()
    reference = plt.figure().add_subplot()
    reference.plot(log.ego_s_m, log.ego_states[:, 3])
    vmax = log.envelope_bounds[:, 2]
    reference.plot(log.ego_s_m[np.isfinite(vmax)], vmax[np.isfinite(vmax)])
    assert (lo, hi) == pytest.approx(reference.get_ylim())
    plt.close(reference.figure)
