"""Move over (and slow down): the shift and the speed bound are where the module docstring puts them."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import ConstraintContext
from constraints.context import RoadLayout
from constraints.move_over import MoveOverGenerator, MoveOverSettings, passing_zones
from preempt_base import InvalidInputError

FRONT_M, OVERHANG_M, WIDTH_M = 3.7, 1.0, 1.85


def hazard(s_m: float, length_m: float = 5.0, side: str = "right") -> SimpleNamespace:
    d = -2.4 if side == "right" else 2.4
    return SimpleNamespace(s_m=s_m, d_m=d, length_m=length_m, width_m=2.0, side=side)


def context(ego_s_m: float, hazards: tuple[SimpleNamespace, ...], speed: float = 10.0) -> ConstraintContext:
    return ConstraintContext(ego_s_m=ego_s_m, ego_d_m=0.0, ego_heading_rad=0.0, ego_speed_mps=speed,
                             layout=RoadLayout(road_type="uni"), hazards=hazards, horizon_s=8.0)


def expected_offset(s: float, rear: float, front: float, x: float, margin: float = 2.0, ramp: float = 10.0
                    ) -> float:
    """The trapezoid written out from the docstring's words, independently of np.interp."""
    hold_start = rear - FRONT_M - margin
    hold_end = front + OVERHANG_M + margin
    if s <= hold_start - ramp or s >= hold_end + ramp:
        return 0.0
    if s < hold_start:
        return x * (s - (hold_start - ramp)) / ramp
    if s <= hold_end:
        return x
    return x * (hold_end + ramp - s) / ramp


@pytest.mark.parametrize("x", [0.5, 1.0, 1.5])
@pytest.mark.parametrize("side", ["right", "left"])
def test_the_corridor_is_the_body_at_the_shifted_offset(x, side):
    h = hazard(100.0, 6.0, side)
    settings_ = MoveOverSettings(offset_m=x, band_m=0.1)
    envelope = MoveOverGenerator(FRONT_M, OVERHANG_M, WIDTH_M, settings_).generate(context(60.0, (h,)))
    assert envelope is not None
    sign = 1.0 if side == "right" else -1.0
    for s in np.arange(70.0, 130.0, 0.7):
        lo, hi = envelope.lateral_at(np.array([s]))
        if not 81.3 <= s <= 116.0:  # the zone: 97 - 3.7 - 2 - 10 to 103 + 1 + 2 + 10
            assert np.isneginf(lo[0]) and np.isposinf(hi[0])
            continue
        offset = sign * expected_offset(s, 97.0, 103.0, x)
        assert lo[0] == pytest.approx(offset - 0.5 * WIDTH_M - 0.1, abs=1e-9)
        assert hi[0] == pytest.approx(offset + 0.5 * WIDTH_M + 0.1, abs=1e-9)


def test_outside_the_zone_nothing_is_bounded():
    envelope = MoveOverGenerator(FRONT_M, OVERHANG_M, WIDTH_M).generate(context(40.0, (hazard(100.0),)))
    lo, hi = envelope.lateral_at(np.array([45.0, 80.0]))  # the zone starts at 97.5 - 3.7 - 2 - 10 = 81.8
    assert np.all(np.isneginf(lo)) and np.all(np.isposinf(hi))
    assert np.all(np.isposinf(envelope.speed_upper_mps))  # no speed bound without slow_speed_mps


def test_the_speed_bound_holds_near_the_front_only():
    settings_ = MoveOverSettings(offset_m=1.0, slow_speed_mps=4.0, slow_before_m=10.0, slow_after_m=1.0)
    generator = MoveOverGenerator(FRONT_M, OVERHANG_M, WIDTH_M, settings_)
    envelope = generator.generate(context(60.0, (hazard(100.0),)))
    # The front bumper from 10 m before the front end (102.5) to 1 m past it: rear axle 88.8-99.8 m.
    _lo, _hi, _vlo, vhi = envelope.at(np.array([88.7, 88.8, 95.0, 99.8, 99.9]))
    assert np.isposinf(vhi[0]) and np.isposinf(vhi[4])
    assert vhi[1:4] == pytest.approx([4.0, 4.0, 4.0])


def test_a_row_is_passed_at_x_throughout():
    row = tuple(hazard(s, 4.5) for s in (100.0, 106.0, 112.0))
    envelope = MoveOverGenerator(FRONT_M, OVERHANG_M, WIDTH_M).generate(context(60.0, row))
    lo, hi = envelope.lateral_at(np.arange(95.0, 117.0, 0.5))
    assert 0.5 * (lo + hi) == pytest.approx(np.full(lo.size, 1.0))


def test_no_hazard_ahead_gives_no_envelope():
    generator = MoveOverGenerator(FRONT_M, OVERHANG_M, WIDTH_M)
    assert generator.generate(context(60.0, ())) is None
    assert generator.generate(context(130.0, (hazard(100.0),))) is None  # zone ends at 115.5


def test_passing_zones_follow_the_body():
    zone, = passing_zones([hazard(100.0, 5.0)], FRONT_M, OVERHANG_M, 2.0, 10.0)
    assert (zone.start_m, zone.hold_start_m, zone.hold_end_m, zone.end_m) == pytest.approx(
        (81.8, 91.8, 105.5, 115.5))
    assert zone.sign == 1.0 and zone.hazard_front_m == pytest.approx(102.5)


@pytest.mark.parametrize(("field", "value", "match"), [
    ("offset_m", -0.1, "offset_m"), ("ramp_m", 0.0, "ramp_m"), ("slow_speed_mps", 0.0, "slow_speed_mps"),
    ("band_m", 3.0, "band_m"), ("knot_spacing_m", 0.0, "knot_spacing_m"),
])
def test_settings_out_of_range_are_refused(field, value, match):
    with pytest.raises(InvalidInputError, match=match):
        MoveOverSettings(**{field: value})


@settings(max_examples=60, deadline=None)
@given(x=st.floats(0.0, 2.0), ego=st.floats(0.0, 140.0), rears=st.lists(st.floats(60.0, 160.0), min_size=1,
                                                                      max_size=4),
       speed=st.floats(0.0, 18.0))
def test_corridor_invariants(x, ego, rears, speed):
    """Wherever bounded, the corridor is the body plus its band, shifted by 0..X away from the hazards."""
    hazards = tuple(hazard(r + 2.5) for r in rears)
    envelope = MoveOverGenerator(FRONT_M, OVERHANG_M, WIDTH_M, MoveOverSettings(offset_m=x)).generate(
        context(ego, hazards, speed))
    if envelope is None:
        return
    lo, hi = envelope.lateral_lower_m, envelope.lateral_upper_m
    bounded = np.isfinite(lo)
    assert np.array_equal(bounded, np.isfinite(hi))
    assert hi[bounded] - lo[bounded] == pytest.approx(np.full(bounded.sum(), WIDTH_M + 0.2))
    centre = 0.5 * (lo[bounded] + hi[bounded])
    assert np.all(centre >= -1e-12) and np.all(centre <= x + 1e-12)
