"""Leave-one-driver-out evaluation, the per-bin baseline and the timing table."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import BinnedEnvelopeModel, format_evaluation, leave_one_driver_out
from benchmarks.envelope_timing import benchmark_hazards, format_envelope_timing, time_envelope_pipeline
from preempt_base import InvalidInputError


def test_baseline_reproduces_per_bin_statistics(study_runs):
    runs = [r for r in study_runs if r.scenario == "van-near-uni"]
    baseline = BinnedEnvelopeModel.fit(runs, min_lateral_std_m=0.0, min_speed_std_mps=0.0)
    centre = -20.25  # the bin [-20.5, -20.0)
    per_run = []
    for run in runs:
        y = run.s_m - run.hazard.s_m
        inside = (y >= -20.5) & (y < -20.0)
        if inside.any():  # at 10 m/s and 10 Hz not every run has a sample in a 0.5 m bin
            per_run.append(np.mean(run.d_m[inside] - run.hazard.d_m))
    assert len(per_run) >= 2
    mean, std, _, _ = baseline.evaluate("van-near-uni", np.array([centre]))
    assert mean[0] == pytest.approx(np.mean(per_run))
    assert std[0] == pytest.approx(np.std(per_run, ddof=1))


def test_leave_one_driver_out_scores_both_models(study_runs):
    result = leave_one_driver_out(study_runs, max_folds=3)
    assert result.n_folds == 3
    assert [s.model for s in result.scores] == ["key-frame model", "key-frame, plain", "per-bin baseline"]
    for score in result.scores:
        assert score.n_trajectories == 3 * 4  # 2 scenarios x 2 runs per held-out driver
        assert 0.3 < score.lateral_inside <= 1.0
        assert score.both_inside <= min(score.lateral_inside, score.speed_inside)
    assert "key-frame model" in format_evaluation(result)


def test_wider_band_contains_more(study_runs):
    narrow = leave_one_driver_out(study_runs, k_sigma=0.5, max_folds=2, compare_plain_spread=False).scores[0]
    wide = leave_one_driver_out(study_runs, k_sigma=2.0, max_folds=2, compare_plain_spread=False).scores[0]
    assert wide.both_inside > narrow.both_inside


def test_evaluation_needs_two_drivers(study_runs):
    one = [r for r in study_runs if r.driver_id == "d00"]
    with pytest.raises(InvalidInputError, match="at least 2 drivers"):
        leave_one_driver_out(one)


def test_timing_table_reports_targets(trained, study_runs):
    timing = time_envelope_pipeline(study_runs, hazard_counts=(1, 3), calls=50)
    assert timing.training_s is not None and timing.training_s > 0
    assert set(timing.generate_median_ms) == {1, 3}
    text = format_envelope_timing(timing)
    assert "target" in text and "training on" in text
    assert len(benchmark_hazards(4)) == 4
