"""Low level: the kinematic-bicycle MPC with envelope box constraints (QP build, backends, plan)."""

from planner.mpc.backends import (
    BACKENDS,
    BackendOptions,
    CasadiOsqpBackend,
    OsqpBackend,
    OsqpPiqpBackend,
    OsqpSetupEveryCycleBackend,
    PiqpBackend,
    QpBackend,
    QpSolution,
    QpsolversBackend,
    available_backends,
    check_backend_name,
    exact_qp_solution,
    make_backend,
    register_backend,
)
from planner.mpc.controller import MpcController, checked_envelope, coasting_function, limited_rollout
from planner.mpc.corridor import CORRIDOR_KNOTS, STRETCH_KNOTS, corridor_function
from planner.mpc.nmpc import NonlinearMpc
from planner.mpc.plan import BodyDimensions, Plan, SolverStatus, body_lateral_extent, envelope_violation
from planner.mpc.qp import AssemblyInput, MpcQp, QpData, QpLayout, bounds_at, corridor_over_body, shift_blocks
from planner.mpc.settings import LateralReference, MpcSettings

__all__ = [
    "BACKENDS",
    "CORRIDOR_KNOTS",
    "STRETCH_KNOTS",
    "AssemblyInput",
    "BackendOptions",
    "BodyDimensions",
    "CasadiOsqpBackend",
    "LateralReference",
    "MpcController",
    "MpcQp",
    "MpcSettings",
    "NonlinearMpc",
    "OsqpBackend",
    "OsqpPiqpBackend",
    "OsqpSetupEveryCycleBackend",
    "PiqpBackend",
    "Plan",
    "QpBackend",
    "QpData",
    "QpLayout",
    "QpSolution",
    "QpsolversBackend",
    "SolverStatus",
    "available_backends",
    "body_lateral_extent",
    "bounds_at",
    "check_backend_name",
    "checked_envelope",
    "coasting_function",
    "corridor_function",
    "corridor_over_body",
    "envelope_violation",
    "exact_qp_solution",
    "limited_rollout",
    "make_backend",
    "register_backend",
    "shift_blocks",
]
