"""Cycles of one planner called from several threads, against the same cycles from one thread.

Run as ``python -X faulthandler -m tests.planner.hammer MODE THREADS``, in a process of its own
so that memory corruption (which a missing lock gives: ``double free or corruption``) kills
this process and fails the test that started it, not the test run. ``MODE`` is ``shared`` (one
planner, all threads) or ``separate`` (one planner per thread). Prints one JSON line: the number
of cycles compared and the cycles whose plans differ from the single-thread replay.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import threading

import numpy as np

from planner import Planner, PlannerResult, PlannerSettings, default_generators
from scenarios import World, study_scenario
from vehicle import KinematicBicycle, Plant, VehicleParams

SPEC = study_scenario("van-near-bi")
PARAMS = VehicleParams.midsize_sedan()
CYCLES = 80
# A short horizon without C code generation: built in seconds, the same solver and workspace.
SETTINGS = PlannerSettings(mpc=dataclasses.replace(PlannerSettings().mpc, horizon_steps=20, jit=False))


def _planner() -> Planner:
    return Planner(SPEC.road, default_generators(PARAMS, "rule"), PARAMS, SETTINGS)


def _inputs() -> list[tuple[np.ndarray, tuple]]:
    """A closed loop's ego states and perceived objects, driven once from one thread."""
    planner, world, path = _planner(), World(SPEC, seed=3), SPEC.road.reference_path
    x, y = path.to_cartesian(SPEC.ego_start_s_m, 0.0)
    plant = Plant(KinematicBicycle(PARAMS), np.array([x, y, path.heading(SPEC.ego_start_s_m), 10.0, 0.0]))
    calls = []
    for _ in range(CYCLES):
        state, objects = plant.state.copy(), tuple(world.visible_objects(plant.state))
        calls.append((state, objects))
        result = planner.plan(state, objects)
        world.step(plant.state, 0.1)
        plant.step(result.first_input)
    return calls


def _same(a: PlannerResult, b: PlannerResult) -> bool:
    return (str(a.plan.status) == str(b.plan.status) and np.array_equal(a.plan.states, b.plan.states)
            and np.array_equal(a.plan.inputs, b.plan.inputs))


def _run_threads(work: list, n_threads: int) -> None:
    barrier = threading.Barrier(n_threads)
    errors: list[BaseException] = []

    def worker(index: int) -> None:
        barrier.wait()  # all threads start together: the cycles overlap from the first
        try:
            work[index]()
        except BaseException as error:  # reported below, not lost with the thread
            errors.append(error)

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(n_threads)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if errors:
        raise errors[0]


def shared(calls: list, n_threads: int) -> tuple[int, list[int]]:
    """One planner hammered by ``n_threads``; compared with a replay in the order the cycles ran."""
    planner = _planner()
    results: dict[int, tuple[int, PlannerResult]] = {}

    def take(thread: int) -> None:
        for index in range(thread, len(calls), n_threads):
            result = planner.plan(*calls[index])
            results[result.cycle] = (index, result)

    _run_threads([lambda t=t: take(t) for t in range(n_threads)], n_threads)
    replay = _planner()
    differ = [cycle for cycle in sorted(results)
              if not _same(replay.plan(*calls[results[cycle][0]]), results[cycle][1])]
    return len(results), differ


def separate(calls: list, n_threads: int) -> tuple[int, list[int]]:
    """One planner per thread, each driving the whole sequence; compared with one thread's."""
    single = _planner()
    reference = [single.plan(*c) for c in calls]
    outcomes: list[list[PlannerResult]] = [[] for _ in range(n_threads)]

    def drive(thread: int) -> None:
        planner = _planner()
        outcomes[thread] = [planner.plan(*c) for c in calls]

    _run_threads([lambda t=t: drive(t) for t in range(n_threads)], n_threads)
    differ = [k for run in outcomes for k, (a, b) in enumerate(zip(run, reference, strict=True))
              if not _same(a, b)]
    return sum(len(run) for run in outcomes), differ


if __name__ == "__main__":
    mode, n = sys.argv[1], int(sys.argv[2])
    compared, differ = {"shared": shared, "separate": separate}[mode](_inputs(), n)
    print(json.dumps({"compared": compared, "differ": differ}))
