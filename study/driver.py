"""A human-like simulated driver for the hazard study and as the closed loop's "human" policy.

Behaviour, per hazard in driving order
--------------------------------------
* **Onset.** ``D_thresh`` (:meth:`DriverParams.onset_distance_m`) is where the path visibly
  departs, the quantity the paper measures; it depends on the traffic condition and shifts with
  the hazard's size and closeness. The plan is made a little earlier, so that the departure the
  study's onset estimator finds after the preview and the steering lag is ``D_thresh``
  (:meth:`SimulatedDriver._trigger_distance_m`).
* **Rows.** Three or more parked vehicles at one kerb at most 4 m apart are one occluder, by the
  rule the learned constraints use (:mod:`scenarios.rows`): met like the first vehicle, passed
  with the offset its most intruding vehicle needs, held past the last one's front.
* **Lateral target.** The driver wants ``clearance`` metres (more for large and near hazards)
  between its body and the hazard's lane-side flank, limited to the road: on a two-way road it
  may cross the lane line by at most ``max_intrusion_bi_m`` (oncoming traffic), on a one-way
  road by ``max_intrusion_uni_m``.
* **Profile.** The lateral reference moves to the target along a ramp that starts at the
  driver's preview point and is complete at ``y_end`` (hazard frame,
  :meth:`DriverParams.evasion_end_m`: like the onset, it depends on the traffic condition and
  shifts with the hazard's size and closeness). The ramp (:func:`evasion_ramp`) bends gently
  and evenly at first (a parabola, so the path departs as the onset estimator assumes) and
  hardest as it lines up, so the path has one dominant bend. The offset is held until the car
  itself is ``hold_distance_m`` past the hazard's front, then returns to the lane centre over
  ``return_distance_m``. With several hazards the largest evasion towards each side wins.
* **Steering.** Pure pursuit on the reference ``lookahead_time_s`` ahead, low-pass filtered
  with ``steering_time_constant_s``, plus Ornstein-Uhlenbeck steering-rate noise.
* **Speed.** Cruise speed, reduced by a fraction near each hazard (more for large and near
  ones). A pedestrian in or close to the path is braked for at ``brake_decel_mps2`` after the
  driver's ``reaction_time_s`` from first sight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios.objects import Hazard
from scenarios.road import Road
from scenarios.rows import ROW_MERGE_GAP_M, ROW_MIN_VEHICLES, RowOccluder, merge_rows
from scenarios.spec import ScenarioSpec
from scenarios.world import ObservedObject
from vehicle import VehicleParams

__all__ = ["DriverParams", "SimulatedDriver", "evasion_ramp", "hazard_size_index"]

_SMALL_LENGTH_M = 5.2
_LARGE_LENGTH_M = 9.0
_MIN_LOOKAHEAD_M = 4.0
_SPEED_GAIN_1PS = 0.8
_MAX_COMFORT_ACCEL_MPS2 = 1.5
_MAX_COMFORT_DECEL_MPS2 = 3.0
_ROAD_MARGIN_M = 0.15
# Fraction of the evasion ramp that is the parabolic start; the rest is the closing bend. At 2/3
# the closing bend is pi times as sharp as the start (pi p / (2 (1 - p))), so the path's largest
# curvature is where the evasion completes, also in a mean over drivers whose starts spread.
_RAMP_START_FRACTION = 2.0 / 3.0
# How far after the plan is made the onset estimator finds the path's departure, per metre of
# preview and of ramp (see SimulatedDriver._trigger_distance_m).
_DEPARTURE_LAG_PREVIEW = 0.2
_DEPARTURE_LAG_RAMP = 0.2


def evasion_ramp(u: np.ndarray | float) -> np.ndarray:
    """Shape of an evasion: 0 at ``u <= 0``, 1 at ``u >= 1``, zero slope at both ends.

    The second derivative is ``2 / p`` on ``[0, p]`` (a parabola, ``u^2 / p``), then a negative
    half-sine lobe on ``[p, 1]`` of peak ``pi / (1 - p)``, with ``p = 2 / 3``. Unlike a half-cosine,
    whose bends at the start and the end are equally sharp (so the argmax of the curvature jumps
    between them from one draw to the next), this one has a single sharpest bend, near the end,
    and its start is the hinge ``a (y - y0)^2`` that the study's onset estimator fits.

    Parameters
    ----------
    u
        Progress along the ramp (0 at its start, 1 at its end); values outside are clipped.

    Returns
    -------
    numpy.ndarray
        The fraction of the full offset reached at ``u``.
    """
    p = _RAMP_START_FRACTION
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    v = np.clip((u - p) / (1.0 - p), 0.0, 1.0)
    closing = p + 2.0 * (u - p) - (1.0 - p) * (v - np.sin(math.pi * v) / math.pi)
    return np.where(u <= p, u * u / p, closing)


def hazard_size_index(hazard: Hazard) -> float:
    """0 for a van-sized (5.2 m) hazard, 1 for a truck-sized (9 m) one, clipped to [0, 1]."""
    return min(max((hazard.length_m - _SMALL_LENGTH_M) / (_LARGE_LENGTH_M - _SMALL_LENGTH_M), 0.0), 1.0)


@dataclass(frozen=True)
class DriverParams:
    """One simulated person's driving style. Defaults are the default population's means."""

    d_thresh_uni_m: float = 37.4
    """Onset distance of the evasion on a one-way road, averaged over hazard types [m]."""
    d_thresh_bi_m: float = 14.1
    """Onset distance of the evasion on a two-way road, averaged over hazard types [m]."""
    d_thresh_size_effect_uni_m: float = 0.5
    """One-way road: onset for a large hazard minus that for a small one [m]."""
    d_thresh_size_effect_bi_m: float = -0.47
    """Two-way road: onset for a large hazard minus that for a small one [m]."""
    d_thresh_closeness_effect_uni_m: float = -5.5
    """One-way road: onset for a near hazard minus that for a far one [m]."""
    d_thresh_closeness_effect_bi_m: float = 2.5
    """Two-way road: onset for a near hazard minus that for a far one [m]."""
    clearance_uni_m: float = 2.0
    """Preferred gap between body and hazard flank on a one-way road [m]."""
    clearance_bi_m: float = 1.6
    """Preferred gap between body and hazard flank on a two-way road [m]."""
    clearance_size_effect_m: float = 0.4
    """Extra gap kept from a large hazard [m]."""
    clearance_near_effect_m: float = 0.4
    """Extra gap kept from a near hazard (one standing on the road) [m]."""
    max_intrusion_uni_m: float = 1.2
    """How far the body may cross into the next lane on a one-way road [m]."""
    max_intrusion_bi_m: float = 0.3
    """How far the body may cross into the oncoming lane on a two-way road [m]."""
    cruise_speed_mps: float = 10.5
    """Preferred speed on the free street [m/s]."""
    speed_reduction: float = 0.12
    """Fraction of the cruise speed given up next to a small, far hazard."""
    speed_reduction_size_effect: float = 0.05
    """Extra fraction given up next to a large hazard."""
    speed_reduction_near_effect: float = 0.05
    """Extra fraction given up next to a near hazard."""
    reaction_time_s: float = 1.1
    """Time from first sight of a pedestrian in the path to braking [s]."""
    brake_decel_mps2: float = 6.5
    """Deceleration when braking for a pedestrian [m/s^2]."""
    steering_time_constant_s: float = 0.25
    """Time constant of the steering low-pass (smoothness) [s]."""
    lookahead_time_s: float = 1.0
    """Preview time of the lateral controller [s]."""
    steering_noise_radps: float = 0.004
    """Standard deviation of the steering-rate noise [rad/s]."""
    noise_correlation_time_s: float = 1.0
    """Correlation time of the steering-rate noise [s]."""
    evasion_end_uni_m: float = -4.5
    """One-way road: hazard-frame ``y`` where the planned evasion is complete, averaged over
    hazard types (negative: before the hazard's centre) [m]."""
    evasion_end_bi_m: float = -4.0
    """Two-way road: hazard-frame ``y`` where the planned evasion is complete, averaged over
    hazard types [m]."""
    evasion_end_size_effect_uni_m: float = 0.5
    """One-way road: ``y`` of the evasion's end for a large hazard minus that for a small one [m]."""
    evasion_end_size_effect_bi_m: float = 0.0
    """Two-way road: ``y`` of the evasion's end for a large hazard minus that for a small one [m]."""
    evasion_end_closeness_effect_uni_m: float = 10.0
    """One-way road: ``y`` of the evasion's end for a near hazard minus that for a far one [m]."""
    evasion_end_closeness_effect_bi_m: float = 0.0
    """Two-way road: ``y`` of the evasion's end for a near hazard minus that for a far one [m]."""
    min_ramp_length_m: float = 6.0
    """Shortest evasion ramp, when the onset is late [m]."""
    return_distance_m: float = 15.0
    """Length of the ramp back to the lane centre after passing [m]."""
    hold_distance_m: float = 3.0
    """The evasion is held this far past the hazard's front end [m]."""

    def __post_init__(self) -> None:
        ranges = {
            "d_thresh_uni_m": (0.0, 200.0),
            "d_thresh_bi_m": (0.0, 200.0),
            "d_thresh_size_effect_uni_m": (-50.0, 50.0),
            "d_thresh_size_effect_bi_m": (-50.0, 50.0),
            "d_thresh_closeness_effect_uni_m": (-50.0, 50.0),
            "d_thresh_closeness_effect_bi_m": (-50.0, 50.0),
            "clearance_uni_m": (0.0, 10.0),
            "clearance_bi_m": (0.0, 10.0),
            "clearance_size_effect_m": (-5.0, 5.0),
            "clearance_near_effect_m": (-5.0, 5.0),
            "max_intrusion_uni_m": (-2.0, 10.0),
            "max_intrusion_bi_m": (-2.0, 10.0),
            "cruise_speed_mps": (0.5, 40.0),
            "speed_reduction": (-0.5, 0.9),
            "speed_reduction_size_effect": (-0.5, 0.5),
            "speed_reduction_near_effect": (-0.5, 0.5),
            "reaction_time_s": (0.0, 5.0),
            "brake_decel_mps2": (0.5, 15.0),
            "steering_time_constant_s": (0.01, 5.0),
            "lookahead_time_s": (0.1, 10.0),
            "steering_noise_radps": (0.0, 1.0),
            "noise_correlation_time_s": (0.01, 100.0),
            "evasion_end_uni_m": (-100.0, 50.0),
            "evasion_end_bi_m": (-100.0, 50.0),
            "evasion_end_size_effect_uni_m": (-50.0, 50.0),
            "evasion_end_size_effect_bi_m": (-50.0, 50.0),
            "evasion_end_closeness_effect_uni_m": (-50.0, 50.0),
            "evasion_end_closeness_effect_bi_m": (-50.0, 50.0),
            "min_ramp_length_m": (0.5, 100.0),
            "return_distance_m": (0.5, 200.0),
            "hold_distance_m": (-20.0, 100.0),
        }
        for name, (low, high) in ranges.items():
            require_range(name, getattr(self, name), low, high, low_inclusive=True)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of every parameter, in declaration order."""
        return tuple(f.name for f in fields(cls))

    def onset_distance_m(self, hazard: Hazard, traffic: str) -> float:
        """``D_thresh`` for this hazard on a road with this traffic [m].

        Parameters
        ----------
        hazard
            The parked hazard (its size and closeness shift the onset).
        traffic
            ``"uni"`` or ``"bi"``.

        Returns
        -------
        float
            Distance before the hazard's centre where the path departs [m].
        """
        if traffic == "uni":
            d = _with_effects(hazard, self.d_thresh_uni_m, self.d_thresh_size_effect_uni_m,
                              self.d_thresh_closeness_effect_uni_m)
        else:
            d = _with_effects(hazard, self.d_thresh_bi_m, self.d_thresh_size_effect_bi_m,
                              self.d_thresh_closeness_effect_bi_m)
        return max(d, 0.5 * hazard.length_m + 1.0)

    def evasion_end_m(self, hazard: Hazard, traffic: str) -> float:
        """Hazard-frame ``y`` where the planned evasion of this hazard is complete [m].

        Parameters
        ----------
        hazard
            The parked hazard (its size and closeness shift the end).
        traffic
            ``"uni"`` or ``"bi"``.

        Returns
        -------
        float
            ``y`` of the ramp's end, relative to the hazard's centre (negative: before it) [m].
        """
        if traffic == "uni":
            return _with_effects(hazard, self.evasion_end_uni_m, self.evasion_end_size_effect_uni_m,
                                 self.evasion_end_closeness_effect_uni_m)
        return _with_effects(hazard, self.evasion_end_bi_m, self.evasion_end_size_effect_bi_m,
                             self.evasion_end_closeness_effect_bi_m)

    def speed_factor(self, hazard: Hazard) -> float:
        """Fraction of the cruise speed kept next to this hazard.

        Parameters
        ----------
        hazard
            The hazard (its kind and closeness choose the factor).
        """
        near = 1.0 if hazard.closeness == "near" else 0.0
        cut = (
            self.speed_reduction
            + self.speed_reduction_size_effect * hazard_size_index(hazard)
            + self.speed_reduction_near_effect * near
        )
        return min(max(1.0 - cut, 0.1), 1.5)


def _with_effects(hazard: Hazard, mean: float, size_effect: float, closeness_effect: float) -> float:
    """``mean`` shifted by half of each effect towards the hazard's size and closeness levels."""
    size = hazard_size_index(hazard) - 0.5
    near = (1.0 if hazard.closeness == "near" else 0.0) - 0.5
    return mean + size_effect * size + closeness_effect * near


@dataclass
class _Evasion:
    """The lateral and speed plan for one hazard once its onset is reached."""

    start_s: float
    full_s: float
    hold_end_s: float
    back_s: float
    offset_m: float
    speed_factor: float

    def progress(self, s: np.ndarray | float) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        up = np.clip((s - self.start_s) / (self.full_s - self.start_s), 0.0, 1.0)
        down = np.clip((s - self.hold_end_s) / (self.back_s - self.hold_end_s), 0.0, 1.0)
        return evasion_ramp(up) * 0.5 * (1.0 + np.cos(math.pi * down))


class SimulatedDriver:
    """Drives a :class:`~vehicle.KinematicBicycle` through a scenario like a person would.

    Parameters
    ----------
    params
        The person's driving style.
    road_or_spec
        The road, or a scenario spec (its road is used). Hazards are taken from what the driver
        sees, so any number of hazards in sequence is handled.
    rng
        Random generator (or seed) for the steering noise.
    vehicle_params
        The driven car's geometry.
    """

    def __init__(
        self,
        params: DriverParams,
        road_or_spec: Road | ScenarioSpec,
        rng: np.random.Generator | int | None = None,
        vehicle_params: VehicleParams | None = None,
    ) -> None:
        if not isinstance(params, DriverParams):
            raise InvalidInputError(f"params must be DriverParams, got {type(params).__name__}")
        if isinstance(road_or_spec, ScenarioSpec):
            road = road_or_spec.road
        elif isinstance(road_or_spec, Road):
            road = road_or_spec
        else:
            raise InvalidInputError(
                f"road_or_spec must be a Road or ScenarioSpec, got {type(road_or_spec).__name__}"
            )
        self.params = params
        self.road = road
        self.vehicle_params = vehicle_params if vehicle_params is not None else VehicleParams()
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.reset()

    def reset(self) -> None:
        """Forget every hazard, pedestrian and the noise state (keeps the random stream)."""
        self._evasions: dict[int, _Evasion] = {}
        self._hazards: dict[int, Hazard] = {}  # every hazard seen so far, by object index
        self._noise_radps = 0.0
        self._last_t_s: float | None = None
        self._ped_first_seen: dict[int, float] = {}
        self._ped_memory: dict[int, tuple[float, float, float, float]] = {}  # s, d, vd, t
        self.braking = False
        """Whether the driver is braking for a pedestrian now."""

    # Plans ----------------------------------------------------------------------------------
    def _lateral_limits(self) -> tuple[float, float]:
        road, hw, p = self.road, self.vehicle_params.half_width_m, self.params
        low = road.right_edge_d_m + hw + _ROAD_MARGIN_M
        high = road.left_edge_d_m - hw - _ROAD_MARGIN_M
        if road.n_lanes > 1:
            intrusion = p.max_intrusion_bi_m if road.traffic == "bi" else p.max_intrusion_uni_m
            high = min(high, road.own_lane_left_d_m - hw + intrusion)
        return low, high

    def _offset_m(self, hazard: Hazard) -> float:
        """The lateral offset the driver wants beside this hazard (or row) [m]."""
        p, hw = self.params, self.vehicle_params.half_width_m
        near = 1.0 if hazard.closeness == "near" else 0.0
        clearance = (
            (p.clearance_bi_m if self.road.traffic == "bi" else p.clearance_uni_m)
            + p.clearance_size_effect_m * hazard_size_index(hazard)
            + p.clearance_near_effect_m * near
        )
        low, high = self._lateral_limits()
        wanted = hazard.inner_edge_d_m + hazard.sign * (hw + clearance)
        offset = min(max(wanted, low), high)
        # Only evade away from the hazard; a hazard already clear of the path needs nothing.
        return max(offset, 0.0) if hazard.sign > 0 else min(offset, 0.0)

    def _plan(self, hazard: Hazard, s_now: float, preview_m: float, whole: Hazard,
              front_s_m: float) -> _Evasion:
        """The plan for ``hazard``, offset for ``whole``, held to ``front_s_m``.

        ``whole`` and ``front_s_m`` are the hazard's own, or those of the row it starts.
        """
        p = self.params
        # The ramp starts at the preview point: a ramp starting at the car would put the point
        # the driver steers for well into it at once, a jerk of the wheel that is the sharpest
        # bend of the whole path on a short (two-way) evasion.
        start = s_now + preview_m
        full = max(hazard.s_m + p.evasion_end_m(hazard, self.road.traffic), start + p.min_ramp_length_m)
        # Held until the car itself, not only its preview point, is past the hazard's front.
        hold_end = max(front_s_m + p.hold_distance_m + preview_m, full)
        return _Evasion(start, full, hold_end, hold_end + p.return_distance_m, self._offset_m(whole),
                        p.speed_factor(whole))

    def _plan_evasions(self, visible: list[ObservedObject], s: float, preview_m: float,
                       speed_mps: float) -> None:
        """Plan an evasion for every occluder whose onset is reached (one per row of cars).

        A row of parked vehicles is one occluder by the rule the learned constraints use
        (:func:`scenarios.rows.merge_rows`): the driver meets it like its first vehicle (onset
        and ramp from that one's size and closeness), keeps the offset its widest, most
        intruding vehicle needs, and holds it until past the last one's front. As more of the row
        comes into view, the plan's hold is drawn out to the new front.
        """
        for obj in visible:
            if obj.kind == "hazard" and obj.index not in self._hazards:
                self._hazards[obj.index] = Hazard.observed(self.road, obj.s_m, obj.d_m, obj.length_m,
                                                           obj.width_m, obj.side)
        ordered = sorted(self._hazards.items(), key=lambda item: item[1].s_m)
        occluders = merge_rows([h for _, h in ordered], ROW_MERGE_GAP_M, ROW_MIN_VEHICLES)
        position = 0
        for occluder in occluders:
            count = occluder.count if isinstance(occluder, RowOccluder) else 1
            index, first = ordered[position]
            position += count
            whole, front = first, first.front_s_m
            if isinstance(occluder, RowOccluder):
                # A stand-in with the row's flank and width; its length only sets the size
                # index, which is a truck's for any row of cars (it saturates at 9 m).
                whole = Hazard.observed(self.road, occluder.s_m, occluder.d_m,
                                        min(occluder.length_m, _LARGE_LENGTH_M), occluder.width_m,
                                        occluder.side)
                front = occluder.s_m + 0.5 * occluder.length_m
            if index in self._evasions:
                if count > 1:
                    self._extend(self._evasions[index], whole, front, preview_m)
                continue
            # D_thresh is where the path visibly departs (what the analysis measures). The plan
            # is made at the trigger distance before the hazard, the ramp runs from the preview
            # point to the evasion's end, and a hinge fitted to the first half of the path's
            # rise lands a fraction of that ramp after the moment of the plan.
            trigger = self._trigger_distance_m(first, preview_m, speed_mps)
            if s >= first.s_m - trigger and s < front:
                self._evasions[index] = self._plan(first, s, preview_m, whole, front)

    def _extend(self, evasion: _Evasion, row: Hazard, front_s_m: float, preview_m: float) -> None:
        """Draw a row's plan out to the row as now seen (its front and its offset)."""
        offset = self._offset_m(row)
        if abs(offset) > abs(evasion.offset_m):
            evasion.offset_m = offset
        hold_end = max(evasion.hold_end_s, front_s_m + self.params.hold_distance_m + preview_m)
        evasion.hold_end_s = hold_end
        evasion.back_s = hold_end + self.params.return_distance_m

    def _trigger_distance_m(self, hazard: Hazard, preview_m: float, speed_mps: float) -> float:
        """How far before the hazard's centre the plan is made, so the path departs at D_thresh [m].

        The departure the onset estimator finds lags the moment of the plan by about
        ``a L + b R`` (preview ``L``, ramp length ``R = T - L + y_end``, ``a = b = 0.2``;
        measured on the study scenes with a noiseless driver: 9 m on the 33 m one-way ramps,
        4 m on the 6 m two-way ones); solving ``T = D + a L + b R`` for ``T``. The steering lag
        adds half a time-constant of travel.

        Parameters
        ----------
        hazard
            The hazard (or a row's first vehicle) met.
        preview_m
            The driver's preview distance now [m].
        speed_mps
            The car's speed now [m/s].

        Returns
        -------
        float
            Distance before the hazard's centre at which the plan is made [m].
        """
        p, traffic = self.params, self.road.traffic
        d, end = p.onset_distance_m(hazard, traffic), p.evasion_end_m(hazard, traffic)
        a, b = _DEPARTURE_LAG_PREVIEW, _DEPARTURE_LAG_RAMP
        trigger = (d + a * preview_m + b * (end - preview_m)) / (1.0 - b)
        # A late onset gets the shortest ramp, and the lag of that ramp.
        if trigger - preview_m + end < p.min_ramp_length_m:
            trigger = d + a * preview_m + b * p.min_ramp_length_m
        return trigger + 0.5 * speed_mps * p.steering_time_constant_s

    def lateral_reference_m(self, s_m: float | np.ndarray) -> np.ndarray:
        """Planned lateral offset at ``s`` given the hazards whose onset was reached [m].

        Parameters
        ----------
        s_m
            Positions along the road [m], a number or an array.
        """
        s = np.asarray(s_m, dtype=float)
        left = np.zeros_like(s)
        right = np.zeros_like(s)
        for ev in self._evasions.values():
            value = ev.offset_m * ev.progress(s)
            left = np.maximum(left, value)
            right = np.minimum(right, value)
        return left + right

    def speed_reference_mps(self, s_m: float) -> float:
        """Planned speed at ``s`` [m/s].

        Parameters
        ----------
        s_m
            Position along the road [m].
        """
        factor = 1.0
        for ev in self._evasions.values():
            factor = min(factor, 1.0 - (1.0 - ev.speed_factor) * float(ev.progress(s_m)))
        return self.params.cruise_speed_mps * factor

    # Acting ---------------------------------------------------------------------------------
    def act(self, ego_state: np.ndarray, visible_objects: list[ObservedObject], t_s: float) -> np.ndarray:
        """The command ``[accel_mps2, steer_rate_radps]`` for the current Cartesian state.

        Parameters
        ----------
        ego_state
            The ego's Cartesian rear-axle state ``(x, y, heading, speed, steer)``.
        visible_objects
            What the driver sees now (:meth:`scenarios.World.visible_objects`).
        t_s
            Time since the start of the run [s].
        """
        p = self.params
        dt = 0.1 if self._last_t_s is None else max(t_s - self._last_t_s, 1e-3)
        self._last_t_s = t_s
        x, y, heading, speed, steer = (float(v) for v in ego_state[:5])
        path = self.road.reference_path
        s_arr, d_arr = path.to_frenet(x, y)
        s, d = float(s_arr), float(d_arr)
        heading_error = math.remainder(heading - float(path.heading(s)), 2 * math.pi)

        # Lateral: pure pursuit on the reference, curvature feed-forward, smoothed, noisy.
        lookahead = max(p.lookahead_time_s * speed, _MIN_LOOKAHEAD_M)
        self._plan_evasions(visible_objects, s, lookahead, speed)
        delta_d = float(self.lateral_reference_m(s + lookahead)) - d
        ex = lookahead * math.cos(heading_error) + delta_d * math.sin(heading_error)
        ey = delta_d * math.cos(heading_error) - lookahead * math.sin(heading_error)
        kappa = 2.0 * ey / (ex * ex + ey * ey) + float(path.curvature(s + 0.5 * lookahead))
        wheelbase = self.vehicle_params.wheelbase_m
        steer_wanted = math.atan(wheelbase * kappa)
        limit = self.vehicle_params.max_steer_rad
        steer_wanted = min(max(steer_wanted, -limit), limit)
        if p.steering_noise_radps > 0.0:
            decay = math.exp(-dt / p.noise_correlation_time_s)
            self._noise_radps = decay * self._noise_radps + p.steering_noise_radps * math.sqrt(
                1.0 - decay * decay
            ) * float(self.rng.standard_normal())
        steer_rate = (steer_wanted - steer) / p.steering_time_constant_s + self._noise_radps

        # Longitudinal: speed plan, or braking for a pedestrian in the path.
        accel = _SPEED_GAIN_1PS * (self.speed_reference_mps(s) - speed)
        accel = min(max(accel, -_MAX_COMFORT_DECEL_MPS2), _MAX_COMFORT_ACCEL_MPS2)
        self.braking = self._pedestrian_in_path(visible_objects, s, d, t_s)
        if self.braking:
            accel = -p.brake_decel_mps2
        return np.array([accel, steer_rate])

    def _pedestrian_in_path(self, visible: list[ObservedObject], s: float, d: float, t_s: float) -> bool:
        for obj in visible:
            if obj.kind == "pedestrian":
                self._ped_memory[obj.index] = (obj.s_m, obj.d_m, obj.vd_mps, t_s)
                if obj.vd_mps != 0.0:
                    self._ped_first_seen.setdefault(obj.index, t_s)
        hw = self.vehicle_params.half_width_m
        front = self.vehicle_params.body_front_m
        for index, seen in self._ped_first_seen.items():
            if t_s - seen < self.params.reaction_time_s:
                continue
            ps, pd, vd, t_mem = self._ped_memory[index]
            pd_now = pd + vd * (t_s - t_mem)
            ahead = -1.0 <= ps - (s + front) <= 40.0
            # In the path, or walking towards it and not yet past the far side of the body.
            crossing = (pd_now - d) * (1.0 if vd > 0 else -1.0) < hw + 0.8
            if ahead and crossing and abs(pd_now - d) < hw + 3.0:
                return True
        return False
