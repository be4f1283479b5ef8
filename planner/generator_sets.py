"""The planner's standard generator sets.

Road limits, own lane, speed limit, static obstacles, the behaviours every policy has
(following a road user ahead, yielding to one whose path crosses the ego's, passing a stopped
or slow one, the lateral-acceleration limit on curves) and the emergency generator, plus one
pre-emptive generator per set.

=================  ==========================================================================
``lane-keeping``   road limits (0.15 m inside the edges, :class:`InsetRoadLimits`), own-lane
                   allowance, speed limit and the emergency generator; no pre-emptive
                   constraint.
``rule``           the same plus the rule-based occlusion speed limit
                   (:mod:`constraints.rule_based`: stop within the visible distance).
``learned``        the same plus the learned hazard envelopes (the shipped models unless
                   others are given); the planner tracks the learned corridor's centre.
=================  ==========================================================================

A new set is one function ``(params, models) -> list of generators`` registered with
:func:`register_generator_set`.
"""

from __future__ import annotations

from collections.abc import Callable

from constraints import (
    ConstraintGenerator,
    EmergencyGenerator,
    EnvelopeGenerator,
    FollowingGenerator,
    LateralAccelerationGenerator,
    LearnedHazardGenerator,
    OcclusionSpeedLimitGenerator,
    OwnLaneAllowanceGenerator,
    PassingGenerator,
    RoadLimitsGenerator,
    ScenarioModelSet,
    SpeedLimitGenerator,
    StaticObstacleGenerator,
    YieldingGenerator,
    default_models,
)
from preempt_base import Registry
from vehicle import VehicleParams

__all__ = ["GENERATOR_SETS", "InsetRoadLimits", "default_generators", "register_generator_set"]

GeneratorSetFactory = Callable[[VehicleParams, ScenarioModelSet | None], list[ConstraintGenerator]]
"""Builds one generator set for a vehicle (and, where it uses them, scenario models)."""

GENERATOR_SETS: Registry[GeneratorSetFactory] = Registry("generator set")
"""Generator sets by name (see the module docstring)."""


def register_generator_set(name: str) -> Callable[[GeneratorSetFactory], GeneratorSetFactory]:
    """Register a generator-set factory under ``name`` (a decorator).

    Parameters
    ----------
    name
        The set's name (not yet taken).
    """
    return GENERATOR_SETS.register(name)


class InsetRoadLimits(RoadLimitsGenerator):
    """The road edges, moved ``margin_m`` inwards (hard).

    The low level meets its bounds only to its solver tolerance, and a body exactly on the curb line already
    counts as leaving the road.

    Parameters
    ----------
    margin_m
        How far inside each edge the bound lies [m].
    name
        Label in the aggregate's source.
    """

    def __init__(self, margin_m: float = 0.15, name: str = "road-limits") -> None:
        super().__init__(name, margin_m)


def _base(params: VehicleParams) -> list[ConstraintGenerator]:
    body = (params.body_front_m, params.rear_overhang_m, params.width_m)
    return [InsetRoadLimits(), OwnLaneAllowanceGenerator(), SpeedLimitGenerator(),
            StaticObstacleGenerator(*body), PassingGenerator(*body), FollowingGenerator(*body),
            YieldingGenerator(*body), LateralAccelerationGenerator()]


def _emergency(params: VehicleParams) -> EmergencyGenerator:
    return EmergencyGenerator(params.body_front_m, params.rear_overhang_m, params.width_m)


@register_generator_set("lane-keeping")
def _lane_keeping(params: VehicleParams, models: ScenarioModelSet | None) -> list[ConstraintGenerator]:
    return [*_base(params), _emergency(params)]


@register_generator_set("rule")
def _rule(params: VehicleParams, models: ScenarioModelSet | None) -> list[ConstraintGenerator]:
    return [*_base(params), OcclusionSpeedLimitGenerator(params.body_front_m), _emergency(params)]


@register_generator_set("learned")
def _learned(params: VehicleParams, models: ScenarioModelSet | None) -> list[ConstraintGenerator]:
    learned = LearnedHazardGenerator(EnvelopeGenerator(models if models is not None else default_models()))
    return [*_base(params), learned, _emergency(params)]


def default_generators(params: VehicleParams, generator_set: str = "learned",
                       models: ScenarioModelSet | None = None) -> list[ConstraintGenerator]:
    """The generators of one registered set (see the module docstring).

    Parameters
    ----------
    params
        The ego vehicle (its footprint sizes the rule and emergency generators).
    generator_set
        A name in :data:`GENERATOR_SETS`: ``"lane-keeping"``, ``"rule"`` or ``"learned"``.
    models
        Scenario models for the learned generator; the shipped ones when None.

    Raises
    ------
    InvalidInputError
        For a name that is not registered.
    """
    return GENERATOR_SETS.lookup(generator_set)(params, models)
