"""The planning problem's goal, as the episode's own ``outcome`` on a CommonRoad scenario.

On the project's streets an episode reaches its goal when the rear axle passes
``spec.end_s_m``. A CommonRoad planning problem states its goal otherwise: a time window, and
optionally a position (a shape, or the goal's lanelets), an orientation and a speed interval.
CommonRoad's solution checker (``solution_checker.goal_reached``) asks commonroad-io's
``GoalRegion.is_reached`` of each KS state of the solution, on the file's own time grid.

:class:`GoalMonitor` asks the same question of the same states while the episode runs, so that
``outcome == "goal"`` exactly when the checker will say the goal was reached: at every grid time
the loop steps over, it interpolates the ego state linearly between the two control samples
around it (as :func:`benchmarks.commonroad_check.ks_trajectory` resamples the log, heading
unwrapped the same way), moves the reference point to the centre of gravity and calls
``GoalRegion.is_reached`` on the ``KSState``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, TypeGuard

import numpy as np

from preempt_base import InvalidInputError
from scenarios.commonroad_io import read_commonroad_file
from scenarios.scripted import ScriptedScenarioSpec
from vehicle import VehicleParams

if TYPE_CHECKING:  # the optional extra: only for annotations
    from commonroad.planning.goal import GoalRegion

    from scenarios.spec import ScenarioSpec

__all__ = ["GoalMonitor", "goal_monitor"]


def _is_commonroad(spec: object) -> TypeGuard[ScriptedScenarioSpec]:
    return (isinstance(spec, ScriptedScenarioSpec) and spec.source_path.lower().endswith(".xml")
            and spec.planning_problem_id is not None)


class GoalMonitor:
    """Watches an episode for the planning problem's goal, on the file's time grid.

    Parameters
    ----------
    goal
        commonroad-io's goal region of the planning problem.
    initial_time_step
        The planning problem's initial time step (the episode's t = 0).
    dt_s
        The file's time step [s].
    lr_m
        Rear axle to centre of gravity [m] (CommonRoad's KS position is the centre of gravity).
    """

    def __init__(self, goal: GoalRegion, initial_time_step: int, dt_s: float, lr_m: float) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise InvalidInputError(f"dt_s must be a positive time step [s], got {dt_s}")
        self._goal = goal
        self._t0 = int(initial_time_step)
        self._dt = float(dt_s)
        self._lr = float(lr_m)
        self._next_k = 0
        self._last: tuple[float, np.ndarray] | None = None
        self.reached_time_s = math.nan
        """Grid time [s] at which the goal was first reached (NaN: not yet)."""

    @property
    def reached(self) -> bool:
        """The goal has been reached at some grid time so far."""
        return math.isfinite(self.reached_time_s)

    def _reached_at(self, k: int, state: np.ndarray) -> bool:
        from commonroad.scenario.state import KSState

        x, y, heading, speed, steer = (float(v) for v in state[:5])
        ks = KSState(time_step=self._t0 + k,
                     position=np.array([x + self._lr * math.cos(heading), y + self._lr * math.sin(heading)]),
                     steering_angle=steer, velocity=speed, orientation=heading)
        return bool(self._goal.is_reached(ks))

    def update(self, t_s: float, state: np.ndarray) -> bool:
        """Tell the monitor the ego state (rear axle ``x, y, heading, speed, steer``) at ``t_s``.

        Call it at every control step, in order. Returns :attr:`reached`.
        """
        state = np.asarray(state, dtype=float).copy()
        if self._last is not None:
            t_prev, s_prev = self._last
            if not t_s > t_prev:
                raise InvalidInputError(f"update times must increase, got {t_s} after {t_prev}")
            # Unwrapped as numpy.unwrap unwraps the whole log: the step in heading is taken short.
            step = (state[2] - s_prev[2] + math.pi) % (2.0 * math.pi) - math.pi
            state[2] = s_prev[2] + step
        else:
            t_prev, s_prev = t_s, state
        # Grid times up to t_s (the 1e-9 as in the resampling of the log).
        last_k = math.floor(t_s / self._dt + 1e-9)
        while not self.reached and self._next_k <= last_k:
            t_k = self._next_k * self._dt
            w = 0.0 if t_s == t_prev else min(max((t_k - t_prev) / (t_s - t_prev), 0.0), 1.0)
            if self._reached_at(self._next_k, (1.0 - w) * s_prev + w * state):
                self.reached_time_s = t_k
            self._next_k += 1
        self._last = (t_s, state)
        return self.reached


def goal_monitor(spec: ScenarioSpec, params: VehicleParams) -> GoalMonitor | None:
    """A :class:`GoalMonitor` for a scenario read from a CommonRoad file, else None.

    The file is read again with commonroad-io (the planning problem's goal region is kept as
    commonroad-io gives it, so that the test is CommonRoad's own).
    """
    if not _is_commonroad(spec):
        return None
    scenario, problems = read_commonroad_file(spec.source_path)
    problem: Any = problems.planning_problem_dict[spec.planning_problem_id]
    return GoalMonitor(problem.goal, int(problem.initial_state.time_step), float(scenario.dt), params.lr_m)
