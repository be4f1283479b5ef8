"""The invariants of every combined learned envelope, over random kerb layouts (hypothesis).

The checks are :func:`benchmarks.envelope_invariants.layout_violations` (the same as
``preempt bench envelope-invariants``); each layout's envelope is compared with the hazards'
own envelopes and boxes and with the hand-over rule of :mod:`constraints.multi_hazard`.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from benchmarks.envelope_invariants import (
    EGO_PLACES,
    Layout,
    check_random_layouts,
    ego_position_m,
    layout_road,
    layout_violations,
    place_vehicles,
)
from constraints import EnvelopeFlag, EnvelopeGenerator, GeneratorSettings, default_models
from preempt_base import InvalidInputError
from scenarios import Hazard

GENERATOR = EnvelopeGenerator(default_models())
"""One generator for every example: it keeps plans, as a planner's does."""

vehicle = st.tuples(
    st.sampled_from(["right", "right", "left"]),
    st.floats(3.5, 14.0),
    st.floats(1.6, 2.6),
    st.one_of(st.floats(0.0, 15.0), st.floats(-3.0, 0.0)),  # gaps, and overlapping boxes
    st.sampled_from(["near", "far"]),
)


@st.composite
def layouts(draw: st.DrawFn) -> Layout:
    traffic = draw(st.sampled_from(["uni", "bi"]))
    n_lanes = draw(st.sampled_from([1, 2])) if traffic == "uni" else 2
    road = layout_road(traffic, n_lanes)
    hazards = place_vehicles(road, draw(st.lists(vehicle, min_size=1, max_size=8)),
                             draw(st.floats(-15.0, 15.0)))
    s = ego_position_m(hazards, draw(st.sampled_from(EGO_PLACES)), draw(st.floats(0.0, 1.0)))
    return Layout(traffic, n_lanes, hazards, s, draw(st.floats(-0.3, 0.3)), draw(st.floats(-0.05, 0.05)),
                  draw(st.floats(2.0, 18.0)))


def _truck_and_van(ego_s_m: float, ego_speed_mps: float = 10.0) -> Layout:
    road = layout_road("uni", 2)
    truck, van = Hazard.parked(road, 100.0, "truck", "near"), Hazard.parked(road, 120.0, "van", "near")
    return Layout("uni", 2, (truck, van), ego_s_m, 0.0, 0.0, ego_speed_mps)


def _facing_cars() -> Layout:
    """A car at the right kerb of a one-lane street, a long one at the left beside it: each
    one's own envelope moves the car away from it, and the two cross."""
    road = layout_road("uni", 1)
    cars = place_vehicles(road, [("right", 7.0, 2.33, 13.2, "far"), ("left", 13.0, 2.57, 10.5, "near")])
    return Layout("uni", 1, cars, 85.0, 0.0, 0.0, 8.0)


@settings(max_examples=2000, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(layout=layouts())
@example(layout=_truck_and_van(70.0))
@example(layout=_truck_and_van(95.0, 4.0))
@example(layout=_facing_cars())
def test_every_combined_envelope_keeps_the_invariants(layout):
    assert layout_violations(GENERATOR, layout) == []


def test_the_checks_find_the_old_defect():
    """The joined envelope without the guard (the plan built as before) breaks the invariants."""
    import dataclasses

    layout = _truck_and_van(70.0)
    generator = EnvelopeGenerator(default_models())
    plan = generator._plan(layout.hazards, "uni", 3.5)
    generator._plans = {key: dataclasses.replace(p, guards=None) for key, p in generator._plans.items()}
    generator._last_plan = None
    assert plan is not None
    problems = layout_violations(generator, layout)
    assert any("less offset than the hazard at 100.0 m alone" in p for p in problems), problems


def test_hazards_leaving_no_room_stop_the_car():
    # The stop's geometry against the two boxes, with each hazard's nearest study model: a model
    # conditioned on the 13 m car (beyond the trained lengths) asks for its offset earlier, so
    # the stop starts before the boxes; the random layouts above check that case's invariants.
    layout = _facing_cars()
    road = layout_road("uni", 1)
    nearest = EnvelopeGenerator(default_models(), GeneratorSettings(model_selection="nearest"))
    envelope = nearest.generate(layout.ego_s_m, 0.0, 0.0, 8.0, layout.hazards, "uni", road=road)
    stop = envelope.speed_upper_mps == 0.0
    assert stop.any()
    # Beside the facing cars (a knot whose segment reaches them), on a line out of both boxes.
    right, left = layout.hazards
    s = envelope.s_m[stop]
    spacing = envelope.s_m[1] - envelope.s_m[0]
    assert (s >= max(right.rear_s_m, left.rear_s_m) - spacing).all()
    assert (s <= min(right.front_s_m, left.front_s_m) + spacing).all()
    assert EnvelopeFlag.NARROWER_THAN_CAR in envelope.flags
    np.testing.assert_array_equal(envelope.lateral_lower_m[stop], envelope.lateral_upper_m[stop])
    assert (envelope.lateral_lower_m[stop] >= right.d_m + 0.5 * right.width_m).all()
    assert (envelope.lateral_upper_m[stop] <= left.d_m - 0.5 * left.width_m).all()


def test_the_command_run_checks_what_the_suite_checks():
    report = check_random_layouts(30, seed=5, generator=GENERATOR)
    assert report.layouts == 30 and report.failing == ()


@pytest.mark.parametrize("examples", [0, -1, 2.5])
def test_the_command_run_needs_a_positive_count(examples):
    with pytest.raises(InvalidInputError, match="examples must be a positive integer"):
        check_random_layouts(examples)
