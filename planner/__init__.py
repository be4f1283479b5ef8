"""Planning tier: the route, the MPC low level and the three-tier stack an embedder uses.

:class:`Planner` runs perception input -> constraint generators -> aggregator -> MPC each cycle;
:func:`default_generators` builds one of the standard generator sets; :func:`plan_route` plans
milestones over a :class:`scenarios.RoadNetwork`. :class:`MpcController` is the low level on
its own. Everything else of the tier is reachable from its module (``planner.mpc``,
``planner.stack``, ``planner.generator_sets``, ``planner.generator_cache``, ``planner.route``).
"""

from planner.generator_cache import GeneratorCacheSettings
from planner.generator_sets import GENERATOR_SETS, InsetRoadLimits, default_generators, register_generator_set
from planner.mpc import MpcController, MpcSettings, Plan, available_backends
from planner.route import Route, plan_route
from planner.stack import LANE_CENTRE, Planner, PlannerResult, PlannerSettings

__all__ = [
    "GENERATOR_SETS",
    "LANE_CENTRE",
    "GeneratorCacheSettings",
    "InsetRoadLimits",
    "MpcController",
    "MpcSettings",
    "Plan",
    "Planner",
    "PlannerResult",
    "PlannerSettings",
    "Route",
    "available_backends",
    "default_generators",
    "plan_route",
    "register_generator_set",
]
