"""The analysis procedure on synthetic data with known answers, and the report."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from preempt_base import InvalidInputError
from scenarios import Hazard
from study import (
    AnalysisSettings,
    Run,
    analyze_demonstrations,
    bin_run,
    estimate_onset_distance_m,
    max_curvature_point_m,
    paper_table1,
    write_report,
)


@settings(max_examples=30, deadline=None)
@given(onset=st.floats(8.0, 60.0), amplitude=st.floats(0.4, 2.5), length=st.floats(8.0, 30.0))
def test_onset_estimator_recovers_a_known_quadratic_start(onset, amplitude, length):
    assume(length < onset)  # the evasion is complete before the hazard, as in the study
    y = np.arange(-90.0, 20.0, 1.0) + 0.37  # 10 Hz at 10 m/s, off-grid
    u = np.clip((y + onset) / length, 0.0, 1.0)
    deviation = amplitude * np.where(u < 0.5, 2 * u**2, 1 - 2 * (1 - u) ** 2)
    assert estimate_onset_distance_m(y, deviation) == pytest.approx(onset, abs=0.6)


def test_onset_estimator_ignores_runs_without_evasion():
    y = np.arange(-90.0, 20.0, 1.0)
    assert math.isnan(estimate_onset_distance_m(y, 0.05 * np.sin(y)))


@settings(max_examples=40, deadline=None)
@given(
    centre=st.floats(-25.0, -3.0),
    width=st.floats(2.5, 4.5),
    amplitude=st.floats(1.5, 2.5),
    phase=st.floats(0.0, 0.5),
)
def test_max_curvature_of_a_gaussian_bump_is_at_its_top(centre, width, amplitude, phase):
    # x = A exp(-(y - c)^2 / (2 w^2)) has x' = 0 and the largest |x''| at y = c, so its
    # curvature peaks exactly at the centre: a closed-form answer, placed anywhere off the bins.
    # The quintic spline's adaptive knots leave up to about 0.8 m (a cubic's: up to 3 m).
    y = np.arange(-60.0, 30.0, 0.5) + phase
    x = amplitude * np.exp(-((y - centre) ** 2) / (2 * width**2))
    assert max_curvature_point_m(y, x, (-40.0, 0.0)) == pytest.approx(centre, abs=1.0)


def _run(run_id, driver, scenario, y, x, speed, kind="van", closeness="near", road="uni", good=True):
    hazard = Hazard(100.0, -2.5, 5.2 if kind == "van" else 9.0, 2.0, kind, closeness)
    n = len(y)
    return Run(
        run_id,
        driver,
        scenario,
        road,
        good,
        None if good else "pedestrian",
        not good,
        hazard,
        (100.0, -2.5),
        -1.75,
        1.75,
        np.arange(n) * 0.1,
        y + 100.0,
        x - 2.5,
        np.zeros(n),
        speed,
        y + 100.0,
        x - 2.5,
    )


def test_binning_averages_every_half_metre():
    y = np.array([-10.0, -9.9, -9.6, -9.2, -8.7])
    run = _run(
        0, 0, "van-near-uni", y, np.array([2.5, 2.5, 2.7, 2.9, 3.1]), np.array([10.0, 12.0, 9.0, 8.0, 7.0])
    )
    bins = bin_run(run, AnalysisSettings(), y_range_m=(-10.0, -8.5))
    np.testing.assert_allclose(bins["y_m"], [-9.75, -9.25, -8.75])
    # Bins [-10, -9.5), [-9.5, -9), [-9, -8.5): samples (-10, -9.9, -9.6), (-9.2,), (-8.7,).
    np.testing.assert_allclose(bins["speed"], [31.0 / 3.0, 8.0, 7.0])
    # Sub-lane of d = x - 2.5 from the right edge (-1.75 m) in 0.2 m strips: 8, 8, 9 | 10 | 11.
    np.testing.assert_allclose(bins["sub_lane"], [25.0 / 3.0, 10.0, 11.0])


def _synthetic_dataset(rng, n_users=8, effect=0.6):
    """Users whose lateral offset and speed differ between levels by known amounts."""
    runs = []
    y = np.arange(-90.0, 25.0, 1.0)
    for user in range(n_users):
        for kind in ("van", "truck"):
            for closeness in ("near", "far"):
                for road in ("uni", "bi"):
                    onset = 37.0 if road == "uni" else 15.0
                    amp = 1.0 + effect * (kind == "truck") + 0.3 * (closeness == "near") + rng.normal(0, 0.05)
                    u = np.clip((y + onset) / 25.0, 0, 1)
                    x = (
                        2.5
                        + amp * np.where(u < 0.5, 2 * u**2, 1 - 2 * (1 - u) ** 2)
                        + rng.normal(0, 0.02, len(y))
                    )
                    speed = 10.0 - (0.5 * (kind == "truck") + 0.3 * (closeness == "near")) * u
                    runs.append(
                        _run(
                            len(runs), user, f"{kind}-{closeness}-{road}", y, x, speed, kind, closeness, road
                        )
                    )
    return runs


def test_analysis_finds_known_effects_and_onsets():
    runs = _synthetic_dataset(np.random.default_rng(0))
    result = analyze_demonstrations(runs)
    d = {(g.traffic, g.independent_variable): g.d_thresh_m for g in result.groups}
    for (traffic, _iv), value in d.items():
        assert value == pytest.approx(37.0 if traffic == "uni" else 15.0, abs=1.0)
    for test in result.tests:
        assert test.ttest_p < 1e-3 and test.wilcoxon_p < 0.05, test
        assert test.users_significant_ttest == test.n_users == 8
    size_sub = next(
        t for t in result.tests if (t.traffic, t.factor, t.dependent_variable) == ("uni", "size", "sub_lane")
    )
    assert size_sub.mean_difference > 0  # trucks are passed further left


def test_analysis_without_an_effect_is_not_significant():
    runs = _synthetic_dataset(np.random.default_rng(1), effect=0.0)
    result = analyze_demonstrations(runs)
    t = next(
        t for t in result.tests if (t.traffic, t.factor, t.dependent_variable) == ("uni", "size", "sub_lane")
    )
    assert t.ttest_p > 0.01


def test_population_level_p_values_respect_the_sample_size():
    runs = _synthetic_dataset(np.random.default_rng(2))
    result = analyze_demonstrations(runs)
    t = next(
        t
        for t in result.tests
        if (t.traffic, t.factor, t.dependent_variable) == ("bi", "closeness", "sub_lane")
    )
    per_user = t.per_user
    assert set(per_user) == set(range(8))
    assert all(0.0 <= tp <= 1.0 and 0.0 <= wp <= 1.0 and n > 20 for tp, wp, n in per_user.values())
    # The smallest two-sided Wilcoxon p of 8 pairs is 2 / 2^8 (all of one sign); the
    # population-level p cannot go below it.
    assert 2 / 2**8 - 1e-12 <= t.wilcoxon_p < 0.05


def test_collision_runs_are_left_out():
    runs = _synthetic_dataset(np.random.default_rng(3))
    crashed = [
        _run(
            1000 + i,
            0,
            r.scenario,
            r.s_m - 100.0,
            r.d_m + 2.5 + 5.0,
            r.speed_mps,
            r.hazard.kind,
            r.hazard.closeness,
            r.road_type,
            good=False,
        )
        for i, r in enumerate(runs[:8])
    ]
    a, b = analyze_demonstrations(runs), analyze_demonstrations(runs + crashed)
    assert [g.d_thresh_m for g in a.groups] == [g.d_thresh_m for g in b.groups]
    assert b.n_good == a.n_good and b.n_runs == a.n_runs + 8


def test_report_files(tmp_path):
    result = analyze_demonstrations(_synthetic_dataset(np.random.default_rng(4)))
    written = write_report(result, tmp_path, source_note="Synthetic test data.")
    assert set(written) == {
        "table1.md",
        "table1.csv",
        "tests.csv",
        "tests_per_user.csv",
        "trajectories.png",
        "speed.png",
    }
    md = (tmp_path / "table1.md").read_text()
    assert "Synthetic test data." in md and "Paper D_thresh" in md and "> 40" in md
    rows = (tmp_path / "table1.csv").read_text().splitlines()
    assert len(rows) == 9 and "paper_d_thresh_m" in rows[0]
    assert (tmp_path / "trajectories.png").read_bytes()[:4] == b"\x89PNG"


def test_paper_table_is_shipped_with_the_package():
    rows = paper_table1()
    assert len(rows) == 8
    uni_small = next(r for r in rows if (r["traffic"], r["independent_variable"]) == ("uni", "small"))
    assert uni_small["d_thresh_m"] == 36.5 and uni_small["max_curvature_point_m"] == -5.56


def test_bad_analysis_inputs_raise():
    with pytest.raises(InvalidInputError, match="no runs"):
        analyze_demonstrations([])
    with pytest.raises(InvalidInputError, match="bin_m"):
        AnalysisSettings(bin_m=0.0)
    with pytest.raises(InvalidInputError, match="baseline_window_m"):
        AnalysisSettings(baseline_window_m=(-50.0, -60.0))
