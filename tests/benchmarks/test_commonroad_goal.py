"""One goal notion: the episode's outcome on a CommonRoad file is the planning problem's goal,
the same verdict as CommonRoad's solution checker."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("commonroad.geometry.shape",
                    reason="needs commonroad-io 2024.x, the range the 'commonroad' extra pins")
pytest.importorskip("commonroad_dc", reason="CommonRoad checks need commonroad-drivability-checker")

from commonroad.geometry.shape import Rectangle

from benchmarks.closed_loop import ClosedLoopSettings, PolicyStep, run_episode
from benchmarks.commonroad_check import check_episode
from benchmarks.commonroad_goal import GoalMonitor, goal_monitor
from benchmarks.metrics import episode_metrics
from preempt_base import InvalidInputError
from scenarios import load_scenario, study_scenario
from tests.scenarios import commonroad_files as cr
from vehicle import VehicleParams

VEHICLE = VehicleParams.bmw_320i()
SPEED = 10.0
START_X = 40.0  # the planning problem's position: the centre of gravity, x = 40 + 10 t


class Cruise:
    """Holds speed and wheel: the centre of gravity is at x = 40 + 10 t, exactly."""

    name = "cruise"

    def reset(self, spec, seed):
        pass

    def act(self, ego_state, visible_objects, t_s):
        return PolicyStep(command=np.zeros(2), uses_planner=False)


def _box(x_lo: float, x_hi: float) -> Rectangle:
    return Rectangle(length=x_hi - x_lo, width=4.0, center=np.array([0.5 * (x_lo + x_hi), 0.0]))


@pytest.mark.parametrize("case,dt,steps,box,goal_s,end_s", [
    # A goal box from x = 91.5: the centre of gravity is inside from t = 5.15 s, first on the
    # 0.1 s grid at 5.2 s; the run goes on to the window's end (8 s).
    ("box", 0.1, (0, 80), (91.5, 101.5), 5.2, 8.0),
    # A time-only goal from step 13 of a 0.25 s grid: reached at 3.25 s, the run ends at 5 s.
    ("time-only", 0.25, (13, 20), None, 3.25, 5.0),
    # A window that opens at the first step: reached at once, and the run still lasts 4 s.
    ("time-only-from-0", 0.1, (0, 40), None, 0.0, 4.0),
    # The box is passed at 0.55-1.45 s, before its time window (3-4 s) opens.
    ("box-too-early", 0.1, (30, 40), (45.5, 54.5), None, 4.0),
    # The box lies behind the start.
    ("box-behind", 0.1, (0, 40), (0.0, 10.0), None, 4.0),
])
def test_the_outcome_is_the_planning_problems_goal_as_commonroad_judges_it(tmp_path, case, dt, steps, box,
                                                                           goal_s, end_s):
    path = cr.write(tmp_path / f"{case}.xml", [cr.lane(cr.straight(), 1)], [],
                    cr.initial(START_X, 0.0, speed=SPEED), dt=dt, goal_steps=steps,
                    goal_shape=None if box is None else _box(*box))
    spec = load_scenario(path)
    log = run_episode(spec, Cruise(), 0, ClosedLoopSettings(vehicle=VEHICLE))
    assert log.outcome == ("timeout" if goal_s is None else "goal") and log.collision is None
    assert log.times_s[-1] == pytest.approx(end_s, abs=1e-9)
    travel = episode_metrics(log)["travel_time_s"]
    if goal_s is None:
        assert np.isnan(log.goal_time_s) and np.isnan(travel)
    else:
        assert log.goal_time_s == pytest.approx(goal_s, abs=1e-9) and travel == log.goal_time_s
    # CommonRoad's solution checker on the same episode: the same verdict.
    verdict = check_episode(log, spec, VEHICLE)
    assert verdict.goal_reached is (goal_s is not None)


def test_a_collision_after_the_goal_is_a_collision(tmp_path):
    # Time-only goal from the first step; a van across the lane at x = 80 is hit at about 3.4 s.
    path = cr.write(tmp_path / "late-van.xml", [cr.lane(cr.straight(), 1)], [cr.parked(5, 80.0, 0.0)],
                    cr.initial(START_X, 0.0, speed=SPEED), goal_steps=(0, 60))
    log = run_episode(load_scenario(path), Cruise(), 0, ClosedLoopSettings(vehicle=VEHICLE))
    assert log.outcome == "collision" and log.collision == "hazard" and np.isnan(log.goal_time_s)


def test_the_projects_own_streets_keep_their_goal():
    assert goal_monitor(study_scenario("van-near-uni"), VEHICLE) is None


def test_the_monitor_needs_increasing_times_and_a_positive_step(tmp_path):
    from scenarios.commonroad_io import read_commonroad_file

    path = cr.write(tmp_path / "g.xml", [cr.lane(cr.straight(), 1)], [], cr.initial(START_X, 0.0))
    _scenario, problems = read_commonroad_file(path)
    goal = next(iter(problems.planning_problem_dict.values())).goal
    with pytest.raises(InvalidInputError, match="dt_s must be a positive time step"):
        GoalMonitor(goal, 0, 0.0, VEHICLE.lr_m)
    monitor = GoalMonitor(goal, 0, 0.1, VEHICLE.lr_m)
    state = np.array([START_X, 0.0, 0.0, SPEED, 0.0])
    assert monitor.update(0.0, state) and monitor.reached_time_s == 0.0  # window (0, 40): at once
    with pytest.raises(InvalidInputError, match=r"update times must increase, got 0\.0 after 0\.0"):
        monitor.update(0.0, state)


def test_the_drive_summary_line_says_the_goal_commonroad_says(tmp_path, capsys):
    from preempt_cli import main

    path = cr.write(tmp_path / "window.xml", [cr.lane(cr.straight(), 1)], [], cr.initial(START_X, 0.0),
                    goal_steps=(13, 20))
    assert main(["drive", "--scenario", str(path), "--policy", "human", "--out", str(tmp_path / "run"),
                 "--no-plots", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "goal reached True" in text  # CommonRoad's line
    # The project's line: the same goal, and no word of a hidden pedestrian the file does not have.
    assert "window / human / seed 0: goal at 1.3 s after 2.0 s\n" in text
