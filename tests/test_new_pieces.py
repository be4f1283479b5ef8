"""The README's "Where a new piece goes": each new piece done once, in the code a user would write.

A road format (``tests/scenarios/test_formats.py``) and a policy reported in the benchmark
(``tests/benchmarks/test_policy_registry.py``) are done in their own test files; here a
generator for a road-user kind and a solver backend.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from constraints import ConstraintContext, Envelope
from planner import Planner, default_generators
from planner.mpc import BACKENDS, MpcController, MpcSettings, QpBackend, exact_qp_solution, register_backend
from scenarios import study_scenario
from vehicle import VehicleParams

SPEC = study_scenario("van-near-uni")
PARAMS = VehicleParams()


@dataclass(frozen=True)
class Seen:
    """A perceived object as perception hands it over."""

    kind: str
    s_m: float
    d_m: float
    length_m: float
    width_m: float
    vs_mps: float = 0.0
    vd_mps: float = 0.0


class TramCaution:
    """A generator for one road-user kind: 6 m/s while a tram is within 60 m ahead (a user's module)."""

    name = "tram-caution"

    def generate(self, context: ConstraintContext) -> Envelope | None:
        ahead = [u for u in context.road_users
                 if u.kind.name == "train" and 0.0 < u.s_m - context.ego_s_m < 60.0]
        if not ahead:
            return None
        return Envelope.constant(context.ego_s_m, context.ego_s_m + 100.0, -np.inf, np.inf, 0.0, 6.0,
                                 source=self.name)


def test_a_generator_for_a_road_user_kind_is_one_object_passed_to_the_planner():
    planner = Planner(SPEC.road, [*default_generators(PARAMS, "lane-keeping"), TramCaution()], PARAMS)
    state = np.array([20.0, 0.0, 0.0, 10.0, 0.0])
    tram = Seen("train", 70.0, 3.5, 30.0, 2.65, vs_mps=8.0)
    result = planner.plan(state, [tram])
    assert result.envelopes["tram-caution"] is not None
    assert result.bounds_at(float(result.frenet_state[0]))[2] == pytest.approx(6.0)
    assert result.plan.states[-1, 3] < 8.0  # the plan slows towards the bound
    far = planner.plan(state, [Seen("train", 200.0, 3.5, 30.0, 2.65, vs_mps=8.0)])
    assert far.envelopes["tram-caution"] is None


@pytest.fixture()
def clarabel_backend():
    pytest.importorskip("clarabel", reason="needs the 'crosscheck' extra: pip install '.[crosscheck]'")

    # A solver backend: this class is all of it.
    @register_backend("clarabel-exact")
    class ClarabelExact(QpBackend):
        def solve(self, qp, x0=None, y0=None):
            return exact_qp_solution(qp, "clarabel")

    yield "clarabel-exact"
    BACKENDS.remove("clarabel-exact")


def test_a_solver_backend_is_one_registered_class(clarabel_backend):
    corridor = Envelope.constant(0.0, 200.0, -1.5, 1.5, 0.0, 12.0, source="corridor")
    state = np.array([10.0, 0.3, 0.0, 9.0, 0.0])
    plans = {name: MpcController(PARAMS, MpcSettings(backend=name)).solve(state, corridor, 0.0, 10.0)
             for name in (clarabel_backend, "piqp")}
    assert plans[clarabel_backend].status == plans["piqp"].status
    np.testing.assert_allclose(plans[clarabel_backend].states[:, 1], plans["piqp"].states[:, 1], atol=0.01)
