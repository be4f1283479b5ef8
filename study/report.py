"""The study report: Table 1 (Markdown and CSV) beside the paper's values, the tests, and plots."""

from __future__ import annotations

import csv
import functools
import math
import os
from pathlib import Path

from preempt_base import InvalidInputError
from preempt_base.atomic import atomic_directory, atomic_save
from scenarios.spec import STUDY_SCENARIO_NAMES
from study.analysis import StudyAnalysis, paper_table1

__all__ = ["plot_profiles", "write_report"]

_PLOT_EXTRA = 'pip install "preemptive-planner[plot]"'


def _num(value: float, digits: int = 2) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _p(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.2g}"


def _paper_d(row: dict) -> str:
    return f"> {row['d_thresh_m']:g}" if row["d_thresh_lower_bound"] else f"{row['d_thresh_m']:g}"


def write_report(
    analysis: StudyAnalysis,
    out_dir: str | os.PathLike,
    *,
    source_note: str,
    dataset: str = "",
    plots: bool = True,
) -> dict[str, Path]:
    """Write the paper's analysis report; returns name -> path.

    The files are ``table1.md``, ``table1.csv``, ``tests.csv``, ``tests_per_user.csv`` and, with
    ``plots``, ``trajectories.png`` and ``speed.png``.

    ``source_note`` is printed at the top of the Markdown report (what the data are).

    The report is built in a temporary sibling folder and moved into place when complete
    (:func:`preempt_base.atomic.atomic_directory`): a failure (disk full, a plot error) leaves no
    partial report, and a new folder never appears without ``table1.md``.

    Parameters
    ----------
    analysis
        The analysis to report.
    out_dir
        Folder of the report.
    source_note
        Where the data came from, printed at the top (simulated drivers or recorded people).
    dataset
        Name of the dataset, printed in the report.
    plots
        Also write the PNG plots (needs matplotlib).
    """
    final = Path(out_dir)
    with atomic_directory(final) as out:
        written = _write_report(analysis, out, source_note=source_note, dataset=dataset, plots=plots)
    return {name: final / path.name for name, path in written.items()}


def _write_report(analysis: StudyAnalysis, out: Path, *, source_note: str, dataset: str, plots: bool
                  ) -> dict[str, Path]:
    paper = {(r["traffic"], r["independent_variable"]): r for r in paper_table1()}
    written: dict[str, Path] = {}

    with open(out / "table1.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "traffic",
                "independent_variable",
                "d_thresh_m",
                "paper_d_thresh_m",
                "paper_d_thresh_is_lower_bound",
                "d_thresh_relative_difference",
                "max_curvature_point_m",
                "paper_max_curvature_point_m",
                "n_runs",
                "n_runs_without_evasion",
            ]
        )
        for g in analysis.groups:
            ref = paper[(g.traffic, g.independent_variable)]
            rel = (g.d_thresh_m - ref["d_thresh_m"]) / ref["d_thresh_m"]
            w.writerow(
                [
                    g.traffic,
                    g.independent_variable,
                    f"{g.d_thresh_m:.3f}",
                    ref["d_thresh_m"],
                    int(ref["d_thresh_lower_bound"]),
                    f"{rel:.4f}",
                    f"{g.max_curvature_point_m:.3f}",
                    ref["max_curvature_point_m"],
                    g.n_runs,
                    g.n_without_evasion,
                ]
            )
    written["table1.csv"] = out / "table1.csv"

    with open(out / "tests.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "traffic",
                "factor",
                "dependent_variable",
                "ttest_rel_p",
                "wilcoxon_p",
                "mean_difference",
                "n_users",
                "users_p_below_alpha_ttest",
                "users_p_below_alpha_wilcoxon",
            ]
        )
        for t in analysis.tests:
            w.writerow(
                [
                    t.traffic,
                    t.factor,
                    t.dependent_variable,
                    f"{t.ttest_p:.3e}",
                    f"{t.wilcoxon_p:.3e}",
                    f"{t.mean_difference:.4f}",
                    t.n_users,
                    t.users_significant_ttest,
                    t.users_significant_wilcoxon,
                ]
            )
    written["tests.csv"] = out / "tests.csv"

    with open(out / "tests_per_user.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            ["traffic", "factor", "dependent_variable", "driver_id", "ttest_rel_p", "wilcoxon_p", "n_bins"]
        )
        for t in analysis.tests:
            for driver, (tp, wp, n) in sorted(t.per_user.items()):
                w.writerow([t.traffic, t.factor, t.dependent_variable, driver, f"{tp:.3e}", f"{wp:.3e}", n])
    written["tests_per_user.csv"] = out / "tests_per_user.csv"

    s = analysis.settings
    lines = [
        "# Hazard study: Table 1 and significance tests",
        "",
        f"**Data:** {source_note}",
        "",
        f"Dataset: `{dataset}`. Runs: {analysis.n_runs}, of which {analysis.n_good} without collision were "
        f"analysed. Drivers: {analysis.n_drivers}; {analysis.drivers_hitting_pedestrian} of them hit the "
        "emerging pedestrian at least once (paper: all but one of 24).",
        "",
        "## Table 1: D_thresh and point of maximum curvature",
        "",
        "Distances in metres in the hazard-centric frame (negative = before the hazard's centre).",
        "",
        "| Traffic | Independent variable | D_thresh [m] | Paper D_thresh [m] | Max. curvature at [m] "
        "| Paper max. curvature at [m] | Runs |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for g in analysis.groups:
        ref = paper[(g.traffic, g.independent_variable)]
        lines.append(
            f"| {g.traffic.capitalize()} | {g.independent_variable.capitalize()} | {_num(g.d_thresh_m)} "
            f"| {_paper_d(ref)} | {_num(g.max_curvature_point_m)} | {ref['max_curvature_point_m']:g} "
            f"| {g.n_runs} |"
        )
    lines += [
        "",
        "D_thresh over all runs of a traffic condition (start of the analysed window): "
        + ", ".join(f"{k} {_num(v)} m" for k, v in analysis.d_thresh_by_traffic_m.items())
        + ".",
        "",
        "## Effect of hazard size and closeness",
        "",
        f"Paired t-test (`scipy.stats.ttest_rel`) and Wilcoxon signed-rank test (`scipy.stats.wilcoxon`) "
        f"on {s.bin_m:g} m bins after D_thresh (up to y = {s.window_end_m:g} m), within each traffic "
        "condition. Population p: across users' median paired differences; users: how many users' own tests "
        f"give p < {s.significance:g}.",
        "",
        "| Traffic | Factor | Dependent variable | t-test p | Wilcoxon p | Mean difference | Users (t-test) "
        "| Users (Wilcoxon) |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    labels = {"size": "large - small", "closeness": "far - near"}
    for t in analysis.tests:
        unit = "sub-lanes" if t.dependent_variable == "sub_lane" else "m/s"
        lines.append(
            f"| {t.traffic.capitalize()} | {t.factor} ({labels[t.factor]}) | {t.dependent_variable} "
            f"| {_p(t.ttest_p)} | {_p(t.wilcoxon_p)} | {_num(t.mean_difference, 3)} {unit} "
            f"| {t.users_significant_ttest}/{t.n_users} | {t.users_significant_wilcoxon}/{t.n_users} |"
        )
    lines += [
        "",
        "## Method",
        "",
        "Non-collision runs only; hazard-centric frame (ROS convention, +y forward, +x left); speed and "
        "sub-lane (0.2 m strips from the right road edge) averaged per 0.5 m bin; only data after D_thresh. "
        "D_thresh: per run, a hinge a*max(0, y - y0)^2 fitted to the rise of the lateral deviation (up to "
        f"{s.onset_fraction:g} of its peak), averaged per group. Maximum curvature: cubic smoothing "
        "spline of the group's mean lateral profile. See `study.analysis` for the details.",
        "",
    ]
    if plots:
        written.update(plot_profiles(analysis, out, source_note))
        lines += ["## Plots", "", "![Lateral position](trajectories.png)", "", "![Speed](speed.png)", ""]
    (out / "table1.md").write_text("\n".join(lines), encoding="utf-8")
    written["table1.md"] = out / "table1.md"
    return written


def plot_profiles(analysis: StudyAnalysis, out_dir: str | os.PathLike, title: str = "") -> dict[str, Path]:
    """PNG plots of the mean and spread.

    (+/- 1 sd) of lateral position and speed per scenario of the good runs; ``title`` goes above them (say
    what the data are).

    Parameters
    ----------
    analysis
        The analysis to plot.
    out_dir
        Folder the PNG files are written to.
    title
        Prefix of the figures' titles.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.patches import Rectangle
    except ImportError:  # pragma: no cover - depends on the installation
        raise InvalidInputError(f"plots need matplotlib: {_PLOT_EXTRA}") from None
    out = Path(out_dir)
    names = [n for n in STUDY_SCENARIO_NAMES if n in analysis.profiles]
    names += sorted(n for n in analysis.profiles if n not in names)
    written = {}
    for key, ylabel, fname in (
        ("x", "lateral position x (left of hazard centre) [m]", "trajectories.png"),
        ("speed", "speed [m/s]", "speed.png"),
    ):
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), sharey=True)
        for ax, traffic in zip(axes, ("uni", "bi"), strict=True):
            for name in names:
                if not name.endswith(traffic):
                    continue
                prof = analysis.profiles[name]
                mean, sd = prof[f"{key}_mean"], prof[f"{key}_sd"]
                (line,) = ax.plot(prof["y_m"], mean, label=f"{name} (n={prof['n']})")
                ax.fill_between(prof["y_m"], mean - sd, mean + sd, color=line.get_color(), alpha=0.15)
                if key == "x":
                    length, width = prof["hazard_length_m"], prof["hazard_width_m"]
                    ax.add_patch(
                        Rectangle(
                            (-0.5 * length, -0.5 * width),
                            length,
                            width,
                            fill=False,
                            ec=line.get_color(),
                            ls="--",
                            lw=0.8,
                        )
                    )
            d = analysis.d_thresh_by_traffic_m.get(traffic, math.nan)
            if math.isfinite(d):
                ax.axvline(-d, color="k", ls=":", lw=1.0, label=f"D_thresh = {d:.1f} m")
            ax.set_title(
                {"uni": "one-way road (no traffic)", "bi": "two-way road (opposing traffic)"}[traffic]
            )
            ax.set_xlabel("y: distance along the road from the hazard centre [m]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        axes[0].set_ylabel(ylabel)
        fig.suptitle(f"{title} Mean and +/- 1 sd of the good runs.".strip(), fontsize=10)
        fig.tight_layout()
        try:
            atomic_save(out / fname, functools.partial(fig.savefig, dpi=110))
        finally:
            plt.close(fig)
        written[fname] = out / fname
    return written
