"""Vehicle tier: parameters, the kinematic bicycle model, and the plant simulation."""

from vehicle.bicycle import CartesianState, FrenetState, Input, KinematicBicycle
from vehicle.discretization import euler_step, rk4_step
from vehicle.errors import (
    InfeasibleError,
    InvalidInputError,
    ModelFileError,
    PlannerError,
    ScenarioFileError,
    SolverError,
)
from vehicle.params import VehicleParams
from vehicle.simulation import Plant, PlantSettings, SimulationResult, simulate
from vehicle.timing import VehicleTiming, format_vehicle_timing, time_vehicle_model

__all__ = [
    "CartesianState",
    "FrenetState",
    "InfeasibleError",
    "Input",
    "InvalidInputError",
    "KinematicBicycle",
    "ModelFileError",
    "PlannerError",
    "Plant",
    "PlantSettings",
    "ScenarioFileError",
    "SimulationResult",
    "SolverError",
    "VehicleParams",
    "VehicleTiming",
    "euler_step",
    "format_vehicle_timing",
    "rk4_step",
    "simulate",
    "time_vehicle_model",
]
