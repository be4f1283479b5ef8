"""CommonRoad's verdicts agree with the project's; solution files CommonRoad reads back."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("commonroad", reason="CommonRoad checks need the 'commonroad' extra (commonroad-io)")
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


def _episode(tmp_path, name, obstacles, policy="lane-keeping", goal=(0, 40)):
    path = cr.write(tmp_path / f"{name}.xml", [cr.lane(cr.straight(), 1)], obstacles, cr.initial(20.0, 0.0),
                    goal_steps=goal)
    spec = load_scenario(path)
    driver = Blind() if policy == "blind" else make_policy(policy, VEHICLE)
    log = run_episode(spec, driver, 0, ClosedLoopSettings(vehicle=VEHICLE))
    return spec, log


@pytest.mark.parametrize("case,policy,obstacle,collides", [
    # A van across the lane centre, driven into at 10 m/s.
    ("blocking-van", "blind", cr.parked(5, 45.0, 0.0), True),
    # The same van: the planner passes it (its static-obstacle corridor) or stops.
    ("blocking-van-planner", "lane-keeping", cr.parked(5, 45.0, 0.0), False),
    # A van well off the road on the curb: nothing to touch.
    ("curb-van", "blind", cr.parked(5, 45.0, -4.5), False),
    ("curb-van-planner", "lane-keeping", cr.parked(5, 45.0, -4.5), False),
])
def test_project_and_commonroad_collision_verdicts_agree(tmp_path, case, policy, obstacle, collides):
    spec, log = _episode(tmp_path, case, [obstacle], policy)
    verdict = check_episode(log, spec)
    assert (log.collision == "hazard") is collides
    assert verdict.collision is collides
    assert verdict.agree
    assert verdict.collided_obstacle_ids == ((5,) if collides else ())
    assert (verdict.min_distance_m[5] == 0.0) is collides
    assert verdict.kinematically_feasible
    if policy != "blind":
        assert verdict.road_compliant


def test_occupancy_sets_are_kept_clear_and_judged_by_commonroad(tmp_path):
    # The set grows across the whole lane from step 5 on: the ego has to stop before it.
    ped = cr.occupancy_pedestrian(6, 55.0, -2.2, steps=40, rise=0.4)
    spec, log = _episode(tmp_path, "sets", [ped])
    verdict = check_episode(log, spec)
    assert log.collision is None and not verdict.collision and verdict.agree
    assert verdict.min_distance_m[6] > 0.0
    assert log.ego_states[-1, 3] < 0.5  # it stopped


def test_solution_file_is_read_back_by_commonroad(tmp_path):
    spec, log = _episode(tmp_path, "solution", [cr.parked(5, 45.0, -4.5)])
    out = write_solution(log, spec, tmp_path / "solution.xml")
    assert not list(tmp_path.glob(".*tmp*"))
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
    good = rows["van"]
    assert good.error == "" and good.cr_collision is False and good.road_compliant is True
    assert good.min_distance_m.startswith("5: ") and good.travel_time_s == pytest.approx(2.0)
    header = (tmp_path / "out" / "commonroad.csv").read_text(encoding="utf-8").splitlines()[0]
    assert header.split(",") == list(COLUMNS)
    table = (tmp_path / "out" / "commonroad.md").read_text(encoding="utf-8")
    assert "| van | lane-keeping | no | yes |" in table
    assert (tmp_path / "out" / "solutions" / "van__lane-keeping.xml").is_file()
