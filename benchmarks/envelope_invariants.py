"""What every combined learned envelope must keep, checked on random kerb layouts.

A *layout* is a straight road (one- or two-way, one or two lanes), 1-8 parked vehicles of mixed
size at either kerb (gaps of 0-15 m, and overlaps, as perception reports them) and an ego
before, beside or between them. :func:`layout_violations` checks the generator's envelope for
it against the hazards' own (single-hazard) envelopes and boxes, at the knots (the envelope is
linear between them, so what holds at both ends of a segment holds along it). A knot is
*beside* a hazard when a segment next to it overlaps the hazard's box along the road, and on
the *bridge* between two consecutive hazards when such a segment overlaps the gap between
their boxes. The invariants:

1. **boxes**: beside a relevant hazard (next to the ego lane, :func:`constraints.relevant_hazards`)
   the body corridor stays out of its box (lower bound at least its flank on the right, upper
   at most it on the left);
2. **beside**: there the corridor is at least as offset as that hazard's own envelope;
3. **bridges**: no bound on a bridge is looser than the looser of the two hazards' own;
4. **hand-overs**: the joined mean path is each hazard's own mean path (its model curve, as
   alone) at its key-frames on its side of the hand-overs the paper's adapted D_thresh rule puts
   (:func:`constraints.multi_hazard.hand_over`);
5. **finite**: the bounds are finite wherever a relevant hazard's behaviour is active (from its
   D_thresh point to its last key-frame).

Invariants 2 and 3 cannot hold where hazards face each other with less room between what
their own envelopes ask than the car needs (two-way traffic is not the case; a one-lane street
with cars at both kerbs is). There the envelope must stop the car: at such knots the speed
upper bound is zero, except near the ego, where it is widened to admit the ego's own speed
(at most ``weight * v0``, the start blend). The check says so rather than skipping the knot.

``preempt bench envelope-invariants --examples N`` runs :func:`check_random_layouts`; the test
suite runs the same checks over layouts drawn by hypothesis.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from constraints import EnvelopeGenerator, HazardLike, relevant_hazards
from constraints.envelope import Envelope
from constraints.multi_hazard import hand_over, merge_rows
from preempt_base import InvalidInputError
from scenarios import Hazard, ReferencePath, Road

__all__ = ["EGO_PLACES", "InvariantReport", "Layout", "check_random_layouts", "draw_layout", "ego_position_m",
           "format_invariant_report", "layout_road", "layout_violations", "place_vehicles"]

EGO_PLACES = ("before", "beside", "between")
"""Where a layout puts the ego relative to its vehicles."""

_TOLERANCE_M = 1e-9
"""Rounding allowed in a comparison of bounds [m]."""


@dataclass(frozen=True)
class Layout:
    """One random kerb layout and the ego's state in it."""

    traffic: str
    """``"uni"`` or ``"bi"``."""
    n_lanes: int
    """Lanes of the road (1 or 2)."""
    hazards: tuple[Hazard, ...]
    """The parked vehicles."""
    ego_s_m: float
    """Ego position along the road [m]."""
    ego_d_m: float
    """Ego lateral offset [m] (within 0.3 m of its lane's centre, clear of every box)."""
    ego_heading_rad: float
    """Ego heading relative to the road [rad]."""
    ego_speed_mps: float
    """Ego speed [m/s]."""

    def __post_init__(self) -> None:
        if self.traffic not in ("uni", "bi"):
            raise InvalidInputError(f"traffic must be 'uni' or 'bi', got {self.traffic!r}")
        if self.n_lanes not in (1, 2):
            raise InvalidInputError(f"n_lanes must be 1 or 2, got {self.n_lanes!r}")
        if not 1 <= len(self.hazards) <= 8:
            raise InvalidInputError(f"a layout has 1-8 vehicles, got {len(self.hazards)}")


def layout_road(traffic: str, n_lanes: int) -> Road:
    """The straight road of a layout (600 m, 3.5 m lanes: the generator's default lane width)."""
    return Road(ReferencePath.straight(600.0), n_lanes=n_lanes, traffic=traffic)  # type: ignore[arg-type]


def place_vehicles(road: Road, vehicles: Sequence[tuple[str, float, float, float, str]],
                   left_offset_m: float = 0.0) -> tuple[Hazard, ...]:
    """Park ``(side, length, width, gap before, closeness)`` vehicles kerb by kerb from s = 100 m.

    Each kerb is filled in order, a vehicle ``gap`` [m] after the previous one's front on the
    same kerb (negative: overlapping boxes); the left kerb starts ``left_offset_m`` later.
    """
    cursor = {"right": 100.0, "left": 100.0 + left_offset_m}
    hazards = []
    for side, length, width, gap, closeness in vehicles:
        centre = cursor[side] + gap + 0.5 * length
        hazards.append(Hazard.parked(road, centre, "car", closeness, side, length_m=length, width_m=width))
        cursor[side] = centre + 0.5 * length
    return tuple(hazards)


def ego_position_m(hazards: Sequence[Hazard], place: str, fraction: float) -> float:
    """An ego position ``before`` (up to 60 m), ``beside`` or ``between`` the vehicles.

    ``fraction`` in [0, 1] picks the position within the stretch (the vehicle or gap by its
    rank, then the place along it); a layout without a gap puts ``between`` beside.
    """
    ordered = sorted(hazards, key=lambda h: h.rear_s_m)
    if place == "before":
        return ordered[0].rear_s_m - 60.0 * fraction
    stretches = [(h.rear_s_m, h.front_s_m) for h in ordered]
    if place == "between":
        gaps = [(a.front_s_m, b.rear_s_m) for a, b in itertools.pairwise(ordered)
                if b.rear_s_m > a.front_s_m]
        stretches = gaps or stretches
    elif place != "beside":
        raise InvalidInputError(f"place must be one of {list(EGO_PLACES)}, got {place!r}")
    position = min(fraction, 1.0 - 1e-12) * len(stretches)
    low, high = stretches[int(position)]
    return low + (position - int(position)) * (high - low)


def draw_layout(rng: np.random.Generator) -> Layout:
    """A layout drawn from the ranges of the module docstring."""
    traffic = "uni" if rng.random() < 0.5 else "bi"
    # One lane on half the one-way streets: there cars at the left kerb are next to the lane.
    n_lanes = 1 if traffic == "uni" and rng.random() < 0.5 else 2
    road = layout_road(traffic, n_lanes)
    vehicles = [(str(rng.choice(["right", "right", "left"])), float(rng.uniform(3.5, 14.0)),
                 float(rng.uniform(1.6, 2.6)),
                 float(rng.uniform(0.0, 15.0)) if rng.random() < 0.85 else float(rng.uniform(-3.0, 0.0)),
                 str(rng.choice(["near", "far"]))) for _ in range(int(rng.integers(1, 9)))]
    hazards = place_vehicles(road, vehicles, float(rng.uniform(-15.0, 15.0)))
    place = str(rng.choice(EGO_PLACES))
    return Layout(traffic, n_lanes, hazards, ego_position_m(hazards, place, float(rng.random())),
                  float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.05, 0.05)),
                  float(rng.uniform(2.0, 18.0)))


def _neighbour_segments(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The far ends of the two segments next to each knot (the knot itself at the grid's ends)."""
    return np.concatenate([s[:1], s[:-1]]), np.concatenate([s[1:], s[-1:]])


def layout_violations(generator: EnvelopeGenerator, layout: Layout) -> list[str]:
    """Every invariant of the module docstring that the envelope for ``layout`` breaks (empty: none)."""
    road = layout_road(layout.traffic, layout.n_lanes)
    ego = (layout.ego_s_m, layout.ego_d_m, layout.ego_heading_rad, layout.ego_speed_mps)

    def envelope(hazards: Sequence[Hazard]) -> Envelope:
        return generator.generate(*ego, hazards, layout.traffic, road=road)

    combined = envelope(layout.hazards)
    s, lower, upper = combined.s_m, combined.lateral_lower_m, combined.lateral_upper_m
    speed_upper = combined.speed_upper_mps
    relevant = sorted(relevant_hazards(layout.hazards, road.lane_width_m,
                                       generator.settings.hazard_relevance_m), key=lambda h: h.s_m)
    own = [envelope([h]) for h in relevant]
    seg_lo, seg_hi = _neighbour_segments(s)
    st = generator.settings
    blend = max(layout.ego_speed_mps * st.start_blend_time_s, st.min_start_blend_m)
    weight = np.clip(1.0 - (s - layout.ego_s_m) / blend, 0.0, 1.0) if blend > 0 else np.zeros(s.size)
    # Where a hazard's own envelope cannot be kept, the car must be stopped before the knot.
    stopped = speed_upper <= weight * layout.ego_speed_mps + _TOLERANCE_M
    problems: list[str] = []

    def report(name: str, bad: np.ndarray) -> None:
        if bad.any():
            i = int(np.argmax(bad))
            problems.append(f"{name} at s = {s[i]:.2f} m (lower {lower[i]:.3f}, upper {upper[i]:.3f} m, "
                            f"speed upper {speed_upper[i]:.2f} m/s)")

    for hazard, alone in zip(relevant, own, strict=True):
        beside = (seg_lo <= hazard.front_s_m) & (seg_hi >= hazard.rear_s_m)
        if hazard.side == "right":
            flank = hazard.d_m + 0.5 * hazard.width_m
            report(f"box of the hazard at {hazard.s_m:.1f} m admitted",
                   beside & (lower < flank - _TOLERANCE_M))
            report(f"less offset than the hazard at {hazard.s_m:.1f} m alone",
                   beside & (lower < alone.lateral_lower_m - _TOLERANCE_M) & ~stopped)
        else:
            flank = hazard.d_m - 0.5 * hazard.width_m
            report(f"box of the hazard at {hazard.s_m:.1f} m admitted",
                   beside & (upper > flank + _TOLERANCE_M))
            report(f"less offset than the hazard at {hazard.s_m:.1f} m alone",
                   beside & (upper > alone.lateral_upper_m + _TOLERANCE_M) & ~stopped)
    for index in range(len(relevant) - 1):
        a, b = relevant[index], relevant[index + 1]
        if a.front_s_m >= b.rear_s_m:
            continue
        bridge = (seg_lo <= b.rear_s_m) & (seg_hi >= a.front_s_m)
        floor = np.minimum(own[index].lateral_lower_m, own[index + 1].lateral_lower_m)
        ceiling = np.maximum(own[index].lateral_upper_m, own[index + 1].lateral_upper_m)
        report(f"bridge {a.s_m:.1f} -> {b.s_m:.1f} m looser than both",
               bridge & ((lower < floor - _TOLERANCE_M) | (upper > ceiling + _TOLERANCE_M)) & ~stopped)
    choices = [generator.choose_model(h, layout.traffic, road.lane_width_m) for h in relevant]
    active = np.zeros(s.size, bool)
    for hazard, choice in zip(relevant, choices, strict=True):
        model = choice.model
        active |= (s >= hazard.s_m - model.d_thresh_m) & (s <= hazard.s_m + model.keyframe_y_m[-1])
    report("bound not finite where a hazard is active",
           active & ~(np.isfinite(lower) & np.isfinite(upper) & np.isfinite(speed_upper)))
    occluders: Sequence[HazardLike] = relevant
    if st.row_merge_gap_m is not None:
        occluders = merge_rows(relevant, st.row_merge_gap_m, st.row_min_vehicles)
    if len(occluders) > 1:
        problems.extend(_hand_over_violations(generator, occluders, layout.traffic, road.lane_width_m))
    return problems


def _hand_over_violations(generator: EnvelopeGenerator, occluders: Sequence[HazardLike],
                          road_type: str, lane_width_m: float) -> list[str]:
    """Key-frames that the joined mean path does not follow on their occluder's side of the hand-overs.

    Occluders are the relevant hazards, with rows merged as the generator's settings say.
    """
    choices = [generator.choose_model(h, road_type, lane_width_m) for h in occluders]
    points = [-np.inf]
    for a, b, ca, cb in zip(occluders[:-1], occluders[1:], choices[:-1], choices[1:], strict=True):
        handed = hand_over(a.s_m, a.length_m, float(ca.road_offset_m(ca.model.active_end_m)),
                           b.s_m, b.length_m, -float(cb.road_offset_m(-cb.model.d_thresh_m)))
        points.append(max(handed.s_m, points[-1]))
    points.append(np.inf)
    problems = []
    for index, (hazard, choice) in enumerate(zip(occluders, choices, strict=True)):
        model = choice.model
        key_s = hazard.s_m + choice.road_offset_m(model.keyframe_y_m)
        start = hazard.s_m + float(choice.road_offset_m(-model.d_thresh_m))
        # Its key-frames from its D_thresh point on (before it, the hazard alone restricts
        # nothing: its own curve is held there) on its side of the hand-overs; a key-frame
        # within 1 mm of a hand-over may be the neighbour's.
        mine = (key_s >= max(points[index], start)) & (key_s < points[index + 1])
        mine &= (np.abs(key_s - points[index]) > 1e-3) & (np.abs(key_s - points[index + 1]) > 1e-3)
        if not mine.any():
            continue
        joined = generator.mean_profile(key_s[mine], occluders, road_type, lane_width_m)
        alone = generator.mean_profile(key_s[mine], [hazard], road_type, lane_width_m)
        if joined is None or alone is None:
            return ["no joined behaviour for relevant hazards"]
        off = np.abs(joined[0] - alone[0])
        if (off > 1e-6).any():
            problems.append(f"hand-over: the joined path leaves the hazard at {hazard.s_m:.1f} m's own "
                            f"key-frame at s = {key_s[mine][int(np.argmax(off))]:.2f} m by {off.max():.3f} m")
    return problems


@dataclass(frozen=True)
class InvariantReport:
    """Result of :func:`check_random_layouts`."""

    layouts: int
    """Layouts checked."""
    failing: tuple[tuple[int, str], ...]
    """``(layout index, first violation)`` of each failing layout."""
    stopped_layouts: int
    """Layouts whose envelope stops the car somewhere (hazards facing each other, no room)."""
    seed: int
    """Seed of the draws (layout ``i`` is drawn from ``[seed, i]``)."""


def check_random_layouts(examples: int, seed: int = 0, generator: EnvelopeGenerator | None = None
                         ) -> InvariantReport:
    """Check :func:`layout_violations` on ``examples`` layouts drawn by :func:`draw_layout`."""
    if not isinstance(examples, int) or examples < 1:
        raise InvalidInputError(f"examples must be a positive integer, got {examples!r}")
    if generator is None:
        from constraints import default_models

        generator = EnvelopeGenerator(default_models())
    failing, stopped = [], 0
    for index in range(examples):
        layout = draw_layout(np.random.default_rng([seed, index]))
        problems = layout_violations(generator, layout)
        if problems:
            failing.append((index, problems[0]))
        road = layout_road(layout.traffic, layout.n_lanes)
        env = generator.generate(layout.ego_s_m, layout.ego_d_m, layout.ego_heading_rad,
                                 layout.ego_speed_mps, layout.hazards, layout.traffic, road=road)
        stopped += bool((env.speed_upper_mps == 0.0).any())
    return InvariantReport(examples, tuple(failing), stopped, seed)


def format_invariant_report(report: InvariantReport) -> str:
    """A plain-text summary."""
    lines = [f"{report.layouts} random layouts (seed {report.seed}): {len(report.failing)} failing, "
             f"{report.stopped_layouts} with a stop where hazards leave no room"]
    lines += [f"  layout {index}: {problem}" for index, problem in report.failing[:20]]
    return "\n".join(lines)
