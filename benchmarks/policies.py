"""The four driving policies the closed-loop benchmark compares on identical episodes.

=================  ==========================================================================
``lane-keeping``   (a) the planner with the ``lane-keeping`` generator set
                   (:mod:`planner.generator_sets`): no pre-emptive constraint; tracks the lane
                   centre at the speed limit.
``rule``           (b) the ``rule`` set: plus the rule-based occlusion speed limit.
``learned``        (c) the ``learned`` set: plus the learned hazard envelopes (ours); tracks the
                   learned corridor's centre where it applies.
``human``          (d) a simulated human driver of the study (:class:`study.SimulatedDriver`),
                   its style drawn from the default population by the episode's seed.
=================  ==========================================================================

Ablations and the rule's tuning grid are policies too (registered here at import, so worker
processes know them): ``learned-lateral-only`` / ``learned-speed-only`` (only that part of the
learned envelope), ``learned-chained`` (every car of a row on its own, the paper's rule, where
``learned`` takes a row as one occluder), ``<policy>-no-emergency`` for every planner policy,
``learned-ksigma-K`` for K in :data:`KSIGMA_ABLATION`, ``learned-clearance-C`` for C in
:data:`CLEARANCE_ABLATION_M`
(their models come from a study re-run with that clearance, see
:func:`benchmarks.closed_loop_benchmark.clearance_models`) and ``rule-gNN`` for the points of
:data:`RULE_GRID`.

A new policy is one factory ``(params, models) -> Policy`` decorated with
:func:`register_policy` in this module. Every planner policy keeps one
:class:`~planner.stack.Planner` (so the MPC's QP is built once) and only switches road between
episodes.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from benchmarks.closed_loop import Policy, PolicyStep
from constraints import (
    ConstraintContext,
    ConstraintGenerator,
    EmergencyGenerator,
    Envelope,
    EnvelopeGenerator,
    GeneratorSettings,
    LearnedHazardGenerator,
    OcclusionSpeedLimitGenerator,
    OcclusionSpeedLimitSettings,
    OwnLaneAllowanceGenerator,
    ScenarioModelSet,
    default_models,
)
from constraints.move_over import MoveOverGenerator, MoveOverSettings
from constraints.two_way import (
    FreeOncomingLaneAllowance,
    FreeOncomingLaneGenerator,
    OnTwoWayRoads,
    WithoutSpeedFloorOnTwoWayRoads,
)
from planner import Planner, PlannerSettings, default_generators
from preempt_base import InvalidInputError, Registry
from scenarios import ObservedObject, ScenarioSpec
from study import SimulatedDriver, default_population_config, draw_population
from vehicle import VehicleParams

__all__ = ["ABLATION_POLICIES", "CLEARANCE_ABLATION_M", "KSIGMA_ABLATION", "LANE_KEEPING_SPEED_SCALES",
           "MOVE_OVER_OFFSETS_M", "MOVE_OVER_SLOW", "PHANTOM_PEDESTRIAN", "POLICIES", "RULE_GRID",
           "TRADEOFF_POLICIES", "HumanPolicy", "PlannerPolicy", "PolicyEntry", "default_benchmark_policies",
           "headline_pairs", "make_policy", "move_over_policy", "policy_names", "register_policy",
           "rule_grid_policy"]

PolicyFactory = Callable[[VehicleParams | None, ScenarioModelSet | None], Policy]
"""Builds one policy for a vehicle (and, where it uses them, scenario models)."""
GeneratorSetFactory = Callable[[VehicleParams, ScenarioModelSet | None], list[ConstraintGenerator]]
"""Builds a planner policy's generators for a vehicle (and scenario models)."""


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
    in_default_benchmark: bool = False
    """True when ``preempt bench closed-loop`` and ``bench commonroad`` run it without
    ``--policies`` (:func:`default_benchmark_policies`)."""
    compared_with: tuple[str, ...] = ()
    """Baselines it is compared with in the benchmark's headline table, each a registered policy
    (:func:`headline_pairs`; ``"rule"`` stands for the rule's tuned point)."""

    def __post_init__(self) -> None:
        if not isinstance(self.compared_with, tuple) or not all(
                isinstance(b, str) and b and b != self.name for b in self.compared_with):
            raise InvalidInputError(f"policy {self.name!r}: compared_with must be a tuple of other "
                                    f"policies' names, got {self.compared_with!r}")


POLICIES: Registry[PolicyEntry] = Registry("policy")
"""Policies by name, in the order of registration (the benchmark's table order)."""


def register_policy(name: str, colour: str, *, uses_learned_models: bool = False,
                    in_default_benchmark: bool = False, compared_with: tuple[str, ...] = ()
                    ) -> Callable[[PolicyFactory], PolicyFactory]:
    """Register a policy factory under ``name`` (a decorator).

    Parameters
    ----------
    name
        Name on the command line, in episode keys and in tables.
    colour
        Matplotlib colour of the policy in every plot.
    uses_learned_models
        Whether the policy reads scenario models.
    in_default_benchmark
        Whether the benchmarks run it when no ``--policies`` are given.
    compared_with
        Baselines of its headline comparisons (see :attr:`PolicyEntry.compared_with`).
    """

    def decorate(factory: PolicyFactory) -> PolicyFactory:
        POLICIES.add(name, PolicyEntry(name, factory, colour, uses_learned_models, in_default_benchmark,
                                       tuple(compared_with)))
        return factory

    return decorate


def policy_names() -> tuple[str, ...]:
    """The registered policy names, in the benchmark's order."""
    return POLICIES.names()


def default_benchmark_policies() -> tuple[str, ...]:
    """The policies a benchmark runs when none are named, in registration order."""
    return tuple(name for name, entry in POLICIES.items() if entry.in_default_benchmark)


def headline_pairs() -> tuple[tuple[str, str], ...]:
    """The (baseline, candidate) pairs of the headline comparisons, from the registry entries."""
    return tuple((baseline, name) for name, entry in POLICIES.items() for baseline in entry.compared_with)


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
    generator_set
        Builds the generators (``(params, models) -> generators``); None takes the planner's
        registered set named ``name`` (:func:`planner.default_generators`).
    """

    def __init__(self, name: str, params: VehicleParams | None = None,
                 settings: PlannerSettings | None = None, models: ScenarioModelSet | None = None,
                 generator_set: GeneratorSetFactory | None = None) -> None:
        self.name = name
        self.params = params if params is not None else VehicleParams()
        self.generators = (generator_set(self.params, models) if generator_set is not None
                           else default_generators(self.params, name, models))
        self.settings = settings if settings is not None else PlannerSettings()
        self.planner: Planner | None = None

    def reset(self, spec: ScenarioSpec, seed: int) -> None:
        """Point the planner at the episode's road and forget the previous plan.

        Parameters
        ----------
        spec
            The episode's scenario.
        seed
            The episode's seed.
        """
        if self.planner is None:
            self.planner = Planner(spec.road, self.generators, self.params, self.settings)
        else:
            self.planner.set_road(spec.road)

    def act(self, ego_state: np.ndarray, visible_objects: list[ObservedObject], t_s: float) -> PolicyStep:
        """One planner cycle.

        Parameters
        ----------
        ego_state
            The ego's Cartesian rear-axle state ``(x, y, heading, speed, steer)``.
        visible_objects
            What the ego sees now (:meth:`scenarios.World.visible_objects`).
        t_s
            Time since the start of the episode [s].
        """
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
    includes_perception_latency = True
    """The simulated driver's reaction time already covers seeing, recognising and acting, so a
    benchmark gives it the world as it is now instead of adding its perception latency again."""

    def __init__(self, params: VehicleParams | None = None, population_size: int = 24) -> None:
        self.params = params if params is not None else VehicleParams()
        self.population = draw_population(default_population_config(), population_size, seed=0)
        self.driver: SimulatedDriver | None = None

    def reset(self, spec: ScenarioSpec, seed: int) -> None:
        """A new driver from the population, with its own noise stream from the seed.

        Parameters
        ----------
        spec
            The episode's scenario.
        seed
            The episode's seed.
        """
        rng = np.random.default_rng([int(seed), 7])
        style = self.population[int(rng.integers(len(self.population)))]
        self.driver = SimulatedDriver(style, spec, rng, self.params)

    def act(self, ego_state: np.ndarray, visible_objects: list[ObservedObject], t_s: float) -> PolicyStep:
        """The driver's command.

        Parameters
        ----------
        ego_state
            The ego's Cartesian rear-axle state ``(x, y, heading, speed, steer)``.
        visible_objects
            What the ego sees now (:meth:`scenarios.World.visible_objects`).
        t_s
            Time since the start of the episode [s].
        """
        if self.driver is None:
            raise InvalidInputError("call reset(spec, seed) before act()")
        command = self.driver.act(ego_state, visible_objects, t_s)
        return PolicyStep(command=np.asarray(command, float), uses_planner=False)


@register_policy("lane-keeping", "tab:red", in_default_benchmark=True)
def _lane_keeping(params: VehicleParams | None, models: ScenarioModelSet | None) -> Policy:
    return PlannerPolicy("lane-keeping", params)


@register_policy("rule", "tab:orange", in_default_benchmark=True)
def _rule(params: VehicleParams | None, models: ScenarioModelSet | None) -> Policy:
    return PlannerPolicy("rule", params)


@register_policy("learned", "tab:blue", uses_learned_models=True, in_default_benchmark=True,
                 compared_with=("lane-keeping", "rule", "human"))
def _learned(params: VehicleParams | None, models: ScenarioModelSet | None) -> Policy:
    return PlannerPolicy("learned", params, models=models)


@register_policy("human", "tab:green", in_default_benchmark=True)
def _human(params: VehicleParams | None, models: ScenarioModelSet | None) -> Policy:
    return HumanPolicy(params)


def make_policy(name: str, params: VehicleParams | None = None,
                models: ScenarioModelSet | None = None) -> Policy:
    """The policy registered as ``name`` (see :data:`POLICIES`).

    Parameters
    ----------
    name
        A registered policy's name.
    params
        The ego vehicle; the default one when None.
    models
        Scenario models for the learned policies; the shipped ones when None.
    """
    return POLICIES.lookup(name).factory(params, models)


# Ablations and the rule's tuning grid ---------------------------------------------------------

KSIGMA_ABLATION = (0.5, 1.0, 2.0)
"""Envelope spreads (in standard deviations) of the ``learned-ksigma-K`` ablation rows."""
CLEARANCE_ABLATION_M = (1.0, 1.5, 2.0, 2.5)
"""Driver clearance assumptions (one-way road; two-way is 0.8 of it, the default population's
ratio) of the ``learned-clearance-C`` rows, each trained on a study re-run with it [m]."""

RULE_GRID: tuple[OcclusionSpeedLimitSettings, ...] = tuple(
    OcclusionSpeedLimitSettings(decel_mps2=a, reaction_time_s=tr, walking_speed_mps=w)
    for a, tr, w in itertools.product((3.0, 5.0), (0.3, 0.8), (0.0, 1.2, 2.0)))
"""Parameter points of the rule's Pareto front (policies ``rule-g00`` ...): assumed braking,
reaction time, and the walking speed credited to a hidden pedestrian (0: no credit)."""


def rule_grid_policy(index: int) -> str:
    """Policy name of point ``index`` of :data:`RULE_GRID`."""
    return f"rule-g{index:02d}"


class _PartOfLearned:
    """Only the lateral or only the speed part of the learned envelope (an ablation)."""

    hard = False

    def __init__(self, inner: ConstraintGenerator, part: str) -> None:
        self.inner = inner
        self.part = part
        self.name = inner.name
        # Without its lateral part the learned corridor is no path to follow.
        self.provides_lateral_reference = part == "lateral"

    def generate(self, context: ConstraintContext) -> Envelope | None:
        envelope = self.inner.generate(context)
        if envelope is None:
            return None
        inf = np.full(envelope.s_m.size, np.inf)
        if self.part == "lateral":
            return replace(envelope, speed_upper_mps=inf)
        return replace(envelope, lateral_lower_m=-inf, lateral_upper_m=inf)


def _learned_generator(models: ScenarioModelSet | None, k_sigma: float = 1.0,
                       chained: bool = False) -> LearnedHazardGenerator:
    settings = GeneratorSettings(k_sigma=k_sigma, row_merge_gap_m=None) if chained else GeneratorSettings(
        k_sigma=k_sigma)
    return LearnedHazardGenerator(EnvelopeGenerator(models if models is not None else default_models(),
                                                    settings))


def _chained(g: ConstraintGenerator, params: VehicleParams, models: ScenarioModelSet | None
             ) -> ConstraintGenerator | None:
    """The learned envelope with every hazard of a row on its own (the paper's rule)."""
    return _learned_generator(models, chained=True) if isinstance(g, LearnedHazardGenerator) else g


Swap = Callable[[ConstraintGenerator, VehicleParams, ScenarioModelSet | None], ConstraintGenerator | None]


def _register_planner(name: str, colour: str, factory: GeneratorSetFactory,
                      uses_models: bool = False, compared_with: tuple[str, ...] = ()) -> None:
    # The policy builds its own generators: the planner's registry of standard sets is not
    # filled from here.
    def policy(params: VehicleParams | None, models: ScenarioModelSet | None) -> Policy:
        return PlannerPolicy(name, params, models=models, generator_set=factory)

    register_policy(name, colour, uses_learned_models=uses_models, compared_with=compared_with)(policy)


def _swapping(base: str, swap: Swap) -> GeneratorSetFactory:
    """The ``base`` set with every generator passed through ``swap`` (None drops it)."""

    def factory(params: VehicleParams, models: ScenarioModelSet | None) -> list[ConstraintGenerator]:
        out = (swap(g, params, models) for g in default_generators(params, base, models))
        return [g for g in out if g is not None]

    return factory


def _only_part(part: str) -> Swap:
    def swap(g: ConstraintGenerator, params: VehicleParams, models: ScenarioModelSet | None
             ) -> ConstraintGenerator | None:
        return _PartOfLearned(g, part) if isinstance(g, LearnedHazardGenerator) else g
    return swap


def _drop_emergency(g: ConstraintGenerator, params: VehicleParams, models: ScenarioModelSet | None
                    ) -> ConstraintGenerator | None:
    return None if isinstance(g, EmergencyGenerator) else g


def _keep(g: ConstraintGenerator, params: VehicleParams, models: ScenarioModelSet | None
          ) -> ConstraintGenerator | None:
    return g


def _k_sigma(k: float) -> Swap:
    def swap(g: ConstraintGenerator, params: VehicleParams, models: ScenarioModelSet | None
             ) -> ConstraintGenerator | None:
        return _learned_generator(models, k) if isinstance(g, LearnedHazardGenerator) else g
    return swap


def _rule_point(settings: OcclusionSpeedLimitSettings) -> Swap:
    def swap(g: ConstraintGenerator, params: VehicleParams, models: ScenarioModelSet | None
             ) -> ConstraintGenerator | None:
        if isinstance(g, OcclusionSpeedLimitGenerator):
            return OcclusionSpeedLimitGenerator(params.body_front_m, settings, params.half_width_m)
        return g
    return swap


_register_planner("learned-chained", "tab:brown", _swapping("learned", _chained), True)
_register_planner("learned-lateral-only", "tab:cyan", _swapping("learned", _only_part("lateral")), True)
_register_planner("learned-speed-only", "tab:purple", _swapping("learned", _only_part("speed")), True)
for _base in ("lane-keeping", "rule", "learned"):
    _register_planner(f"{_base}-no-emergency", "0.4", _swapping(_base, _drop_emergency), _base == "learned")
for _k in KSIGMA_ABLATION:
    _register_planner(f"learned-ksigma-{_k:g}", "tab:blue", _swapping("learned", _k_sigma(_k)), True)
for _c in CLEARANCE_ABLATION_M:
    # The models are the clearance study's: the benchmark passes them in (uses_models).
    _register_planner(f"learned-clearance-{_c:g}", "tab:blue", _swapping("learned", _keep), True)
for _i, _settings in enumerate(RULE_GRID):
    _register_planner(rule_grid_policy(_i), "tab:orange", _swapping("rule", _rule_point(_settings)))

ABLATION_POLICIES: tuple[str, ...] = (
    "learned-lateral-only", "learned-speed-only", "lane-keeping-no-emergency", "rule-no-emergency",
    "learned-no-emergency", *(f"learned-ksigma-{k:g}" for k in KSIGMA_ABLATION),
    *(f"learned-clearance-{c:g}" for c in CLEARANCE_ABLATION_M))
"""The ablation rows of ``preempt bench closed-loop --ablations``, in table order."""


# The trade-off study: the baselines one would build first, and the two-way policy -------------
#
# ``lane-keeping-speed-F``  lane keeping under F times the speed limit (F in LANE_KEEPING_SPEED_SCALES);
# ``move-over-X``           lane keeping moved X m away from a parked vehicle while passing it;
# ``move-over-X-slow-V``    the same and at most V m/s near the vehicle's front (constraints.move_over);
# ``learned-oncoming``      the learned corridor moved a further 0.5 m into the free oncoming lane on
#                           two-way roads (constraints.two_way.FreeOncomingLaneGenerator);
# ``learned-phantom``       the learned policy plus, on two-way roads, the speed bound of a phantom
#                           pedestrian at the parked vehicle's front (constraints.two_way.OnTwoWayRoads);
# ``learned-two-way``       both.
# ``learned-two-way-stop``  the same with the plain stop rule on two-way roads (no walk credit);
# ``learned-two-way-stop-no-floor``  and without the learned speed floor on two-way roads.

LANE_KEEPING_SPEED_SCALES = (0.8, 0.9)
"""Fractions of the speed limit of the scaled lane-keeping points."""
MOVE_OVER_OFFSETS_M = (0.5, 1.0, 1.5)
"""``X`` of the move-over points [m]."""
MOVE_OVER_SLOW = ((1.0, 4.0),)
"""``(X [m], speed near the front [m/s])`` of the move-over-and-slow points."""
PHANTOM_PEDESTRIAN = OcclusionSpeedLimitSettings(decel_mps2=5.0, reaction_time_s=0.3, walking_speed_mps=1.7)
"""The phantom pedestrian's speed bound: the rule's stop within the visible distance (5 m/s^2 after
0.3 s, the tuned rule's point) or clearing the conflict before a pedestrian walking at 1.7 m/s
(the fastest of the benchmark's jitter) reaches the body from the parked vehicle's flank."""
STOP_BEFORE_OCCLUDER = OcclusionSpeedLimitSettings(decel_mps2=5.0, reaction_time_s=0.3, walking_speed_mps=0.0)
"""The phantom pedestrian without walk credit: the rule's stop within the visible distance (its
grid's safe end, ``rule-g06``). On a two-way road the learned corridor moves over about 0.1 m, so
the walk credit of :data:`PHANTOM_PEDESTRIAN` buys the car little room there, and under the
time-to-arrival trigger most of ``learned-two-way``'s collisions were on those roads (17 of 86
two-way episodes against 4 of 114 one-way, 200-episode trade-off study; the rule's safe points:
5 of 86)."""


class _ScaledSpeedLimit:
    """The road's speed limit times a factor (hard): the scaled lane-keeping baseline."""

    hard = True

    def __init__(self, factor: float) -> None:
        self.factor = factor
        self.name = f"speed-limit-x{factor:g}"

    def generate(self, context: ConstraintContext) -> Envelope | None:
        """The scaled limit over the horizon, None on an unlimited road.

        Parameters
        ----------
        context
            The road layout (its speed limit) and the horizon.

        Returns
        -------
        Envelope or None
            A constant speed bound.
        """
        limit = context.layout.speed_limit_mps
        if not np.isfinite(limit):
            return None
        return Envelope.constant(context.ego_s_m, context.s_end_m, -np.inf, np.inf, 0.0,
                                 self.factor * float(limit), self.name)


def move_over_policy(offset_m: float, slow_speed_mps: float | None = None) -> str:
    """Policy name of a move-over point.

    Parameters
    ----------
    offset_m
        The shift ``X`` [m].
    slow_speed_mps
        The speed near the front for move over and slow down; None for move over alone [m/s].

    Returns
    -------
    str
        ``move-over-X`` or ``move-over-X-slow-V``.
    """
    name = f"move-over-{offset_m:g}"
    return name if slow_speed_mps is None else f"{name}-slow-{slow_speed_mps:g}"


ExtraGenerators = Callable[[VehicleParams, ScenarioModelSet | None], list[ConstraintGenerator]]


def _adding(base: str, extra: ExtraGenerators, swap: Swap = _keep) -> GeneratorSetFactory:
    """The ``base`` set passed through ``swap``, with ``extra`` generators before the emergency generator.

    The emergency generator stays last: its speed bound answers a visible pedestrian whatever the
    pre-emptive generators ask.
    """
    inner = _swapping(base, swap)

    def factory(params: VehicleParams, models: ScenarioModelSet | None) -> list[ConstraintGenerator]:
        generators = inner(params, models)
        at = next((i for i, g in enumerate(generators) if isinstance(g, EmergencyGenerator)), len(generators))
        return [*generators[:at], *extra(params, models), *generators[at:]]

    return factory


def _move_over(offset_m: float, slow_speed_mps: float | None) -> ExtraGenerators:
    def extra(params: VehicleParams, models: ScenarioModelSet | None) -> list[ConstraintGenerator]:
        settings = MoveOverSettings(offset_m=offset_m, slow_speed_mps=slow_speed_mps)
        return [MoveOverGenerator(params.body_front_m, params.rear_overhang_m, params.width_m, settings)]
    return extra


def _scaled_speed(factor: float) -> ExtraGenerators:
    def extra(params: VehicleParams, models: ScenarioModelSet | None) -> list[ConstraintGenerator]:
        return [_ScaledSpeedLimit(factor)]
    return extra


def _phantom(params: VehicleParams, models: ScenarioModelSet | None) -> list[ConstraintGenerator]:
    rule = OcclusionSpeedLimitGenerator(params.body_front_m, PHANTOM_PEDESTRIAN, params.half_width_m)
    return [OnTwoWayRoads(rule, name="phantom-pedestrian")]


def _stop_before_occluder(params: VehicleParams, models: ScenarioModelSet | None
                          ) -> list[ConstraintGenerator]:
    rule = OcclusionSpeedLimitGenerator(params.body_front_m, STOP_BEFORE_OCCLUDER, params.half_width_m)
    return [OnTwoWayRoads(rule, name="stop-before-occluder")]


def _nothing(params: VehicleParams, models: ScenarioModelSet | None) -> list[ConstraintGenerator]:
    return []


def _free_oncoming_lane(g: ConstraintGenerator, params: VehicleParams, models: ScenarioModelSet | None
                        ) -> ConstraintGenerator | None:
    """The learned corridor and the own-lane allowance, both moved over where the oncoming lane is free."""
    if isinstance(g, LearnedHazardGenerator):
        return FreeOncomingLaneGenerator(g, params.body_front_m, params.rear_overhang_m, params.width_m)
    if isinstance(g, OwnLaneAllowanceGenerator):
        return FreeOncomingLaneAllowance(g, params.body_front_m, params.rear_overhang_m)
    return g


def _free_oncoming_lane_without_floor(g: ConstraintGenerator, params: VehicleParams,
                                      models: ScenarioModelSet | None) -> ConstraintGenerator | None:
    """:func:`_free_oncoming_lane`, the learned corridor's speed floor dropped on two-way roads."""
    swapped = _free_oncoming_lane(g, params, models)
    if isinstance(g, LearnedHazardGenerator) and swapped is not None:
        return WithoutSpeedFloorOnTwoWayRoads(swapped)
    return swapped


for _f in LANE_KEEPING_SPEED_SCALES:
    _register_planner(f"lane-keeping-speed-{_f:g}", "tab:pink", _adding("lane-keeping", _scaled_speed(_f)))
for _x in MOVE_OVER_OFFSETS_M:
    _register_planner(move_over_policy(_x), "tab:olive", _adding("lane-keeping", _move_over(_x, None)))
for _x, _v in MOVE_OVER_SLOW:
    _register_planner(move_over_policy(_x, _v), "tab:gray", _adding("lane-keeping", _move_over(_x, _v)))
# Not in the default benchmark; compared with the learned policy (and the rule) wherever a run has both.
_register_planner("learned-oncoming", "tab:cyan", _adding("learned", _nothing, _free_oncoming_lane), True,
                  compared_with=("learned",))
_register_planner("learned-phantom", "tab:purple", _adding("learned", _phantom), True,
                  compared_with=("learned",))
_register_planner("learned-two-way", "navy", _adding("learned", _phantom, _free_oncoming_lane), True,
                  compared_with=("learned", "rule"))
_register_planner("learned-two-way-stop", "midnightblue",
                  _adding("learned", _stop_before_occluder, _free_oncoming_lane), True,
                  compared_with=("learned", "rule"))
_register_planner("learned-two-way-stop-no-floor", "slateblue",
                  _adding("learned", _stop_before_occluder, _free_oncoming_lane_without_floor), True,
                  compared_with=("learned", "rule"))

TRADEOFF_POLICIES: tuple[str, ...] = (
    "lane-keeping", "lane-keeping-speed-0.9", move_over_policy(0.5), move_over_policy(1.5),
    *(move_over_policy(x, v) for x, v in MOVE_OVER_SLOW), "learned", "learned-oncoming", "learned-two-way",
    "learned-two-way-stop", "learned-two-way-stop-no-floor")
"""The trade-off study's policies besides the rule's points (``preempt bench tradeoff``), in table order.
A subset of the registered points (``lane-keeping-speed-0.8``, ``move-over-1`` and
``learned-phantom`` are left out), so that a run fits the machine's time: each point costs
0.6 CPU-s per episode on a quiet core."""
