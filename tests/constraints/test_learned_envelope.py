"""Envelope generation: validity over random inputs, model selection, several hazards."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from constraints import (
    EnvelopeFlag,
    EnvelopeGenerator,
    GeneratorSettings,
    body_reach_m,
    envelope_in_ego_frame,
    relevant_hazards,
)
from preempt_base import InvalidInputError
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


def test_reference_corridor_is_widened_by_the_demonstration_half_width(trained):
    model = trained["van-near-uni"]
    hazard = Hazard(s_m=100.0, d_m=-2.55)
    env = EnvelopeGenerator(
        trained, GeneratorSettings(k_sigma=0.0, start_blend_time_s=0.0, min_start_blend_m=0.0,
                                   body_corridor=False)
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
    profile, _, _ = generator._combined(hazards, choices)
    d_mu, _, v_mu, _ = profile(s)
    expected_d = (
        np.concatenate(
            [model.lateral_mean_m[first_keys < handed.s_m], model.lateral_mean_m[second_keys >= handed.s_m]]
        )
        - 2.55
    )
    expected_v = np.concatenate(
        [model.speed_mean_mps[first_keys < handed.s_m], model.speed_mean_mps[second_keys >= handed.s_m]]
    )
    # Inside the active stretch (from the first D_thresh point; before it the curve is held),
    # to the resolution of the models' own tabulated curves.
    inside = s >= 100.0 - model.d_thresh_m
    np.testing.assert_allclose(d_mu[inside], expected_d[inside], atol=1e-4)
    np.testing.assert_allclose(v_mu[inside], expected_v[inside], atol=1e-4)


# Body corridor, multi-hazard join, narrow corridors, relevance -------------------------------

NO_BLEND = {"start_blend_time_s": 0.0, "min_start_blend_m": 0.0}


def _mean_path_body_points(generator, hazard, road_type, s_from, s_to):
    """Points of the body outline of a car whose rear axle follows the hazard's mean path.

    An independent reference for the body corridor: the rectangle is placed exactly (heading
    from a finite difference of the mean path) at every 5 cm of the path and its outline
    sampled every 5 cm, in road coordinates (s, d) of a straight road.
    """
    choice = generator.choose_model(hazard, road_type)
    st = generator.settings
    model = choice.model
    low, high = -model.d_thresh_m, model.keyframe_y_m[-1]

    def mean(s):
        x_mu, _, _, _ = model.evaluate(np.clip(s - hazard.s_m, low, high))
        return hazard.d_m + choice.sign * (x_mu + choice.lateral_shift_m)

    s_ref = np.arange(s_from, s_to, 0.05)
    slope = (mean(s_ref + 1e-4) - mean(s_ref - 1e-4)) / 2e-4
    psi = np.arctan(slope)
    w = model.demo_half_width_m
    lon = np.concatenate([np.linspace(-st.rear_overhang_m, st.body_front_m, 95),
                          np.full(39, st.body_front_m), np.full(39, -st.rear_overhang_m)])
    lat = np.concatenate([np.full(95, w), np.linspace(-w, w, 39), np.linspace(-w, w, 39)])
    lon, lat = np.concatenate([lon, lon[:95]]), np.concatenate([lat, -lat[:95]])
    sigma = s_ref[:, None] + lon * np.cos(psi)[:, None] - lat * np.sin(psi)[:, None]
    d = mean(s_ref)[:, None] + lon * np.sin(psi)[:, None] + lat * np.cos(psi)[:, None]
    return sigma.ravel(), d.ravel()


@pytest.mark.parametrize(
    ("hazard", "road_type"),
    [
        (Hazard(s_m=100.0, d_m=-2.55), "uni"),
        (Hazard(s_m=100.0, d_m=-3.3, length_m=9.0, width_m=2.5), "bi"),
        (Hazard(s_m=100.0, d_m=2.55, side="left"), "uni"),
    ],
)
def test_body_of_a_car_on_the_mean_path_fits_the_learned_corridor(trained, hazard, road_type):
    generator = EnvelopeGenerator(trained, GeneratorSettings(k_sigma=0.0, lane_width_m=3.5,
                                                             n_lanes=4, **NO_BLEND))
    ego_s = 40.0
    env = generator.generate(ego_s, 0.0, 0.0, 12.0, [hazard], road_type,
                             horizon_m=120.0)
    active = np.isfinite(env.lateral_lower_m)
    s_from, s_to = env.s_m[active][0], env.s_m[active][-1]
    sigma, d = _mean_path_body_points(generator, hazard, road_type, s_from, s_to)
    inside = (sigma >= s_from) & (sigma <= s_to)
    lo, hi, _, _ = env.at(sigma[inside])
    # The road's edges clip the corridor on purpose (-1.75 and 12.25 m here); elsewhere the
    # body of the mean-path car is inside.
    # The generator samples the mean path every path_step_m (0.25 m), which leaves millimetres.
    right = lo > -1.75 + 1e-9
    left = hi < 12.25 - 1e-9
    assert right.mean() + left.mean() > 0.9
    assert (d[inside][right] >= lo[right] - 3e-3).all()
    assert (d[inside][left] <= hi[left] + 3e-3).all()
    old = EnvelopeGenerator(trained, GeneratorSettings(k_sigma=0.0, lane_width_m=3.5, n_lanes=4,
                                                       body_corridor=False, **NO_BLEND))
    before = old.generate(ego_s, 0.0, 0.0, 12.0, [hazard], road_type, horizon_m=120.0)
    lo_old, hi_old, _, _ = before.at(sigma[inside])
    # ... which the old corridor (reference corridor +/- half width) does not hold.
    assert max((lo_old - d[inside])[right].max(initial=0.0),
               (d[inside] - hi_old)[left].max(initial=0.0)) > 0.02


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hazard=hazard_strategy, heading=st.floats(-0.4, 0.4), k=st.floats(0.0, 2.0))
def test_body_corridor_contains_the_reference_corridor_widened_by_the_half_width(
        trained, hazard, heading, k):
    body = EnvelopeGenerator(trained, GeneratorSettings(k_sigma=k, n_lanes=4))
    old = EnvelopeGenerator(trained, GeneratorSettings(k_sigma=k, n_lanes=4, body_corridor=False))
    new_env = body.generate(hazard.s_m - 30.0, 0.0, heading, 10.0, [hazard])
    old_env = old.generate(hazard.s_m - 30.0, 0.0, heading, 10.0, [hazard])
    assert new_env.is_valid()
    np.testing.assert_array_equal(np.isfinite(new_env.lateral_lower_m),
                                  np.isfinite(old_env.lateral_lower_m))
    finite = np.isfinite(old_env.lateral_lower_m)
    assert (new_env.lateral_lower_m[finite] <= old_env.lateral_lower_m[finite] + 1e-9).all()
    assert (new_env.lateral_upper_m[finite] >= old_env.lateral_upper_m[finite] - 1e-9).all()


def test_joined_behaviour_does_not_overshoot_towards_the_hazards():
    """Truck at 100 m, van at 120 m, straight one-way road (the shipped models).

    The natural cubic spline through the joined key-frames gave a lower bound of -0.30 m at
    111 m where the van alone gives -0.02 m; on the van's side of the hand-over the joined
    bound is the van's own, and across the bridge it stays between the two behaviours.
    """
    from constraints import default_models
    from scenarios import ReferencePath, Road

    road = Road(ReferencePath.straight(400.0), n_lanes=2, traffic="uni")
    truck, van = Hazard.parked(road, 100.0, "truck", "near"), Hazard.parked(road, 120.0, "van", "near")
    generator = EnvelopeGenerator(default_models(), GeneratorSettings(body_corridor=False, **NO_BLEND))
    kwargs = {"road": road, "horizon_m": 80.0}
    joined = generator.generate(70.0, 0.0, 0.0, 10.0, [truck, van], "uni", **kwargs)
    alone_van = generator.generate(70.0, 0.0, 0.0, 10.0, [van], "uni", **kwargs)
    alone_truck = generator.generate(70.0, 0.0, 0.0, 10.0, [truck], "uni", **kwargs)
    s = np.arange(108.0, 130.0, 0.25)
    np.testing.assert_allclose(joined.at(s)[0], alone_van.at(s)[0], atol=0.02)
    assert joined.at(111.0)[0][0] >= alone_van.at(111.0)[0][0] - 0.02
    bridge = np.arange(101.0, 108.0, 0.25)
    floor = np.minimum(alone_van.at(bridge)[0], alone_truck.at(bridge)[0])
    assert (joined.at(bridge)[0] >= floor - 0.02).all()


@pytest.mark.parametrize("ego_s", [70.0, 90.0, 98.0])
def test_the_truck_and_van_corridor_holds_beside_the_truck_and_across_the_bridge(ego_s):
    """Issue 30: a near truck (9 m) at 100 m and a near van at 120 m on a one-way street.

    The joined behaviour hands over at the truck's front (104.5 m); its bridge to the van's
    first key-frame swerves back 1 m in 3.3 m, and the body swept along it took the lower bound
    from the truck's own +0.6 m to -1.54 m between 101 and 108 m, 4 cm into the truck's box
    (flank at -1.5 m). Beside the truck the corridor is now the truck's own; on the bridge it
    is never looser than the looser of the two hazards' own envelopes.
    """
    from constraints import default_models
    from scenarios import ReferencePath, Road

    road = Road(ReferencePath.straight(400.0), n_lanes=2, traffic="uni")
    truck, van = Hazard.parked(road, 100.0, "truck", "near"), Hazard.parked(road, 120.0, "van", "near")
    generator = EnvelopeGenerator(default_models())
    kwargs = {"road": road, "horizon_m": 80.0}
    joined = generator.generate(ego_s, 0.0, 0.0, 10.0, [truck, van], "uni", **kwargs)
    alone_truck = generator.generate(ego_s, 0.0, 0.0, 10.0, [truck], "uni", **kwargs)
    alone_van = generator.generate(ego_s, 0.0, 0.0, 10.0, [van], "uni", **kwargs)
    s = joined.s_m
    before, after = np.r_[s[0], s[:-1]], np.r_[s[1:], s[-1]]
    beside_truck = (before <= truck.front_s_m) & (after >= truck.rear_s_m)
    bridge = (before <= van.rear_s_m) & (after >= truck.front_s_m)
    lower = joined.lateral_lower_m
    assert beside_truck.any() and bridge.any()
    assert (lower[beside_truck] >= alone_truck.lateral_lower_m[beside_truck]).all()
    assert (lower[beside_truck] >= truck.d_m + 0.5 * truck.width_m).all()
    floor = np.minimum(alone_truck.lateral_lower_m, alone_van.lateral_lower_m)
    assert (lower[bridge] >= floor[bridge]).all()
    # The figures of the issue: from 101 to 108 m the lower bound stays above -1 m (the van's
    # own envelope there is -0.97 to -0.70 m).
    stretch = np.arange(max(101.0, ego_s + 5.0), 108.0, 0.25)
    assert (joined.at(stretch)[0] > -1.0).all()


def test_corridor_narrower_than_the_car_is_flagged():
    from constraints import default_models
    from scenarios import ReferencePath, Road

    generator = EnvelopeGenerator(default_models())
    one_lane = Road(ReferencePath.straight(300.0), n_lanes=1, traffic="uni")
    two_lanes = Road(ReferencePath.straight(300.0), n_lanes=2, traffic="uni")
    narrow = generator.generate(80.0, 0.0, 0.0, 10.0, [Hazard.parked(one_lane, 100.0, "van", "near")],
                                "uni", road=one_lane)
    assert EnvelopeFlag.NARROWER_THAN_CAR in narrow.flags
    wide = generator.generate(80.0, 0.0, 0.0, 10.0, [Hazard.parked(two_lanes, 100.0, "van", "near")],
                              "uni", road=two_lanes)
    assert EnvelopeFlag.NARROWER_THAN_CAR not in wide.flags


@pytest.mark.parametrize(
    ("d_m", "width_m", "side", "relevant"),
    [
        (-2.55, 2.0, "right", True),    # near, on the curb next to the lane
        (-3.9, 2.0, "right", False),    # its flank 1.2 m beyond the lane edge
        (4.25, 2.0, "left", False),     # at the left curb of a two-lane one-way street
        (2.55, 2.0, "left", True),      # just left of the ego lane
    ],
)
def test_relevance_rule(d_m, width_m, side, relevant):
    from constraints import relevant_hazards

    hazard = Hazard(s_m=100.0, d_m=d_m, width_m=width_m, side=side)
    assert (relevant_hazards([hazard], 3.5, 1.0) == (hazard,)) is relevant


def test_van_at_the_left_curb_does_not_pull_a_direct_generate_or_aggregate(trained):
    from constraints import ConstraintContext, standard_aggregator
    from scenarios import ReferencePath, Road

    road = Road(ReferencePath.straight(300.0), n_lanes=2, traffic="uni")
    van = Hazard(s_m=100.0, d_m=road.left_edge_d_m - 1.0, side="left")
    generator = EnvelopeGenerator(trained)
    env = generator.generate(80.0, 0.0, 0.0, 10.0, [van], "uni", road=road)
    assert np.isinf(env.lateral_lower_m).all() and np.isinf(env.lateral_upper_m).all()
    aggregator = standard_aggregator(generator=generator)
    context = ConstraintContext(80.0, 0.0, 0.0, 10.0, hazards=(van,), road=road)
    empty = ConstraintContext(80.0, 0.0, 0.0, 10.0, road=road)
    with_van, without = aggregator.aggregate(context), aggregator.aggregate(empty)
    s = np.linspace(80.0, 110.0, 31)
    np.testing.assert_array_equal(with_van.at(s)[0], without.at(s)[0])
    np.testing.assert_array_equal(with_van.at(s)[1], without.at(s)[1])


def _same_envelope(a, b) -> None:
    for name in ("s_m", "lateral_lower_m", "lateral_upper_m", "speed_lower_mps", "speed_upper_mps"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.flags == b.flags


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hazards=st.lists(hazard_strategy, min_size=1, max_size=3),
       moved=st.floats(-5.0, 5.0).filter(lambda x: abs(x) > 1e-3),
       ego=st.lists(st.tuples(st.floats(0.0, 200.0), st.floats(-1.0, 1.0), st.floats(-0.3, 0.3),
                              st.floats(0.0, 15.0)), min_size=2, max_size=4))
def test_kept_hazard_plans_never_change_an_envelope(trained, hazards, moved, ego):
    """A generator that keeps plans gives what a fresh one gives, also after a hazard moved."""
    kept = EnvelopeGenerator(trained)
    shifted = [Hazard(s_m=h.s_m + moved, d_m=h.d_m, length_m=h.length_m, width_m=h.width_m,
                      side=h.side) for h in hazards]
    # Tuples as a planner's context hands them (the generator then answers a repeated scene
    # from its last plan), lists as other callers may.
    for scene in (tuple(hazards), tuple(shifted), hazards, tuple(hazards)):
        for s, d, heading, speed in ego:
            _same_envelope(kept.generate(s, d, heading, speed, scene, "uni"),
                           EnvelopeGenerator(trained).generate(s, d, heading, speed, scene, "uni"))


class _MovableHazard:
    """A hazard-like object whose position its owner changes in place."""

    def __init__(self, s_m: float) -> None:
        self.s_m, self.d_m, self.length_m, self.width_m, self.side = s_m, -2.55, 5.2, 2.0, "right"


def test_a_hazard_object_changed_in_place_gets_a_new_plan(trained):
    kept = EnvelopeGenerator(trained)
    hazard = _MovableHazard(60.0)
    scene = (hazard,)
    first = kept.generate(20.0, 0.0, 0.0, 10.0, scene, "uni")
    hazard.s_m = 64.0
    moved = kept.generate(20.0, 0.0, 0.0, 10.0, scene, "uni")
    _same_envelope(moved, EnvelopeGenerator(trained).generate(20.0, 0.0, 0.0, 10.0, scene, "uni"))
    assert not np.array_equal(first.lateral_lower_m, moved.lateral_lower_m)


def _reference_lateral(generator, s, plan):
    """A plan's body corridor at the knots ``s``, knot by knot (unbounded outside its stretch)."""
    st_ = generator.settings
    path, lower, upper = plan.path_s_m, plan.reach_lower_m[:-1], plan.reach_upper_m[:-1]
    lateral = np.array([np.full(s.size, -np.inf), np.full(s.size, np.inf)])
    for i in range(s.size):
        if not plan.start_m <= s[i] <= plan.end_m:
            continue
        before = s[max(i - 1, 0)] - st_.body_front_m
        after = s[min(i + 1, s.size - 1)] + st_.rear_overhang_m
        # The last sample at or before the window, the first at or after it, and all between.
        left, right = np.flatnonzero(path <= before), np.flatnonzero(path >= after)
        j0 = left[-1] if left.size else 0
        j1 = right[0] if right.size else path.size - 1
        lateral[:, i] = lower[j0:j1 + 1].min(), upper[j0:j1 + 1].max()
    return lateral


def _reference_centre(generator, s, plan):
    """A plan's reference-point corridor widened by the half width at the knots ``s``, knot by knot."""
    k, half = generator.settings.k_sigma, plan.half_width_m
    d_mu, d_sd, _, _ = plan.profile(s)
    active = (s >= plan.start_m) & (s <= plan.end_m)
    return np.array([np.where(active, d_mu - k * d_sd - half, -np.inf),
                     np.where(active, d_mu + k * d_sd + half, np.inf)])


def _reference_hold(generator, s, lateral, hazards, road_type, corridor):
    """The hazards' own envelopes (``corridor`` of each one's plan) and boxes held knot by knot."""
    relevant = sorted(relevant_hazards(hazards, generator.settings.lane_width_m), key=lambda h: h.s_m)
    own = [lateral if len(relevant) == 1 else
           corridor(generator, s, generator._plan([h], road_type, generator.settings.lane_width_m))
           for h in relevant]
    out = lateral.copy()
    for i in range(s.size):
        lo, hi = s[max(i - 1, 0)], s[min(i + 1, s.size - 1)]
        for h, (own_lo, own_hi) in zip(relevant, own, strict=True):
            if lo <= h.front_s_m and hi >= h.rear_s_m:
                if h.side == "right":
                    out[0, i] = max(out[0, i], own_lo[i], h.d_m + 0.5 * h.width_m)
                else:
                    out[1, i] = min(out[1, i], own_hi[i], h.d_m - 0.5 * h.width_m)
        for k in range(len(relevant) - 1):
            a, b = relevant[k], relevant[k + 1]
            if a.front_s_m < b.rear_s_m and lo <= b.rear_s_m and hi >= a.front_s_m:
                out[0, i] = max(out[0, i], min(own[k][0][i], own[k + 1][0][i]))
                out[1, i] = min(out[1, i], max(own[k][1][i], own[k + 1][1][i]))
    return out


def _reference_guard(generator, s, plan, hazards, road_type):
    """The held lateral bounds, the knots where they cross and those where the reference-point
    corridors held the same way cross (no room: the car stops)."""
    body = generator.settings.body_corridor
    lateral = _reference_lateral(generator, s, plan) if body else _reference_centre(generator, s, plan)
    out = _reference_hold(generator, s, lateral, hazards, road_type,
                          _reference_lateral if body else _reference_centre)
    centre = _reference_hold(generator, s, _reference_centre(generator, s, plan), hazards, road_type,
                             _reference_centre)
    stopped = centre[0] > centre[1]
    crossed = (out[0] > out[1]) | stopped
    relevant = relevant_hazards(hazards, generator.settings.lane_width_m)
    for i in np.flatnonzero(crossed):
        lo, hi = s[max(i - 1, 0)], s[min(i + 1, s.size - 1)]
        beside = [h for h in relevant if lo <= h.front_s_m and hi >= h.rear_s_m]
        low = max((h.d_m + 0.5 * h.width_m for h in beside if h.side == "right"), default=-np.inf)
        high = min((h.d_m - 0.5 * h.width_m for h in beside if h.side == "left"), default=np.inf)
        out[:, i] = min(max(0.5 * (out[0, i] + out[1, i]), low), high)
    return out, stopped


def _reference_envelope(generator, s0, d0, heading, v0, hazards, road_type):
    """The learned envelope worked out knot by knot over the whole grid, with plain masks."""
    st_ = generator.settings
    s = generator.grid(s0, v0)
    rows = np.array([np.full(s.size, -np.inf), np.full(s.size, np.inf), np.zeros(s.size),
                     np.full(s.size, np.inf)])
    plan = generator._plan(hazards, road_type, st_.lane_width_m)
    if plan is None:
        return s, rows
    active = (s >= plan.start_m) & (s <= plan.end_m)
    lateral, stopped = _reference_guard(generator, s, plan, hazards, road_type)
    v_mu, v_sd = plan.speeds(s)
    full = np.vstack([lateral, np.maximum(v_mu - st_.k_sigma * v_sd, 0.0),
                      np.maximum(v_mu + st_.k_sigma * v_sd, 0.0)])
    full[2:, stopped] = 0.0
    rows = np.where(active, full, rows)
    right_reach, left_reach = body_reach_m(float(np.tan(heading)), st_.body_front_m,
                                           st_.rear_overhang_m, plan.half_width_m)
    ego = np.array([[d0 - right_reach], [d0 + left_reach], [v0], [v0]])
    if not st_.body_corridor:
        ego[:2] = [[d0 - plan.half_width_m], [d0 + plan.half_width_m]]
    sign = np.array([[-1.0], [1.0], [-1.0], [1.0]])
    blend = max(v0 * st_.start_blend_time_s, st_.min_start_blend_m)
    weight = np.clip(1.0 - (s - s0) / blend, 0.0, 1.0)
    rows = rows + (sign * weight) * np.maximum(sign * (ego - rows), 0.0)
    rows[:2] = np.where(active, np.clip(rows[:2], RIGHT_EDGE, LEFT_EDGE), rows[:2])
    return s, rows


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hazards=st.lists(hazard_strategy, min_size=0, max_size=3),
       ego=st.tuples(st.floats(0.0, 200.0), st.floats(-1.0, 1.0), st.floats(-0.4, 0.4),
                     st.floats(0.0, 15.0)),
       road_type=st.sampled_from(["uni", "bi"]))
@example(hazards=[Hazard(s_m=60.0, d_m=-2.55)], ego=(40.0, 0.2, 0.1, 10.0), road_type="uni")
@example(hazards=[Hazard(s_m=20.0, d_m=1.0, length_m=2.0, width_m=1.0, side="right"),
                  Hazard(s_m=20.0, d_m=1.0, length_m=3.0, width_m=1.0, side="left")],
         ego=(0.0, 0.0, 0.0, 0.0), road_type="uni")  # no room beside the two: a stop
@pytest.mark.parametrize("body_corridor", [True, False])
def test_the_envelope_is_the_knot_by_knot_reference(trained, hazards, ego, road_type, body_corridor):
    """Only the restricted knots are worked on; every knot comes out as the plain rule gives it."""
    generator = EnvelopeGenerator(trained, GeneratorSettings(body_corridor=body_corridor))
    envelope = generator.generate(*ego, hazards, road_type)
    s, rows = _reference_envelope(generator, *ego, hazards, road_type)
    np.testing.assert_array_equal(envelope.s_m, s)
    np.testing.assert_array_equal(envelope.stacked_bounds, rows)
    assert envelope.finite == bool(np.isfinite(rows).all())


def test_a_horizon_too_short_for_distinct_knots_is_rejected(trained):
    with pytest.raises(InvalidInputError, match=r"no distinct knots at s = 1000000000000\.0 m"):
        EnvelopeGenerator(trained).generate(1e12, 0.0, 0.0, 5.0, [], "uni", horizon_m=1e-6)


def test_kept_hazard_plans_are_bounded(trained):
    generator = EnvelopeGenerator(trained)
    for i in range(100):
        generator.generate(0.0, 0.0, 0.0, 8.0, [Hazard(s_m=40.0 + 0.5 * i, d_m=-2.55)], "uni")
    assert len(generator._plans) <= 32


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hazards=st.lists(hazard_strategy, min_size=1, max_size=3),
       ego=st.tuples(st.floats(0.0, 200.0), st.floats(-1.0, 1.0), st.floats(-0.3, 0.3),
                     st.floats(0.0, 15.0)),
       road_type=st.sampled_from(["uni", "bi"]))
@example(hazards=[Hazard(s_m=100.0, d_m=-2.55), Hazard(s_m=112.0, d_m=-2.55)],
         ego=(60.0, 0.0, 0.0, 10.0), road_type="uni")  # two joined hazards
# Facing each other at one place: the hand-over swerves from one side to the other, and the body
# swept along that swerve once left room where the reference-point corridors leave none.
@example(hazards=[Hazard(s_m=20.0, d_m=1.0, length_m=2.0, width_m=1.0, side="right"),
                  Hazard(s_m=20.0, d_m=1.0, length_m=3.0, width_m=1.0, side="left")],
         ego=(0.0, 0.0, 0.0, 0.0), road_type="uni")
def test_the_speed_band_is_the_full_profiles_with_or_without_the_body_corridor(
        trained, hazards, ego, road_type):
    """With the body corridor the band comes from the plan's speed half: the same numbers."""
    s, d, heading, speed = ego
    body = EnvelopeGenerator(trained).generate(s, d, heading, speed, hazards, road_type)
    centre = EnvelopeGenerator(trained, GeneratorSettings(body_corridor=False)).generate(
        s, d, heading, speed, hazards, road_type)
    np.testing.assert_array_equal(body.s_m, centre.s_m)
    np.testing.assert_array_equal(body.speed_lower_mps, centre.speed_lower_mps)
    np.testing.assert_array_equal(body.speed_upper_mps, centre.speed_upper_mps)
    plan = EnvelopeGenerator(trained)._plan(hazards, road_type, 3.5)
    if plan is not None:
        x = np.linspace(0.0, 260.0, 521)
        _, _, v_mu, v_sd = plan.profile(x)
        speeds = plan.speeds(x)
        np.testing.assert_array_equal(speeds[0], v_mu)
        np.testing.assert_array_equal(speeds[1], v_sd)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hazard=hazard_strategy,
       ego=st.lists(st.tuples(st.floats(0.0, 200.0), st.floats(-1.0, 1.0), st.floats(-0.4, 0.4),
                              st.floats(0.0, 15.0)), min_size=1, max_size=3),
       road_type=st.sampled_from(["uni", "bi"]))
@example(hazard=Hazard(s_m=60.0, d_m=-2.55), ego=[(45.0, 0.0, 0.0, 8.0), (58.0, 0.3, 0.05, 6.0)],
         road_type="uni")  # beside the van: the guard's test runs
def test_the_guards_shortcut_gives_what_the_full_stopping_test_gives(trained, hazard, ego, road_type):
    """A plan whose box stays clear of the reference corridor skips sampling the profile in the
    guard: the envelopes are those of the same plan with the full test, to the last bit."""
    from dataclasses import replace

    shortcut = EnvelopeGenerator(trained)
    full = EnvelopeGenerator(trained)
    plan = full._plan((hazard,), road_type, 3.5)
    if plan is None:
        return
    # The full generator's kept plan without the shortcut (the key is the one it just stored).
    key = next(iter(full._plans))
    full._plans[key] = replace(plan, boxes_clear_reference=False)
    full._last_plan = None
    for s, d, heading, speed in ego:
        _same_envelope(shortcut.generate(s, d, heading, speed, (hazard,), road_type),
                       full.generate(s, d, heading, speed, (hazard,), road_type))


def test_the_guards_shortcut_applies_beside_a_parked_van_and_not_to_a_box_in_the_corridor():
    from dataclasses import replace

    from constraints import default_models

    generator = EnvelopeGenerator(default_models())
    van = Hazard(s_m=60.0, d_m=-2.55)
    plan = generator._plan((van,), "uni", 3.5)
    assert plan.boxes_clear_reference
    # Two hazards are held to each one's own envelope: no shortcut.
    assert not generator._plan((van, Hazard(s_m=75.0, d_m=-2.55)), "uni", 3.5).boxes_clear_reference
    # The same van with its flank moved past the corridor's upper bound: the full test runs.
    deep = replace(plan.guards, flank_m=np.array([[4.0]]))
    assert not generator._boxes_clear_reference(van, plan.choices[0], deep, plan.half_width_m)


def test_a_single_box_in_the_reference_corridor_stops_the_car_with_the_full_test(trained):
    """Models whose mean path runs along the hazard's centre line (through its box): the guard
    takes the full test, which finds no room beside it, and the speed band is zero there, as
    the knot-by-knot reference has it."""
    from dataclasses import replace

    from constraints import ScenarioModelSet

    through = ScenarioModelSet(tuple(replace(m, lateral_mean_m=np.zeros_like(m.lateral_mean_m),
                                             lateral_std_m=np.full_like(m.lateral_std_m, 0.05))
                                     for m in trained))
    generator = EnvelopeGenerator(through)
    van = Hazard(s_m=60.0, d_m=-1.0, length_m=5.0, width_m=2.0)
    plan = generator._plan((van,), "uni", 3.5)
    assert plan is not None and not plan.boxes_clear_reference
    envelope = generator.generate(50.0, 0.0, 0.0, 6.0, (van,), "uni")
    _, rows = _reference_envelope(generator, 50.0, 0.0, 0.0, 6.0, (van,), "uni")
    np.testing.assert_array_equal(envelope.stacked_bounds, rows)
    beside = (envelope.s_m > van.rear_s_m) & (envelope.s_m < van.front_s_m)
    assert beside.any() and (envelope.speed_upper_mps[beside] == 0.0).all()
