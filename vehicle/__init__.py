"""Vehicle tier: parameters, the kinematic bicycle model, and the plant simulation."""

from vehicle.bicycle import CartesianState, FrenetState, Input, KinematicBicycle
from vehicle.discretization import euler_step, rk4_step
from vehicle.params import VehicleParams
from vehicle.simulation import Plant, PlantSettings, SimulationResult, simulate
from vehicle.symbolic import Rhs, Stepper, Symbolic, SymbolicT

__all__ = [
    "CartesianState",
    "FrenetState",
    "Input",
    "KinematicBicycle",
    "Plant",
    "PlantSettings",
    "Rhs",
    "SimulationResult",
    "Stepper",
    "Symbolic",
    "SymbolicT",
    "VehicleParams",
    "euler_step",
    "rk4_step",
    "simulate",
]
