"""Low level: the kinematic-bicycle MPC with envelope box constraints (QP build, backends, plan)."""

from planner.mpc.backends import (
    SOLVER_BACKENDS,
    CasadiOsqpBackend,
    OsqpBackend,
    OsqpSetupEveryCycleBackend,
    QpBackend,
    QpSolution,
    QpsolversBackend,
    available_backends,
    exact_qp_solution,
    make_backend,
)
from planner.mpc.controller import MpcController, limited_rollout, repair_envelope
from planner.mpc.nmpc import NonlinearMpc
from planner.mpc.plan import Plan, body_lateral_extent, envelope_violation
from planner.mpc.qp import MpcQp, QpData, QpLayout, bounds_at, corridor_over_body, shift_blocks
from planner.mpc.settings import LateralReference, MpcSettings

__all__ = [
    "SOLVER_BACKENDS",
    "CasadiOsqpBackend",
    "LateralReference",
    "MpcController",
    "MpcQp",
    "MpcSettings",
    "NonlinearMpc",
    "OsqpBackend",
    "OsqpSetupEveryCycleBackend",
    "Plan",
    "QpBackend",
    "QpData",
    "QpLayout",
    "QpSolution",
    "QpsolversBackend",
    "available_backends",
    "body_lateral_extent",
    "bounds_at",
    "corridor_over_body",
    "envelope_violation",
    "exact_qp_solution",
    "limited_rollout",
    "make_backend",
    "repair_envelope",
    "shift_blocks",
]
