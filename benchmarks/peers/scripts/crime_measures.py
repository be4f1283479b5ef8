"""CriMe's criticality measures of an ego trajectory in a CommonRoad scene; run by the peers' Python.

Shipped with preemptive-planner as package data and run as a script by the interpreter of the
peers' environment (``preempt peers install``), never imported by the project: commonroad-crime
needs commonroad-clcs, which pins ``osqp~=0.6``. Files only::

    python crime_measures.py SCENE.xml SOLUTION.xml OUT.json [--ignore-obstacle ID ...]

The solution's trajectory (KS states at the centre of gravity) becomes a dynamic obstacle of
the vehicle type's size, added to the scene as CriMe's ego; every other obstacle is judged
against it. Written to ``OUT.json``::

    {"format": "preempt-crime/1", "crime_version": str, "steps": int,
     "min_ttc_s": float | null, "min_thw_s": float | null,
     "max_required_deceleration_mps2": float | null, "dce_m": float | null, "ttce_s": float | null,
     "errors": {measure: reason}}

* ``min_ttc_s``: smallest TTC (constant acceleration, along the lanelet) over the trajectory's
  time steps and the other obstacles, each (step, obstacle) pair computed on its own;
* ``min_thw_s``: smallest time headway;
* ``max_required_deceleration_mps2``: the largest braking CriMe's ``ALongReq`` says the ego needs
  at any step to avoid a collision (a positive number; 0 when no braking is needed);
* ``dce_m`` / ``ttce_s``: CriMe's distance of closest encounter over the whole trajectory (from its
  first step) and when it happens, for the nearest obstacle.

``null`` means CriMe gave no finite value (no obstacle ahead in the ego's lanelet, say). A pair
for which CriMe raises (an obstacle outside the ego's curvilinear frame) is left out and counted
in ``errors`` with the first reason; a measure that could not be set up at all is ``null``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from importlib import metadata


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", help="CommonRoad scenario XML")
    parser.add_argument("solution", help="CommonRoad solution XML of the ego")
    parser.add_argument("out", help="result JSON to write")
    parser.add_argument("--ignore-obstacle", type=int, action="append", default=[],
                        help="obstacle id left out of the scene (a recorded ego trajectory)")
    return parser.parse_args(argv)


def _finite(values: list[float], pick) -> float | None:
    finite = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return pick(finite) if finite else None


def _ego(scenario, solution):
    """The solution's trajectory as a dynamic obstacle with accelerations (CriMe reads them)."""
    import numpy as np
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import CustomState, InitialState
    from commonroad.scenario.trajectory import Trajectory
    from commonroad_dc.feasibility.vehicle_dynamics import VehicleParameterMapping

    pps = solution.planning_problem_solutions[0]
    params = VehicleParameterMapping.from_vehicle_type(pps.vehicle_type)
    states = pps.trajectory.state_list
    dt = float(scenario.dt)
    speed = np.array([s.velocity for s in states], dtype=float)
    heading = np.unwrap(np.array([s.orientation for s in states], dtype=float))
    accel = np.gradient(speed, dt) if len(states) > 1 else np.zeros(1)
    yaw_rate = np.gradient(heading, dt) if len(states) > 1 else np.zeros(1)
    custom = [CustomState(time_step=int(s.time_step), position=np.asarray(s.position, float),
                          orientation=float(heading[k]), velocity=float(speed[k]),
                          acceleration=float(accel[k]), velocity_y=0.0, acceleration_y=0.0,
                          yaw_rate=float(yaw_rate[k]))
              for k, s in enumerate(states)]
    shape = Rectangle(length=float(params.l), width=float(params.w))
    first = custom[0]
    initial = InitialState(time_step=first.time_step, position=first.position, orientation=first.orientation,
                           velocity=first.velocity, acceleration=first.acceleration, yaw_rate=first.yaw_rate,
                           slip_angle=0.0)
    prediction = None
    if len(custom) > 1:
        prediction = TrajectoryPrediction(Trajectory(first.time_step + 1, custom[1:]), shape)
    ego = DynamicObstacle(scenario.generate_object_id(), ObstacleType.CAR, shape, initial, prediction)
    return ego, custom


def _reason(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0]}" if text else type(error).__name__


def main(argv: list[str]) -> int:
    """Compute the measures and write them (module docstring)."""
    args = _parse(argv)
    import logging

    logging.disable(logging.WARNING)  # CriMe logs every measure and step at INFO
    from commonroad.common.file_reader import CommonRoadFileReader
    from commonroad.common.solution import CommonRoadSolutionReader
    from commonroad_crime.data_structure.configuration import CriMeConfiguration
    from commonroad_crime.measure import DCE, THW, TTC, ALongReq

    scenario, _problems = CommonRoadFileReader(args.scene).open()
    for oid in args.ignore_obstacle:
        obstacle = scenario.obstacle_by_id(oid)
        if obstacle is not None:
            scenario.remove_obstacle(obstacle)
    ego, states = _ego(scenario, CommonRoadSolutionReader.open(args.solution))
    scenario.add_objects(ego)
    # CriMe builds the ego's curvilinear frame from the lanelet its centre is assigned to.
    scenario.assign_obstacles_to_lanelets(obstacle_ids={ego.obstacle_id}, use_center_only=True)
    config = CriMeConfiguration()
    config.update(ego_id=ego.obstacle_id, sce=scenario)
    steps = [s.time_step for s in states]
    errors: dict[str, str] = {}

    def per_pair(measure) -> list[float]:
        # One (step, obstacle) pair at a time: CriMe raises for an obstacle outside the ego's
        # curvilinear frame, and over all obstacles at once that would lose the whole step.
        values: list[float] = []
        failed, pairs, first = 0, 0, ""
        try:
            evaluator = measure(config)
        except Exception as error:  # CriMe raises bare exceptions; one measure must not stop the rest
            errors[measure.measure_name.value] = _reason(error)
            return values
        for step in steps:
            for other in scenario.obstacles:
                if other.obstacle_id == ego.obstacle_id or other.state_at_time(step) is None:
                    continue
                pairs += 1
                try:
                    values.append(evaluator.compute_criticality(step, other.obstacle_id, verbose=False))
                except Exception as error:  # as above: the pair is left out and counted
                    failed += 1
                    first = first or _reason(error)
        if failed:
            errors[measure.measure_name.value] = (f"{failed} of {pairs} (step, obstacle) pairs raised, "
                                                  f"e.g. {first}")
        return values

    ttc = per_pair(TTC)
    thw = per_pair(THW)
    a_req = per_pair(ALongReq)
    dce = ttce = None
    try:
        evaluator = DCE(config)
        dce = evaluator.compute_criticality(steps[0], verbose=False)
        dce = float(dce) if dce is not None and math.isfinite(float(dce)) else None
        ttce_steps = getattr(evaluator, "time_dce", math.inf)
        ttce = (float(ttce_steps) - steps[0]) * float(scenario.dt) if math.isfinite(ttce_steps) else None
    except Exception as error:  # as above
        errors["DCE"] = _reason(error)
    weakest = _finite(a_req, min)
    payload = {
        "format": "preempt-crime/1", "crime_version": metadata.version("commonroad-crime"),
        "steps": len(steps),
        "min_ttc_s": _finite(ttc, min), "min_thw_s": _finite(thw, min),
        "max_required_deceleration_mps2": None if weakest is None else max(0.0, -weakest),
        "dce_m": dce, "ttce_s": ttce, "errors": errors}
    tmp = f"{args.out}.tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as handle:
        json.dump(payload, handle, allow_nan=False)
    os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
