"""Hand-made CommonRoad files for the tests, written with commonroad-io's own writer."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.common.util import FileFormat, Interval
from commonroad.geometry.shape import Circle, Polygon, Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.prediction.prediction import Occupancy, SetBasedPrediction, TrajectoryPrediction
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LaneletType
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle
from commonroad.scenario.scenario import Scenario, ScenarioID
from commonroad.scenario.state import CustomState, InitialState
from commonroad.scenario.trajectory import Trajectory

WIDTH = 3.5


def lane(centre: np.ndarray, lanelet_id: int, width: float = WIDTH, **relations: object) -> Lanelet:
    """A lanelet of constant width around a centre polyline."""
    d = np.gradient(centre, axis=0)
    normal = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
    return Lanelet(centre + 0.5 * width * normal, centre, centre - 0.5 * width * normal, lanelet_id,
                   lanelet_type={LaneletType.URBAN}, **relations)  # type: ignore[arg-type]


def straight(length: float = 200.0, n: int = 21) -> np.ndarray:
    """A straight centre line along +x from x = 0."""
    return np.column_stack([np.linspace(0.0, length, n), np.zeros(n)])


def arc(radius: float = 60.0, angle: float = 1.2, n: int = 60) -> np.ndarray:
    """A left-turning circular centre line from the origin, heading +x."""
    a = np.linspace(0.0, angle, n)
    return np.column_stack([radius * np.sin(a), radius * (1.0 - np.cos(a))])


def initial(x: float, y: float, heading: float = 0.0, speed: float = 10.0, step: int = 0) -> InitialState:
    """An initial state."""
    return InitialState(time_step=step, position=np.array([x, y]), orientation=heading, velocity=speed,
                        acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)


def trajectory_obstacle(obstacle_id: int, kind: ObstacleType, shape: object, xy: np.ndarray,
                        heading: float, speed: float) -> DynamicObstacle:
    """A dynamic obstacle following ``xy`` (one row per time step, from step 0)."""
    states = [CustomState(time_step=k, position=xy[k].copy(), orientation=heading, velocity=speed)
              for k in range(1, len(xy))]
    start = initial(float(xy[0, 0]), float(xy[0, 1]), heading, speed)
    prediction = TrajectoryPrediction(Trajectory(1, states), shape)
    return DynamicObstacle(obstacle_id, kind, shape, start, prediction)


def occupancy_pedestrian(obstacle_id: int, x: float, y0: float, steps: int, rise: float,
                         half: float = 0.4) -> DynamicObstacle:
    """A pedestrian with a set-based prediction: boxes growing in +y by ``rise`` per step."""
    occupancies = []
    for k in range(1, steps + 1):
        box = np.array([[x - half, y0 - half], [x + half, y0 - half], [x + half, y0 + half + rise * k],
                        [x - half, y0 + half + rise * k]])
        occupancies.append(Occupancy(k, Polygon(box)))
    return DynamicObstacle(obstacle_id, ObstacleType.PEDESTRIAN, Circle(0.35),
                           initial(x, y0, 0.5 * math.pi, 1.5), SetBasedPrediction(1, occupancies))


def write(path: Path, lanelets: list[Lanelet], obstacles: list[object], start: InitialState | None,
          dt: float = 0.1, goal_steps: tuple[int, int] = (0, 40), goal_shape: object | None = None) -> Path:
    """Write a scenario (and a planning problem from ``start``, unless None) with commonroad-io.

    The goal is the time window ``goal_steps``, and the shape ``goal_shape`` when given.
    """
    scenario = Scenario(dt, ScenarioID(country_id="ZAM", map_name="Test", map_id=1))
    network = LaneletNetwork()
    for ll in lanelets:
        network.add_lanelet(ll)
    scenario.add_objects(network)
    for obstacle in obstacles:
        scenario.add_objects(obstacle)
    problems = PlanningProblemSet()
    if start is not None:
        where = {} if goal_shape is None else {"position": goal_shape}
        goal = GoalRegion([CustomState(time_step=Interval(*goal_steps), **where)])
        problems = PlanningProblemSet([PlanningProblem(900, start, goal)])
    CommonRoadFileWriter(scenario, problems, author="tests", affiliation="", source="tests", tags=set(),
                         file_format=FileFormat.XML).write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    return path


def parked(obstacle_id: int, x: float, y: float, length: float = 5.2, width: float = 2.0,
           heading: float = 0.0) -> StaticObstacle:
    """A parked vehicle."""
    shape = Rectangle(length=length, width=width)
    return StaticObstacle(obstacle_id, ObstacleType.PARKED_VEHICLE, shape,
                          initial(x, y, heading, 0.0))


def polygon_obstacle(obstacle_id: int, xy: np.ndarray) -> StaticObstacle:
    """A static obstacle with a polygon outline (vertices relative to its position (0, 0))."""
    return StaticObstacle(obstacle_id, ObstacleType.PARKED_VEHICLE, Polygon(xy),
                          initial(0.0, 0.0, 0.0, 0.0))
