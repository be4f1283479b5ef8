"""CommonRoad's verdicts agree with the project's; solution files CommonRoad reads back."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("commonroad", reason="CommonRoad checks need the 'commonroad' extra (commonroad-io)")
pytest.importorskip("commonroad.geometry.shape",
                    reason="needs commonroad-io 2024.x, the range the 'commonroad' extra pins "
                           "(2026.1 has no commonroad.geometry.shape)")
pytest.importorskip("commonroad_dc", reason="CommonRoad checks need commonroad-drivability-checker")
pytest.importorskip("vehiclemodels", reason="CommonRoad checks need commonroad-vehicle-models")

from commonroad.common.solution import CommonRoadSolutionReader, VehicleModel, VehicleType

from benchmarks.closed_loop import ClosedLoopSettings, PolicyStep, run_episode
from benchmarks.commonroad_check import check_episode, write_solution
from benchmarks.policies import make_policy
from scenarios import load_scenario
from tests.scenarios import commonroad_files as cr
from vehicle import VehicleParams

VEHICLE = VehicleParams.bmw_320i()


class Blind:
    """Holds speed and steering whatever it sees: drives into whatever stands on the lane."""

    name = "blind"

    def reset(self, spec, seed):
        pass

    def act(self, ego_state, visible_objects, t_s):
        return PolicyStep(command=np.zeros(2), uses_planner=False)


def _episode(tmp_path, name, obstacles, policy="lane-keeping", goal=(0, 40), centre=None, start=None):
    centre = cr.straight() if centre is None else centre
    start = cr.initial(20.0, 0.0) if start is None else start
    path = cr.write(tmp_path / f"{name}.xml", [cr.lane(centre, 1)], obstacles, start, goal_steps=goal)
    spec = load_scenario(path)
    driver = Blind() if policy == "blind" else make_policy(policy, VEHICLE)
    log = run_episode(spec, driver, 0, ClosedLoopSettings(vehicle=VEHICLE))
    return spec, log


def _walker(obstacle_id, x, y0, steps=41, speed=1.5):
    """A pedestrian on a trajectory, walking across the lane (+y) from ``(x, y0)``."""
    from commonroad.geometry.shape import Circle
    from commonroad.scenario.obstacle import ObstacleType

    xy = np.column_stack([np.full(steps, x), y0 + speed * 0.1 * np.arange(steps)])
    return cr.trajectory_obstacle(obstacle_id, ObstacleType.PEDESTRIAN, Circle(0.3), xy, 0.5 * math.pi, speed)


@pytest.mark.parametrize("case,policy,obstacle,collides,kind", [
    # A van across the lane centre, driven into at 10 m/s.
    ("blocking-van", "blind", cr.parked(5, 45.0, 0.0), True, "hazard"),
    # The same van: the planner passes it (its static-obstacle corridor) or stops.
    ("blocking-van-planner", "lane-keeping", cr.parked(5, 45.0, 0.0), False, None),
    # A van well off the road on the curb: nothing to touch.
    ("curb-van", "blind", cr.parked(5, 45.0, -4.5), False, None),
    ("curb-van-planner", "lane-keeping", cr.parked(5, 45.0, -4.5), False, None),
    # A pedestrian on a trajectory who steps into the lane in front of the ego.
    ("walker", "blind", _walker(5, 48.0, -3.0), True, "pedestrian"),
    ("walker-planner", "lane-keeping", _walker(5, 48.0, -3.0), False, None),
    # An occupancy set that covers the lane from step 5 on.
    ("set", "blind", cr.occupancy_pedestrian(5, 55.0, -2.2, steps=40, rise=0.4), True, "pedestrian"),
])
def test_project_and_commonroad_collision_verdicts_agree(tmp_path, case, policy, obstacle, collides, kind):
    spec, log = _episode(tmp_path, case, [obstacle], policy)
    verdict = check_episode(log, spec)
    assert log.collision == kind
    assert verdict.collision is collides
    assert verdict.agree and verdict.road_agree
    assert verdict.collided_obstacle_ids == ((5,) if collides else ())
    assert (verdict.min_distance_m[5] == 0.0) is collides
    assert math.isnan(verdict.first_collision_time_s) is not collides
    if collides:  # CommonRoad's grid is the control period: the same step as the project's contact
        assert verdict.first_collision_time_s == pytest.approx(log.times_s[-1], abs=0.1 + 1e-9)
    # The solution checker on the file read back: CommonRoad's own box (at the centre of
    # gravity, 13 cm ahead of the body's centre) gives the same verdict here.
    assert verdict.solution.obstacle_collision is collides
    assert verdict.solution.starts_at_initial_state
    assert verdict.kinematically_feasible and verdict.solution.ks_infeasible_step == -1
    assert verdict.road_compliant


@pytest.mark.parametrize("policy,on_road", [("blind", False), ("lane-keeping", True)])
def test_project_and_commonroad_road_verdicts_agree(tmp_path, policy, on_road):
    # A left bend of 60 m radius: holding the wheel straight leaves the road on the outside.
    a0 = 0.1
    start = cr.initial(60.0 * math.sin(a0), 60.0 * (1.0 - math.cos(a0)), a0)
    spec, log = _episode(tmp_path, f"bend-{policy}", [], policy, centre=cr.arc(60.0, 1.2, 80), goal=(0, 30),
                         start=start)
    verdict = check_episode(log, spec)
    assert (log.collision == "road_boundary") is not on_road
    assert verdict.road_compliant is on_road
    assert verdict.road_agree and verdict.agree and not verdict.collision
    assert math.isnan(verdict.first_off_road_time_s) is on_road


def test_solution_checker_flags_an_infeasible_jump_and_a_missed_goal(tmp_path):
    from commonroad.common.solution import (
        CommonRoadSolutionWriter,
        CostFunction,
        PlanningProblemSolution,
        Solution,
    )
    from commonroad.scenario.state import KSState
    from commonroad.scenario.trajectory import Trajectory

    from benchmarks.commonroad_check import check_solution
    from scenarios.commonroad_io import read_commonroad_file

    path = cr.write(tmp_path / "jump.xml", [cr.lane(cr.straight(), 1)], [], cr.initial(20.0, 0.0),
                    goal_steps=(30, 40))
    spec = load_scenario(path)
    scenario, _ = read_commonroad_file(path)
    # 10 m/s along the lane, then 3 m sideways within one step at step 6; it ends at step 10,
    # before the goal's time window opens.
    xs = 20.0 + np.arange(11)
    ys = np.where(np.arange(11) >= 6, 3.0, 0.0)
    states = [KSState(time_step=k, position=np.array([xs[k], ys[k]]), steering_angle=0.0, velocity=10.0,
                      orientation=0.0) for k in range(11)]
    solution = Solution(scenario.scenario_id, [PlanningProblemSolution(
        planning_problem_id=spec.planning_problem_id, vehicle_model=VehicleModel.KS,
        vehicle_type=VehicleType.BMW_320i, cost_function=CostFunction.SM1, trajectory=Trajectory(0, states))])
    CommonRoadSolutionWriter(solution).write_to_file(output_path=str(tmp_path), filename="jump_sol.xml",
                                                     overwrite=True)
    check = check_solution(tmp_path / "jump_sol.xml", spec)
    assert check.starts_at_initial_state and not check.obstacle_collision
    assert not check.ks_feasible and check.ks_infeasible_step == 6
    assert not check.goal_reached and not check.valid
    assert check.failures == ("ks", "goal")


def test_occupancy_sets_are_kept_clear_and_judged_by_commonroad(tmp_path):
    # The set grows across the whole lane from step 5 on: the ego has to stop before it.
    ped = cr.occupancy_pedestrian(6, 55.0, -2.2, steps=40, rise=0.4)
    spec, log = _episode(tmp_path, "sets", [ped])
    verdict = check_episode(log, spec)
    assert log.collision is None and not verdict.collision and verdict.agree
    assert not verdict.solution.obstacle_collision
    assert verdict.min_distance_m[6] > 0.0
    assert log.ego_states[-1, 3] < 0.5  # it stopped


def test_the_recorded_ego_is_left_out_of_commonroad_checks(tmp_path):
    from commonroad.geometry.shape import Rectangle
    from commonroad.scenario.obstacle import ObstacleType

    # A recorded ego: starts exactly at the initial state and drives straight through a van.
    xy = np.column_stack([20.0 + np.arange(41), np.zeros(41)])
    recorded = cr.trajectory_obstacle(8, ObstacleType.CAR, Rectangle(length=4.5, width=1.6), xy, 0.0, 10.0)
    spec, log = _episode(tmp_path, "recorded", [recorded, cr.parked(5, 45.0, -4.5)])
    assert spec.ignored_obstacle_ids == (8,)
    verdict = check_episode(log, spec)
    assert not verdict.collision and 8 not in verdict.min_distance_m
    assert not verdict.solution.obstacle_collision and verdict.solution.valid


def test_solution_file_is_read_back_by_commonroad(tmp_path):
    spec, log = _episode(tmp_path, "scenario", [cr.parked(5, 45.0, -4.5)])
    out = write_solution(log, spec, tmp_path / "new" / "solution.xml")  # the folder is made
    assert not list((tmp_path / "new").glob(".*tmp*"))
    verdict = check_episode(log, spec, solution_path=tmp_path / "checked.xml")
    assert verdict.solution.path == str(tmp_path / "checked.xml") and (tmp_path / "checked.xml").is_file()
    assert verdict.solution.valid and verdict.solution.failures == ()
    solution = CommonRoadSolutionReader.open(str(out))
    (pps,) = solution.planning_problem_solutions
    assert pps.vehicle_model == VehicleModel.KS and pps.vehicle_type == VehicleType.BMW_320i
    assert pps.planning_problem_id == spec.planning_problem_id
    states = pps.trajectory.state_list
    assert len(states) == math.floor(log.times_s[-1] / 0.1 + 1e-9) + 1
    # The first KS state is the planning problem's initial state (centre of gravity).
    np.testing.assert_allclose(states[0].position, [20.0, 0.0], atol=0.01)
    assert states[0].velocity == pytest.approx(10.0)


def test_bench_commonroad_writes_its_table_and_reports_bad_files(tmp_path):
    from benchmarks.commonroad_benchmark import COLUMNS, run_commonroad_benchmark

    folder = tmp_path / "files"
    folder.mkdir()
    cr.write(folder / "van.xml", [cr.lane(cr.straight(), 1)], [cr.parked(5, 60.0, -2.55)],
             cr.initial(20.0, 0.0), goal_steps=(0, 20))
    (folder / "broken.xml").write_text("<commonRoad>", encoding="utf-8")
    report = run_commonroad_benchmark(folder, tmp_path / "out", ["lane-keeping"], progress=False)
    rows = {r.scenario: r for r in report.rows}
    assert "broken.xml" in rows["broken"].error and rows["broken"].cr_collision is None
    assert rows["broken"].error_kind == "input"
    good = rows["van"]
    assert good.error == "" and good.cr_collision is False and good.road_compliant is True
    assert good.min_distance_m.startswith("5: ") and good.duration_s == pytest.approx(2.0)
    assert good.outcome == "goal" and good.goal_time_s == 0.0  # the window opens at the first step
    header = (tmp_path / "out" / "commonroad.csv").read_text(encoding="utf-8").splitlines()[0]
    assert header.split(",") == list(COLUMNS)
    table = (tmp_path / "out" / "commonroad.md").read_text(encoding="utf-8")
    assert "| van | lane-keeping | no | no | - | yes |" in table
    assert (tmp_path / "out" / "solutions" / "van__lane-keeping.xml").is_file()
