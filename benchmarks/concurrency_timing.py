"""What the planner's concurrency contract costs a cycle, measured side by side.

Three planners drive the same closed loop in lockstep, their cycles interleaved (cycle k of
each before cycle k+1 of any), so the machine's load falls on all three alike:

* ``lock`` -- the shipped contract: :meth:`planner.Planner.plan` holds the planner's and the
  controller's :class:`threading.Lock` (a second thread waits);
* ``detect`` -- the alternative measured and not taken: a non-blocking acquire that raises
  :class:`preempt_base.PlannerError` at a second concurrent entry;
* ``none`` -- no guard at all (unsafe from several threads; the baseline).

The three run the same arithmetic on the same inputs, so their plans are identical and the
difference of their cycle times is the guard's cost alone.
"""

from __future__ import annotations

import threading
import time
import timeit
from dataclasses import dataclass
from types import TracebackType

import numpy as np

from planner import Planner, default_generators
from preempt_base import PlannerError, require_range
from scenarios import World, study_scenario
from vehicle import KinematicBicycle, Plant, VehicleParams

__all__ = ["VARIANTS", "ConcurrencyTiming", "format_concurrency_timing", "time_concurrency_contract"]

VARIANTS = ("lock", "detect", "none")
"""The guards compared, the shipped one first."""


class _NoGuard:
    """A context manager in place of a lock: the unguarded baseline."""

    def __enter__(self) -> None:
        return None

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 trace: TracebackType | None) -> None:
        return None


class _DetectingGuard:
    """A lock that refuses a second concurrent entry instead of waiting."""

    def __init__(self) -> None:
        self._lock = threading.Lock()

    def __enter__(self) -> None:
        if not self._lock.acquire(blocking=False):
            raise PlannerError("this planner is already planning in another thread")

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 trace: TracebackType | None) -> None:
        self._lock.release()


@dataclass(frozen=True)
class ConcurrencyTiming:
    """Cycle times of the three guards over the same interleaved closed loop."""

    scenario: str
    """The study scenario driven."""
    cycles: int
    """Cycles timed per guard (the first of each episode, which sets the solver up, excluded)."""
    median_ms: dict[str, float]
    """Median wall time of :meth:`Planner.plan` per guard [ms]."""
    p90_ms: dict[str, float]
    """90th percentile per guard [ms]."""
    paired_median_us: dict[str, float]
    """Median over cycles of (guard's cycle time - unguarded cycle time) [us]: the guard's cost."""
    identical_plans: bool
    """Whether every guard's plans were bit for bit the unguarded ones (they must be)."""
    guard_pair_ns: dict[str, float]
    """One cycle's guard alone, uncontended: entering and leaving the planner's and the
    controller's guard, best of five timings of 100 000 [ns] (the cycle times above are too
    noisy to resolve it)."""


def _guarded(planner: Planner, variant: str) -> Planner:
    guard = {"detect": _DetectingGuard, "none": _NoGuard}.get(variant)
    if guard is not None:  # one guard each: the planner's cycle enters the controller's
        planner._lock = guard()  # type: ignore[assignment]
        planner.controller._lock = guard()  # type: ignore[assignment]
    return planner


def time_concurrency_contract(scenario: str = "van-near-bi", episodes: int = 3, seconds: float = 12.0,
                              generator_set: str = "rule") -> ConcurrencyTiming:
    """Time the three guards' cycles over ``episodes`` closed loops of ``seconds`` each.

    Raises
    ------
    InvalidInputError
        ``episodes`` or ``seconds`` out of range, or an unknown scenario or generator set.
    """
    require_range("episodes", episodes, 0, 1000, unit="")
    require_range("seconds", seconds, 0.0, 600.0, unit="s")
    spec, params = study_scenario(scenario), VehicleParams.midsize_sedan()
    planners = {v: _guarded(Planner(spec.road, default_generators(params, generator_set), params), v)
                for v in VARIANTS}
    times: dict[str, list[float]] = {v: [] for v in VARIANTS}
    identical = True
    path = spec.road.reference_path
    x, y = path.to_cartesian(spec.ego_start_s_m, 0.0)
    start = np.array([x, y, path.heading(spec.ego_start_s_m), spec.ego_start_speed_mps, 0.0])
    for episode in range(int(episodes)):
        for planner in planners.values():
            planner.reset()
        world, plant = World(spec, seed=episode), Plant(KinematicBicycle(params), start.copy())
        for cycle in range(round(seconds / 0.1)):
            objects = tuple(world.visible_objects(plant.state))
            plans = {}
            # The order rotates so that no guard always runs right after the plant's step.
            for variant in VARIANTS[cycle % 3:] + VARIANTS[:cycle % 3]:
                t0 = time.perf_counter()
                plans[variant] = planners[variant].plan(plant.state, objects)
                elapsed = time.perf_counter() - t0
                if cycle > 0:
                    times[variant].append(elapsed)
            identical &= all(np.array_equal(plans[v].plan.inputs, plans["none"].plan.inputs)
                             for v in VARIANTS)
            world.step(plant.state, 0.1)
            plant.step(plans["lock"].first_input)
    arrays = {v: np.array(times[v]) for v in VARIANTS}
    pair_ns = {}
    for variant, planner in planners.items():
        outer, inner = planner._lock, planner.controller._lock

        def enter_both(outer: object = outer, inner: object = inner) -> None:
            with outer, inner:  # type: ignore[attr-defined]
                pass

        pair_ns[variant] = min(timeit.repeat(enter_both, number=100_000, repeat=5)) / 100_000 * 1e9
    return ConcurrencyTiming(
        scenario=scenario, cycles=len(times["none"]),
        median_ms={v: float(np.median(a)) * 1e3 for v, a in arrays.items()},
        p90_ms={v: float(np.percentile(a, 90)) * 1e3 for v, a in arrays.items()},
        paired_median_us={v: float(np.median(a - arrays["none"])) * 1e6 for v, a in arrays.items()},
        identical_plans=bool(identical), guard_pair_ns=pair_ns)


def format_concurrency_timing(result: ConcurrencyTiming) -> str:
    """The timing as a table."""
    lines = [f"planner cycle by concurrency guard ({result.scenario}, {result.cycles} cycles each, "
             "interleaved)",
             f"{'guard':<8}{'median [ms]':>13}{'p90 [ms]':>10}{'cost vs none [us]':>19}"
             f"{'guard alone [ns]':>18}"]
    for v in VARIANTS:
        lines.append(f"{v:<8}{result.median_ms[v]:>13.3f}{result.p90_ms[v]:>10.3f}"
                     f"{result.paired_median_us[v]:>19.2f}{result.guard_pair_ns[v]:>18.0f}")
    lines.append(f"plans identical across guards: {'yes' if result.identical_plans else 'NO'}")
    return "\n".join(lines)
