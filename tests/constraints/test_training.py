"""Training: hazard-frame round trip, left-hand mirroring, envelopes follow the demonstrations."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import (
    EnvelopeGenerator,
    GeneratorSettings,
    TrainingSettings,
    train_models,
    train_scenario_model,
)
from preempt_base import InvalidInputError
from scenarios import Hazard, from_hazard_frame, to_hazard_frame


@settings(max_examples=50, deadline=None)
@given(s=st.floats(-1e3, 1e3), d=st.floats(-10, 10), hs=st.floats(-1e3, 1e3), hd=st.floats(-5, 5))
def test_hazard_frame_round_trip_is_exact(s, d, hs, hd):
    hazard = Hazard(s_m=hs, d_m=hd)
    x, y = to_hazard_frame(s, d, hazard)
    s_back, d_back = from_hazard_frame(x, y, hazard)
    # Exact up to the rounding of one subtraction and one addition.
    assert s_back == pytest.approx(s, abs=4 * np.spacing(max(abs(s), abs(hs), 1.0)))
    assert d_back == pytest.approx(d, abs=4 * np.spacing(max(abs(d), abs(hd), 1.0)))


def test_one_model_per_scenario(trained, study_runs):
    assert trained.names == tuple(sorted({r.scenario for r in study_runs}))
    for model in trained:
        assert model.n_demonstrations == sum(r.scenario == model.name for r in study_runs)


def test_left_side_demonstrations_train_the_mirrored_model(study_runs):
    right = [r for r in study_runs if r.scenario == "van-near-uni"]
    left = []
    for run in right:
        hazard = dataclasses.replace(run.hazard, d_m=-run.hazard.d_m, side="left")
        left.append(dataclasses.replace(run, hazard=hazard, d_m=-run.d_m))
    a, b = train_scenario_model("x", right), train_scenario_model("x", left)
    np.testing.assert_allclose(a.lateral_mean_m, b.lateral_mean_m, atol=1e-9)
    np.testing.assert_allclose(a.speed_mean_mps, b.speed_mean_mps, atol=1e-9)
    assert a.hazard_intrusion_m == pytest.approx(b.hazard_intrusion_m)


@pytest.mark.parametrize("scenario", ["van-near-uni", "truck-far-bi"])
def test_envelope_mean_follows_mean_demonstration_within_one_sigma(trained, study_runs, scenario):
    runs = [r for r in study_runs if r.scenario == scenario]
    model = trained[scenario]
    hazard = runs[0].hazard
    generator = EnvelopeGenerator(
        trained,
        GeneratorSettings(grid_points=121, start_blend_time_s=0.0, min_start_blend_m=0.0, min_horizon_m=80.0),
    )
    ego_s = hazard.s_m - model.d_thresh_m
    envelope = generator.generate(ego_s, 0.0, 0.0, 10.0, [hazard], model.road_type)
    active = np.isfinite(envelope.lateral_lower_m)
    assert active.sum() > 50
    s = envelope.s_m[active]
    half = model.demo_half_width_m
    centre_lo, centre_hi = envelope.lateral_lower_m[active] + half, envelope.lateral_upper_m[active] - half
    mean_d, sigma_d = 0.5 * (centre_lo + centre_hi), 0.5 * (centre_hi - centre_lo)
    mean_v = 0.5 * (envelope.speed_lower_mps[active] + envelope.speed_upper_mps[active])
    sigma_v = 0.5 * (envelope.speed_upper_mps[active] - envelope.speed_lower_mps[active])
    demo_d = np.mean([np.interp(s, r.s_m, r.d_m) for r in runs], axis=0)
    demo_v = np.mean([np.interp(s, r.s_m, r.speed_mps) for r in runs], axis=0)
    assert np.all(np.abs(mean_d - demo_d) <= sigma_d)
    assert np.all(np.abs(mean_v - demo_v) <= sigma_v)


def test_behaviour_starts_near_the_demonstrated_onset(trained):
    # The synthetic drivers start moving 35 m (van, one-way) and 15 m (truck, two-way) before the
    # hazard (sd 3 m across drivers), with a 15 m ramp; D_thresh is the drivers' own onset.
    assert 32.0 < trained["van-near-uni"].d_thresh_m < 39.0
    assert 12.0 < trained["truck-far-bi"].d_thresh_m < 18.0


def test_training_needs_good_demonstrations(study_runs):
    bad = [dataclasses.replace(r, good=False) for r in study_runs]
    with pytest.raises(InvalidInputError, match="no good demonstrations"):
        train_models(bad)


def test_training_rejects_a_scenario_with_mixed_road_types(study_runs):
    runs = [r for r in study_runs if r.scenario == "van-near-uni"]
    mixed = [*runs[:3], *(dataclasses.replace(r, road_type="bi") for r in runs[3:])]
    with pytest.raises(InvalidInputError, match="mixes road types"):
        train_scenario_model("van-near-uni", mixed)


def test_training_settings_are_validated():
    with pytest.raises(InvalidInputError, match="window_start_m"):
        TrainingSettings(window_start_m=10.0)


def test_a_short_recording_does_not_shorten_the_model(study_runs):
    runs = [r for r in study_runs if r.scenario == "van-near-uni"]
    full = train_scenario_model("van-near-uni", runs)
    first = runs[0]
    late = first.s_m >= first.hazard.s_m - 20.0
    short = dataclasses.replace(
        first, s_m=first.s_m[late], d_m=first.d_m[late], speed_mps=first.speed_mps[late]
    )
    trained = train_scenario_model("van-near-uni", [short, *runs[1:]])
    assert trained.y_range_m[0] == pytest.approx(full.y_range_m[0], abs=1.0)
    assert trained.n_demonstrations == len(runs) - 1


def test_along_road_spread_is_folded_in_to_first_order():
    from constraints.training import _at_fixed_distance

    y = np.linspace(-50.0, 30.0, 6)
    mean = np.column_stack([y, 0.1 * y + 2.0, 10.0 - 0.05 * y])
    std = np.column_stack([np.full(6, 2.0), np.full(6, 0.3), np.full(6, 0.4)])
    lateral, speed = _at_fixed_distance(mean, std)
    np.testing.assert_allclose(lateral, np.hypot(0.3, 0.1 * 2.0))
    np.testing.assert_allclose(speed, np.hypot(0.4, 0.05 * 2.0))
    still = std.copy()
    still[:, 0] = 0.0
    np.testing.assert_allclose(_at_fixed_distance(mean, still)[0], 0.3)


def test_plain_spread_option_keeps_the_clustered_std(study_runs):
    runs = [r for r in study_runs if r.scenario == "van-near-uni"]
    folded = train_scenario_model("m", runs)
    plain = train_scenario_model("m", runs, TrainingSettings(spread_along_road=False))
    np.testing.assert_allclose(folded.lateral_mean_m, plain.lateral_mean_m)
    assert np.all(folded.lateral_std_m >= plain.lateral_std_m - 1e-12)
    assert np.any(folded.lateral_std_m > plain.lateral_std_m + 1e-3)
