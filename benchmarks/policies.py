"""The four driving policies the closed-loop benchmark compares on identical episodes.

=================  ==========================================================================
``lane-keeping``   (a) the planner with the ``lane-keeping`` generator set
                   (:mod:`planner.generators`): no pre-emptive constraint; tracks the lane
                   centre at the speed limit.
``rule``           (b) the ``rule`` set: plus the rule-based occlusion speed limit.
``learned``        (c) the ``learned`` set: plus the learned hazard envelopes (ours); tracks the
                   learned corridor's centre where it applies.
``human``          (d) a simulated human driver of the study (:class:`scenarios.SimulatedDriver`),
                   its style drawn from the default population by the episode's seed.
=================  ==========================================================================

A new policy is one factory ``(params, models) -> Policy`` decorated with
:func:`register_policy` in this module. Every planner policy keeps one
:class:`~planner.stack.Planner` (so the MPC's QP is built once)
and only switches road between episodes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.closed_loop import Policy, PolicyStep
from common import InvalidInputError, Registry
from constraints import ScenarioModelSet
from planner import Planner, PlannerSettings, default_generators
from scenarios import ScenarioSpec, SimulatedDriver, default_population_config, draw_population
from vehicle import VehicleParams

__all__ = ["POLICIES", "HumanPolicy", "PlannerPolicy", "PolicyEntry", "make_policy", "policy_names",
           "register_policy"]

PolicyFactory = Callable[[VehicleParams | None, ScenarioModelSet | None], Policy]
"""Builds one policy for a vehicle (and, where it uses them, scenario models)."""


@dataclass(frozen=True)
class PolicyEntry:
    """A registered policy."""

    name: str
    """Name used on the command line, in episode keys and in tables."""
    factory: PolicyFactory
    """Builds the policy."""
    colour: str
    """Matplotlib colour of the policy in every plot."""
    uses_learned_models: bool = False
    """True when the policy reads scenario models (a benchmark passes its model file only then)."""


POLICIES: Registry[PolicyEntry] = Registry("policy")
"""Policies by name, in the order of registration (the benchmark's table order)."""


def register_policy(name: str, colour: str, *, uses_learned_models: bool = False
                    ) -> Callable[[PolicyFactory], PolicyFactory]:
    """Register a policy factory under ``name`` (a decorator)."""

    def decorate(factory: PolicyFactory) -> PolicyFactory:
        POLICIES.add(name, PolicyEntry(name, factory, colour, uses_learned_models))
        return factory

    return decorate


def policy_names() -> tuple[str, ...]:
    """The registered policy names, in the benchmark's order."""
    return POLICIES.names()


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
        self.settings = settings if settings is not None else PlannerSettings()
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


@register_policy("lane-keeping", "tab:red")
def _lane_keeping(params: VehicleParams | None, models: ScenarioModelSet | None) -> Policy:
    return PlannerPolicy("lane-keeping", params)


@register_policy("rule", "tab:orange")
def _rule(params: VehicleParams | None, models: ScenarioModelSet | None) -> Policy:
    return PlannerPolicy("rule", params)


@register_policy("learned", "tab:blue", uses_learned_models=True)
def _learned(params: VehicleParams | None, models: ScenarioModelSet | None) -> Policy:
    return PlannerPolicy("learned", params, models=models)


@register_policy("human", "tab:green")
def _human(params: VehicleParams | None, models: ScenarioModelSet | None) -> Policy:
    return HumanPolicy(params)


def make_policy(name: str, params: VehicleParams | None = None,
                models: ScenarioModelSet | None = None) -> Policy:
    """The policy registered as ``name`` (see :data:`POLICIES`)."""
    return POLICIES.lookup(name).factory(params, models)
