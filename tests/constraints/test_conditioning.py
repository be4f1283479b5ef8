"""Models conditioned on the hazard: exact at a scene's own features, bounded between scenes,
flags naming the feature outside the trained range, and the leave-one-scene-out table."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.envelope_loso import format_loso, leave_one_scene_out
from constraints import (
    EnvelopeFlag,
    EnvelopeGenerator,
    GeneratorSettings,
    ScenarioModel,
    ScenarioModelSet,
    condition_model,
    model_weights,
)
from preempt_base import InvalidInputError
from scenarios import Hazard, ReferencePath, Road


def _model(name: str, length: float, width: float, intrusion: float, level: float,
           speed: float, d_thresh: float) -> ScenarioModel:
    """A synthetic scene: an evasion to ``level`` metres, at ``speed``, from ``-d_thresh``."""
    y = np.array([-60.0, -d_thresh, -0.5 * length, 0.5 * length, 30.0])
    lateral = np.array([2.0, 2.0, 2.0 + level, 2.0 + level, 2.0])
    return ScenarioModel(name, "uni", length, width, intrusion, 1.85, y, np.zeros(5), lateral,
                         np.full(5, 0.2 + 0.1 * level), np.full(5, speed), np.full(5, 0.3), d_thresh,
                         25.0, n_demonstrations=10)


# A 2 x 2 design like the study's: van / truck, near / far, with different behaviours.
DESIGN = (
    _model("van-near", 5.2, 2.0, 0.2, 1.0, 9.0, 35.0),
    _model("van-far", 5.2, 2.0, -0.3, 0.4, 10.0, 40.0),
    _model("truck-near", 9.0, 2.5, 0.25, 1.6, 8.5, 36.0),
    _model("truck-far", 9.0, 2.5, -0.3, 0.7, 9.5, 41.0),
)


@pytest.mark.parametrize("model", DESIGN, ids=lambda m: m.name)
def test_a_scenes_own_features_give_its_own_model(model):
    chosen = condition_model(DESIGN, model.hazard_length_m, model.hazard_width_m,
                             model.hazard_intrusion_m)
    assert chosen.model is model
    assert chosen.outside == ()


def test_weights_reproduce_the_features_and_sum_to_one():
    # Independent reference: bilinear interpolation on the rectangle gives these weights.
    weights = model_weights(DESIGN[:2] + DESIGN[2:], 7.1, -0.05)
    assert weights.sum() == pytest.approx(1.0)
    features = np.array([[m.hazard_length_m, m.hazard_intrusion_m] for m in DESIGN])
    np.testing.assert_allclose(weights @ features, [7.1, -0.05], atol=1e-9)


def test_three_scenes_give_the_plane_through_them():
    # The plane through three points is exact on linear data: a "behaviour" linear in the
    # features is predicted without error at the fourth corner.
    weights = model_weights(DESIGN[:3], 9.0, -0.3)
    values = np.array([1.0 + 0.5 * m.hazard_length_m - 2.0 * m.hazard_intrusion_m for m in DESIGN[:3]])
    assert weights @ values == pytest.approx(1.0 + 0.5 * 9.0 + 0.6)


@settings(max_examples=60, deadline=None)
@given(length=st.floats(5.2, 9.0), intrusion=st.floats(-0.3, 0.2))
def test_between_scenes_the_curves_lie_between_theirs(length, intrusion):
    chosen = condition_model(DESIGN, length, 2.2, intrusion)
    assert chosen.outside == ()
    weights = np.array([w for _, w in chosen.weights])
    assert np.all(weights >= -1e-9) and np.all(weights <= 1.0 + 1e-9)
    y = np.linspace(-60.0, 30.0, 181)
    own = np.array([m.evaluate(y) for m in DESIGN])  # (model, quantity, y)
    got = np.array(chosen.model.evaluate(y))
    # A natural spline through the 0.25 m key-frames may overshoot the weighted curves by a hair.
    assert np.all(got <= own.max(axis=0) + 2e-3) and np.all(got >= own.min(axis=0) - 2e-3)
    lo, hi = min(m.d_thresh_m for m in DESIGN), max(m.d_thresh_m for m in DESIGN)
    assert lo <= chosen.model.d_thresh_m <= hi


@pytest.mark.parametrize(
    ("length", "width", "intrusion", "outside"),
    [
        (4.5, 1.8, 0.18, ()),                          # a parked car
        (12.0, 2.6, 0.26, ("length",)),                # a bus: longer than any trained hazard
        (5.2, 2.0, 1.0, ("intrusion",)),               # a van half on the pavement, 1 m on the lane
        (15.0, 3.2, -1.0, ("length", "width", "intrusion")),
    ],
)
def test_the_flag_names_the_feature_outside_the_trained_range(length, width, intrusion, outside):
    assert condition_model(DESIGN, length, width, intrusion).outside == outside


def test_outside_the_range_the_query_is_clamped_to_it():
    bus = condition_model(DESIGN, 12.0, 2.6, 0.25)
    truck = condition_model(DESIGN, 9.0, 2.5, 0.25)
    assert bus.model is truck.model


def _one_lane_road() -> Road:
    return Road(ReferencePath.straight(200.0), n_lanes=1, traffic="uni")


@pytest.mark.parametrize("side", ["right", "left"])
def test_cars_on_either_side_of_a_one_way_street_are_in_distribution(side):
    road = _one_lane_road()
    car = Hazard.parked(road, 100.0, kind="van", closeness="near", side=side, length_m=4.5, width_m=1.8)
    generator = EnvelopeGenerator(ScenarioModelSet(DESIGN))
    envelope = generator.generate(40.0, 0.0, 0.0, 10.0, [car], "uni", road, 100.0)
    assert EnvelopeFlag.OUT_OF_DISTRIBUTION not in envelope.flags
    assert np.isfinite(envelope.lateral_lower_m).any()


def test_a_bus_is_flagged_by_its_length_in_the_envelope():
    road = _one_lane_road()
    bus = Hazard.parked(road, 100.0, kind="truck", closeness="near", length_m=12.0, width_m=2.6)
    envelope = EnvelopeGenerator(ScenarioModelSet(DESIGN)).generate(40.0, 0.0, 0.0, 10.0, [bus], "uni",
                                                                    road, 100.0)
    assert {EnvelopeFlag.OUT_OF_DISTRIBUTION, "out-of-distribution:length"} <= envelope.flags
    nearest = EnvelopeGenerator(ScenarioModelSet(DESIGN), GeneratorSettings(model_selection="nearest"))
    assert "out-of-distribution:length" in nearest.generate(40.0, 0.0, 0.0, 10.0, [bus], "uni", road,
                                                            100.0).flags


def test_bad_inputs_raise():
    with pytest.raises(InvalidInputError, match="model_selection must be one of"):
        GeneratorSettings(model_selection="closest")
    with pytest.raises(InvalidInputError, match="at least one scenario model"):
        model_weights((), 5.0, 0.0)
    with pytest.raises(InvalidInputError, match="one value per feature"):
        condition_model(DESIGN, 5.0, 2.0, 0.0, tolerances_m=(1.0,))
    with pytest.raises(InvalidInputError, match="must be finite"):
        model_weights(DESIGN, float("nan"), 0.0)


def test_leave_one_scene_out_on_a_design_linear_in_the_features():
    # Behaviours linear in (length, intrusion): the plane through the other three predicts a
    # held-out scene almost exactly, the nearest scene does not.
    linear = tuple(
        ScenarioModel(f"{kind}-{close}-uni", "uni", length, width, intrusion, 1.85,
                      np.array([-60.0, -38.0, -3.0, 3.0, 30.0]), np.zeros(5),
                      np.array([2.0, 2.0, 2.0 + lvl, 2.0 + lvl, 2.0]), np.full(5, 0.2),
                      np.full(5, 10.0 - lvl), np.full(5, 0.3), 38.0, 25.0)
        for kind, length, width in (("van", 5.2, 2.0), ("truck", 9.0, 2.5))
        for close, intrusion in (("near", 0.2), ("far", -0.3))
        for lvl in [0.5 + 0.1 * (length - 5.2) + 1.0 * (intrusion + 0.3)])
    rows = leave_one_scene_out(ScenarioModelSet(linear))
    assert len(rows) == 8
    for scene in {r.scene for r in rows}:
        nearest, conditioned = (next(r for r in rows if r.scene == scene and r.method == m)
                                for m in ("nearest", "conditioned"))
        assert conditioned.lateral_rms_m < 0.01 < nearest.lateral_rms_m
        assert conditioned.corridor_iou > nearest.corridor_iou
    assert "conditioned" in format_loso(rows)


@pytest.mark.parametrize("name", ["van-near-uni", "truck-far-uni", "van-far-bi", "truck-near-bi"])
def test_a_study_scene_gets_the_same_envelope_either_way(name):
    # Reference: the nearest-model rule, which picks the scene's own model for a study hazard.
    from constraints import default_models
    from scenarios import study_scenario

    spec = study_scenario(name, emergence_probability=0.0)
    hazard = spec.hazards[0]
    args = (hazard.s_m - 45.0, 0.0, 0.0, 10.0, [hazard], spec.traffic, spec.road, 90.0)
    models = default_models()
    conditioned = EnvelopeGenerator(models).generate(*args)
    nearest = EnvelopeGenerator(models, GeneratorSettings(model_selection="nearest")).generate(*args)
    for field in ("lateral_lower_m", "lateral_upper_m", "speed_lower_mps", "speed_upper_mps"):
        np.testing.assert_array_equal(getattr(conditioned, field), getattr(nearest, field))
    assert conditioned.flags == nearest.flags
