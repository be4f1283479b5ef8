"""The README's embedding example, run as written, plans with the learned corridor as reference."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from planner import LANE_CENTRE, Planner, PlannerSettings, default_generators
from preempt_base import InvalidInputError
from scenarios import study_scenario
from vehicle import VehicleParams

README = Path(__file__).resolve().parents[1] / "README.md"


def _embedding_example() -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split("## Embedding the planner", 1)[1]
    match = re.search(r"```python\n(.*?)```", section, flags=re.S)
    if match is None:
        raise AssertionError("the README's embedding section has no python block")
    return match.group(1)


def test_readme_embedding_example_tracks_the_learned_corridor():
    code = _embedding_example()
    # Collect every cycle's result while running the example exactly as written.
    code = code.replace("    plant.step(result.plan.first_input)",
                        "    plant.step(result.plan.first_input)\n    results.append(result)")
    namespace: dict[str, object] = {"results": []}
    exec(compile(code, str(README), "exec"), namespace)
    results = namespace["results"]
    assert isinstance(results, list) and len(results) == 100
    learned = [r for r in results if r.envelopes.get("learned-hazards") is not None]
    assert learned, "the learned generator never applied in the README's example"
    # The reference is the learned corridor's centre wherever it is bounded (looked up at the
    # predicted s of the knot, which differs from the measured s by millimetres).
    for result in learned:
        envelope = result.envelopes["learned-hazards"]
        lo, hi, _, _ = envelope.at(result.frenet_state[0])
        if np.isfinite(lo[0]) and np.isfinite(hi[0]):
            assert result.lateral_reference_m[0] == pytest.approx(0.5 * (lo[0] + hi[0]), abs=0.02)
    # Past the hazard the corridor moves the reference off the lane centre (by about a metre).
    assert max(abs(r.lateral_reference_m).max() for r in learned) > 0.5


def test_reference_generator_names_are_checked():
    spec = study_scenario("van-near-uni")
    params = VehicleParams()
    generators = default_generators(params, "learned")
    with pytest.raises(InvalidInputError, match="reference_generator 'learned' is not one of"):
        Planner(spec.road, generators, params, PlannerSettings(reference_generator="learned"))
    by_type = Planner(spec.road, generators, params)
    assert by_type.reference_generator == "learned-hazards"
    lane = Planner(spec.road, generators, params, PlannerSettings(reference_generator=LANE_CENTRE),
                   controller=by_type.controller)
    assert lane.reference_generator is None
    lane_keeping = Planner(spec.road, default_generators(params, "lane-keeping"), params,
                           controller=by_type.controller)
    assert lane_keeping.reference_generator is None
