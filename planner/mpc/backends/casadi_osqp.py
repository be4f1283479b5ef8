"""``casadi-osqp``: CasADi's conic interface with its OSQP plugin, called through a zero-copy buffer.

The QP is wrapped in one CasADi function (warm start via ``warm_start_primal``/``_dual``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp

from planner.mpc.backends.base import (
    BackendOptions,
    QpBackend,
    QpSolution,
    register_backend,
    require_bool,
    require_int,
)
from planner.mpc.plan import SolverStatus
from planner.mpc.qp import QpData
from planner.mpc.settings import MpcSettings
from preempt_base import SolverError
from preempt_base.validation import require_range

__all__ = ["CasadiOsqpBackend", "CasadiOsqpOptions"]


@dataclass(frozen=True)
class CasadiOsqpOptions(BackendOptions):
    """The settings CasADi's OSQP plugin is given (taken from :class:`~planner.mpc.MpcSettings`)."""

    eps_abs: float = 1e-3
    """Absolute tolerance (``MpcSettings.eps_abs``; 100x tighter with polishing)."""
    eps_rel: float = 1e-3
    """Relative tolerance (``MpcSettings.eps_rel``; 100x tighter with polishing)."""
    polishing: bool = True
    """Polish the solution (``MpcSettings.polishing``)."""
    max_iter: int = 4000
    """Iteration limit (``MpcSettings.max_iter``)."""
    warm_start: bool = True
    """Warm-start primal and dual (``MpcSettings.warm_start``)."""

    def __post_init__(self) -> None:
        require_range("eps_abs", self.eps_abs, 0.0, 1.0)
        require_range("eps_rel", self.eps_rel, 0.0, 1.0, low_inclusive=True)
        require_int("max_iter", self.max_iter, 1, 10_000_000)
        require_bool("polishing", self.polishing)
        require_bool("warm_start", self.warm_start)

    @classmethod
    def from_settings(cls, settings: MpcSettings) -> CasadiOsqpOptions:
        """The plugin's options of ``settings``.

        Parameters
        ----------
        settings
            The MPC's settings.

        Returns
        -------
        CasadiOsqpOptions
            The options.
        """
        return cls(eps_abs=settings.eps_abs, eps_rel=settings.eps_rel, polishing=settings.polishing,
                   max_iter=settings.max_iter, warm_start=settings.warm_start)


def _full_symmetric_pattern(upper: sp.csc_matrix) -> tuple[sp.csc_matrix, np.ndarray]:
    """The full symmetric matrix of an upper triangle, and where its values come from."""
    coo = upper.tocoo()
    label = np.arange(coo.nnz)
    off = coo.row != coo.col
    rows = np.concatenate([coo.row, coo.col[off]])
    cols = np.concatenate([coo.col, coo.row[off]])
    labels = np.concatenate([label, label[off]]) + 1.0
    full = sp.coo_matrix((labels, (rows, cols)), shape=upper.shape).tocsc()
    full.sort_indices()
    source = full.data.astype(int) - 1
    full.data = upper.data[source]
    return full, source


def _casadi_sparsity(matrix: sp.csc_matrix) -> ca.Sparsity:
    return ca.Sparsity(matrix.shape[0], matrix.shape[1], matrix.indptr.tolist(),
                       matrix.indices.tolist())


@register_backend("casadi-osqp")
class CasadiOsqpBackend(QpBackend):
    """CasADi's conic interface with the OSQP plugin, called through a zero-copy buffer.

    Parameters
    ----------
    settings
        The MPC's settings (:class:`CasadiOsqpOptions` are taken from them).
    qp
        A QP of the pattern.
    option
        Unused (the name takes no option).
    """

    supports_warm_start = True
    options_type = CasadiOsqpOptions

    @classmethod
    def available(cls) -> bool:
        """True when this CasADi build has its OSQP plugin.

        Returns
        -------
        bool
            Whether ``casadi.conic`` has ``osqp``.
        """
        return bool(ca.has_conic("osqp"))

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        super().__init__(settings, qp, option)
        self.solver_options: CasadiOsqpOptions = CasadiOsqpOptions.from_settings(settings)
        opts = self.solver_options
        if not ca.has_conic("osqp"):
            raise SolverError("this CasADi build has no OSQP plugin; use backend 'osqp'")
        upper = qp.P.tocsc()
        upper.sort_indices()
        self._h_full, self._h_source = _full_symmetric_pattern(upper)
        a = qp.A
        h_sp, a_sp = _casadi_sparsity(self._h_full), _casadi_sparsity(a)
        # The plugin wraps OSQP 0.6, whose option is called ``polish``. It does not tell when
        # polishing failed (the osqp backend then re-solves tighter), so with polishing it runs
        # 100x tighter from the start.
        tighter = 0.01 if opts.polishing else 1.0
        options: dict[str, Any] = {
            "osqp": {"verbose": False, "eps_abs": tighter * opts.eps_abs,
                     "eps_rel": tighter * opts.eps_rel,
                     "polish": opts.polishing, "max_iter": opts.max_iter},
            "warm_start_primal": opts.warm_start,
            "warm_start_dual": opts.warm_start,
            "error_on_fail": False,
        }
        self._conic = ca.conic("mpc_qp", "osqp", {"h": h_sp, "a": a_sp}, options)
        n, m = self.n_variables, self.n_constraints
        h = ca.MX.sym("h", h_sp)
        g = ca.MX.sym("g", n)
        am = ca.MX.sym("a", a_sp)
        lba, uba = ca.MX.sym("lba", m), ca.MX.sym("uba", m)
        x0, lam_a0, lam_x0 = ca.MX.sym("x0", n), ca.MX.sym("lam_a0", m), ca.MX.sym("lam_x0", n)
        lbx = ca.DM.ones(n) * -np.inf
        ubx = ca.DM.ones(n) * np.inf
        sol = self._conic(h=h, g=g, a=am, lba=lba, uba=uba, lbx=lbx, ubx=ubx, x0=x0,
                          lam_a0=lam_a0, lam_x0=lam_x0)
        self._function = ca.Function("mpc_qp_solve", [h, g, am, lba, uba, x0, lam_a0, lam_x0],
                                     [sol["x"], sol["lam_a"]])
        self._h = self._h_full.data.copy()
        self._g = np.zeros(n)
        self._a = np.zeros(a.nnz)
        self._lba, self._uba = np.zeros(m), np.zeros(m)
        self._x0, self._lam_a0, self._lam_x0 = np.zeros(n), np.zeros(m), np.zeros(n)
        self._x, self._lam_a = np.zeros(n), np.zeros(m)
        self._buffer, self._evaluate = self._function.buffer()
        for i, array in enumerate((self._h, self._g, self._a, self._lba, self._uba, self._x0,
                                   self._lam_a0, self._lam_x0)):
            # CasADi's type stubs ask for a size; the binding takes it from the buffer.
            self._buffer.set_arg(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        self._buffer.set_res(0, memoryview(self._x))  # type: ignore[call-arg, arg-type]
        self._buffer.set_res(1, memoryview(self._lam_a))  # type: ignore[call-arg, arg-type]

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` warm-started from ``x0`` / ``y0`` (see :meth:`QpBackend.solve`).

        Parameters
        ----------
        qp
            The QP.
        x0, y0
            Primal and dual warm start, or None (zeros).

        Returns
        -------
        QpSolution
            The solution.
        """
        self._h[:] = qp.P.data[self._h_source]
        self._g[:] = qp.q
        self._a[:] = qp.A.data
        self._lba[:] = qp.lower
        self._uba[:] = qp.upper
        if x0 is not None and y0 is not None:
            self._x0[:] = x0
            self._lam_a0[:] = y0
        else:
            self._x0[:] = 0.0
            self._lam_a0[:] = 0.0
        start = time.perf_counter()
        self._evaluate()
        elapsed = time.perf_counter() - start
        stats = self._buffer.stats()
        raw = str(stats.get("return_status", "unknown"))
        status = _CASADI_OSQP_STATUS.get(raw, SolverStatus.FAILED)
        solved = status.usable and bool(np.isfinite(self._x).all())
        return QpSolution(
            x=self._x.copy() if solved else None,
            y=self._lam_a.copy() if solved else None,
            status=status if solved or not status.usable else SolverStatus.FAILED,
            detail="" if status is not SolverStatus.FAILED else raw,
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=elapsed,
        )


_CASADI_OSQP_STATUS = {
    "solved": SolverStatus.SOLVED, "solved inaccurate": SolverStatus.SOLVED_INACCURATE,
    "primal infeasible": SolverStatus.INFEASIBLE, "dual infeasible": SolverStatus.DUAL_INFEASIBLE,
    "maximum iterations reached": SolverStatus.MAX_ITERATIONS,
    "run time limit reached": SolverStatus.TIME_LIMIT,
}
