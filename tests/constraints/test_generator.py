"""Envelope generation: validity over random inputs, model selection, several hazards."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from common import InvalidInputError
from constraints import EnvelopeFlag, EnvelopeGenerator, GeneratorSettings, envelope_in_ego_frame
from scenarios import Hazard

RIGHT_EDGE, LEFT_EDGE = -1.75, 5.25

hazard_strategy = st.builds(
    Hazard,
    s_m=st.floats(20.0, 200.0),
    d_m=st.floats(-4.0, 6.0),
    length_m=st.floats(2.0, 15.0),
    width_m=st.floats(1.0, 3.0),
    side=st.sampled_from(["right", "left"]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    ego_s=st.floats(0.0, 200.0),
    ego_d=st.floats(-1.5, 5.0),
    heading=st.floats(-0.5, 0.5),
    speed=st.floats(0.0, 20.0),
    hazards=st.lists(hazard_strategy, min_size=0, max_size=4),
    road_type=st.sampled_from(["uni", "bi"]),
    k=st.floats(0.0, 3.0),
)
def test_envelope_is_never_crossed_and_stays_on_the_road(
    trained, ego_s, ego_d, heading, speed, hazards, road_type, k
):
    generator = EnvelopeGenerator(trained, GeneratorSettings(k_sigma=k))
    envelope = generator.generate(ego_s, ego_d, heading, speed, hazards, road_type)
    assert envelope.is_valid()
    assert np.all(envelope.lateral_lower_m <= envelope.lateral_upper_m)
    assert np.all(envelope.speed_lower_mps <= envelope.speed_upper_mps)
    assert np.all(envelope.speed_lower_mps >= 0.0)
    finite = np.isfinite(envelope.lateral_lower_m)
    assert np.array_equal(finite, np.isfinite(envelope.lateral_upper_m))
    assert np.all(envelope.lateral_lower_m[finite] >= RIGHT_EDGE)
    assert np.all(envelope.lateral_upper_m[finite] <= LEFT_EDGE)
    assert envelope.s_m[0] == ego_s
    assert envelope.s_m[-1] - ego_s == pytest.approx(max(5.0 * speed, 30.0))


def test_spread_grows_with_k(trained):
    hazard = Hazard(s_m=100.0, d_m=-2.55)
    widths = []
    for k in (0.5, 1.0, 2.0):
        env = EnvelopeGenerator(trained, GeneratorSettings(k_sigma=k)).generate(
            70.0, 0.0, 0.0, 10.0, [hazard]
        )
        active = np.isfinite(env.lateral_lower_m)
        widths.append(np.mean(env.lateral_upper_m[active] - env.lateral_lower_m[active]))
    assert widths[0] < widths[1] < widths[2]


def test_body_corridor_is_widened_by_the_demonstration_half_width(trained):
    model = trained["van-near-uni"]
    hazard = Hazard(s_m=100.0, d_m=-2.55)
    env = EnvelopeGenerator(
        trained, GeneratorSettings(k_sigma=0.0, start_blend_time_s=0.0, min_start_blend_m=0.0)
    ).generate(60.0, 0.0, 0.0, 10.0, [hazard])
    active = np.isfinite(env.lateral_lower_m)
    width = env.lateral_upper_m[active] - env.lateral_lower_m[active]
    np.testing.assert_allclose(width, model.demo_vehicle_width_m, atol=1e-9)


def test_envelope_is_unbounded_before_d_thresh(trained):
    model = trained["van-near-uni"]
    hazard = Hazard(s_m=200.0, d_m=-2.55)
    env = EnvelopeGenerator(trained).generate(150.0, 0.0, 0.0, 10.0, [hazard])
    before = env.s_m < hazard.s_m - model.d_thresh_m
    assert before.any() and (~before).any()
    assert np.isinf(env.lateral_lower_m[before]).all() and np.isinf(env.speed_upper_mps[before]).all()
    assert np.isfinite(env.speed_upper_mps[~before]).all()


def test_current_state_is_inside_the_envelope_at_the_ego(trained):
    hazard = Hazard(s_m=100.0, d_m=-2.55)
    env = EnvelopeGenerator(trained).generate(90.0, -0.4, 0.0, 14.0, [hazard])
    half = 0.5 * trained["van-near-uni"].demo_vehicle_width_m
    assert env.lateral_lower_m[0] <= -0.4 - half + 1e-9
    assert env.speed_lower_mps[0] <= 14.0 <= env.speed_upper_mps[0]


@pytest.mark.parametrize(
    ("hazard", "road_type", "expected", "ood"),
    [
        (Hazard(s_m=100.0, d_m=-2.55, length_m=5.2, width_m=2.0), "uni", "van-near-uni", False),
        (Hazard(s_m=100.0, d_m=-3.3, length_m=9.0, width_m=2.5), "bi", "truck-far-bi", False),
        (Hazard(s_m=100.0, d_m=-3.3, length_m=9.0, width_m=2.5), "uni", "van-near-uni", True),
        (Hazard(s_m=100.0, d_m=3.3, length_m=9.0, width_m=2.5, side="left"), "bi", "truck-far-bi", False),
        (Hazard(s_m=100.0, d_m=-2.55, length_m=7.0, width_m=2.0), "uni", "van-near-uni", True),
    ],
)
def test_model_selection_and_out_of_distribution_flag(trained, hazard, road_type, expected, ood):
    generator = EnvelopeGenerator(trained)
    choice = generator.choose_model(hazard, road_type)
    assert choice.model.name == expected
    assert choice.out_of_distribution is ood
    env = generator.generate(80.0, 0.0, 0.0, 10.0, [hazard], road_type)
    assert (EnvelopeFlag.OUT_OF_DISTRIBUTION in env.flags) is ood


def test_left_hazard_mirrors_the_right_one(trained):
    generator = EnvelopeGenerator(
        trained, GeneratorSettings(start_blend_time_s=0.0, min_start_blend_m=0.0, lane_width_m=3.5, n_lanes=3)
    )
    right = generator.generate(70.0, 0.0, 0.0, 10.0, [Hazard(s_m=100.0, d_m=-2.55)])
    left = generator.generate(70.0, 0.0, 0.0, 10.0, [Hazard(s_m=100.0, d_m=2.55, side="left")])
    active = np.isfinite(right.lateral_lower_m)
    np.testing.assert_allclose(left.lateral_upper_m[active], -right.lateral_lower_m[active], atol=1e-9)
    np.testing.assert_allclose(left.speed_upper_mps, right.speed_upper_mps)


def test_several_hazards_are_joined_and_overlap_is_flagged(trained):
    generator = EnvelopeGenerator(trained, GeneratorSettings(min_horizon_m=120.0, grid_points=241))
    single = generator.generate(40.0, 0.0, 0.0, 10.0, [Hazard(s_m=100.0, d_m=-2.55)])
    apart = [Hazard(s_m=100.0, d_m=-2.55), Hazard(s_m=108.0, d_m=-2.55)]
    joined = generator.generate(40.0, 0.0, 0.0, 10.0, apart)
    assert EnvelopeFlag.OVERLAP_LIMIT not in joined.flags
    # Before the second hazard's influence the joined envelope is the first hazard's.
    early = joined.s_m < 100.0
    np.testing.assert_allclose(joined.lateral_lower_m[early], single.lateral_lower_m[early], atol=0.05)
    # It still restricts past the second hazard's box, where the single one has ended or relaxed.
    assert np.isfinite(joined.lateral_lower_m[joined.s_m > 112.0]).any()
    overlapping = [Hazard(s_m=100.0, d_m=-2.55), Hazard(s_m=101.0, d_m=-2.55)]
    flagged = generator.generate(40.0, 0.0, 0.0, 10.0, overlapping)
    assert EnvelopeFlag.OVERLAP_LIMIT in flagged.flags and flagged.is_valid()


def test_ego_frame_conversion_rotates_by_heading(trained):
    env = EnvelopeGenerator(trained).generate(80.0, 0.5, 0.0, 10.0, [Hazard(s_m=100.0, d_m=-2.55)])
    straight = envelope_in_ego_frame(env, 80.0, 0.5, 0.0)
    finite = np.isfinite(env.lateral_lower_m)
    np.testing.assert_allclose(straight.lower_x_m, env.s_m - 80.0)
    np.testing.assert_allclose(straight.lower_y_m[finite], env.lateral_lower_m[finite] - 0.5)
    turned = envelope_in_ego_frame(env, 80.0, 0.5, 0.1)
    radius = np.hypot(turned.upper_x_m, turned.upper_y_m)
    np.testing.assert_allclose(radius[finite], np.hypot(straight.upper_x_m, straight.upper_y_m)[finite])
    assert np.isnan(turned.lower_y_m[~finite]).all()


def test_bad_inputs_are_rejected(trained):
    generator = EnvelopeGenerator(trained)
    with pytest.raises(InvalidInputError, match="road_type"):
        generator.generate(0.0, 0.0, 0.0, 10.0, [], "gravel")
    with pytest.raises(InvalidInputError, match="ego_speed_mps"):
        generator.generate(0.0, 0.0, 0.0, -1.0, [])
    with pytest.raises(InvalidInputError, match="grid_points"):
        GeneratorSettings(grid_points=1)


@pytest.mark.parametrize(("gap_m", "rule"), [(12.0, "box-end"), (4.0, "centre-average")])
def test_joined_spline_passes_through_each_hazards_keyframes_on_its_side_of_the_hand_over(
    trained, gap_m, rule
):
    from constraints import hand_over

    generator = EnvelopeGenerator(trained)
    hazards = [Hazard(s_m=100.0, d_m=-2.55), Hazard(s_m=100.0 + gap_m, d_m=-2.55)]
    choices = [generator.choose_model(h, "uni") for h in hazards]
    model = choices[0].model
    handed = hand_over(100.0, 5.2, model.active_end_m, 100.0 + gap_m, 5.2, model.d_thresh_m)
    assert handed.rule == rule
    first_keys = 100.0 + model.keyframe_y_m
    second_keys = 100.0 + gap_m + model.keyframe_y_m
    before = first_keys[first_keys < handed.s_m]
    after = second_keys[second_keys >= handed.s_m]
    s = np.concatenate([before, after])
    _, d_mu, _, v_mu, _, _ = generator._combined(s, hazards, choices)
    expected_d = (
        np.concatenate(
            [model.lateral_mean_m[first_keys < handed.s_m], model.lateral_mean_m[second_keys >= handed.s_m]]
        )
        - 2.55
    )
    expected_v = np.concatenate(
        [model.speed_mean_mps[first_keys < handed.s_m], model.speed_mean_mps[second_keys >= handed.s_m]]
    )
    np.testing.assert_allclose(d_mu, expected_d, atol=1e-9)
    np.testing.assert_allclose(v_mu, expected_v, atol=1e-9)
