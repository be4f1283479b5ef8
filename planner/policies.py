"""The four driving policies the closed-loop benchmark compares on identical episodes.

=================  ==========================================================================
``lane-keeping``   (a) the stack without any pre-emptive constraint: road limits (0.15 m
                   inside the edges, :class:`InsetRoadLimits`), own-lane allowance, speed
                   limit and the emergency generator; tracks the lane centre at the speed limit.
``rule``           (b) the same plus the rule-based occlusion speed limit
                   (:mod:`constraints.rule_based`: stop within the visible distance).
``learned``        (c) the same plus the learned hazard envelopes from the shipped models
                   (ours); tracks the learned corridor's centre where it applies.
``human``          (d) a simulated human driver of the study (:class:`scenarios.SimulatedDriver`),
                   its style drawn from the default population by the episode's seed.
=================  ==========================================================================

Every planner policy keeps one :class:`~planner.stack.Planner` (so the MPC's QP is built once)
and only switches road between episodes.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from constraints import (
    ConstraintContext,
    EmergencyGenerator,
    Envelope,
    EnvelopeGenerator,
    LearnedHazardGenerator,
    OcclusionSpeedLimitGenerator,
    OwnLaneAllowanceGenerator,
    RoadLimitsGenerator,
    ScenarioModelSet,
    SpeedLimitGenerator,
    default_models,
)
from planner.closed_loop import PolicyStep
from planner.stack import Planner, PlannerSettings
from scenarios import ScenarioSpec, SimulatedDriver, default_population_config, draw_population
from vehicle import InvalidInputError, VehicleParams
from vehicle._validation import require_range

__all__ = ["POLICY_NAMES", "HumanPolicy", "InsetRoadLimits", "PlannerPolicy", "default_generators",
           "make_policy"]

POLICY_NAMES = ("lane-keeping", "rule", "learned", "human")
"""Names accepted by :func:`make_policy`, in the benchmark's order."""

_LEARNED = "learned-hazards"


class InsetRoadLimits:
    """The road edges, moved ``margin_m`` inwards (hard): the low level meets its bounds only to
    its solver tolerance, and a body exactly on the curb line already counts as leaving the road."""

    hard = True

    def __init__(self, margin_m: float = 0.15, name: str = "road-limits") -> None:
        self.margin_m = require_range("margin_m", margin_m, 0.0, 2.0, low_inclusive=True, unit="m")
        self.name = name
        self._inner = RoadLimitsGenerator(name)

    def generate(self, context: ConstraintContext) -> Envelope:
        """Constant bounds ``margin_m`` inside the road edges."""
        edges = self._inner.generate(context)
        return replace(edges, lateral_lower_m=edges.lateral_lower_m + self.margin_m,
                       lateral_upper_m=edges.lateral_upper_m - self.margin_m)


def default_generators(params: VehicleParams, policy: str = "learned",
                       models: ScenarioModelSet | None = None) -> list[Any]:
    """The generator set of a planner policy (see the module docstring).

    Parameters
    ----------
    params
        The ego vehicle (its footprint sizes the rule and emergency generators).
    policy
        ``"lane-keeping"``, ``"rule"`` or ``"learned"``.
    models
        Scenario models for the learned generator; the shipped ones when None.
    """
    if policy not in POLICY_NAMES[:3]:
        raise InvalidInputError(f"planner policy must be one of {list(POLICY_NAMES[:3])}, got {policy!r}")
    generators: list[Any] = [InsetRoadLimits(), OwnLaneAllowanceGenerator(), SpeedLimitGenerator()]
    if policy == "rule":
        generators.append(OcclusionSpeedLimitGenerator(params.body_front_m))
    if policy == "learned":
        learned = EnvelopeGenerator(models if models is not None else default_models())
        generators.append(LearnedHazardGenerator(learned, name=_LEARNED))
    generators.append(EmergencyGenerator(params.body_front_m, params.rear_overhang_m, params.width_m))
    return generators


class PlannerPolicy:
    """A policy that runs the three-tier :class:`~planner.stack.Planner` every control period.

    Parameters
    ----------
    name
        ``"lane-keeping"``, ``"rule"`` or ``"learned"``.
    params
        The ego vehicle.
    settings
        Planner settings; the lateral reference follows the learned corridor for ``learned``.
    models
        Scenario models for ``learned``.
    """

    def __init__(self, name: str, params: VehicleParams | None = None,
                 settings: PlannerSettings | None = None, models: ScenarioModelSet | None = None) -> None:
        self.name = name
        self.params = params if params is not None else VehicleParams()
        self.generators = default_generators(self.params, name, models)
        self.settings = settings if settings is not None else PlannerSettings(
            reference_generator=_LEARNED if name == "learned" else None)
        self.planner: Planner | None = None

    def reset(self, spec: ScenarioSpec, seed: int) -> None:
        """Point the planner at the episode's road and forget the previous plan."""
        if self.planner is None:
            self.planner = Planner(spec.road, self.generators, self.params, self.settings)
        else:
            self.planner.set_road(spec.road)

    def act(self, ego_state: np.ndarray, visible_objects: list[Any], t_s: float) -> PolicyStep:
        """One planner cycle."""
        if self.planner is None:
            raise InvalidInputError("call reset(spec, seed) before act()")
        result = self.planner.plan(ego_state, visible_objects)
        return PolicyStep(command=result.first_input,
                          envelope_bounds=result.bounds_at(result.frenet_state[0]),
                          fallback=result.fallback, uses_planner=True, detail=result)


class HumanPolicy:
    """A simulated human driver; the style is drawn per episode from the default population.

    Parameters
    ----------
    params
        The ego vehicle.
    population_size
        Drivers in the population; the episode's seed picks one of them.
    """

    name = "human"

    def __init__(self, params: VehicleParams | None = None, population_size: int = 24) -> None:
        self.params = params if params is not None else VehicleParams()
        self.population = draw_population(default_population_config(), population_size, seed=0)
        self.driver: Any = None

    def reset(self, spec: ScenarioSpec, seed: int) -> None:
        """A new driver from the population, with its own noise stream from the seed."""
        rng = np.random.default_rng([int(seed), 7])
        style = self.population[int(rng.integers(len(self.population)))]
        self.driver = SimulatedDriver(style, spec, rng, self.params)

    def act(self, ego_state: np.ndarray, visible_objects: list[Any], t_s: float) -> PolicyStep:
        """The driver's command."""
        command = self.driver.act(ego_state, visible_objects, t_s)
        return PolicyStep(command=np.asarray(command, float), uses_planner=False)


def make_policy(name: str, params: VehicleParams | None = None,
                models: ScenarioModelSet | None = None) -> PlannerPolicy | HumanPolicy:
    """The policy called ``name`` (one of :data:`POLICY_NAMES`)."""
    if name == "human":
        return HumanPolicy(params)
    if name in POLICY_NAMES:
        return PlannerPolicy(name, params, models=models)
    raise InvalidInputError(f"policy must be one of {list(POLICY_NAMES)}, got {name!r}")
