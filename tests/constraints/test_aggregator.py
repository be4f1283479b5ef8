"""Constraint aggregation: intersection, repair of crossed bounds, user generators."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from constraints import (
    ConstraintAggregator,
    ConstraintContext,
    Envelope,
    EnvelopeFlag,
    EnvelopeGenerator,
    OwnLaneAllowanceGenerator,
    RoadLayout,
    RoadLimitsGenerator,
    SpeedLimitGenerator,
    repair_envelope,
    standard_aggregator,
)
from preempt_base import InvalidInputError
from scenarios import Hazard


class FixedGenerator:
    """A user generator returning the same bounds every time."""

    def __init__(self, name, lower, upper, speed_upper=np.inf, hard=False):
        self.name, self.lower, self.upper, self.speed_upper, self.hard = name, lower, upper, speed_upper, hard

    def generate(self, context):
        s = [context.ego_s_m, context.s_end_m]
        return Envelope(
            s, [self.lower] * 2, [self.upper] * 2, [0.0, 0.0], [self.speed_upper] * 2, source=self.name
        )


class NotApplicable:
    name = "never"

    def generate(self, context):
        return None


def context(**kwargs):
    base = dict(ego_s_m=50.0, ego_d_m=0.0, ego_heading_rad=0.0, ego_speed_mps=10.0)
    base.update(kwargs)
    return ConstraintContext(**base)


def test_intersection_of_road_allowance_and_speed_limit():
    aggregator = ConstraintAggregator(
        [RoadLimitsGenerator(), OwnLaneAllowanceGenerator(0.5), SpeedLimitGenerator(), NotApplicable()]
    )
    env = aggregator.aggregate(context(layout=RoadLayout(road_type="bi", speed_limit_mps=11.0)))
    np.testing.assert_allclose(env.lateral_lower_m, -1.75)
    np.testing.assert_allclose(env.lateral_upper_m, 2.25)
    np.testing.assert_allclose(env.speed_upper_mps, 11.0)
    assert env.source == "road-limits+own-lane-allowance+speed-limit"
    assert env.s_m[0] == 50.0 and env.s_m[-1] == pytest.approx(100.0)
    uni = aggregator.aggregate(context(layout=RoadLayout(road_type="uni")))
    np.testing.assert_allclose(uni.lateral_upper_m, 5.25)
    assert np.isinf(uni.speed_upper_mps).all()


def test_crossed_lateral_bounds_are_repaired_inside_the_hard_limits():
    aggregator = ConstraintAggregator(
        [
            RoadLimitsGenerator(),
            FixedGenerator("push-left", 2.0, 6.0),
            FixedGenerator("stay-right", -3.0, 1.0),
        ]
    )
    env = aggregator.aggregate(context())
    assert env.is_valid() and EnvelopeFlag.REPAIRED in env.flags
    np.testing.assert_allclose(env.lateral_lower_m, 1.0)
    np.testing.assert_allclose(env.lateral_upper_m, 2.0)


def test_crossed_speed_bounds_drop_to_the_upper_bound():
    crossed = Envelope([0.0, 10.0], [-1, -1], [1, 1], [8.0, 8.0], [5.0, 9.0])
    repaired = repair_envelope(crossed)
    np.testing.assert_allclose(repaired.speed_lower_mps, [5.0, 8.0])
    assert repaired.is_valid() and EnvelopeFlag.REPAIRED in repaired.flags
    valid = Envelope([0.0, 10.0], [-1, -1], [1, 1], [0.0, 0.0], [5.0, 9.0])
    assert repair_envelope(valid) is valid


def test_a_repair_keeps_the_knots_source_and_flags_and_clips_into_the_hard_corridor():
    crossed = Envelope([0.0, 5.0, 10.0], [-1.0, 2.0, 3.0], [1.0, 1.0, 0.5], [0.0] * 3, [np.inf] * 3,
                       source="learned+edges", flags=frozenset({EnvelopeFlag.OUT_OF_DISTRIBUTION}))
    hard = Envelope([0.0, 10.0], [-1.5, -1.5], [1.75, 1.75], [0.0, 0.0], [np.inf, np.inf])
    repaired = repair_envelope(crossed, hard)
    np.testing.assert_array_equal(repaired.s_m, crossed.s_m)
    np.testing.assert_array_equal(repaired.lateral_lower_m, [-1.0, 1.0, 0.5])
    np.testing.assert_array_equal(repaired.lateral_upper_m, [1.0, 1.75, 1.75])  # 3.0 clipped to 1.75
    assert repaired.source == "learned+edges"
    assert repaired.flags == {EnvelopeFlag.OUT_OF_DISTRIBUTION, EnvelopeFlag.REPAIRED}
    assert repaired.is_valid() and not repaired._finite  # the speed bound is infinite
    assert not repaired.stacked_bounds.flags.writeable


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    bounds=st.lists(st.tuples(st.floats(-5, 5), st.floats(0, 4), st.floats(0, 30)), min_size=1, max_size=5),
    speed=st.floats(0, 20),
    road_type=st.sampled_from(["uni", "bi"]),
    hazard_s=st.floats(40, 150),
)
def test_aggregate_is_never_crossed(trained, bounds, speed, road_type, hazard_s):
    aggregator = standard_aggregator(trained)
    for index, (low, width, vmax) in enumerate(bounds):
        aggregator.register(FixedGenerator(f"user-{index}", low, low + width, vmax))
    env = aggregator.aggregate(
        context(
            ego_speed_mps=speed,
            layout=RoadLayout(road_type=road_type),
            hazards=(Hazard(s_m=hazard_s, d_m=-2.55),),
        )
    )
    assert env.is_valid()
    finite = np.isfinite(env.lateral_lower_m)
    assert np.all(env.lateral_lower_m[finite] >= -1.75 - 1e-9)
    assert np.all(env.lateral_upper_m[np.isfinite(env.lateral_upper_m)] <= 5.25 + 1e-9)


def test_learned_hazards_enter_the_aggregate(trained):
    aggregator = standard_aggregator(trained)
    hazard = Hazard(s_m=90.0, d_m=-2.55)
    env = aggregator.aggregate(context(hazards=(hazard,)))
    learned = EnvelopeGenerator(trained).generate(50.0, 0.0, 0.0, 10.0, [hazard], "uni")
    lo, hi, _, vhi = env.at(learned.s_m)
    finite = np.isfinite(learned.lateral_lower_m)
    assert np.all(lo[finite] >= learned.lateral_lower_m[finite] - 1e-9)
    assert np.all(hi[finite] <= learned.lateral_upper_m[finite] + 1e-9)
    assert np.all(vhi[finite] <= learned.speed_upper_mps[finite] + 1e-9)
    assert "learned-hazards" in env.source


def test_registration_is_validated():
    aggregator = ConstraintAggregator([RoadLimitsGenerator()])
    with pytest.raises(InvalidInputError, match="already registered"):
        aggregator.register(RoadLimitsGenerator())
    with pytest.raises(InvalidInputError, match="not a constraint generator"):
        aggregator.register(object())
    with pytest.raises(InvalidInputError, match="no generator named"):
        aggregator.unregister("absent")
    aggregator.unregister("road-limits")
    assert aggregator.generators == ()


def test_a_generator_returning_garbage_is_reported():
    class Broken:
        name = "broken"

        def generate(self, context):
            return [1, 2, 3]

    with pytest.raises(InvalidInputError, match="broken"):
        ConstraintAggregator([Broken()]).aggregate(context())


def test_context_is_validated():
    with pytest.raises(InvalidInputError, match="ego_speed_mps"):
        context(ego_speed_mps=-1.0)
    with pytest.raises(InvalidInputError, match="road_type"):
        RoadLayout(road_type="gravel")


class KnotsGenerator:
    """A user generator with knots at given fractions of the context's horizon (0 and 1: its ends)."""

    def __init__(self, name, fractions, lower, width):
        self.name, self.fractions, self.lower, self.width = name, sorted(set(fractions)), lower, width

    def generate(self, context):
        start, end = context.ego_s_m, context.s_end_m
        s = [start + f * (end - start) if f not in (0.0, 1.0) else (start if f == 0.0 else end)
             for f in self.fractions]
        lower = self.lower + 0.1 * np.arange(len(s))
        # A speed floor of its own (1-3 m/s), so single-knot envelopes (columns) have one too.
        return Envelope(s, lower, lower + self.width, -self.lower + 0.5 * np.arange(len(s)),
                        10.0 + np.arange(len(s)), source=self.name)


_FRACTIONS = st.lists(st.sampled_from([-0.5, 0.0, 0.1, 0.25, 0.5, 0.7, 1.0, 1.5]), min_size=1,
                      max_size=6, unique=True)
# Knots from exactly the horizon's start to its end, as the learned generator's.
_SPANNING = st.lists(st.sampled_from([0.1, 0.25, 0.5, 0.7]), max_size=3).map(lambda f: [0.0, *f, 1.0])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.one_of(_FRACTIONS, _SPANNING), st.floats(-3, -1), st.floats(3, 5)),
                min_size=1, max_size=4),
       st.booleans())
def test_aggregate_is_the_pointwise_intersection_on_the_union_of_knots(shapes, with_road):
    """The grid is every knot inside the horizon plus its ends, the bounds each envelope's there."""
    generators = [KnotsGenerator(f"user-{i}", f, low, w) for i, (f, low, w) in enumerate(shapes)]
    if with_road:
        generators += [RoadLimitsGenerator(), SpeedLimitGenerator()]
    ctx = context(layout=RoadLayout(road_type="uni", speed_limit_mps=12.0))
    envelopes = [g.generate(ctx) for g in generators]
    start, end = ctx.ego_s_m, ctx.s_end_m
    union = np.union1d([start, end], np.concatenate([e.s_m for e in envelopes]))
    grid = union[(union >= start) & (union <= end)]
    combined = ConstraintAggregator(generators).aggregate(ctx)
    assert EnvelopeFlag.REPAIRED not in combined.flags  # every corridor holds [-0.5, 0] m
    np.testing.assert_array_equal(combined.s_m, grid)
    values = np.stack([e.bounds_at(grid) for e in envelopes])
    np.testing.assert_array_equal(combined.lateral_lower_m, values[:, 0].max(axis=0))
    np.testing.assert_array_equal(combined.lateral_upper_m, values[:, 1].min(axis=0))
    np.testing.assert_array_equal(combined.speed_lower_mps, values[:, 2].max(axis=0))
    np.testing.assert_array_equal(combined.speed_upper_mps, values[:, 3].min(axis=0))
    # Built without the constructor's checks: the same envelope as one that passes them.
    checked = Envelope(combined.s_m, combined.lateral_lower_m, combined.lateral_upper_m,
                       combined.speed_lower_mps, combined.speed_upper_mps)
    assert combined._finite == checked._finite
    assert not combined.stacked_bounds.flags.writeable and not combined.s_m.flags.writeable


def _reference_repair(envelope: Envelope, hard: Envelope | None) -> np.ndarray:
    """The repair rule written out knot by knot: (5, K) knots and bounds."""
    out = np.vstack([envelope.s_m, envelope.stacked_bounds]).copy()
    hard_rows = hard.bounds_at(envelope.s_m) if hard is not None else None
    for k in range(envelope.s_m.size):
        lo, hi, vlo, vhi = out[1:, k]
        if lo > hi:
            lo, hi = hi, lo
            if hard_rows is not None and hard_rows[0, k] <= hard_rows[1, k]:
                lo = min(max(lo, hard_rows[0, k]), hard_rows[1, k])
                hi = min(max(hi, hard_rows[0, k]), hard_rows[1, k])
        if vlo > vhi:
            vlo = vhi
        out[1:, k] = lo, hi, vlo, vhi
    return out


@settings(max_examples=80, deadline=None)
@given(rows=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(0, 15), st.floats(0, 15)),
                     min_size=2, max_size=8),
       hard_lo=st.floats(-2.5, 0.0), hard_hi=st.floats(-0.5, 2.5), with_hard=st.booleans())
def test_repair_follows_the_rule_knot_by_knot(rows, hard_lo, hard_hi, with_hard):
    """Crossed corridor pairs swapped and clipped into the hard corridor, a crossed speed band
    dropped to its upper bound; a valid envelope comes back as itself."""
    lo, hi, vlo, vhi = (np.array(column) for column in zip(*rows, strict=True))
    envelope = Envelope(np.arange(lo.size, dtype=float), lo, hi, vlo, vhi)
    hard = (Envelope([-1.0, 20.0], [hard_lo] * 2, [hard_hi] * 2, [0.0] * 2, [np.inf] * 2)
            if with_hard else None)
    repaired = repair_envelope(envelope, hard)
    if envelope.is_valid():
        assert repaired is envelope
        return
    np.testing.assert_array_equal(np.vstack([repaired.s_m, repaired.stacked_bounds]),
                                  _reference_repair(envelope, hard))
    assert EnvelopeFlag.REPAIRED in repaired.flags
    # the validity the repair records is what a fresh check of its bounds finds
    assert repaired.is_valid() and not repaired.crossed().any()
    assert Envelope(repaired.s_m, *repaired.stacked_bounds).is_valid()
    if not (lo > hi).any():  # only the speed band crossed: the hard corridor plays no part
        np.testing.assert_array_equal(repaired.stacked_bounds, repair_envelope(envelope).stacked_bounds)


def test_a_braking_band_under_a_speed_floor_is_repaired_in_the_aggregate():
    """Only the speed band crossed (as in every cycle of an emergency stop under a speed floor)."""
    class SpeedBand:
        hard = False

        def __init__(self, name, lower, upper):
            self.name, self.lower, self.upper = name, lower, upper

        def generate(self, context):
            s = [context.ego_s_m, context.ego_s_m + 20.0, context.s_end_m]
            return Envelope(s, [-np.inf] * 3, [np.inf] * 3, self.lower, self.upper, source=self.name)

    aggregator = ConstraintAggregator([RoadLimitsGenerator(), SpeedLimitGenerator(),
                                       SpeedBand("floor", [6.0, 6.0, 6.0], [np.inf] * 3),
                                       SpeedBand("braking", [0.0] * 3, [8.0, 3.0, 0.0])])
    env = aggregator.aggregate(context(layout=RoadLayout(speed_limit_mps=12.0)))
    assert env.is_valid() and EnvelopeFlag.REPAIRED in env.flags
    np.testing.assert_array_equal(env.speed_upper_mps, [8.0, 3.0, 0.0])
    np.testing.assert_array_equal(env.speed_lower_mps, [6.0, 3.0, 0.0])
    np.testing.assert_array_equal(env.lateral_lower_m, -1.75)
    np.testing.assert_array_equal(env.lateral_upper_m, 5.25)


def test_validity_is_worked_out_once_and_a_copy_works_it_out_again():
    crossed = Envelope([0.0, 10.0], [0.5, 0.5], [-0.5, -0.5], [0.0, 0.0], [10.0, 10.0])
    assert not crossed.is_valid()
    assert crossed.__dict__["_valid"] is False  # kept: the bounds are read-only
    fixed = replace(crossed, lateral_lower_m=np.array([-1.0, -1.0]))
    assert fixed.is_valid() and not crossed.is_valid()
