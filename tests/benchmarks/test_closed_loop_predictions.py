"""The closed loop hands a CommonRoad file's own future trajectories on only when asked."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("commonroad", reason="CommonRoad tests need the 'commonroad' extra (commonroad-io)")
pytest.importorskip("commonroad.geometry.shape",
                    reason="needs commonroad-io 2024.x, the range the 'commonroad' extra pins "
                           "(2026.1 has no commonroad.geometry.shape)")

from benchmarks.closed_loop import ClosedLoopSettings, PolicyStep, run_episode
from preempt_base import InvalidInputError
from tests.scenarios.test_commonroad_streets import _braking_lead, _straight_scene
from vehicle import VehicleParams


def test_the_closed_loop_hands_file_predictions_on_only_when_asked(tmp_path):
    lead, *_ = _braking_lead()
    spec = _straight_scene(tmp_path, "lead", [lead], goal_steps=(0, 3))

    class PredictionLog:
        name = "prediction-log"

        def __init__(self) -> None:
            self.predicted: list[object] = []

        def reset(self, spec, seed):
            self.predicted.clear()

        def act(self, ego_state, visible_objects, t_s):
            self.predicted += [o.predicted for o in visible_objects]
            return PolicyStep(np.zeros(2), uses_planner=False)

    for on in (False, True):
        policy = PredictionLog()
        settings = ClosedLoopSettings(vehicle=VehicleParams.bmw_320i(), file_predictions=on)
        run_episode(spec, policy, 0, settings)
        assert policy.predicted and all((p is not None) == on for p in policy.predicted)
    with pytest.raises(InvalidInputError, match="file_predictions must be True or False"):
        ClosedLoopSettings(file_predictions="yes")  # type: ignore[arg-type]
