"""The values the vehicle model's formulas take: CasADi expressions, NumPy arrays and numbers.

The same arithmetic builds the MPC's CasADi model and steps the simulated plant in NumPy
(:mod:`vehicle.discretization`), so its signatures are generic over the kind of value: a
formula given CasADi ``SX`` returns ``SX``, given NumPy arrays returns an array.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, TypeAlias, TypeVar

import casadi as ca
import numpy as np

__all__ = ["Rhs", "Stepper", "Symbolic", "SymbolicT"]

Symbolic: TypeAlias = ca.SX | ca.MX | ca.DM | np.ndarray | float
"""A state, input, parameter or derivative: a CasADi expression, a NumPy array or a number."""

SymbolicT = TypeVar("SymbolicT", ca.SX, ca.MX, ca.DM, np.ndarray)
"""One kind of array-like value through a formula (its arguments and its result alike)."""

Rhs: TypeAlias = Callable[[SymbolicT, SymbolicT, Symbolic | None], SymbolicT]
"""A right-hand side ``f(x, u, p) -> x'`` (``p`` the curvature, None when a callable gives it)."""


class Stepper(Protocol):
    """One integrator step ``(f, x, u, p, dt) -> x_next`` (:func:`vehicle.rk4_step`)."""

    def __call__(self, f: Rhs[SymbolicT], x: SymbolicT, u: SymbolicT, p: Symbolic | None,
                 dt: float) -> SymbolicT:
        """The state after one step.

        Parameters
        ----------
        f
            Right-hand side ``f(x, u, p) -> x'``.
        x
            State.
        u
            Inputs, held over the step.
        p
            Parameters passed to ``f`` unchanged (the curvature).
        dt
            Step length [s].

        Returns
        -------
        SymbolicT
            The next state, of the kind of ``x``.
        """
