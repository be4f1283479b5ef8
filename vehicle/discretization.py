"""Explicit one-step integrators written with arithmetic only.

They accept CasADi expressions and NumPy arrays alike, so the MPC's discrete model and the
simulation's plant step are literally the same formula.
"""

from __future__ import annotations

from vehicle.symbolic import Rhs, Symbolic, SymbolicT

__all__ = ["euler_step", "rk4_step"]


def euler_step(f: Rhs[SymbolicT], x: SymbolicT, u: SymbolicT, p: Symbolic | None, dt: float) -> SymbolicT:
    """One explicit Euler step of ``x' = f(x, u, p)`` (first order, for comparison).

    Parameters
    ----------
    f
        Right-hand side ``f(x, u, p) -> x'``.
    x
        State (NumPy array or CasADi expression).
    u
        Inputs, held over the step.
    p
        Parameters passed to ``f`` unchanged (the curvature).
    dt
        Step length [s].
    """
    return x + dt * f(x, u, p)


def rk4_step(f: Rhs[SymbolicT], x: SymbolicT, u: SymbolicT, p: Symbolic | None, dt: float) -> SymbolicT:
    """One classical fourth-order Runge-Kutta step of ``x' = f(x, u, p)``, inputs held.

    Parameters
    ----------
    f
        Right-hand side ``f(x, u, p) -> x'``.
    x
        State (NumPy array or CasADi expression).
    u
        Inputs, held over the step.
    p
        Parameters passed to ``f`` unchanged (the curvature).
    dt
        Step length [s].
    """
    k1 = f(x, u, p)
    k2 = f(x + 0.5 * dt * k1, u, p)
    k3 = f(x + 0.5 * dt * k2, u, p)
    k4 = f(x + dt * k3, u, p)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
