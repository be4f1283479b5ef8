"""Run-time envelope generation from scenario models (the paper's "Constraint Generation").

Inputs are the paper's: the ego's lateral position (sub-lane) and heading, its speed, the
perceived hazards (position, size, side) and the road type. The output is an
:class:`~constraints.envelope.Envelope` on a grid in the road frame from the ego's position
over the distance horizon ``max(speed * horizon_s, min_horizon_m)``.

Per hazard:

* **Model selection**: by default (``model_selection="conditioned"``) the models of the hazard's
  road type conditioned on its length and intrusion onto the lane (:mod:`constraints.conditioning`:
  a model's own scene gets that model, anything between the scenes a regression of their
  curves); ``"nearest"`` keeps the former rule, the model closest in (length, width, intrusion),
  each difference divided by its tolerance (``ood_length_tolerance_m`` ...). A feature outside
  the trained range by more than its tolerance (or no model of that road type, when models of
  any type are used) flags the envelope :attr:`EnvelopeFlag.OUT_OF_DISTRIBUTION`, plus
  ``"out-of-distribution:<feature>"`` naming the feature (``length``, ``width``, ``intrusion``,
  ``road-type``).
* **Placement**: the model's key-frames are placed at ``s = s_hazard + y``; the lateral offset is
  ``d = d_hazard + x``, mirrored (``d = d_hazard - x``) for a hazard on the left. A hazard
  wider than the model's is given ``(width - model width) / 2`` more room on its lane side, so
  the learned clearance to its flank is kept.
* **Spread**: the car's reference point (rear axle) stays within ``mean +/- k * std``. Speed
  bounds are ``mean +/- k * std`` (not below zero).
* **Body corridor**: an envelope bounds the *body*, so the reference-point corridor is widened by
  the footprint swept by a car that follows the mean path. At a mean-path heading
  ``psi(s) = atan(d mu / ds)`` the body reaches ``max(l_f sin psi, -l_r sin psi) + w cos psi``
  to the left of its reference point and ``max(-l_f sin psi, l_r sin psi) + w cos psi`` to the
  right (``l_f``/``l_r`` front and rear extent from the rear axle, ``w`` the half width); the
  bound at road position ``sigma`` is the extreme over every reference position whose body covers
  ``sigma`` (``[sigma - l_f, sigma + l_r]``). This is exactly the dual of the MPC's body rows
  (four corners against the tightest corridor over the body's stretch), so a car on the mean path
  meets them without slack; widening by ``w`` alone (the old rule) leaves a car on a swerving
  mean path outside its own corridor by up to ``l_f sin psi``. It widens the lateral bounds
  only: the speed band, and where hazards leave no room so that the car must stop, are the same
  with or without it.
* **Relevance**: only hazards whose lane-side flank lies within ``hazard_relevance_m`` of the
  ego lane shape the envelope (:func:`relevant_hazards`; a van at the far curb or in the
  oncoming lane shapes no pre-emptive behaviour). Every caller gets this rule, the
  :class:`planner.Planner` uses the same function for its context.
* **Extent**: a hazard restricts the road from its D_thresh point to its last key-frame;
  elsewhere the envelope is unbounded (+/-inf laterally, speed in [0, inf)).

Several hazards follow :mod:`constraints.multi_hazard`; their key-frame sets are joined by one
shape-preserving piecewise cubic (Fritsch-Carlson, SciPy's PCHIP) per quantity: a natural cubic
spline through the joined key-frames overshoots between two hazards (a truck at 100 m and a van
at 120 m: -0.30 m at 111 m where the van alone gives -0.02 m), PCHIP stays within the
neighbouring key-frames. Beside each vehicle the corridor is then held at least as offset as
that vehicle's own envelope and out of its box, and across the gap between two no looser than
the looser of their own (:meth:`EnvelopeGenerator._guard`); a row of parked cars is one long
occluder (:attr:`GeneratorSettings.row_merge_gap_m`). Lateral bounds are clipped to the road's
edges, and near the ego (over ``start_blend_time_s`` of travel) they are relaxed so the car's
current pose (position and heading) and speed are admissible, fading linearly back to the
learned bounds. A corridor left
narrower than the car somewhere is flagged :attr:`EnvelopeFlag.NARROWER_THAN_CAR`.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np
from scipy.interpolate import PchipInterpolator

from constraints._hazard_geometry import hazard_intrusion_m, hazard_side_sign
from constraints.conditioning import FEATURES, ConditionedModel, condition_model
from constraints.context import ConstraintContext, HazardLike, relevant_hazards
from constraints.envelope import Envelope, EnvelopeFlag
from constraints.model import ScenarioModel, ScenarioModelSet
from constraints.multi_hazard import RowOccluder, hand_over, merge_rows
from preempt_base import InvalidInputError
from preempt_base.validation import require_finite, require_range
from scenarios.objects import Hazard
from scenarios.road import LaneGeometry
from scenarios.rows import ROW_MERGE_GAP_M, ROW_MIN_VEHICLES

MODEL_SELECTIONS = ("conditioned", "nearest")
"""Values of :attr:`GeneratorSettings.model_selection`."""

__all__ = ["LEARNED_HAZARDS", "EnvelopeGenerator", "GeneratorSettings", "LearnedHazardGenerator",
           "ModelChoice", "body_reach_m"]


_Profile = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
"""Mean lateral offset, its std, mean speed and its std at road positions."""
_SpeedProfile = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""Mean speed and its std at road positions (the last two of a :data:`_Profile`)."""


@dataclass(frozen=True)
class GeneratorSettings:
    """Settings of :class:`EnvelopeGenerator`."""

    horizon_s: float = 5.0
    """Time horizon; the distance horizon is speed times this [s]."""
    min_horizon_m: float = 30.0
    """Shortest distance horizon (used at low speed) [m]."""
    grid_points: int = 51
    """Number of envelope knots over the distance horizon."""
    k_sigma: float = 1.0
    """Spread of the envelope in standard deviations."""
    start_blend_time_s: float = 1.0
    """Travel time over which the bounds are relaxed to admit the ego's current state [s]."""
    min_start_blend_m: float = 3.0
    """Shortest relaxation distance [m]."""
    lane_width_m: float = 3.5
    """Lane width used for the road edges when no road is given [m]."""
    n_lanes: int = 2
    """Number of lanes used for the road edges when no road is given."""
    ood_length_tolerance_m: float = 1.0
    """Length difference to the nearest model beyond which a hazard is out of distribution [m]."""
    ood_width_tolerance_m: float = 0.3
    """Width difference beyond which a hazard is out of distribution [m]."""
    ood_intrusion_tolerance_m: float = 0.3
    """Difference in intrusion onto the lane beyond which a hazard is out of distribution [m]."""
    model_selection: str = "conditioned"
    """``"conditioned"`` (the models conditioned on the hazard's features) or ``"nearest"`` (the
    closest trained model), see the module docstring."""
    overlap_limit: float = 0.5
    """Box overlap (fraction of the shorter box) beyond which OVERLAP_LIMIT is flagged."""
    # Chosen by measurement over constraining the reference point to the learned centre corridor
    # (with body rows for the physical bounds only): on the learned closed loop the body corridor
    # alone took the body outside the learned envelope from 10.6 to 0.0 cm (median) and the QPs
    # over 1,000 iterations from 75 to 7, with one corridor and one set of body rows per knot;
    # the alternative adds a second set of soft rows to every QP.
    body_corridor: bool = True
    """Widen the reference-point corridor by the footprint a car following the mean path sweeps
    (heading and length, see the module docstring); False widens by the half width only. The
    speed bounds are the same either way."""
    body_front_m: float = 3.75
    """Distance from the demonstration car's reference point (rear axle) to its front bumper [m]
    (the default :class:`vehicle.VehicleParams`)."""
    rear_overhang_m: float = 0.95
    """Distance from the demonstration car's rear axle to its rear bumper [m]."""
    # The samples are taken once per hazard configuration, so a fine step costs little per
    # cycle. Against a 0.011 m reference over the 8 study scenarios the sampled bounds were off
    # by up to 8.5 cm at 0.25 m, 1.7 cm at 0.05 m and 0.7 cm at 0.02 m.
    path_step_m: float = 0.02
    """Sampling step of the mean path for the swept footprint [m]."""
    hazard_relevance_m: float = 1.0
    """Hazards whose lane-side flank lies further than this from the ego lane are ignored [m]
    (see :func:`relevant_hazards`)."""
    # Chosen by measurement on 60 paired parked-row episodes (pedestrian always walking out,
    # time-to-arrival trigger): chained hazard by hazard, the learned policy hit the pedestrian
    # 12 times and came within 0.5 m 20 times; with the row as one occluder 8 and 14, every
    # discordant pair in its favour (McNemar p = 0.125 and 0.031), at 0.21 s (1.1 %) more
    # travel time. Chained, each car of a row gets the van's behaviour and its hand-over at the
    # car's front, so the corridor swings back towards the kerb at every gap a pedestrian can
    # step out of. Under the aimed trigger neither collided (30 pairs, +/-0.3 % time).
    row_merge_gap_m: float | None = ROW_MERGE_GAP_M
    """Take runs of at least :attr:`row_min_vehicles` hazards at one kerb at most this far
    apart as one long occluder (:func:`constraints.multi_hazard.merge_rows`), whose nearest
    model's behaviour is drawn out along the row [m]; None chains every hazard on its own (the
    paper's rule). Each vehicle's own envelope and box still hold beside it."""
    row_min_vehicles: int = ROW_MIN_VEHICLES
    """Fewest vehicles of a row taken as one occluder: two hazards keep the paper's rule."""

    def __post_init__(self) -> None:
        require_range("horizon_s", self.horizon_s, 0.0, 60.0, unit="s")
        require_range("min_horizon_m", self.min_horizon_m, 0.0, 1e3, unit="m")
        if not isinstance(self.grid_points, int) or self.grid_points < 2:
            raise InvalidInputError(f"grid_points must be an integer >= 2, got {self.grid_points!r}")
        require_range("k_sigma", self.k_sigma, 0.0, 10.0, low_inclusive=True)
        require_range("start_blend_time_s", self.start_blend_time_s, 0.0, 10.0, low_inclusive=True, unit="s")
        require_range("min_start_blend_m", self.min_start_blend_m, 0.0, 100.0, low_inclusive=True, unit="m")
        require_range("lane_width_m", self.lane_width_m, 0.0, 10.0, unit="m")
        if not isinstance(self.n_lanes, int) or self.n_lanes < 1:
            raise InvalidInputError(f"n_lanes must be an integer >= 1, got {self.n_lanes!r}")
        for name in ("ood_length_tolerance_m", "ood_width_tolerance_m", "ood_intrusion_tolerance_m"):
            require_range(name, getattr(self, name), 0.0, 100.0, unit="m")
        require_range("overlap_limit", self.overlap_limit, 0.0, 1.0, low_inclusive=True)
        if self.model_selection not in MODEL_SELECTIONS:
            raise InvalidInputError(f"model_selection must be one of {MODEL_SELECTIONS}, "
                                    f"got {self.model_selection!r}")
        if not isinstance(self.body_corridor, bool):
            raise InvalidInputError(f"body_corridor must be True or False, got {self.body_corridor!r}")
        require_range("body_front_m", self.body_front_m, 0.0, 30.0, low_inclusive=True, unit="m")
        require_range("rear_overhang_m", self.rear_overhang_m, 0.0, 30.0, low_inclusive=True, unit="m")
        require_range("path_step_m", self.path_step_m, 0.01, 5.0, unit="m")
        require_range("hazard_relevance_m", self.hazard_relevance_m, 0.0, 20.0, low_inclusive=True,
                      unit="m")
        if self.row_merge_gap_m is not None:
            require_range("row_merge_gap_m", self.row_merge_gap_m, 0.0, 50.0, low_inclusive=True,
                          unit="m")
        if not isinstance(self.row_min_vehicles, int) or self.row_min_vehicles < 2:
            raise InvalidInputError(f"row_min_vehicles must be an integer >= 2, "
                                    f"got {self.row_min_vehicles!r}")


@overload
def body_reach_m(slope: float, body_front_m: float, rear_overhang_m: float,
                 half_width_m: float) -> tuple[float, float]: ...
@overload
def body_reach_m(slope: np.ndarray, body_front_m: float, rear_overhang_m: float,
                 half_width_m: float) -> tuple[np.ndarray, np.ndarray]: ...
def body_reach_m(slope: np.ndarray | float, body_front_m: float, rear_overhang_m: float,
                 half_width_m: float) -> tuple[np.ndarray, np.ndarray] | tuple[float, float]:
    """How far a car's body reaches right and left of its reference point at a path slope.

    The heading is ``psi = atan(slope)``; the reach is ``max(-l_f sin psi, l_r sin psi) + w cos
    psi`` to the right and ``max(l_f sin psi, -l_r sin psi) + w cos psi`` to the left [m].
    A number gives numbers (the ego's own heading, every cycle: no array calls), an array
    arrays.

    Parameters
    ----------
    slope
        Path slope ``dd/ds``, a number or an array.
    body_front_m
        Rear axle to front bumper [m].
    rear_overhang_m
        Rear axle to rear bumper [m].
    half_width_m
        Half the body's width [m].
    """
    if isinstance(slope, float | int):
        cos_f = 1.0 / math.sqrt(1.0 + slope * slope)
        sin_f, across_f = slope * cos_f, half_width_m * cos_f
        return (max(-body_front_m * sin_f, rear_overhang_m * sin_f) + across_f,
                max(body_front_m * sin_f, -rear_overhang_m * sin_f) + across_f)
    slope = np.asarray(slope, float)
    cos = 1.0 / np.sqrt(1.0 + slope * slope)
    sin = slope * cos
    across = half_width_m * cos
    right = np.maximum(-body_front_m * sin, rear_overhang_m * sin) + across
    left = np.maximum(body_front_m * sin, -rear_overhang_m * sin) + across
    return right, left


@dataclass(frozen=True)
class ModelChoice:
    """Which model a hazard was matched to."""

    model: ScenarioModel
    """The selected model."""
    out_of_distribution: bool
    """True when the hazard differs from the model beyond the tolerances."""
    sign: float
    """+1 for a hazard on the right, -1 on the left (lateral mirroring)."""
    lateral_shift_m: float
    """Extra room given on the hazard's lane side for a wider hazard [m]."""
    stretch_m: float = 0.0
    """How far each half of the model's behaviour beside the hazard is drawn out for a row
    taken as one long occluder (:attr:`GeneratorSettings.row_merge_gap_m`) [m]: key-frames
    beyond the model's box move out by it, those beside it are spread evenly along the row."""
    outside: tuple[str, ...] = ()
    """The features outside the trained range (see :class:`constraints.ConditionedModel`)."""

    def road_offset_m(self, y_m: np.ndarray | float) -> np.ndarray:
        """Road offset from the hazard's centre of model-relative distances ``y_m`` [m].

        Parameters
        ----------
        y_m
            Distances in the model's hazard frame [m].
        """
        y = np.asarray(y_m, float)
        if self.stretch_m == 0.0:
            return y
        half = 0.5 * self.model.hazard_length_m
        return y + self.stretch_m * np.clip(y / half, -1.0, 1.0)

    def model_y_m(self, offset_m: np.ndarray) -> np.ndarray:
        """Model-relative distances of road offsets from the hazard's centre (the inverse) [m].

        Parameters
        ----------
        offset_m
            Offsets along the road from the hazard's centre [m].
        """
        if self.stretch_m == 0.0:
            return offset_m
        half = 0.5 * self.model.hazard_length_m
        beyond = np.abs(offset_m) >= half + self.stretch_m
        return np.where(beyond, offset_m - np.sign(offset_m) * self.stretch_m,
                        offset_m * (half / (half + self.stretch_m)))


@dataclass(frozen=True)
class _HazardPlan:
    """Everything of a learned envelope that depends on the hazards only, not on the ego.

    Parked hazards stand still, so the generator keeps one per hazard configuration and each
    cycle only samples it on the ego's grid and blends in the ego's pose.
    """

    choices: tuple[ModelChoice, ...]
    """The model of each relevant hazard, ordered along the road."""
    flags: frozenset[str]
    """Out-of-distribution and overlap flags."""
    start_m: float
    """First road position the hazards restrict (the first one's D_thresh point) [m]."""
    end_m: float
    """Last road position they restrict (the last one's last key-frame) [m]."""
    profile: _Profile
    """Mean path, its spread, mean speed and its spread at road positions."""
    speeds: _SpeedProfile
    """The speed half of :attr:`profile`, the same numbers (the body corridor replaces the
    lateral half on the ego's grid)."""
    half_width_m: float
    """Half width of the demonstration cars [m]."""
    path_s_m: np.ndarray | None
    """Samples of the mean path over the restricted stretch (with two steps either side), every
    ``path_step_m``; None without the body corridor."""
    reach_lower_m: np.ndarray | None
    """Reference-point lower bound minus the body's reach to the right at each sample (the last
    one repeated, for the window reduction) [m]."""
    reach_upper_m: np.ndarray | None
    """Upper bound plus the reach to the left, as :attr:`reach_lower_m` [m]."""
    guards: _Guards | None = None
    """What the corridor must keep beside and between the hazards
    (:meth:`EnvelopeGenerator._guard`); None for the plan of a hazard inside another plan."""
    boxes_clear_reference: bool = False
    """True when no hazard's box reaches into the reference-point corridor anywhere (one hazard,
    its lane-side flank on the far side of the corridor's nearest bound at every position, with
    a margin of :data:`_CLEAR_MARGIN_M`): the guard's stopping test then needs no profile."""


@dataclass(frozen=True)
class _Guards:
    """What the corridor must keep beside and between the hazards of a plan, one row per hazard.

    The hazards are ordered along the road; arrays of one number per hazard have shape (G, 1).
    """

    rear_m: np.ndarray
    """Rear ends of the boxes along the road [m]."""
    front_m: np.ndarray
    """Front ends of the boxes [m]."""
    right: np.ndarray
    """True for a hazard on the right (its flank bounds the corridor from below)."""
    flank_m: np.ndarray
    """Lateral offsets of the boxes' lane-side flanks [m]."""
    apart: np.ndarray
    """(G - 1, 1): True where a box ends before the next one begins (a bridge between them)."""
    own: tuple[_HazardPlan, ...]
    """Each hazard's envelope alone; empty when the plan has one hazard (it is its own)."""
    start_m: np.ndarray
    """First road position each hazard alone restricts [m]."""
    end_m: np.ndarray
    """Last road position each restricts [m]."""
    offset: np.ndarray
    """Where each own plan's samples start in :attr:`lower_m` and :attr:`upper_m`."""
    lower_m: np.ndarray | None
    """Every own plan's ``reach_lower_m``, one after the other (None without the body corridor)."""
    upper_m: np.ndarray | None
    """Every own plan's ``reach_upper_m``, as :attr:`lower_m`."""
    paths: tuple[np.ndarray, ...] = ()
    """Every own plan's ``path_s_m`` (empty without the body corridor)."""
    sizes: np.ndarray = field(default_factory=lambda: np.zeros((0, 1), np.intp))
    """Number of samples of each path."""

    @property
    def paths_count(self) -> int:
        """Number of own plans with samples."""
        return len(self.paths)


_UNBOUNDED = np.array([[-np.inf], [np.inf], [0.0], [np.inf]])
"""Lateral lower, lateral upper, speed lower and speed upper bound where no hazard restricts."""
_WIDEN_SIGN = np.array([[-1.0], [1.0], [-1.0], [1.0]])
"""The direction in which each of those bounds widens."""

_PLAN_CACHE_SIZE = 32
"""Hazard configurations whose plans a generator keeps (a scene rarely has more in view)."""
_CLEAR_MARGIN_M = 1e-6
"""How far a box's flank must stay from the reference corridor for the guard's shortcut
(:attr:`_HazardPlan.boxes_clear_reference`) [m]: far above the rounding of metres (1e-15 m)."""


class EnvelopeGenerator:
    """Learned hazard envelopes from a :class:`ScenarioModelSet` (see the module docstring).

    Parameters
    ----------
    models
        The scenario models.
    settings
        Generation settings.
    """

    def __init__(self, models: ScenarioModelSet, settings: GeneratorSettings | None = None) -> None:
        if not isinstance(models, ScenarioModelSet):
            raise InvalidInputError(f"models must be a ScenarioModelSet, got {type(models).__name__}")
        self.models = models
        self.settings = settings or GeneratorSettings()
        s = self.settings
        self._tolerances = np.array([s.ood_length_tolerance_m, s.ood_width_tolerance_m,
                                     s.ood_intrusion_tolerance_m])
        self._features = np.array([[m.hazard_length_m, m.hazard_width_m, m.hazard_intrusion_m]
                                   for m in models.models])
        self._road_types = np.array([m.road_type for m in models.models])
        self._unit_grid = np.linspace(0.0, 1.0, s.grid_points)
        self._plans: dict[tuple[Any, ...], _HazardPlan] = {}
        self._conditioned: dict[tuple[Any, ...], ConditionedModel] = {}
        self._last_plan: tuple[GeneratorSettings, ScenarioModelSet, str, float,
                               tuple[HazardLike, ...], _HazardPlan] | None = None

    # Model selection -----------------------------------------------------------------------
    def choose_model(self, hazard: HazardLike, road_type: str,
                     lane_width_m: float | None = None) -> ModelChoice:
        """The model used for ``hazard`` on a road of ``road_type`` (``settings.model_selection``).

        A :class:`~constraints.multi_hazard.RowOccluder` longer than its model gets the model's
        behaviour drawn out along it (:attr:`ModelChoice.stretch_m`): the model is chosen (or
        conditioned) for a vehicle of at most the longest trained length, and a row longer than
        that by more than the length tolerance is flagged ``out-of-distribution:length``.

        Parameters
        ----------
        hazard
            The perceived hazard.
        road_type
            ``"uni"`` or ``"bi"``.
        lane_width_m
            Lane width for the hazard's intrusion [m]; the settings' when None.
        """
        half_lane = 0.5 * (lane_width_m or self.settings.lane_width_m)
        sign = hazard_side_sign(hazard)
        intrusion = hazard_intrusion_m(hazard, -half_lane, half_lane)
        feature = np.array([hazard.length_m, hazard.width_m, intrusion])
        same = self._road_types == road_type
        candidates = np.flatnonzero(same) if same.any() else np.arange(len(self.models))
        row = isinstance(hazard, RowOccluder)
        if row:
            feature[0] = min(feature[0], float(self._features[candidates, 0].max()))
        if self.settings.model_selection == "conditioned":
            key = (road_type, *feature.tolist())
            conditioned = self._conditioned.get(key)
            if conditioned is None:
                length, width, lane_intrusion = feature.tolist()
                conditioned = condition_model([self.models.models[i] for i in candidates], length,
                                              width, lane_intrusion, self._tolerances.tolist())
                if len(self._conditioned) >= _PLAN_CACHE_SIZE:
                    del self._conditioned[next(iter(self._conditioned))]  # the oldest
                self._conditioned[key] = conditioned
            model = conditioned.model
            outside = (*(() if same.any() else ("road-type",)), *conditioned.outside)
        else:
            scaled = (self._features[candidates] - feature) / self._tolerances
            best = int(candidates[np.argmin((scaled**2).sum(axis=1))])
            model = self.models.models[best]
            far = np.abs(self._features[best] - feature) > self._tolerances
            outside = (*(() if same.any() else ("road-type",)),
                       *(name for name, out in zip(FEATURES, far, strict=True) if out))
        # A row taken as one occluder draws the model's behaviour out along its length; a row
        # longer than any trained hazard is still flagged for it (no study scene was that long).
        stretch = max(0.5 * (hazard.length_m - model.hazard_length_m), 0.0) if row else 0.0
        if row and hazard.length_m - feature[0] > self._tolerances[0] and "length" not in outside:
            outside = (*outside, "length")
        return ModelChoice(model, bool(outside), sign, 0.5 * (hazard.width_m - model.hazard_width_m),
                           stretch_m=stretch, outside=tuple(outside))

    def mean_profile(self, s_m: np.ndarray, hazards: Sequence[HazardLike], road_type: str = "uni",
                     lane_width_m: float | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """The joined behaviour at road positions ``s_m``, before spread, body and ego are applied.

        Mean lateral offset [m], its std [m], mean speed [m/s] and its std [m/s], held constant
        outside the stretch the hazards restrict; None when no hazard is relevant. What the
        hand-over rule (:mod:`constraints.multi_hazard`) decides is visible here: each hazard's
        own model curve on its side of the hand-overs.

        Parameters
        ----------
        s_m
            Positions along the road [m].
        hazards
            The perceived hazards.
        road_type
            ``"uni"`` or ``"bi"``.
        lane_width_m
            Lane width [m]; the settings' when None.
        """
        plan = self._plan(hazards, road_type, lane_width_m or self.settings.lane_width_m)
        if plan is None:
            return None
        return plan.profile(np.asarray(s_m, float))

    # Generation ----------------------------------------------------------------------------
    def grid(self, ego_s_m: float, ego_speed_mps: float, horizon_m: float | None = None) -> np.ndarray:
        """Envelope knots over the distance horizon from ``ego_s_m`` [m].

        The horizon is ``max(speed * horizon_s, min_horizon_m)`` unless ``horizon_m`` is given.

        Parameters
        ----------
        ego_s_m
            The ego's rear axle along the road [m].
        ego_speed_mps
            The ego's speed [m/s] (sets the distance horizon).
        horizon_m
            Distance horizon [m]; ``max(speed * horizon_s, min_horizon_m)`` when None.

        Raises
        ------
        InvalidInputError
            The knots would not be distinct floats (a horizon of micrometres a million metres
            down the road).
        """
        if horizon_m is None:
            horizon_m = max(ego_speed_mps * self.settings.horizon_s, self.settings.min_horizon_m)
        # Rounding moves each knot by at most half an ulp of the largest position, and each step
        # of the unit grid by less than one more: four ulps of spacing keep the knots strictly
        # increasing (checked here once, so the per-cycle envelope needs no scan of its knots).
        if horizon_m <= 4.0 * (self._unit_grid.size - 1) * math.ulp(abs(ego_s_m) + horizon_m):
            raise InvalidInputError(f"a distance horizon of {horizon_m!r} m gives no distinct knots "
                                    f"at s = {ego_s_m!r} m; use a longer horizon")
        return ego_s_m + horizon_m * self._unit_grid

    def generate(
        self,
        ego_s_m: float,
        ego_d_m: float,
        ego_heading_rad: float,
        ego_speed_mps: float,
        hazards: Sequence[HazardLike],
        road_type: str = "uni",
        road: LaneGeometry | None = None,
        horizon_m: float | None = None,
    ) -> Envelope:
        """The learned envelope ahead of the ego.

        Parameters
        ----------
        ego_s_m, ego_d_m
            Ego position in the road frame [m] (``d`` gives its sub-lane, see
            :func:`constraints.sub_lane_offset_m` to go from a sub-lane index to ``d``).
        ego_heading_rad
            Ego heading relative to the road [rad]: near the ego the bounds are relaxed to admit
            the body at this heading (use :func:`constraints.envelope_in_ego_frame` for the
            ego-frame view).
        ego_speed_mps
            Ego speed [m/s]; sets the distance horizon.
        hazards
            Perceived hazards in any order; those away from the ego lane are ignored
            (:func:`relevant_hazards`).
        road_type
            ``"uni"`` or ``"bi"``.
        road
            Optional road (``scenarios.Road``); its edges and lane width replace the settings'.
        horizon_m
            Distance horizon [m] replacing the speed-based one (the aggregator passes its
            context's, so every generator covers the same stretch).
        """
        s0 = require_finite("ego_s_m", ego_s_m)
        d0 = require_finite("ego_d_m", ego_d_m)
        heading = require_finite("ego_heading_rad", ego_heading_rad)
        v0 = require_range("ego_speed_mps", ego_speed_mps, 0.0, 100.0, low_inclusive=True, unit="m/s")
        if road_type not in ("uni", "bi"):
            raise InvalidInputError(f"road_type must be 'uni' or 'bi', got {road_type!r}")
        if horizon_m is not None:
            require_range("horizon_m", horizon_m, 0.0, 1e4, unit="m")
        return self._generate_checked(s0, d0, heading, v0, hazards, road_type, road, horizon_m)

    def _generate_checked(self, s0: float, d0: float, ego_heading_rad: float, v0: float,
                          hazards: Sequence[HazardLike], road_type: str, road: LaneGeometry | None,
                          horizon_m: float | None) -> Envelope:
        """:meth:`generate` for arguments already checked (floats in their ranges).

        :class:`LearnedHazardGenerator` calls it with a context's values, which the context
        checked when it was made.
        """
        if road is not None:
            lane_width = float(road.lane_width_m)
            right_edge, left_edge = float(road.right_edge_d_m), float(road.left_edge_d_m)
        else:
            lane_width = self.settings.lane_width_m
            right_edge = -0.5 * lane_width
            left_edge = right_edge + self.settings.n_lanes * lane_width
        s = self.grid(s0, v0, horizon_m)
        plan = self._plan(hazards, road_type, lane_width)
        # Rows: knots, lateral lower, lateral upper, speed lower, speed upper. Unbounded outside
        # the stretch the hazards restrict; inside it only that slice of knots is worked on
        # (NumPy calls on the per-cycle path cost several us each, whatever their size).
        data = np.empty((5, s.size))
        data[0] = s
        data[1:] = _UNBOUNDED
        if plan is None:
            return Envelope._from_checked(data, "learned", frozenset(), finite=False)
        # Positions are found in a list of the knots (np.searchsorted on a Python number costs
        # about 5 us a call, bisect under 1).
        knots = s.tolist()
        first, stop = bisect.bisect_left(knots, plan.start_m), bisect.bisect_right(knots, plan.end_m)
        if first >= stop:
            return Envelope._from_checked(data, "learned", plan.flags, finite=False)
        flags = plan.flags
        st = self.settings
        k, half = st.k_sigma, plan.half_width_m
        inside = s[first:stop]
        bounds = data[1:, first:stop]
        # The two segments next to each knot (the knot itself at either end of the grid): the
        # body corridor's windows and the guard's overlap tests both start from them.
        seg_lo, seg_hi = np.empty(inside.size), np.empty(inside.size)
        if first:
            seg_lo[:] = s[first - 1:stop - 1]
        else:
            seg_lo[0], seg_lo[1:] = s[0], s[:stop - 1]
        if stop < s.size:
            seg_hi[:] = s[first + 1:stop + 1]
        else:
            seg_hi[-1], seg_hi[:-1] = s[-1], s[first + 1:]
        profile: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        if st.body_corridor:
            bounds[0], bounds[1] = self._body_corridor(plan, seg_lo, seg_hi)
            right, left = body_reach_m(math.tan(ego_heading_rad), st.body_front_m,
                                       st.rear_overhang_m, half)
            ego_lo, ego_hi = d0 - right, d0 + left
        else:
            profile = plan.profile(inside)
            d_mu, d_sd = profile[0], profile[1]
            bounds[0], bounds[1] = d_mu - k * d_sd - half, d_mu + k * d_sd + half
            ego_lo, ego_hi = d0 - half, d0 + half
        crossed, stopped, profile = self._guard(plan, inside, seg_lo, seg_hi, bounds[:2], profile)
        # The speed half of the profile the guard sampled, when it did (the same numbers as
        # plan.speeds, without sampling the model again: one cycle in two near a hazard).
        v_mu, v_sd = (profile[2], profile[3]) if profile is not None else plan.speeds(inside)
        np.maximum(v_mu - k * v_sd, 0.0, out=bounds[2])
        np.maximum(v_mu + k * v_sd, 0.0, out=bounds[3])
        if stopped is not None:
            bounds[2:, stopped] = 0.0
        if crossed is not None:
            flags = flags | {EnvelopeFlag.NARROWER_THAN_CAR}
        blend = max(v0 * st.start_blend_time_s, st.min_start_blend_m)
        # Near the ego each bound widens to admit the ego as it is: lower bounds move down to
        # it, upper bounds up (the sign of each row), with a weight that falls from 1 at the ego
        # to 0 at ``blend`` ahead. Only the knots before that point are touched (a margin of a
        # part in 1e9 keeps every knot whose weight is not exactly 0).
        near = (bisect.bisect_right(knots, s0 + blend * (1.0 + 1e-9), first, stop) - first
                if blend > 0 else 0)
        if near:
            # np.minimum(np.maximum(...)) is np.clip without its Python-level dispatch.
            weight = np.minimum(np.maximum(1.0 - (inside[:near] - s0) / blend, 0.0), 1.0)
            ego = np.array([[ego_lo], [ego_hi], [v0], [v0]])
            widened = bounds[:, :near]
            widened += (_WIDEN_SIGN * weight) * np.maximum(_WIDEN_SIGN * (ego - widened), 0.0)
        lateral = bounds[:2]
        np.minimum(np.maximum(lateral, right_edge, out=lateral), left_edge, out=lateral)
        # 1 um: a corridor exactly as wide as the car is not narrower than it.
        if (bounds[1] - bounds[0] < 2.0 * half - 1e-6).any():
            flags = flags | {EnvelopeFlag.NARROWER_THAN_CAR}
        # Checked by construction: the knots are a grid of checked numbers (strictly increasing,
        # see grid()), and every bound is a model value, a checked ego value or a road edge.
        return Envelope._from_checked(data, "learned", flags, finite=first == 0 and stop == s.size)

    def _plan(self, hazards: Sequence[HazardLike], road_type: str, lane_width_m: float
              ) -> _HazardPlan | None:
        """The hazard-only part of the envelope (None without relevant hazards), kept per configuration.

        The key holds every hazard attribute the plan reads, so a hazard that moves or changes
        size (or a perception estimate that jitters) gets a new plan: the cache saves time for
        parked hazards and never changes a result.
        """
        st = self.settings
        # The last call's answer when nothing it read has changed (every cycle while parked
        # hazards stay in view). Only for hazards that compare by value (scenarios.Hazard is
        # frozen): another object may equal itself after its attributes changed.
        last = self._last_plan
        if (last is not None and last[0] is st and last[1] is self.models and last[2] == road_type
                and last[3] == lane_width_m and last[4] == hazards
                and all(type(h) is Hazard for h in hazards)):
            return last[5]
        ordered = sorted(relevant_hazards(hazards, lane_width_m, st.hazard_relevance_m), key=lambda h: h.s_m)
        if not ordered:
            self._last_plan = None
            return None
        # The settings and models are part of the key too: a generator given new ones (the
        # attributes are public) must not serve plans made with the old.
        key = (st, id(self.models), road_type, float(lane_width_m),
               *((float(h.s_m), float(h.d_m), float(h.length_m), float(h.width_m), hazard_side_sign(h))
                 for h in ordered))
        plan = self._plans.get(key)
        if plan is None:
            occluders: Sequence[HazardLike] = ordered
            if st.row_merge_gap_m is not None:
                occluders = merge_rows(ordered, st.row_merge_gap_m, st.row_min_vehicles)
            plan = self._build_plan(occluders, road_type, lane_width_m, guarded=ordered)
            if len(self._plans) >= _PLAN_CACHE_SIZE:
                del self._plans[next(iter(self._plans))]  # the oldest
            self._plans[key] = plan
        self._last_plan = (st, self.models, road_type, lane_width_m, tuple(hazards), plan)
        return plan

    def _build_plan(self, ordered: Sequence[HazardLike], road_type: str, lane_width_m: float,
                    guarded: Sequence[HazardLike] | None = None) -> _HazardPlan:
        """The plan of the occluders ``ordered`` along the road, guarding the vehicles ``guarded``.

        ``guarded`` are the relevant vehicles themselves (the occluders unless rows were merged);
        None builds a plan without guards (a vehicle's own envelope inside another plan).
        """
        st = self.settings
        choices = tuple(self.choose_model(h, road_type, lane_width_m) for h in ordered)
        flags: set[str] = set()
        if any(c.out_of_distribution for c in choices):
            flags.add(EnvelopeFlag.OUT_OF_DISTRIBUTION)
            flags.update(f"{EnvelopeFlag.OUT_OF_DISTRIBUTION}:{name}" for c in choices for name in c.outside)
        speeds: _SpeedProfile
        if len(ordered) == 1:
            profile, speeds, (start, end) = self._single(ordered[0], choices[0])
        else:
            profile, (start, end), overlapped = self._combined(ordered, choices)
            if overlapped:
                flags.add(EnvelopeFlag.OVERLAP_LIMIT)
            whole = profile

            def speeds(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                _, _, v_mu, v_sd = whole(x)
                return v_mu, v_sd
        half = float(max(c.model.demo_half_width_m for c in choices))
        guards = None if guarded is None else self._guards(guarded, road_type, lane_width_m)
        if guards is not None and guards.own:
            # A row taken as one occluder restricts the road wherever one of its vehicles would
            # alone (the profile is held beyond its own stretch).
            start = min(float(start), float(guards.start_m.min()))
            end = max(float(end), float(guards.end_m.max()))
        path = lower = upper = None
        if st.body_corridor:
            # The profile is held constant outside [start, end], so two samples beyond either
            # end (zero slope there) stand for the whole road outside.
            step = st.path_step_m
            path = np.arange(start - 2.0 * step, end + 3.0 * step, step)
            d_mu, d_sd, _, _ = profile(path)
            right, left = body_reach_m(np.gradient(d_mu, step), st.body_front_m, st.rear_overhang_m,
                                       half)
            raw_lo = d_mu - st.k_sigma * d_sd - right
            raw_hi = d_mu + st.k_sigma * d_sd + left
            lower, upper = np.append(raw_lo, raw_lo[-1]), np.append(raw_hi, raw_hi[-1])
        clear = (len(ordered) == 1 and guards is not None and not guards.own
                 and self._boxes_clear_reference(ordered[0], choices[0], guards, half))
        return _HazardPlan(choices, frozenset(flags), float(start), float(end), profile, speeds, half,
                           path, lower, upper, guards, clear)

    def _boxes_clear_reference(self, hazard: HazardLike, choice: ModelChoice, guards: _Guards,
                               half_width_m: float) -> bool:
        """Whether the guards' boxes stay out of one hazard's reference-point corridor everywhere.

        The corridor is ``mean +/- (k * std + w)`` of :meth:`_single`'s profile, which takes the
        model's values at distances held to ``[-D_thresh, last key-frame]``. Those are linear
        between the model's look-up nodes, and so is the corridor (affine in them): its values at
        the nodes inside that interval and at its two ends bound it at any road position. The
        margin covers the rounding of the interpolation and of the sums.
        """
        model = choice.model
        low, high = -model.d_thresh_m, float(model.keyframe_y_m[-1])
        nodes = model.tabulated_y_m
        y = np.concatenate([[low], nodes[(nodes > low) & (nodes < high)], [high]])
        x_mu, x_sd, _, _ = model.evaluate(y)
        d_mu = hazard.d_m + choice.sign * (x_mu + choice.lateral_shift_m)
        k = self.settings.k_sigma
        lowest_upper = float((d_mu + k * x_sd + half_width_m).min())
        highest_lower = float((d_mu - k * x_sd - half_width_m).max())
        right = guards.flank_m[guards.right]
        left = guards.flank_m[~guards.right]
        return ((right.size == 0 or float(right.max()) <= lowest_upper - _CLEAR_MARGIN_M)
                and (left.size == 0 or float(left.min()) >= highest_lower + _CLEAR_MARGIN_M))

    def _guards(self, ordered: Sequence[HazardLike], road_type: str, lane_width_m: float) -> _Guards:
        """The guards of the hazards ``ordered`` along the road, with their own plans when several."""
        signs = np.array([[hazard_side_sign(h)] for h in ordered])
        centre = np.array([[float(h.s_m)] for h in ordered])
        half = 0.5 * np.array([[float(h.length_m)] for h in ordered])
        flank = np.array([[float(h.d_m)] for h in ordered]) + signs * 0.5 * np.array(
            [[float(h.width_m)] for h in ordered])
        rear, front = centre - half, centre + half
        own = (tuple(self._build_plan([h], road_type, lane_width_m) for h in ordered) if len(ordered) > 1
               else ())
        sizes = [0] + [p.reach_lower_m.size for p in own if p.reach_lower_m is not None]
        lower = upper = None
        if own and self.settings.body_corridor:
            lower = np.concatenate([p.reach_lower_m for p in own if p.reach_lower_m is not None])
            upper = np.concatenate([p.reach_upper_m for p in own if p.reach_upper_m is not None])
        paths = tuple(p.path_s_m for p in own if p.path_s_m is not None) if lower is not None else ()
        return _Guards(rear, front, signs > 0, flank, front[:-1] < rear[1:], own,
                       np.array([[p.start_m] for p in own]), np.array([[p.end_m] for p in own]),
                       np.cumsum(sizes)[:-1, None] if own else np.zeros((0, 1), np.intp), lower, upper,
                       paths, np.array([[p.size] for p in paths], np.intp).reshape(-1, 1))

    def _body_corridor(self, plan: _HazardPlan, seg_lo: np.ndarray, seg_hi: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Lateral bounds at the knots for the body of a car following the mean path.

        The mean path and its spread are sampled every ``path_step_m`` (once per hazard
        configuration, :class:`_HazardPlan`); at each sample the body's reach at the path's
        slope gives the reference-point bound plus the reach. A knot takes the extreme over
        every reference position whose body covers any point of the two segments next to it,
        ``[seg_lo - l_f, seg_hi + l_r]`` (``seg_lo`` and ``seg_hi`` are the knots before and
        after it, the knot itself at either end of the grid): the envelope is linear between
        knots, so both ends of a segment then bound everything the segment must admit.
        """
        st = self.settings
        path, lower, upper = plan.path_s_m, plan.reach_lower_m, plan.reach_upper_m
        if path is None or lower is None or upper is None:
            raise InvalidInputError("this plan was built without the body corridor")
        count = seg_lo.size
        before = seg_lo - st.body_front_m
        after = seg_hi + st.rear_overhang_m
        # Samples bracketing each window; reduceat over (first, last) pairs takes the extreme of
        # raw[first:last] at the even results (the repeated last sample keeps last == len valid).
        # Windows past either end of the samples take the end sample, which holds there.
        # A search gives 0..path.size, so the last sample at or before a window start is at most
        # path.size - 1 and the first after its end at least 1: one clamp each keeps them in
        # range (the array method: no Python-level wrapper).
        pairs = np.empty(2 * count, dtype=np.intp)
        low, high = pairs[0::2], pairs[1::2]
        low[:] = path.searchsorted(before, side="right")
        low -= 1
        np.maximum(low, 0, out=low)
        high[:] = path.searchsorted(after, side="left")
        high += 1
        np.minimum(high, path.size, out=high)
        return np.minimum.reduceat(lower, pairs)[0::2], np.maximum.reduceat(upper, pairs)[0::2]

    def _own_bounds(self, inside: np.ndarray, seg_lo: np.ndarray, seg_hi: np.ndarray,
                    guards: _Guards, body: bool = True, needed: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Each hazard's own lateral bounds at the knots ``inside``, shape (G, K).

        :meth:`_body_corridor` for every own plan at once (one reduction over all their
        samples, the segments next to each knot from ``seg_lo`` to ``seg_hi``); unbounded where
        a hazard alone restricts nothing. With ``body`` False, or for plans built without the
        body corridor, the reference-point corridor widened by the half width
        (``mean +/- (k * std + w)``) instead, sampled only at the knots of ``needed`` (G, K)
        when given (unbounded at the others).
        """
        st = self.settings
        if not body or guards.lower_m is None or guards.upper_m is None:
            shape = (len(guards.own), inside.size)
            lower, upper = np.full(shape, -np.inf), np.full(shape, np.inf)
            # A plan's profile costs four interpolations of its model: only where the guard
            # reads this hazard's own bounds (beside it or on a bridge next to it; a row of 12
            # cars asks for a handful of knots of a few cars), the same numbers elementwise.
            read = range(len(guards.own)) if needed is None else np.flatnonzero(needed.any(axis=1))
            for index in read:
                plan = guards.own[index]
                at = slice(None) if needed is None else np.flatnonzero(needed[index])
                d_mu, d_sd, _, _ = plan.profile(inside[at])
                # Term by term as the joined corridor (generate), to the last bit.
                lower[index, at] = d_mu - st.k_sigma * d_sd - plan.half_width_m
                upper[index, at] = d_mu + st.k_sigma * d_sd + plan.half_width_m
        else:
            before = seg_lo - st.body_front_m
            after = seg_hi + st.rear_overhang_m
            count = inside.size
            shape = (guards.paths_count, count)
            low, high = np.empty(shape, np.intp), np.empty(shape, np.intp)
            # As _body_corridor: the last sample at or before each window, the first at or
            # after it, within the plan's samples (the array method: no Python-level wrapper).
            for index, path in enumerate(guards.paths):
                low[index] = path.searchsorted(before, side="right")
                high[index] = path.searchsorted(after, side="left")
            pairs = np.empty((guards.paths_count, 2 * count), dtype=np.intp)
            pairs[:, 0::2] = np.minimum(np.maximum(low - 1, 0), guards.sizes - 1)
            pairs[:, 1::2] = np.minimum(np.maximum(high + 1, 1), guards.sizes)
            pairs += guards.offset
            flat = pairs.ravel()
            lower = np.minimum.reduceat(guards.lower_m, flat)[0::2].reshape(-1, count)
            upper = np.maximum.reduceat(guards.upper_m, flat)[0::2].reshape(-1, count)
        outside = (inside < guards.start_m) | (inside > guards.end_m)
        lower[outside], upper[outside] = -np.inf, np.inf
        return lower, upper

    def _guard(self, plan: _HazardPlan, inside: np.ndarray, seg_lo: np.ndarray, seg_hi: np.ndarray,
               lateral: np.ndarray, profile: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None
               ) -> tuple[np.ndarray | None, np.ndarray | None,
                          tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None]:
        """Hold the lateral bounds ``bounds[:2]`` to the hazards' own envelopes and out of their boxes.

        A knot is *beside* a hazard when a segment next to it overlaps the hazard's box along
        the road, and on the *bridge* from one hazard to the next when such a segment overlaps
        the gap between their boxes. The envelope is linear between knots, so what holds at
        both ends of a segment holds along it. Beside a hazard on the right the lower bound is
        at least the hazard's own envelope's and its flank (mirrored on the left); on a bridge
        each bound is no looser than the looser of the two hazards' own. The joined behaviour
        alone gives neither: the paper's rule hands over at the end of the first box, and the
        cubic bridge from the first hazard's last key-frame to the next one's first may be a
        steep swerve back towards the hazards (a near truck 9 m long at 100 m and a near van at
        120 m, one-way: 1 m in 3.3 m), whose swept body took the lower bound 2 m below both
        hazards' own and 4 cm into the truck's box.

        Where what is held on the two sides crosses (hazards facing each other with less room
        than their own envelopes ask), no lateral position is admissible: both bounds meet at
        the middle (kept out of the boxes) and the speed bounds are zero there, so the car stops
        before it. Whether the room is there is decided on the reference-point corridors widened
        by the half width (``mean +/- (k * std + w)``, the joined one and each hazard's own),
        held the same way, whatever the lateral bounds are: the body corridor widens them by the
        footprint swept along the mean path, and across a hand-over from a hazard on one side to
        one on the other (a steep swerve) that footprint reaches past what either hazard's own
        envelope leaves, so deciding on it would let the car on at speed where the reference
        corridors leave no room, and the speed band would depend on the lateral widening. The
        body corridor contains the reference one, so it crosses only where that does.

        ``inside`` are the knots, ``seg_lo`` and ``seg_hi`` the ends of the segments next to
        each (the knot itself at either end of the grid), ``lateral`` the (2, K) lateral bounds
        (held in place) and ``profile`` the plan's profile at the knots when the caller has it.
        Returns the mask of the knots where no lateral position is admissible, the mask of
        those where the speed band must be zero (both None when there are none), and the
        profile at the knots when it was needed here (else the one given), so that the caller
        need not sample the plan again for the speed band.
        """
        guards = plan.guards
        if guards is None:
            return None, None, profile
        beside = (seg_lo <= guards.front_m) & (seg_hi >= guards.rear_m)
        if not beside.any():
            return None, None, profile
        right, left = beside & guards.right, beside & ~guards.right
        box_floor = np.where(right, guards.flank_m, -np.inf).max(axis=0)
        box_ceiling = np.where(left, guards.flank_m, np.inf).min(axis=0)
        bridge = ((seg_lo <= guards.rear_m[1:]) & (seg_hi >= guards.front_m[:-1]) & guards.apart
                  if guards.own else None)
        # Where each hazard's own bounds are read: beside it, and on the bridges next to it.
        needed = right | left
        if bridge is not None:
            needed[:-1] |= bridge
            needed[1:] |= bridge

        def hold(lateral: np.ndarray, body: bool) -> np.ndarray:
            """Hold ``lateral`` (lower and upper rows, in place); the knots where they cross."""
            if guards.own:
                own_lo, own_hi = self._own_bounds(inside, seg_lo, seg_hi, guards, body, needed)
                floor = np.maximum(np.where(right, own_lo, -np.inf).max(axis=0), box_floor)
                ceiling = np.minimum(np.where(left, own_hi, np.inf).min(axis=0), box_ceiling)
                if bridge is not None and bridge.any():
                    floor = np.maximum(floor, np.where(bridge, np.minimum(own_lo[:-1], own_lo[1:]),
                                                       -np.inf).max(axis=0))
                    ceiling = np.minimum(ceiling, np.where(bridge, np.maximum(own_hi[:-1], own_hi[1:]),
                                                           np.inf).min(axis=0))
            else:
                floor, ceiling = box_floor, box_ceiling
            np.maximum(lateral[0], floor, out=lateral[0])
            np.minimum(lateral[1], ceiling, out=lateral[1])
            return lateral[0] > lateral[1]

        crossed = hold(lateral, self.settings.body_corridor)
        if self.settings.body_corridor and plan.boxes_clear_reference:
            # Every box on the far side of the reference corridor's bound: holding that corridor
            # crosses it exactly where the boxes themselves cross (a floor above a ceiling), so
            # the profile is not sampled (the caller samples the speed half alone).
            stopped = box_floor > box_ceiling
            crossed |= stopped
        elif self.settings.body_corridor:
            # The numbers the generator takes without the body corridor, term by term.
            profile = plan.profile(inside)
            d_mu, d_sd = profile[0], profile[1]
            k, half = self.settings.k_sigma, plan.half_width_m
            stopped = hold(np.array([d_mu - k * d_sd - half, d_mu + k * d_sd + half]), False)
            crossed |= stopped
        else:
            stopped = crossed
        if not crossed.any():
            return None, None, profile
        # The middle, kept out of the boxes (relevant hazards leave the lane's centre line free,
        # so between the boxes there is always a line).
        middle = np.minimum(np.maximum(0.5 * (lateral[0, crossed] + lateral[1, crossed]),
                                       box_floor[crossed]), box_ceiling[crossed])
        lateral[0, crossed] = lateral[1, crossed] = middle
        return crossed, stopped, profile

    @staticmethod
    def _single(hazard: HazardLike, choice: ModelChoice
                ) -> tuple[_Profile, _SpeedProfile, tuple[float, float]]:
        """One hazard's profile and its speed half, and the ends of the stretch it restricts [m]."""
        model = choice.model
        low, high = -model.d_thresh_m, float(model.keyframe_y_m[-1])
        centre = float(hazard.s_m)
        to_model = choice.model_y_m

        def profile(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            # Held at the active stretch's ends: a car whose body reaches into the stretch from
            # outside is taken to drive there as at the stretch's end.
            x_mu, x_sd, v_mu, v_sd = model.evaluate(np.minimum(np.maximum(to_model(x - centre), low), high))
            return hazard.d_m + choice.sign * (x_mu + choice.lateral_shift_m), x_sd, v_mu, v_sd

        def speeds(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return model.evaluate_speed(np.minimum(np.maximum(to_model(x - centre), low), high))

        return profile, speeds, (centre + float(choice.road_offset_m(low)),
                                 centre + float(choice.road_offset_m(high)))

    def _combined(self, hazards: Sequence[HazardLike], choices: Sequence[ModelChoice]
                  ) -> tuple[_Profile, tuple[float, float], bool]:
        """Join the hazards' behaviours at the hand-over points (own model curves, PCHIP bridges)."""
        # From the earliest D_thresh point to the latest last key-frame: a long hazard's
        # behaviour may start before a shorter one's that stands ahead of it, or end after the
        # next one's.
        start = min(h.s_m + float(c.road_offset_m(-c.model.d_thresh_m))
                    for h, c in zip(hazards, choices, strict=True))
        end = max(h.s_m + float(c.road_offset_m(c.model.keyframe_y_m[-1]))
                  for h, c in zip(hazards, choices, strict=True))
        bounds = [start]
        overlapped = False
        for a, b, ca, cb in zip(hazards[:-1], hazards[1:], choices[:-1], choices[1:], strict=True):
            handed = hand_over(a.s_m, a.length_m, float(ca.road_offset_m(ca.model.active_end_m)), b.s_m,
                               b.length_m, -float(cb.road_offset_m(-cb.model.d_thresh_m)))
            overlapped |= handed.box_overlap_fraction > self.settings.overlap_limit
            bounds.append(max(handed.s_m, bounds[-1]))
        bounds.append(max(end, bounds[-1]))
        knots_s, values = [], []
        segments: list[tuple[float, float, HazardLike, ModelChoice]] = []
        for index, (hazard, choice) in enumerate(zip(hazards, choices, strict=True)):
            model = choice.model
            key_s = hazard.s_m + choice.road_offset_m(model.keyframe_y_m)
            is_last = index == len(hazards) - 1
            keep = (key_s >= bounds[index]) & ((key_s <= bounds[index + 1]) if is_last
                                               else (key_s < bounds[index + 1]))
            if index == 0:
                # The first hazard's key-frames before its D_thresh point shape the curve too,
                # so up to the first hand-over it matches that hazard's own model.
                keep = key_s < bounds[1]
            key_s = key_s[keep]
            if key_s.size:
                segments.append((-np.inf if index == 0 else float(key_s[0]),
                                 np.inf if is_last else float(key_s[-1]), hazard, choice))
            x_mu, x_sd, v_mu, v_sd = (model.lateral_mean_m[keep], model.lateral_std_m[keep],
                                      model.speed_mean_mps[keep], model.speed_std_mps[keep])
            d_mu = hazard.d_m + choice.sign * (x_mu + choice.lateral_shift_m)
            knots_s.append(key_s)
            values.append(np.column_stack([d_mu, x_sd, v_mu, v_sd]))
        knot_s = np.concatenate(knots_s)
        table = np.vstack(values)
        distinct = np.concatenate([[True], np.diff(knot_s) > 1e-6])
        knot_s, table = knot_s[distinct], table[distinct]
        low = max(float(knot_s[0]), start) if knot_s.size else start
        high = min(float(knot_s[-1]), end) if knot_s.size else end
        bridge: Callable[[np.ndarray], np.ndarray]
        if knot_s.size < 2:
            row = table[0] if knot_s.size else np.zeros(4)

            def bridge(x: np.ndarray) -> np.ndarray:
                return np.tile(row, (np.size(x), 1))
        else:
            # Between the last key-frame one hazard keeps and the first the next keeps, a
            # shape-preserving cubic (PCHIP, Fritsch-Carlson) bridges the two behaviours: it
            # stays between the neighbouring key-frames, where the natural cubic spline through
            # all joined key-frames swung past both towards a hazard.
            bridge = PchipInterpolator(knot_s, table, axis=0, extrapolate=True)

        def profile(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            x = np.clip(x, low, high)
            out = bridge(x)
            # On its own side of the hand-overs, each hazard's model curve as it is alone.
            for seg_lo, seg_hi, hazard, choice in segments:
                mine = (x >= seg_lo) & (x <= seg_hi)
                if mine.any():
                    x_mu, x_sd, v_mu, v_sd = choice.model.evaluate(choice.model_y_m(x[mine] - hazard.s_m))
                    out[mine] = np.column_stack([
                        hazard.d_m + choice.sign * (x_mu + choice.lateral_shift_m), x_sd, v_mu, v_sd])
            return out[:, 0], np.maximum(out[:, 1], 0.0), out[:, 2], np.maximum(out[:, 3], 0.0)

        return profile, (float(start), float(end)), overlapped


LEARNED_HAZARDS = "learned-hazards"
"""Default name of :class:`LearnedHazardGenerator` (the key of its envelope in a planner result)."""


class LearnedHazardGenerator:
    """Learned envelopes for the context's hazards; does not apply when there are none.

    Its corridor is the demonstrated path, so it declares itself a lateral reference
    (``provides_lateral_reference``): a :class:`planner.Planner` tracks the centre of its
    corridor where it applies without being told its name.

    Parameters
    ----------
    generator
        The learned envelope generator.
    name
        Its name, the key of its envelope in a planner result.
    """

    hard = False
    provides_lateral_reference = True

    def __init__(self, generator: EnvelopeGenerator, name: str = LEARNED_HAZARDS) -> None:
        self.generator = generator
        self.name = name

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The learned envelope, or None without hazards.

        Parameters
        ----------
        context
            The ego, the road's layout, the hazards and ``extras`` of this cycle.
        """
        if not context.hazards:
            return None
        # The context checked its ego values, road type and horizon when it was made (a horizon
        # of at most 100 m/s times 60 s): the generator's own checks would repeat them.
        return self.generator._generate_checked(
            float(context.ego_s_m), float(context.ego_d_m), float(context.ego_heading_rad),
            float(context.ego_speed_mps), context.hazards, context.layout.road_type, context.road,
            context.horizon_m)
