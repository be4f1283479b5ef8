"""The real reactive planner and CriMe in the peers' environment, against closed forms.

Skipped, with the install hint, when the peers' environment is not installed
(``preempt peers install``). The scenes are built here with commonroad-io: a straight lane
with a car parked in it, where CriMe's time to collision, required deceleration and distance
of closest encounter of an ego at constant speed have closed forms; and the same lane with the
car beside it, which the reactive planner drives to the goal without touching it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("commonroad.geometry.shape",
                    reason="needs commonroad-io 2024.x, the range the 'commonroad' extra pins")
pytest.importorskip("commonroad_dc", reason="CommonRoad checks need commonroad-drivability-checker")

from benchmarks.peers import install_hint, peer_environment, run_crime, run_peer
from tests.scenarios import commonroad_files as cr

ENVIRONMENT = peer_environment()
pytestmark = [pytest.mark.peers,
              pytest.mark.skipif(not ENVIRONMENT.installed, reason=install_hint(ENVIRONMENT.venv))]

# CommonRoad's BMW 320i (vehicle type 2), the vehicle of the solution files.
LENGTH_M = 4.508


# The test road heads this way, not along +x: CriMe's ALongReq takes a lanelet orientation of
# exactly 0 rad for "outside the projection domain" and then needs no braking.
HEADING = 0.3


def _along(s: float) -> np.ndarray:
    return s * np.array([math.cos(HEADING), math.sin(HEADING)])


def _solution(path: Path, x0: float, speed: float, steps: int) -> Path:
    """A solution file: KS states at constant speed along the road from the centre of gravity at s = x0."""
    from commonroad.common.solution import (
        CommonRoadSolutionWriter,
        CostFunction,
        PlanningProblemSolution,
        Solution,
        VehicleModel,
        VehicleType,
    )
    from commonroad.scenario.scenario import ScenarioID
    from commonroad.scenario.state import KSState
    from commonroad.scenario.trajectory import Trajectory

    states = [KSState(time_step=k, position=_along(x0 + speed * 0.1 * k), steering_angle=0.0,
                      velocity=speed, orientation=HEADING) for k in range(steps + 1)]
    solution = Solution(ScenarioID(country_id="ZAM", map_name="Test", map_id=1), [PlanningProblemSolution(
        planning_problem_id=900, vehicle_model=VehicleModel.KS, vehicle_type=VehicleType(2),
        cost_function=CostFunction.SM1, trajectory=Trajectory(0, states))])
    CommonRoadSolutionWriter(solution).write_to_file(output_path=str(path.parent), filename=path.name,
                                                     overwrite=True)
    return path


@pytest.mark.parametrize("speed,car_x", [(10.0, 60.0), (8.0, 50.0)])
def test_crime_measures_match_the_closed_forms_behind_a_parked_car(tmp_path, speed, car_x):
    car_length, x0, steps = 4.0, 20.0, 10
    centre = cr.straight() @ np.array([[math.cos(HEADING), math.sin(HEADING)],
                                       [-math.sin(HEADING), math.cos(HEADING)]])
    scene = cr.write(tmp_path / "scene.xml", [cr.lane(centre, 1)],
                     [cr.parked(5, *_along(car_x), length=car_length, width=1.8, heading=HEADING)],
                     cr.initial(*_along(x0), heading=HEADING, speed=speed), goal_steps=(0, steps))
    measures = run_crime(scene, _solution(tmp_path / "ego.xml", x0, speed, steps), ENVIRONMENT.python)
    assert measures.error == "", measures

    def gap(k: int) -> float:  # bumper to bumper at step k, constant speed towards a standing car
        return (car_x - car_length / 2) - (x0 + speed * 0.1 * k + LENGTH_M / 2)

    # TTC and the required braking (v^2 / 2 gap) are worst at the last step. CriMe measures the
    # gap along its own curvilinear frame (the lanelet's centre line, smoothed and resampled),
    # which here differs from the straight bumper-to-bumper gap by up to about 1 m: hence 2 %
    # and 10 %. The DCE is a polygon distance and exact; its loop runs over the prediction's
    # states, which start at step 1, and so stops one step short of the last.
    assert measures.min_ttc_s == pytest.approx(gap(steps) / speed, rel=0.02), measures
    assert measures.max_required_deceleration_mps2 == pytest.approx(speed**2 / (2 * gap(steps)), rel=0.1)
    assert measures.dce_m == pytest.approx(gap(steps - 1), abs=0.01), measures
    assert measures.ttce_s == pytest.approx(0.1 * (steps - 1))


def test_the_reactive_planner_drives_past_a_parked_car_to_the_goal(tmp_path):
    from commonroad.geometry.shape import Rectangle

    from benchmarks.commonroad_check import check_episode
    from benchmarks.peers.judge import episode_from_solution
    from scenarios import load_scenario
    from vehicle import VehicleParams

    goal = Rectangle(length=20.0, width=3.5, center=np.array([110.0, 0.0]))
    scene = cr.write(tmp_path / "scene.xml", [cr.lane(cr.straight(), 1)],
                     [cr.parked(5, 60.0, -3.2, length=4.5, width=1.8)], cr.initial(20.0, 0.0, speed=10.0),
                     goal_steps=(0, 150), goal_shape=goal)
    spec = load_scenario(scene)
    run = run_peer("reactive-planner", scene, spec.planning_problem_id, tmp_path / "peer.xml",
                   ENVIRONMENT.python)
    assert run.error == "" and run.status == "goal", run
    assert run.cycle_cpu_s and all(c > 0 for c in run.cycle_cpu_s)
    vehicle = VehicleParams.preset("bmw-320i")
    log = episode_from_solution(run.solution_path, spec, "reactive-planner", vehicle, run.status)
    verdict = check_episode(log, spec, vehicle, solution_path=tmp_path / "judged.xml")
    assert verdict.collision is False and verdict.road_compliant is True and verdict.goal_reached is True
    assert math.isfinite(verdict.min_distance_m[5]) and verdict.min_distance_m[5] > 0
