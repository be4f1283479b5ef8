"""``piqp``: the PIQP interior-point solver with a persistent workspace, updated in place.

The single-variable rows become variable bounds. Interior-point, so no warm start, but its
iteration count hardly depends on the active set (8-25 on the captured hard QPs, where ADMM
needs hundreds).
"""

from __future__ import annotations

import importlib.util
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from planner.mpc.backends.base import BackendOptions, QpBackend, QpSolution, register_backend, require_int
from planner.mpc.plan import SolverStatus
from planner.mpc.qp import QpData
from planner.mpc.settings import MpcSettings
from preempt_base import SolverError
from preempt_base.validation import require_range

__all__ = ["PiqpBackend", "PiqpOptions"]

_PIQP_MAX_ITER = 500  # an interior-point method that has not converged by then will not


@dataclass(frozen=True)
class PiqpOptions(BackendOptions):
    """PIQP's settings as the MPC uses them (taken from :class:`~planner.mpc.MpcSettings`)."""

    eps_abs: float = 1e-8
    """Absolute tolerance on the residuals and the duality gap (``MpcSettings.piqp_eps_abs``)."""
    eps_rel: float = 1e-9
    """Relative tolerance on the residuals and the duality gap (``MpcSettings.piqp_eps_rel``)."""
    max_iter: int = _PIQP_MAX_ITER
    """Iteration limit: ``MpcSettings.max_iter``, at most 500."""

    def __post_init__(self) -> None:
        require_range("eps_abs", self.eps_abs, 0.0, 1.0)
        require_range("eps_rel", self.eps_rel, 0.0, 1.0, low_inclusive=True)
        require_int("max_iter", self.max_iter, 1, _PIQP_MAX_ITER)

    @classmethod
    def from_settings(cls, settings: MpcSettings) -> PiqpOptions:
        """PIQP's options of ``settings``.

        Parameters
        ----------
        settings
            The MPC's settings.

        Returns
        -------
        PiqpOptions
            The options.
        """
        return cls(eps_abs=settings.piqp_eps_abs, eps_rel=settings.piqp_eps_rel,
                   max_iter=min(settings.max_iter, _PIQP_MAX_ITER))


def _row_submatrix(matrix: sp.csc_matrix, rows: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """The rows ``rows`` of a CSC matrix as CSC, and where its values come from in ``.data``."""
    labelled = sp.csc_matrix((np.arange(1, matrix.nnz + 1, dtype=float), matrix.indices,
                              matrix.indptr), shape=matrix.shape)
    sub = labelled.tocsr()[rows].tocsc()
    sub.sort_indices()
    source = sub.data.astype(np.intp) - 1
    sub.data = matrix.data[source]
    return sub, source


@register_backend("piqp")
class PiqpBackend(QpBackend):
    """PIQP (proximal interior point) with a persistent workspace, updated in place.

    The constraint rows are split once, from the pattern: rows with ``l == u`` are equalities,
    rows with a single unit entry are variable bounds (the MPC's input, state and slack limits),
    the rest two-sided inequalities. An interior-point method does not use a warm start; its
    iteration count barely depends on the active set, which is what bounds the cycle when the
    active set changes (ADMM then needs hundreds of iterations).

    Parameters
    ----------
    settings
        The MPC's settings (:class:`PiqpOptions` are taken from them).
    qp
        A QP of the pattern; the workspace is set up on it.
    option
        Unused (the name takes no option).
    """

    supports_warm_start = False

    @classmethod
    def available(cls) -> bool:
        """True when the piqp package is installed.

        Returns
        -------
        bool
            Whether ``piqp`` can be imported.
        """
        return importlib.util.find_spec("piqp") is not None

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        super().__init__(settings, qp, option)
        self.solver_options: PiqpOptions = PiqpOptions.from_settings(settings)
        opts = self.solver_options
        try:
            import piqp
        except ImportError as error:  # pragma: no cover - depends on the installation
            raise SolverError('the piqp backend needs PIQP: pip install "preemptive-planner[crosscheck]"'
                              ) from error
        self._piqp = piqp
        a = qp.A.tocsr()
        counts = np.diff(a.indptr)
        first = a.indptr[:-1]
        unit = np.zeros(a.shape[0], dtype=bool)
        has = counts == 1
        unit[has] = a.data[first[has]] == 1.0
        equal = (qp.lower == qp.upper) & ~unit
        general = ~equal & ~unit
        self._equal, self._general = np.flatnonzero(equal), np.flatnonzero(general)
        self._bound_rows = np.flatnonzero(unit)
        self._bound_cols = a.indices[first[unit]]
        # One bound row per variable (the MPC's layout) is a plain scatter; several need the
        # tightest of them (ufunc.at, several times slower).
        self._one_row_per_bound = bool(np.unique(self._bound_cols).size == self._bound_cols.size)
        self._a_eq, self._eq_source = _row_submatrix(qp.A, self._equal)
        self._g, self._g_source = _row_submatrix(qp.A, self._general)
        self._p = qp.P.copy()
        self._solver = piqp.SparseSolver()
        st = self._solver.settings
        st.verbose = False
        st.max_iter = opts.max_iter
        st.eps_abs = st.eps_duality_gap_abs = opts.eps_abs
        st.eps_rel = st.eps_duality_gap_rel = opts.eps_rel
        st.compute_timings = True
        # The equilibration from the set-up is kept on updates: the QPs share their sparsity and
        # scales (the controller sets up on a nominal one). Measured on the learned closed loop
        # (8 scenarios x 3 seeds): the same iterations and hand-overs (197 vs 198), about 0.1 ms
        # less per hand-over and a p99 cycle 0.1-0.2 ms lower.
        st.preconditioner_reuse_on_update = True
        self._solver.setup(self._p, qp.q.copy(), self._a_eq, qp.lower[self._equal].copy(),
                           self._g, *self._general_bounds(qp), *self._variable_bounds(qp))
        # The workspace holds this QP: its first solve needs no update.
        self._setup_qp: QpData | None = qp

    def _general_bounds(self, qp: QpData) -> tuple[np.ndarray, np.ndarray]:
        return qp.lower[self._general].copy(), qp.upper[self._general].copy()

    def _variable_bounds(self, qp: QpData) -> tuple[np.ndarray, np.ndarray]:
        lower = np.full(self.n_variables, -np.inf)
        upper = np.full(self.n_variables, np.inf)
        if self._one_row_per_bound:
            lower[self._bound_cols] = qp.lower[self._bound_rows]
            upper[self._bound_cols] = qp.upper[self._bound_rows]
        else:
            np.maximum.at(lower, self._bound_cols, qp.lower[self._bound_rows])
            np.minimum.at(upper, self._bound_cols, qp.upper[self._bound_rows])
        return lower, upper

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` (an interior-point method: no warm start; see :meth:`QpBackend.solve`).

        Parameters
        ----------
        qp
            The QP.
        x0, y0
            Ignored.

        Returns
        -------
        QpSolution
            The solution, multipliers in OSQP's convention.
        """
        begin = time.perf_counter()
        if qp is self._setup_qp:
            self._setup_qp = None
        else:
            self._a_eq.data[:] = qp.A.data[self._eq_source]
            self._g.data[:] = qp.A.data[self._g_source]
            h_l, h_u = self._general_bounds(qp)
            x_l, x_u = self._variable_bounds(qp)
            p_matrix = None
            # Compared, not taken from ``qp.P_changed``: that flag is relative to the builder's
            # previous QP, and a hybrid backend hands PIQP only some of them.
            if not np.array_equal(self._p.data, qp.P.data):
                self._p.data[:] = qp.P.data
                p_matrix = self._p
            self._solver.update(P=p_matrix, c=qp.q, A=self._a_eq, b=qp.lower[self._equal],
                                G=self._g, h_l=h_l, h_u=h_u, x_l=x_l, x_u=x_u)
        start = time.perf_counter()
        status = self._solver.solve()
        elapsed = time.perf_counter() - start
        result = self._solver.result
        solved = status == self._piqp.PIQP_SOLVED
        x = np.array(result.x) if solved else None
        if x is not None and not np.isfinite(x).all():
            x, solved = None, False
        y = None
        if solved:
            # Multipliers in OSQP's convention (one per row of l <= Az <= u, positive where the
            # upper bound is active), checked against stationarity P z + q + A'y = 0.
            y = np.zeros(self.n_constraints)
            y[self._equal] = result.y
            y[self._general] = np.asarray(result.z_u) - np.asarray(result.z_l)
            y[self._bound_rows] = (np.asarray(result.z_bu) - np.asarray(result.z_bl))[self._bound_cols]
        return QpSolution(
            x=x, y=y,
            status=SolverStatus.SOLVED if solved else (
                SolverStatus.MAX_ITERATIONS if status == self._piqp.PIQP_MAX_ITER_REACHED
                else SolverStatus.FAILED),
            iterations=int(result.info.iter),
            solve_time_s=elapsed,
            detail="" if solved else str(status),
            update_time_s=start - begin,
        )
