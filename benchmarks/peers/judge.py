"""A peer's solution file as an episode, so the project's CommonRoad checks judge it as they judge a policy.

:func:`benchmarks.commonroad_check.check_episode` judges an :class:`~benchmarks.episode_log.EpisodeLog`:
:func:`episode_from_solution` reads a CommonRoad solution file (KS states, positions at the
centre of gravity) with commonroad-io and turns it into one on the file's own grid, with the
ego at the rear axle (``lr`` behind the centre of gravity) as the project's logs keep it. The
checker then writes the solution file back from it, so both planners are judged on a file
written by the same writer, with the same body, by the same checks.
"""

from __future__ import annotations

import math
import os

import numpy as np

from benchmarks.episode_log import EpisodeLog
from preempt_base import InvalidInputError
from scenarios.commonroad_io import read_commonroad_file
from scenarios.scripted import ScriptedScenarioSpec
from vehicle import VehicleParams

__all__ = ["episode_from_solution"]


def episode_from_solution(solution_path: str | os.PathLike, spec: ScriptedScenarioSpec, policy: str,
                          params: VehicleParams, outcome: str = "") -> EpisodeLog:
    """The trajectory of a CommonRoad solution file as an episode of ``spec``.

    Parameters
    ----------
    solution_path
        A CommonRoad solution file for ``spec``'s file and planning problem.
    spec
        The scenario, as :func:`scenarios.load_scenario` read it from the CommonRoad file.
    policy
        Name the episode carries (the peer's).
    params
        The ego; its ``lr_m`` moves the centre of gravity to the rear axle.
    outcome
        The episode's outcome as the peer reported it.

    Returns
    -------
    EpisodeLog
        Times from 0 at the planning problem's initial time step, rear-axle states
        (x, y, heading, speed, steer); what only the project's world knows (road frame, envelope,
        perception) is NaN or empty, and the project's own collision verdict is None.

    Raises
    ------
    InvalidInputError
        The file has no solution for ``spec``'s planning problem, or its trajectory skips a step.
    """
    from commonroad.common.solution import CommonRoadSolutionReader

    wanted = spec.planning_problem_id
    if wanted is None or not spec.source_path:
        raise InvalidInputError("episode_from_solution needs a scenario read from a CommonRoad file")
    solution = CommonRoadSolutionReader.open(str(solution_path))
    matching = [p for p in solution.planning_problem_solutions if int(p.planning_problem_id) == int(wanted)]
    if not matching:
        raise InvalidInputError(f"{solution_path}: no solution for planning problem "
                                f"{spec.planning_problem_id}")
    states = matching[0].trajectory.state_list
    steps = np.array([int(s.time_step) for s in states])
    if steps.size == 0 or np.any(np.diff(steps) != 1):
        raise InvalidInputError(f"{solution_path}: the trajectory's time steps are not consecutive")
    scenario, problems = read_commonroad_file(spec.source_path)
    t0 = int(problems.planning_problem_dict[wanted].initial_state.time_step)
    heading = np.unwrap(np.array([float(s.orientation) for s in states]))
    centre = np.array([np.asarray(s.position, float) for s in states])
    rear = centre - params.lr_m * np.column_stack([np.cos(heading), np.sin(heading)])
    ego = np.column_stack([rear, heading, [float(s.velocity) for s in states],
                           [float(s.steering_angle) for s in states]])
    n = len(states)
    nan = np.full(n, math.nan)
    return EpisodeLog(
        scenario=spec.name, policy=policy, seed=0, times_s=(steps - t0) * float(scenario.dt), ego_states=ego,
        ego_frenet=np.full((n, 3), math.nan), applied_inputs=np.full((n, 2), math.nan),
        envelope_bounds=np.full((n, 3), math.nan), cycle_times_s=nan, fallback_flags=np.zeros(n, bool),
        objects={}, outcome=outcome, collision=None, pedestrian_emerged=False, ego_length_m=params.length_m,
        ego_width_m=params.width_m, ego_rear_overhang_m=params.rear_overhang_m,
        wheelbase_m=params.wheelbase_m, hazard_s_m=np.array([h.s_m for h in spec.hazards]),
        hazard_d_m=np.array([h.d_m for h in spec.hazards]))
