"""``osqp-piqp``: OSQP capped at ``max_iter`` iterations, PIQP for the QPs it does not finish.

The planner's default: a bounded cycle, exact plans where the active set changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.mpc.backends.base import BackendOptions, QpBackend, QpSolution, register_backend, require_int
from planner.mpc.backends.osqp_ import OsqpBackend
from planner.mpc.backends.piqp_ import PiqpBackend
from planner.mpc.plan import SolverStatus
from planner.mpc.qp import QpData
from planner.mpc.settings import MpcSettings

__all__ = ["OsqpPiqpBackend", "OsqpPiqpOptions"]


@dataclass(frozen=True)
class OsqpPiqpOptions(BackendOptions):
    """OSQP's iteration limits in the hybrid (taken from :class:`~planner.mpc.MpcSettings`).

    Each solver's own options are :class:`~planner.mpc.backends.osqp_.OsqpOptions` and
    :class:`~planner.mpc.backends.piqp_.PiqpOptions`.
    """

    max_iter: int = 4000
    """OSQP's iterations before a QP goes to PIQP (``MpcSettings.max_iter``)."""
    max_iter_after_handover: int = 25
    """OSQP's iterations right after a hand-over, until it solves a QP within them again
    (``MpcSettings.max_iter_after_handover``)."""

    def __post_init__(self) -> None:
        require_int("max_iter", self.max_iter, 1, 10_000_000)
        require_int("max_iter_after_handover", self.max_iter_after_handover, 1, 10_000_000)

    @classmethod
    def from_settings(cls, settings: MpcSettings) -> OsqpPiqpOptions:
        """The hybrid's options of ``settings``.

        Parameters
        ----------
        settings
            The MPC's settings.

        Returns
        -------
        OsqpPiqpOptions
            The options.
        """
        return cls(max_iter=settings.max_iter, max_iter_after_handover=settings.max_iter_after_handover)


@register_backend("osqp-piqp")
class OsqpPiqpBackend(QpBackend):
    """OSQP (warm-started ADMM) with an iteration cap, and PIQP for the QPs it does not finish.

    ADMM is fastest while the active set stays put, which is most cycles, and slow exactly when
    it changes (a pedestrian steps out, slack becomes active: hundreds to thousands of
    iterations, and centimetres from the exact answer when stopped early). An interior-point
    method needs 10-50 iterations whatever the active set. So OSQP runs up to
    ``settings.max_iter`` iterations; a QP it has not solved by then (or solved only
    inaccurately) is handed to PIQP from scratch, whose multipliers then warm-start OSQP's next
    cycle. :attr:`handovers` counts the hand-overs; the solution's ``detail`` says ``piqp``.

    Parameters
    ----------
    settings
        The MPC's settings (each solver takes its options from them, the hand-over its
        :class:`OsqpPiqpOptions`).
    qp
        A QP of the pattern; both workspaces are set up on it.
    option
        Unused (the name takes no option).
    """

    supports_warm_start = True
    hands_over = True
    options_type = OsqpPiqpOptions

    @classmethod
    def available(cls) -> bool:
        """True when PIQP is installed.

        Returns
        -------
        bool
            Whether PIQP can be imported.
        """
        return PiqpBackend.available()

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        super().__init__(settings, qp, option)
        self.solver_options: OsqpPiqpOptions = OsqpPiqpOptions.from_settings(settings)
        self._osqp = OsqpBackend(settings, qp)
        # Both workspaces are built here (PIQP's costs about as much as OSQP's, 1 ms at N = 50),
        # which the controller does before the closed loop starts, so that the first hand-over
        # of a run costs no more than the others.
        self._piqp = PiqpBackend(settings, qp)
        self.handovers = 0
        """QPs handed to PIQP so far."""
        self.solves = 0
        """QPs solved so far."""
        self._short = False  # OSQP on its short limit (after a hand-over)

    @property
    def after_handover(self) -> bool:
        """True right after a hand-over (OSQP on ``settings.max_iter_after_handover``).

        Until OSQP solves a QP within that limit again.
        """
        return self._short

    def restart(self) -> bool:
        """Restart OSQP (see :meth:`OsqpBackend.restart`); PIQP keeps nothing between solves.

        Returns
        -------
        bool
            True (OSQP can).
        """
        self._limit(short=False)
        return self._osqp.restart()

    def _limit(self, short: bool) -> None:
        if short != self._short:
            opts = self.solver_options
            self._osqp.set_max_iter(opts.max_iter_after_handover if short else opts.max_iter)
            self._short = short

    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve ``qp`` warm-started from ``x0`` / ``y0`` (see :meth:`QpBackend.solve`).

        After a hand-over OSQP gets ``settings.max_iter_after_handover`` iterations, until it
        solves a QP within them again.

        Parameters
        ----------
        qp
            The QP.
        x0, y0
            OSQP's primal and dual warm start, or None.

        Returns
        -------
        QpSolution
            OSQP's solution, or PIQP's (``detail == "piqp"``).
        """
        self.solves += 1
        first = self._osqp.solve(qp, x0, y0)
        if first.status is SolverStatus.SOLVED:
            self._limit(short=False)
            return first
        return self.hand_over(qp, first)

    def continue_solve(self, first: QpSolution, max_iter: int) -> QpSolution:
        """OSQP's ``first`` solution continued at 10x tighter tolerances (the controller's hook).

        See :meth:`OsqpBackend.refine`; iterations and times of both are summed, ``detail`` says
        ``refined``.

        Parameters
        ----------
        first
            OSQP's solution to continue.
        max_iter
            Most further iterations.

        Returns
        -------
        QpSolution
            The refined solution.
        """
        more = self._osqp.refine(0.1, max_iter)
        return QpSolution(more.x, more.y, more.status, first.iterations + more.iterations,
                          first.solve_time_s + more.solve_time_s,
                          detail="refined" if more.status.usable else more.detail,
                          update_time_s=first.update_time_s)

    def hand_over(self, qp: QpData, first: QpSolution | None = None) -> QpSolution:
        """Solve ``qp`` with PIQP, after OSQP's ``first`` attempt or (None) without one.

        Used when OSQP did not solve it, when the caller rejects its solution, or when the
        caller knows that OSQP would need hundreds of iterations; iterations and times of both
        attempts are summed. Either way OSQP is on its short limit from the next QP.

        Parameters
        ----------
        qp
            The QP.
        first
            OSQP's attempt, or None when OSQP did not see the QP.

        Returns
        -------
        QpSolution
            PIQP's solution.
        """
        self.handovers += 1
        if first is None:
            self.solves += 1
            self._osqp.skip(qp)
            first = QpSolution(None, None, SolverStatus.UNSOLVED, 0, 0.0)
        self._limit(short=True)
        second = self._piqp.solve(qp)
        iterations = first.iterations + second.iterations if first.iterations >= 0 else second.iterations
        return QpSolution(second.x, second.y, second.status, iterations,
                          first.solve_time_s + second.solve_time_s,
                          detail="piqp" if second.status.usable else second.detail,
                          update_time_s=first.update_time_s + second.update_time_s)
