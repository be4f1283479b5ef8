"""Drive one CommonRoad scene with commonroad-reactive-planner; run by the peers' own Python.

This file is shipped with preemptive-planner as package data and run as a script by the
interpreter of the peers' environment (``preempt peers install``), never imported by the
project: the reactive planner needs commonroad-clcs, which pins ``osqp~=0.6``, and cannot live
beside the project. It speaks through files only::

    python reactive_planner_run.py SCENE.xml OUT_DIR --planning-problem ID [--ignore-obstacle ID ...]

and writes ``OUT_DIR/solution.xml`` (the driven trajectory as a CommonRoad solution file, KS
model, BMW 320i, positions at the centre of gravity) and ``OUT_DIR/result.json``::

    {"format": "preempt-peer-run/1", "status": "goal" | "no-trajectory" | "time-limit",
     "message": str, "planner_version": str, "dt_s": float, "initial_time_step": int,
     "steps": int, "cycles": [{"time_step": int, "cpu_s": float, "wall_s": float}, ...]}

The closed loop follows the planner's own example loop: a new plan every
``replanning_frequency`` steps, the ego moved along the last plan in between, until the
planning problem's goal holds, the planner finds no trajectory, or the goal's last time step
has passed. ``cpu_s`` (``time.process_time``) and ``wall_s`` (``time.perf_counter``) time one
call of ``ReactivePlanner.plan`` each. Multiprocessing is switched off so the CPU time is the
whole cost of a cycle and the planner uses one core, as the project's planner does.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from importlib import metadata


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", help="CommonRoad scenario XML")
    parser.add_argument("out", help="folder for solution.xml and result.json (exists)")
    parser.add_argument("--planning-problem", type=int, required=True, help="planning problem id")
    parser.add_argument("--ignore-obstacle", type=int, action="append", default=[],
                        help="obstacle id left out of the scene (a recorded ego trajectory)")
    parser.add_argument("--horizon-s", type=float, default=6.0,
                        help="planning horizon [s] (the planner's default: 60 steps of 0.1 s)")
    parser.add_argument("--extend-m", type=float, default=150.0,
                        help="the reference path is continued this far past both ends [m]")
    return parser.parse_args(argv)


def _extended(path, length_m: float):
    """The polyline continued straight by ``length_m`` past both ends.

    The route ends at the goal, but the planner samples a whole horizon ahead; past the end of
    its curvilinear frame a sample cannot be converted and ``plan`` raises.
    """
    import numpy as np

    path = np.asarray(path, dtype=float)
    ahead = path[-1] - path[-2]
    behind = path[0] - path[1]
    steps = np.linspace(0.0, 1.0, 21)[1:, None]
    tail = path[-1] + steps * length_m * ahead / np.linalg.norm(ahead)
    head = (path[0] + steps * length_m * behind / np.linalg.norm(behind))[::-1]
    return np.vstack([head, path, tail])


def _write_json(path: str, payload: dict) -> None:
    # Written aside and renamed, so the reader never sees half a file.
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as handle:
        json.dump(payload, handle, allow_nan=False)
    os.replace(tmp, path)


def _configured(scenario, problem, horizon_s: float):
    from commonroad_rp.utility.config import ReactivePlannerConfiguration

    config = ReactivePlannerConfiguration()
    config.planning.dt = float(scenario.dt)
    config.planning.time_steps_computation = max(1, round(horizon_s / scenario.dt))
    config.planning.planning_horizon = config.planning.dt * config.planning.time_steps_computation
    # Its time sampling starts at t_min and must span two steps (0.25 s files: 0.5 s, not 0.4 s).
    config.sampling.t_min = max(float(config.sampling.t_min), 2.0 * float(scenario.dt))
    config.debug.multiproc = False
    config.debug.show_plots = config.debug.save_plots = False
    config.debug.logging_level = "ERROR"
    config.update(scenario=scenario, planning_problem=problem)
    return config


def _drive(planner, problem, dt: float, cycles: list) -> tuple[str, str]:
    """The closed loop (module docstring); returns (status, message)."""
    goal_steps = [int(s.time_step.end) for s in problem.goal.state_list if hasattr(s, "time_step")]
    first = int(problem.initial_state.time_step)
    last_step = max(goal_steps) if goal_steps else first + round(30.0 / dt)
    frequency = int(planner.config.planning.replanning_frequency)
    planner.record_state_and_input(planner.x_0)
    optimal = None
    offset = 0
    while not planner.goal_reached():
        if planner.x_0.time_step >= last_step:
            return "time-limit", f"the goal's last time step {last_step} passed"
        offset = 0 if optimal is None else offset + 1
        if offset == frequency or optimal is None:
            planner.set_desired_velocity(current_speed=planner.x_0.velocity)
            cpu, wall = time.process_time(), time.perf_counter()
            optimal = planner.plan()
            cycles.append({"time_step": int(planner.x_0.time_step), "cpu_s": time.process_time() - cpu,
                           "wall_s": time.perf_counter() - wall})
            if not optimal:
                return "no-trajectory", f"no trajectory found at time step {planner.x_0.time_step}"
            offset = 0
        # Move one step along the plan: its states and curvilinear states after this one.
        trajectory, lon, lat = optimal
        state = trajectory.state_list[1 + offset]
        planner.record_state_and_input(state)
        planner.reset(initial_state_cart=state, initial_state_curv=(lon[1 + offset], lat[1 + offset]),
                      collision_checker=planner.collision_checker,
                      coordinate_system=planner.coordinate_system)
    return "goal", ""


def _write_solution(planner, scenario, problem_id: int, folder: str) -> int:
    """The recorded states as a KS solution file; returns (first time step, number of states)."""
    from commonroad.common.solution import (
        CommonRoadSolutionWriter,
        CostFunction,
        PlanningProblemSolution,
        Solution,
        VehicleModel,
        VehicleType,
    )
    from commonroad.scenario.state import KSState
    from commonroad.scenario.trajectory import Trajectory
    from commonroad_rp.state import ReactivePlannerState

    # CommonRoad's KS position is the centre of gravity, the planner's the rear axle.
    rear = float(planner.vehicle_params.wb_rear_axle)
    states = []
    for s in planner.record_state_list:
        centre = ReactivePlannerState.shift_state_to_center(s, rear)
        states.append(KSState(time_step=int(s.time_step), position=centre.position,
                              steering_angle=float(s.steering_angle), velocity=float(s.velocity),
                              orientation=float(s.orientation)))
    solution = Solution(scenario.scenario_id, [PlanningProblemSolution(
        planning_problem_id=problem_id, vehicle_model=VehicleModel.KS,
        vehicle_type=VehicleType(int(planner.vehicle_params.id_type_vehicle)), cost_function=CostFunction.SM1,
        trajectory=Trajectory(int(states[0].time_step), states))])
    CommonRoadSolutionWriter(solution).write_to_file(output_path=folder, filename="solution.xml",
                                                     overwrite=True)
    return len(states)


def _reason(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0][:200]}" if text else type(error).__name__


def main(argv: list[str]) -> int:
    """Drive the scene and write the solution and the result (module docstring)."""
    args = _parse(argv)
    import logging

    logging.disable(logging.WARNING)  # the planner logs every cycle at INFO
    from commonroad.common.file_reader import CommonRoadFileReader
    from commonroad_rp.reactive_planner import ReactivePlanner
    from commonroad_rp.utility.utils_coordinate_system import (
        create_coordinate_system,
        create_initial_ref_path,
    )

    scenario, problems = CommonRoadFileReader(args.scene).open()
    for oid in args.ignore_obstacle:
        obstacle = scenario.obstacle_by_id(oid)
        if obstacle is not None:
            scenario.remove_obstacle(obstacle)
    problem = problems.planning_problem_dict[args.planning_problem]
    config = _configured(scenario, problem, args.horizon_s)
    # The planner's own route and curvilinear frame (its default smoothing of the reference path).
    reference = _extended(create_initial_ref_path(scenario.lanelet_network, problem), args.extend_m)
    planner = ReactivePlanner(config)
    planner.set_reference_path(coordinate_system=create_coordinate_system(reference))
    cycles: list[dict[str, float]] = []
    try:
        status, message = _drive(planner, problem, float(scenario.dt), cycles)
    except Exception as error:  # the planner raises bare exceptions; the states so far are still a result
        status = "error"
        message = f"the planner raised at time step {planner.x_0.time_step}: {_reason(error)}"
    steps = _write_solution(planner, scenario, args.planning_problem, args.out)
    _write_json(os.path.join(args.out, "result.json"), {
        "format": "preempt-peer-run/1", "status": status, "message": message,
        "planner_version": metadata.version("commonroad-reactive-planner"), "dt_s": float(scenario.dt),
        "initial_time_step": int(planner.record_state_list[0].time_step), "steps": steps, "cycles": cycles})
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
