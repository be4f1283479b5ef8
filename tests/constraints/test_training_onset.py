"""Fidelity: a trained model switches on where the demonstrations it was trained on start."""

from __future__ import annotations

import numpy as np
import pytest

from constraints import TrainingSettings, train_models
from scenarios import to_hazard_frame
from study import AnalysisSettings, estimate_onset_distance_m


def _drivers_onset_m(runs) -> float:
    """The analysis' D_thresh of the runs (mean of the per-run hinge estimates)."""
    onsets = []
    for r in runs:
        x, y = to_hazard_frame(r.s_m, r.d_m, r.hazard)
        x = np.asarray(x) * (1.0 if r.hazard.side == "right" else -1.0)
        y = np.asarray(y)
        base = (y >= -85.0) & (y <= -60.0)
        onsets.append(estimate_onset_distance_m(y, x - np.median(x[base]), AnalysisSettings()))
    return float(np.nanmean(onsets))


@pytest.mark.parametrize("scenario", ["van-near-uni", "truck-far-bi"])
def test_model_onset_matches_the_drivers_d_thresh_within_2_m(trained, study_runs, scenario):
    runs = [r for r in study_runs if r.scenario == scenario]
    assert trained[scenario].d_thresh_m == pytest.approx(_drivers_onset_m(runs), abs=2.0)


def test_the_mean_curve_threshold_switches_on_later(study_runs):
    """The old estimate (the mean curve's 0.15 m departure) is what the issue measured as late."""
    late = train_models(study_runs, TrainingSettings(onset_from_demonstrations=False))
    runs = [r for r in study_runs if r.scenario == "van-near-uni"]
    assert late["van-near-uni"].d_thresh_m < _drivers_onset_m(runs) - 2.0
