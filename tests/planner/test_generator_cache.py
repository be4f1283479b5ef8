"""A generator's kept envelope against a fresh call, and what invalidates it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import ConstraintContext, Envelope, RoadLayout
from planner import GeneratorCacheSettings, Planner, PlannerSettings, default_generators
from planner.generator_cache import ENVELOPE_TOLERANCE, CachedGenerator
from preempt_base import InvalidInputError
from scenarios import Hazard, study_scenario
from vehicle import VehicleParams

PARAMS = VehicleParams()
TOLERANCE = GeneratorCacheSettings()
SCENARIOS = {name: study_scenario(name) for name in ("van-near-uni", "truck-near-bi")}
# Each standard generator, by name (two sets: the learned one and the rule's occlusion limit).
GENERATORS = {g.name: g for set_name in ("learned", "rule") for g in default_generators(PARAMS, set_name)}


def _context(scenario: str, s: float, d: float, heading: float, speed: float) -> ConstraintContext:
    spec = SCENARIOS[scenario]
    hazards = spec.hazards
    return ConstraintContext(ego_s_m=s, ego_d_m=d, ego_heading_rad=heading, ego_speed_mps=speed,
                             layout=RoadLayout.from_road(spec.road), hazards=hazards, road=spec.road,
                             extras={"pedestrians": (), "oncoming": (), "all_hazards": hazards,
                                     "road_users": ()})


def _gap(kept: Envelope, fresh: Envelope, start: float, end: float, shift_m: float) -> tuple[float, float]:
    """Largest lateral [m] and speed [m/s] difference of two envelopes over [start, end].

    Where a bound is finite in one and infinite in the other, the position must lie within
    ``shift_m`` (how far the ego's move shifted the knots) of a knot of the fresh envelope: an
    envelope that ends or begins between knots does so one knot shift apart.
    """
    s = np.linspace(start, end, 2001)
    a, b = kept.bounds_at(s), fresh.bounds_at(s)
    both = np.isfinite(a) & np.isfinite(b)
    differ = np.flatnonzero((np.isfinite(a) != np.isfinite(b)).any(axis=0))
    if differ.size:
        nearest = np.abs(s[differ, None] - fresh.s_m[None, :]).min(axis=1)
        assert nearest.max() <= shift_m * (1.0 + 1e-6) + 1e-9
    diff = np.where(both, np.abs(np.where(both, a, 0.0) - np.where(both, b, 0.0)), 0.0)
    return float(diff[:2].max()), float(diff[2:].max())


@settings(max_examples=60, deadline=None)
@given(scenario=st.sampled_from(sorted(SCENARIOS)), name=st.sampled_from(sorted(GENERATORS)),
       s=st.floats(40.0, 120.0), d=st.floats(-0.6, 0.6), heading=st.floats(-0.15, 0.15),
       speed=st.floats(0.0, 14.0), moves=st.tuples(*[st.floats(-0.99, 0.99)] * 4))
def test_a_kept_envelope_is_a_fresh_call_within_the_tolerance(scenario: str, name: str, s: float, d: float,
                                                              heading: float, speed: float,
                                                              moves: tuple[float, ...]) -> None:
    generator = GENERATORS[name]
    cached = CachedGenerator(generator, TOLERANCE)
    first = _context(scenario, s, d, heading, speed)
    cached.generate(first)
    tol = TOLERANCE
    now = replace(first, ego_s_m=s + moves[0] * tol.position_m, ego_d_m=d + moves[1] * tol.lateral_m,
                  ego_heading_rad=heading + moves[2] * tol.heading_rad,
                  ego_speed_mps=max(speed + moves[3] * tol.speed_mps, 0.0))
    kept = cached.generate(now)
    assert cached.hits == 1  # within the tolerance: answered from the kept envelope
    fresh = generator.generate(now)
    assert (kept is None) == (fresh is None)
    if kept is None or fresh is None:
        return
    # Re-anchored to the new horizon, as a fresh call covers it.
    if fresh.s_m[0] == now.ego_s_m:
        assert kept.s_m[0] == now.ego_s_m and kept.s_m[-1] == fresh.s_m[-1]
    shift = abs(now.ego_s_m - first.ego_s_m) + abs(now.horizon_m - first.horizon_m)
    lateral, speed_gap = _gap(kept, fresh, now.ego_s_m, now.s_end_m, shift)
    assert lateral <= ENVELOPE_TOLERANCE[0] and speed_gap <= ENVELOPE_TOLERANCE[1]


@pytest.mark.parametrize(("field", "move"), [("ego_s_m", 2e-4), ("ego_d_m", -2e-3),
                                             ("ego_heading_rad", 2e-4), ("ego_speed_mps", 4e-5)])
def test_a_move_beyond_the_tolerance_asks_the_generator(field: str, move: float) -> None:
    cached = CachedGenerator(GENERATORS["learned-hazards"], TOLERANCE)
    first = _context("van-near-uni", 80.0, 0.0, 0.0, 10.0)
    cached.generate(first)
    cached.generate(replace(first, **{field: getattr(first, field) + move}))
    assert (cached.hits, cached.misses) == (0, 2)


def test_any_other_change_asks_the_generator() -> None:
    cached = CachedGenerator(GENERATORS["learned-hazards"], TOLERANCE)
    first = _context("van-near-uni", 80.0, 0.0, 0.0, 10.0)
    moved = Hazard(110.05, -2.55, 5.2, 2.0, "van", "near", "right")
    other_road = study_scenario("van-near-uni").road
    changes = [replace(first, hazards=(moved,)), replace(first, road=other_road),
               replace(first, horizon_s=4.0), replace(first, min_horizon_m=40.0),
               replace(first, extras={**first.extras, "pedestrians": ("someone",)}),
               replace(first, layout=RoadLayout.from_road(SCENARIOS["truck-near-bi"].road))]
    for changed in changes:
        cached.clear()
        cached.generate(first)
        cached.generate(changed)
    assert cached.hits == 0 and cached.misses == 2 * len(changes)
    # Equal by value counts as the same: a rebuilt hazard tuple and extras dict.
    cached.clear()
    cached.generate(first)
    # first's hazards are the scenario's own (scenarios.Hazard, a dataclass replace rebuilds).
    rebuilt = tuple(replace(h) for h in SCENARIOS["van-near-uni"].hazards)
    again = replace(first, hazards=rebuilt, extras=dict(first.extras))
    assert cached.generate(again) is cached.generate(again)
    assert cached.hits == 2


def test_clear_forgets_the_kept_envelope() -> None:
    cached = CachedGenerator(GENERATORS["speed-limit"], TOLERANCE)
    context = _context("van-near-uni", 80.0, 0.0, 0.0, 10.0)
    cached.generate(context)
    cached.clear()
    cached.generate(context)
    assert (cached.hits, cached.misses) == (0, 2)


def test_the_planner_keeps_envelopes_while_the_ego_stands_and_forgets_them_on_reset() -> None:
    spec = SCENARIOS["van-near-uni"]
    planner = Planner(spec.road, default_generators(PARAMS, "learned"), PARAMS)
    x, y = spec.road.reference_path.to_cartesian(60.0, 0.0)
    heading = float(spec.road.reference_path.heading(60.0))
    standing = np.array([float(x), float(y), heading, 0.0, 0.0])
    first = planner.plan(standing)
    second = planner.plan(standing)
    caches = [r.source for r in planner._traced]
    assert all(isinstance(c, CachedGenerator) and (c.hits, c.misses) == (1, 1) for c in caches)
    for name, envelope in first.envelopes.items():
        assert envelope is second.envelopes[name]
    planner.reset()
    planner.plan(standing)
    assert all(isinstance(c, CachedGenerator) and c.misses == 2 for c in caches)
    uncached = Planner(spec.road, default_generators(PARAMS, "learned"), PARAMS,
                       PlannerSettings(generator_cache=None))
    assert not any(isinstance(r.source, CachedGenerator) for r in uncached._traced)
    # The same inputs give the same envelopes, so the same plans (the second warm-started alike).
    np.testing.assert_array_equal(uncached.plan(standing).plan.states, first.plan.states)
    np.testing.assert_array_equal(uncached.plan(standing).plan.states, second.plan.states)


class Clocked:
    """A generator that reads more than its context, and says so."""

    name = "clocked"
    cacheable = False

    def generate(self, context: ConstraintContext) -> Envelope | None:
        return None


def test_a_generator_that_is_not_cacheable_is_asked_every_cycle() -> None:
    spec = SCENARIOS["van-near-uni"]
    planner = Planner(spec.road, [*default_generators(PARAMS, "lane-keeping"), Clocked()], PARAMS)
    sources = {r.name: r.source for r in planner._traced}
    assert isinstance(sources["road-limits"], CachedGenerator)
    assert isinstance(sources["clocked"], Clocked)


def test_the_wrapper_reads_as_its_generator() -> None:
    learned = GENERATORS["learned-hazards"]
    cached = CachedGenerator(learned, TOLERANCE)
    assert (cached.name, cached.hard, cached.provides_lateral_reference) == (learned.name, False, True)
    assert CachedGenerator(GENERATORS["road-limits"], TOLERANCE).hard


@pytest.mark.parametrize(("field", "value", "message"), [
    ("position_m", -1e-3, r"position_m must lie in \[0, 1\] m"),
    ("lateral_m", 2.0, r"lateral_m must lie in \[0, 1\] m"),
    ("heading_rad", float("nan"), r"heading_rad"),
    ("speed_mps", 1.5, r"speed_mps must lie in \[0, 1\] m/s"),
])
def test_tolerances_are_checked(field: str, value: float, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        GeneratorCacheSettings(**{field: value})  # type: ignore[arg-type]


def test_planner_settings_refuse_another_cache_type() -> None:
    with pytest.raises(InvalidInputError, match="generator_cache must be GeneratorCacheSettings or None"):
        PlannerSettings(generator_cache=0.001)  # type: ignore[arg-type]
