"""``osqp-setup-every-cycle``: OSQP set up from freshly assembled matrices every cycle (for comparison)."""

from __future__ import annotations

import time

import numpy as np
import osqp
import scipy.sparse as sp

from planner.mpc.backends.base import QpBackend, QpSolution, register_backend
from planner.mpc.backends.osqp_ import OsqpOptions, osqp_solution
from planner.mpc.qp import QpData
from planner.mpc.settings import MpcSettings

__all__ = ["OsqpSetupEveryCycleBackend"]


@register_backend("osqp-setup-every-cycle")
class OsqpSetupEveryCycleBackend(QpBackend):
    """OSQP set up from freshly assembled matrices every cycle, without warm start.

    This is how several production stacks call OSQP; it is kept for comparison. Its options are
    OSQP's (:class:`~planner.mpc.backends.osqp_.OsqpOptions`), with OSQP's warm start off.

    Parameters
    ----------
    settings
        The MPC's settings.
    qp
        A QP of the pattern.
    option
        Unused (the name takes no option).
    """

    supports_warm_start = False
    options_type = OsqpOptions

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        super().__init__(settings, qp, option)
        self.solver_options: OsqpOptions = OsqpOptions.from_settings(settings)

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` from scratch (the warm start is not used; see :meth:`QpBackend.solve`).

        Parameters
        ----------
        qp
            The QP.
        x0, y0
            Ignored.

        Returns
        -------
        QpSolution
            The solution; its time includes the set-up.
        """
        # Assemble both matrices from (row, column, value) triplets, as such stacks do per cycle.
        p_coo, a_coo = qp.P.tocoo(), qp.A.tocoo()
        p_matrix = sp.coo_matrix((p_coo.data, (p_coo.row, p_coo.col)), shape=qp.P.shape).tocsc()
        a_matrix = sp.coo_matrix((a_coo.data, (a_coo.row, a_coo.col)), shape=qp.A.shape).tocsc()
        solver = osqp.OSQP()
        keywords = self.solver_options.setup_keywords(warm_starting=False)
        start = time.perf_counter()  # the set-up is part of this backend's solve
        solver.setup(p_matrix, qp.q.copy(), a_matrix, qp.lower.copy(), qp.upper.copy(), **keywords)
        result = solver.solve(raise_error=False)
        elapsed = time.perf_counter() - start
        return osqp_solution(result.info.status_val, result.x, result.y, int(result.info.iter),
                             elapsed)
