"""Scenario families: named generators of scenarios, one registry for every command.

A family turns a *variation* (a non-negative integer) into a :class:`~scenarios.ScenarioSpec`.
An episode of the closed-loop benchmark is ``(family, variation, policy, seed)``.

* the 8 study scenarios (``"van-near-uni"`` ...), exactly as in the study (variation ignored);
* out-of-training cases the paper shows: ``two-hazards-gap`` (two hazards in sequence whose
  boxes do not overlap), ``two-hazards-overlap`` (boxes overlapping along the road),
  ``three-hazards`` and ``bi-oncoming`` (a two-way road with a stream of oncoming cars);
* ``random``: variation ``i`` draws, from its own seed, the road type, curvature, hazard
  kinds, closeness, side, count and gaps, the speed limit and start speed, and the
  pedestrian's trigger time and walking speed;
* ``network``: variation ``i`` drives street ``i mod n`` of the default road network
  (:func:`scenarios.default_network`) with a pedestrian behind one of its hazards;
* ``parked-row``: variation ``i`` draws a row of 4-12 parked cars of mixed sizes at the right
  kerb with gaps of 0.5-3 m, and a pedestrian who may step out of any gap (:func:`parked_row`).

The pedestrian walks out with probability 0.3, as in the study (``emergence`` changes it; 1.0
gives efficient paired runs); the episode's seed decides. The study scenarios keep the study's
pedestrian (walks out when the ego is 2 s away); the out-of-training cases use a later one
(1.2 s), and random and network variations draw the time from [0.6, 2.0] s. ``trigger="aimed"``
times every pedestrian at the car's footprint instead (:class:`scenarios.Pedestrian`).

Given a ``seed``, :func:`family_scenario` jitters the scene (:func:`jitter_scenario`): every
episode of a benchmark is then a distinct scene, reproducible from ``(family, variation,
seed)`` and the same for every policy, so paired comparisons stay paired. The ranges are
:data:`JITTER_RANGES`.

A new family is one function ``variation -> ScenarioSpec`` decorated with
:func:`register_family` in this module (or in the user's code before it is looked up).
:func:`resolve_scenario` is what every command that takes ``--scenario`` uses: a study name, a
family with an optional ``:variation``, or a scenario file.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from preempt_base import InvalidInputError, Registry
from scenarios.io import load_scenario, scenario_suffixes
from scenarios.network import default_network
from scenarios.objects import Hazard, OncomingVehicle, Pedestrian
from scenarios.road import PathSegment, ReferencePath, Road, Traffic
from scenarios.spec import STUDY_SCENARIO_NAMES, ScenarioSpec, study_scenario

__all__ = ["FAMILIES", "JITTER_RANGES", "OOTD_FAMILIES", "PARKED_ROW_CARS", "PARKED_ROW_GAPS_M",
           "family_names", "family_scenario", "is_parked_row", "jitter_scenario", "parked_row",
           "register_family", "resolve_scenario"]

FamilyFunction = Callable[[int], ScenarioSpec]
"""Builds the scenario of one variation."""

FAMILIES: Registry[FamilyFunction] = Registry("scenario family")
"""Scenario families by name, in the order of registration."""

OOTD_FAMILIES = ("two-hazards-gap", "two-hazards-overlap", "three-hazards", "bi-oncoming")
"""The out-of-training families."""

_EMERGENCE = 0.3


def register_family(name: str) -> Callable[[FamilyFunction], FamilyFunction]:
    """Register a scenario family under ``name`` (a decorator).

    Parameters
    ----------
    name
        The family's name (not yet taken).
    """
    return FAMILIES.register(name)


def family_names() -> tuple[str, ...]:
    """The registered family names, in the order of registration."""
    return FAMILIES.names()


_OOTD_TTA_S = 1.2
_RUN_OUT_M = 35.0
_APPROACH_M = 90.0


def _scenario(name: str, road: Road, hazards: list[Hazard], ped_hazard: int, *, tta_s: float = 2.0,
              walking_mps: float = 1.4, start_speed_mps: float = 10.0,
              oncoming: Sequence[OncomingVehicle] = (), approach_m: float = _APPROACH_M) -> ScenarioSpec:
    first = min(h.rear_s_m for h in hazards)
    last = max(h.front_s_m for h in hazards)
    start = max(first - approach_m, 0.0)
    return ScenarioSpec(
        name=name, road=road, hazards=tuple(hazards),
        pedestrians=(Pedestrian(hazard_index=ped_hazard, emergence_probability=_EMERGENCE,
                                trigger_tta_s=tta_s, walking_speed_mps=walking_mps),),
        oncoming=tuple(oncoming), ego_start_s_m=start, ego_start_speed_mps=start_speed_mps,
        end_s_m=min(last + _RUN_OUT_M, road.reference_path.length_m),
        max_duration_s=60.0,
    )


def _straight_road(traffic: Traffic, length_m: float = 260.0, speed_limit_mps: float = 11.2) -> Road:
    return Road(ReferencePath.straight(length_m), traffic=traffic, speed_limit_mps=speed_limit_mps,
                name=f"straight-{traffic}")


def _ootd(family: str, variation: int = 0) -> ScenarioSpec:
    if family == "bi-oncoming":
        road = _straight_road("bi")
        hazard = Hazard.parked(road, 110.0, "truck", "near")
        cars = [OncomingVehicle(s_start_m=150.0 + 35.0 * k, lane=1, speed_mps=9.0) for k in range(4)]
        return _scenario(family, road, [hazard], 0, oncoming=cars, tta_s=_OOTD_TTA_S)
    road = _straight_road("uni")
    if family == "two-hazards-gap":
        hazards = [Hazard.parked(road, 110.0, "van", "near"), Hazard.parked(road, 124.0, "truck", "near")]
    elif family == "two-hazards-overlap":
        hazards = [Hazard.parked(road, 110.0, "truck", "far"), Hazard.parked(road, 116.0, "van", "near")]
    elif family == "three-hazards":
        hazards = [Hazard.parked(road, 110.0, "van", "near"), Hazard.parked(road, 122.0, "van", "far"),
                   Hazard.parked(road, 136.0, "truck", "near")]
    else:
        raise InvalidInputError(f"unknown out-of-training family {family!r}; "
                                f"choose one of {list(OOTD_FAMILIES)}")
    return _scenario(family, road, hazards, len(hazards) - 1, tta_s=_OOTD_TTA_S)


def _random(variation: int) -> ScenarioSpec:
    rng = np.random.default_rng([variation, 1234])
    traffic: Traffic = "bi" if rng.random() < 0.5 else "uni"
    limit = float(rng.uniform(8.5, 13.9))
    curvature = float(rng.choice([0.0, 0.0, rng.uniform(-0.008, 0.008)]))
    # Left: parked at the left curb of a one-way street (the far side from the ego's lane).
    side = "left" if traffic == "uni" and rng.random() < 0.2 else "right"
    path = ReferencePath([PathSegment(60.0, 0.0), PathSegment(60.0, curvature), PathSegment(160.0, 0.0)])
    road = Road(path, n_lanes=2, traffic=traffic, speed_limit_mps=limit, name=f"random-{variation}")
    n_hazards = int(rng.choice([1, 1, 2, 3]))
    hazards, s = [], float(rng.uniform(100.0, 120.0))
    for _ in range(n_hazards):
        kind = str(rng.choice(["van", "truck"]))
        closeness = str(rng.choice(["near", "far"]))
        hazard = Hazard.parked(road, s, kind, closeness, side)
        hazards.append(hazard)
        s = hazard.front_s_m + float(rng.uniform(0.5, 15.0)) + 0.5 * 9.0
    oncoming: tuple[OncomingVehicle, ...] = ()
    if road.traffic == "bi":
        oncoming = (OncomingVehicle(s_start_m=hazards[0].s_m + float(rng.uniform(40.0, 120.0)), lane=1,
                                    speed_mps=float(rng.uniform(7.0, 11.0))),)
    return _scenario(f"random-{variation}", road, hazards, int(rng.integers(n_hazards)),
                     tta_s=float(rng.uniform(0.6, 2.0)), walking_mps=float(rng.uniform(1.0, 1.8)),
                     start_speed_mps=float(min(limit, rng.uniform(7.0, 12.0))), oncoming=oncoming)


PARKED_ROW_CARS = (4, 12)
"""Fewest and most cars of a ``parked-row`` variation."""
PARKED_ROW_GAPS_M = (0.5, 3.0)
"""Range of the gaps between consecutive cars of a row [m]."""
_ROW_SIZES_M = ((3.6, 1.65), (4.3, 1.8), (4.7, 1.85), (5.0, 1.95), (5.2, 2.0), (6.0, 2.1))
"""(length, width) of the kinds of a row [m]: small, compact and mid-size cars, an estate or
SUV, a van and a long van; drawn with equal probability, then each within +/-0.2 m."""


def is_parked_row(scenario_name: str) -> bool:
    """Whether a scenario name is one of the ``parked-row`` family's (``parked-row-N``).

    Parameters
    ----------
    scenario_name
        A scenario's name.

    Returns
    -------
    bool
        True for ``parked-row-`` followed by a variation number.
    """
    head, _, number = scenario_name.rpartition("-")
    return head == "parked-row" and number.isdigit()


def parked_row(variation: int) -> ScenarioSpec:
    """A row of 4-12 parked cars of mixed sizes at the right kerb, gaps of 0.5-3 m between them.

    Variation ``i`` draws, from its own seed, the road type, the number of cars, each one's
    size and the gap before it, the row's closeness to the lane, the speed limit and start
    speed, and the gap the pedestrian steps out of (after any car of the row, the last one
    included) with its trigger time and walking speed.
    """
    rng = np.random.default_rng([variation, 4321])
    traffic: Traffic = "bi" if rng.random() < 0.5 else "uni"
    limit = float(rng.uniform(8.5, 13.9))
    road = _straight_road(traffic, 320.0, limit)
    road = dataclasses.replace(road, name=f"parked-row-{variation}")
    closeness = "near" if rng.random() < 0.5 else "far"
    hazards, rear = [], float(rng.uniform(100.0, 120.0))
    for _ in range(int(rng.integers(PARKED_ROW_CARS[0], PARKED_ROW_CARS[1] + 1))):
        length, width = _ROW_SIZES_M[int(rng.integers(len(_ROW_SIZES_M)))]
        length, width = length + float(rng.uniform(-0.2, 0.2)), width + float(rng.uniform(-0.1, 0.1))
        hazards.append(Hazard.parked(road, rear + 0.5 * length, "car", closeness, "right", length, width))
        rear += length + float(rng.uniform(*PARKED_ROW_GAPS_M))
    oncoming: tuple[OncomingVehicle, ...] = ()
    if traffic == "bi":
        oncoming = (OncomingVehicle(s_start_m=hazards[0].s_m + float(rng.uniform(60.0, 160.0)), lane=1,
                                    speed_mps=float(rng.uniform(7.0, 11.0))),)
    return _scenario(f"parked-row-{variation}", road, hazards, int(rng.integers(len(hazards))),
                     tta_s=float(rng.uniform(0.6, 2.0)), walking_mps=float(rng.uniform(1.0, 1.8)),
                     start_speed_mps=float(min(limit, rng.uniform(7.0, 12.0))), oncoming=oncoming)


def _network(variation: int) -> ScenarioSpec:
    network = default_network()
    segments = [network.segment(i, forward) for i, street in enumerate(network.streets)
                for forward in ((True, False) if street.traffic == "bi" else (True,))]
    segments = [seg for seg in segments if any(h[1] < 0 for h in seg.hazards)]
    segment = segments[variation % len(segments)]
    road = segment.road()
    hazards = segment.hazard_objects()
    right = [i for i, h in enumerate(hazards) if h.side == "right"]
    rng = np.random.default_rng([variation, 99])
    oncoming: tuple[OncomingVehicle, ...] = ()
    if road.traffic == "bi":
        oncoming = (OncomingVehicle(s_start_m=segment.length_m, lane=1, speed_mps=9.0),)
    spec = _scenario(f"network-{segment.street.name.replace(' ', '-').lower()}"
                     f"-{'fwd' if segment.forward else 'rev'}", road, hazards, int(rng.choice(right)),
                     tta_s=float(rng.uniform(0.6, 2.0)), start_speed_mps=min(10.0, road.speed_limit_mps),
                     oncoming=oncoming, approach_m=min(hazards[0].rear_s_m, _APPROACH_M))
    return spec


def _study_family(name: str) -> FamilyFunction:
    def family(variation: int) -> ScenarioSpec:
        return study_scenario(name, emergence_probability=_EMERGENCE)

    return family


def _ootd_family(name: str) -> FamilyFunction:
    def family(variation: int) -> ScenarioSpec:
        return _ootd(name, variation)

    return family


for _name in STUDY_SCENARIO_NAMES:
    register_family(_name)(_study_family(_name))
for _name in OOTD_FAMILIES:
    register_family(_name)(_ootd_family(_name))
register_family("random")(_random)
register_family("network")(_network)
register_family("parked-row")(parked_row)


JITTER_RANGES: dict[str, tuple[float, float]] = {
    "lane_width_m": (3.0, 3.75),
    "hazard_shift_m": (-5.0, 5.0),
    "hazard_each_m": (-0.5, 0.5),
    "hazard_lateral_m": (-0.15, 0.15),
    "pedestrian_tta_factor": (0.75, 1.25),
    "pedestrian_gap_m": (0.2, 0.8),
    "walking_speed_mps": (1.1, 1.7),
    "aim_fraction": (0.25, 0.75),
    "ego_speed_factor": (0.85, 1.1),
    "speed_limit_factor": (0.92, 1.08),
    "oncoming_shift_m": (-10.0, 10.0),
    "oncoming_speed_factor": (0.85, 1.15),
}
"""Ranges of the per-episode jitter (uniform draws). Lane widths of urban streets are
3.0-3.75 m; the whole group of hazards moves along the road and each one a little on its own,
and sideways relative to its curb (``closeness`` keeps its meaning); the pedestrian's trigger
time is scaled, its start gap and walking speed drawn (adults cross at 1.1-1.7 m/s), and an
aimed pedestrian is aimed at 25-75 % of the car's width (Euro NCAP's impact points); the ego's
start speed and the speed limit are scaled; oncoming cars start and drive differently."""


def _u(rng: np.random.Generator, key: str) -> float:
    low, high = JITTER_RANGES[key]
    return float(rng.uniform(low, high))


def jitter_scenario(spec: ScenarioSpec, seed: int) -> ScenarioSpec:
    """The scene of ``spec`` with every quantity in :data:`JITTER_RANGES` drawn from ``seed``.

    The draws come from their own stream (seeded by the seed and the scenario's name), so they
    do not depend on the policy or on the world's own draws (whether the pedestrian walks out).

    Parameters
    ----------
    spec
        The scene to vary.
    seed
        Seed of the draws; the same seed gives the same scene.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInputError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng([int(seed), zlib.crc32(spec.name.encode()), 7919])
    old = spec.road
    road = dataclasses.replace(old, lane_width_m=_u(rng, "lane_width_m"),
                               speed_limit_mps=old.speed_limit_mps * _u(rng, "speed_limit_factor"))
    shift = _u(rng, "hazard_shift_m")
    hazards = []
    for h in spec.hazards:
        # Keep the hazard where it stands relative to its own curb, then nudge it sideways.
        edge_change = (road.right_edge_d_m - old.right_edge_d_m if h.side == "right"
                       else road.left_edge_d_m - old.left_edge_d_m)
        outward = -1.0 if h.side == "right" else 1.0
        d = h.d_m + edge_change + outward * _u(rng, "hazard_lateral_m")
        hazards.append(dataclasses.replace(h, s_m=h.s_m + shift + _u(rng, "hazard_each_m"), d_m=d))
    pedestrians = []
    for p in spec.pedestrians:
        tta = None if p.trigger_tta_s is None else p.trigger_tta_s * _u(rng, "pedestrian_tta_factor")
        pedestrians.append(dataclasses.replace(
            p, trigger_tta_s=tta, gap_m=_u(rng, "pedestrian_gap_m"),
            walking_speed_mps=_u(rng, "walking_speed_mps"), aim_fraction=_u(rng, "aim_fraction")))
    oncoming = [dataclasses.replace(c, s_start_m=c.s_start_m + _u(rng, "oncoming_shift_m"),
                                    speed_mps=c.speed_mps * _u(rng, "oncoming_speed_factor"))
                for c in spec.oncoming]
    start_speed = min(spec.ego_start_speed_mps * _u(rng, "ego_speed_factor"), road.speed_limit_mps)
    end = min(spec.end_s_m + max(shift, 0.0), road.reference_path.length_m)
    return dataclasses.replace(spec, road=road, hazards=tuple(hazards), pedestrians=tuple(pedestrians),
                               oncoming=tuple(oncoming), ego_start_speed_mps=start_speed, end_s_m=end)


def family_scenario(family: str, variation: int = 0, *, seed: int | None = None,
                    emergence: float | None = None, trigger: str | None = None) -> ScenarioSpec:
    """The scenario of one family and variation (see the module docstring).

    Parameters
    ----------
    family, variation
        Which scene.
    seed
        Jitter the scene from this seed (:func:`jitter_scenario`); None keeps it exact.
    emergence
        Probability that each pedestrian walks out; None keeps the family's (0.3).
    trigger
        ``"tta"`` or ``"aimed"`` for every pedestrian; None keeps the family's (``"tta"``).
    """
    function = FAMILIES.lookup(family)
    if isinstance(variation, bool) or not isinstance(variation, (int, np.integer)) or variation < 0:
        raise InvalidInputError(f"variation must be a non-negative integer, got {variation!r}")
    spec = function(int(variation))
    changes: dict[str, object] = {}
    if emergence is not None:
        changes["emergence_probability"] = emergence
    if trigger is not None:
        changes["trigger"] = trigger
    if changes:  # Pedestrian validates the values
        spec = dataclasses.replace(spec, pedestrians=tuple(dataclasses.replace(p, **changes)  # type: ignore[arg-type]
                                                           for p in spec.pedestrians))
    return spec if seed is None else jitter_scenario(spec, seed)


def resolve_scenario(text: str | Path) -> ScenarioSpec:
    """A scenario from what a user typed: a file path, a family name, or ``family:variation``.

    Parameters
    ----------
    text
        A scenario file's path, a family name, or ``family:variation``.

    Raises
    ------
    InvalidInputError
        For a name that is neither a file nor a registered family.
    ScenarioFileError
        For a file that does not load.
    """
    value = str(text)
    path = Path(value)
    if path.suffix.lower() in scenario_suffixes() or path.exists():
        return load_scenario(path)
    family, _, variation = value.partition(":")
    if family not in FAMILIES:
        raise InvalidInputError(f"--scenario {value!r} is neither a file nor a scenario family; "
                                f"families: {', '.join(FAMILIES)}")
    if variation and not variation.isdigit():
        raise InvalidInputError(f"--scenario {value!r}: the variation after ':' must be a non-negative "
                                "integer")
    return family_scenario(family, int(variation) if variation else 0)
