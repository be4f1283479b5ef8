"""Micro-benchmark of the vehicle model's hot paths (used by ``preempt bench vehicle``)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from vehicle.bicycle import KinematicBicycle
from vehicle.params import VehicleParams
from vehicle.simulation import Plant, PlantSettings

__all__ = ["VehicleTiming", "format_vehicle_timing", "time_vehicle_model"]


@dataclass(frozen=True)
class VehicleTiming:
    """Median per-call cost of the model's hot paths [us]."""

    numpy_rk4_step_us: float
    """One NumPy RK4 step of the Cartesian model, no argument checks."""
    plant_step_us: float
    """One plant control period (delay, saturation, 4 RK4 sub-steps)."""
    casadi_linearization_us: float
    """One call of the CasADi ``(x, u, kappa) -> (x_next, A, B)`` function, DM arguments."""
    casadi_linearization_numpy_us: float
    """The same call with NumPy arguments and NumPy results (includes the conversions)."""
    calls: int
    """Calls timed per figure."""


def _median_us(fn, calls: int) -> float:
    samples = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        fn()
        samples[i] = time.perf_counter() - t0
    return float(np.median(samples) * 1e6)


def time_vehicle_model(calls: int = 5000, seed: int = 0) -> VehicleTiming:
    """Time the NumPy plant step and the CasADi linearisation, median of ``calls`` calls each.

    Parameters
    ----------
    calls
        Timed calls per function.
    seed
        Seed of the random states and inputs.
    """
    rng = np.random.default_rng(seed)
    params = VehicleParams()
    cart = KinematicBicycle(params, "cartesian")
    frenet = KinematicBicycle(params, "frenet")
    x = np.array([0.0, 0.0, 0.1, 12.0, 0.05])
    u = np.array([0.5, 0.01])
    plant = Plant(cart, x, PlantSettings(dt_s=0.1, substeps=4))
    lin = frenet.linearization_function(0.1)
    xf = np.array([10.0, 0.3, 0.02, 12.0, 0.01]) + 0.01 * rng.standard_normal(5)
    x_dm, u_dm, k_dm = ca.DM(xf), ca.DM(u), ca.DM(0.01)

    def lin_numpy() -> None:
        out = lin(xf, u, 0.01)
        [np.asarray(o) for o in out]

    return VehicleTiming(
        numpy_rk4_step_us=_median_us(lambda: cart.integrate(x, u, 0.1, 0.0), calls),
        plant_step_us=_median_us(lambda: plant.step(u), calls),
        casadi_linearization_us=_median_us(lambda: lin(x_dm, u_dm, k_dm), calls),
        casadi_linearization_numpy_us=_median_us(lin_numpy, calls),
        calls=calls,
    )


def format_vehicle_timing(timing: VehicleTiming) -> str:
    """A Markdown table of the timing figures.

    Parameters
    ----------
    timing
        The figures of :func:`time_vehicle_model`.
    """
    rows = [
        ("NumPy RK4 step (Cartesian)", timing.numpy_rk4_step_us),
        ("Plant step (4 RK4 sub-steps, saturation)", timing.plant_step_us),
        ("CasADi linearisation, DM in/out", timing.casadi_linearization_us),
        ("CasADi linearisation, NumPy in/out", timing.casadi_linearization_numpy_us),
    ]
    lines = [f"| path (median of {timing.calls} calls) | us/call |", "|---|---:|"]
    lines += [f"| {name} | {value:.1f} |" for name, value in rows]
    return "\n".join(lines)
