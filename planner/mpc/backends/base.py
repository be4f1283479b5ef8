"""The backend base class, its result, the options base class and the registry of backends.

A backend is one :class:`QpBackend` subclass in a module of its own, decorated with
:func:`register_backend`; nothing else lists the names (:func:`available_backends`,
:func:`make_backend` and the settings' validation read the registry). Each backend takes what
it needs from :class:`~planner.mpc.MpcSettings` into a frozen options dataclass of its own
(a :class:`BackendOptions` subclass), so the solver's settings are checked and named in one
place per solver.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, TypeVar

import numpy as np

from planner.mpc.plan import SolverStatus
from planner.mpc.qp import QpData
from planner.mpc.settings import MpcSettings
from preempt_base import InvalidInputError, Registry

__all__ = [
    "BACKENDS",
    "BackendOptions",
    "QpBackend",
    "QpSolution",
    "available_backends",
    "check_backend_name",
    "make_backend",
    "register_backend",
    "require_bool",
    "require_int",
]


def require_int(name: str, value: int, low: int, high: int) -> int:
    """``value`` when it is an integer in ``[low, high]``, else :class:`InvalidInputError`.

    Parameters
    ----------
    name
        The option's name, for the message.
    value
        The value to check.
    low, high
        The smallest and largest value allowed.

    Returns
    -------
    int
        ``value``.
    """
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise InvalidInputError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
    return value


def require_bool(name: str, value: bool) -> bool:
    """``value`` when it is True or False, else :class:`InvalidInputError`.

    Parameters
    ----------
    name
        The option's name, for the message.
    value
        The value to check.

    Returns
    -------
    bool
        ``value``.
    """
    if not isinstance(value, bool):
        raise InvalidInputError(f"{name} must be True or False, got {value!r}")
    return value


@dataclass(frozen=True)
class BackendOptions:
    """Base of a backend's options: what the solver is told, taken from the MPC's settings."""

    @classmethod
    def from_settings(cls, settings: MpcSettings) -> BackendOptions:
        """The options a backend of these settings uses.

        Parameters
        ----------
        settings
            The MPC's settings.

        Returns
        -------
        BackendOptions
            The options (a backend without options of its own has none to take).
        """
        return cls()


@dataclass(frozen=True)
class QpSolution:
    """What a backend returns for one QP."""

    x: np.ndarray | None
    """Primal solution, shape (n,), or None when the solver produced none."""
    y: np.ndarray | None
    """Constraint multipliers, shape (m,), or None when not available."""
    status: SolverStatus
    """How the solve ended."""
    iterations: int
    """Solver iterations (-1 when the backend does not report them)."""
    solve_time_s: float
    """Wall time of the call that solves the QP (after its values are handed over) [s]."""
    detail: str = ""
    """More about the solve: the exception type of a :attr:`SolverStatus.SOLVER_ERROR`, or
    ``piqp`` when a hybrid backend handed the QP over."""
    update_time_s: float = 0.0
    """Time spent handing the new values to the solver's workspace [s] (OSQP refactorises its
    KKT matrix there when the constraint matrix changed)."""


class QpBackend(ABC):
    """A QP solver bound to one sparsity pattern; :meth:`solve` updates values in place.

    Subclasses are registered with :func:`register_backend`. A backend whose name takes an
    option (``qpsolvers:<solver>``) sets :attr:`takes_option` and lists the options that work
    here in :meth:`options`. A backend with settings of its own names their dataclass in
    :attr:`options_type`; the instance's :attr:`solver_options` holds them.

    Parameters
    ----------
    settings
        The MPC's settings (the backend takes its options from them).
    qp
        A QP of the sparsity pattern the backend is bound to.
    option
        The part of the name after ``:`` for a :attr:`takes_option` backend, else None.
    """

    name: str = ""
    """Registered name (set by :func:`register_backend`)."""
    supports_warm_start: bool = False
    """True when :meth:`solve` uses the primal/dual warm start it is given."""
    takes_option: bool = False
    """True when the backend is named ``<name>:<option>``."""
    options_type: ClassVar[type[BackendOptions]] = BackendOptions
    """The dataclass of this backend's options (:meth:`BackendOptions.from_settings`)."""

    def __init__(self, settings: MpcSettings, qp: QpData, option: str | None = None) -> None:
        self.settings = settings
        self.solver_options = self.options_type.from_settings(settings)
        self.n_variables = qp.P.shape[0]
        self.n_constraints = qp.A.shape[0]
        self.option = option

    @classmethod
    def available(cls) -> bool:
        """True when the backend can be built in this installation.

        Returns
        -------
        bool
            Whether its solver is installed.
        """
        return True

    @classmethod
    def options(cls) -> tuple[str, ...]:
        """The options that work here (for :attr:`takes_option` backends).

        Returns
        -------
        tuple of str
            The names after ``:`` that can be built.
        """
        return ()

    @abstractmethod
    def solve(self, qp: QpData, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> QpSolution:
        """Solve a QP of the pattern given at construction, warm-started from ``x0``/``y0``.

        Parameters
        ----------
        qp
            The QP (same sparsity as at construction).
        x0, y0
            Primal and dual warm start, or None.

        Returns
        -------
        QpSolution
            The solution and how the solve ended.
        """

    def restart(self) -> bool:
        """Forget the last iterate and whatever the solver adapted since its set-up.

        The next solve then behaves as the first one of a new backend, without the cost of a new
        set-up.

        Returns
        -------
        bool
            False when this backend cannot do that (the caller builds a new one).
        """
        return False

    # The hooks of a hybrid backend (a fast iterative solver with an exact one behind it). The
    # controller calls them on every backend; these defaults are a backend with nothing behind
    # it, so that the controller needs no test of the backend's type.
    hands_over: bool = False
    """True when the backend has an exact solver behind its own (:meth:`hand_over`): the
    controller then hands it the QPs whose active set moved and checks its solutions'
    consistency, continuing (:meth:`continue_solve`) or handing over those that fail."""

    @property
    def after_handover(self) -> bool:
        """True right after a hand-over (a hybrid backend's iterative solver on its short limit)."""
        return False

    def hand_over(self, qp: QpData, first: QpSolution | None = None) -> QpSolution:
        """Solve ``qp`` exactly, after the backend's own attempt ``first`` or without one.

        A backend with nothing behind it solves it the one way it has.

        Parameters
        ----------
        qp
            The QP.
        first
            The backend's own attempt, or None.

        Returns
        -------
        QpSolution
            The exact solver's solution.
        """
        return self.solve(qp)

    def continue_solve(self, first: QpSolution, max_iter: int) -> QpSolution:
        """``first`` continued at tighter tolerances for up to ``max_iter`` iterations.

        A backend that cannot continue a solve returns ``first``.

        Parameters
        ----------
        first
            The solution to continue.
        max_iter
            Most further iterations.

        Returns
        -------
        QpSolution
            The continued solution.
        """
        return first


_B = TypeVar("_B", bound=type[QpBackend])

BACKENDS: Registry[type[QpBackend]] = Registry("QP backend")
"""Registered backend classes by name (add one with :func:`register_backend`)."""


def register_backend(name: str) -> Callable[[_B], _B]:
    """Register a :class:`QpBackend` subclass under ``name`` (a class decorator).

    Parameters
    ----------
    name
        The backend's name (non-empty, without ``:``).

    Returns
    -------
    callable
        The decorator, which returns the class unchanged.

    Examples
    --------
    >>> @register_backend("my-solver")  # doctest: +SKIP
    ... class MySolverBackend(QpBackend):
    ...     def solve(self, qp, x0=None, y0=None): ...
    """
    if not isinstance(name, str) or not name or ":" in name:
        raise InvalidInputError(f"a backend name must be a non-empty string without ':', got {name!r}")

    def decorate(cls: _B) -> _B:
        if not (isinstance(cls, type) and issubclass(cls, QpBackend)):
            raise InvalidInputError(f"{cls!r} is not a QpBackend subclass")
        BACKENDS.add(name, cls)  # raises for a name already registered
        cls.name = name
        return cls

    return decorate


def available_backends() -> list[str]:
    """Names of the registered backends that can be built here, sorted.

    Returns
    -------
    list of str
        ``name``, or ``name:option`` for backends that take an option.
    """
    names: list[str] = []
    for name, cls in BACKENDS.items():
        if not cls.available():
            continue
        names += [f"{name}:{option}" for option in cls.options()] if cls.takes_option else [name]
    return sorted(names)


def check_backend_name(name: str) -> tuple[type[QpBackend], str | None]:
    """The backend class and option of ``name``; raises for a name that is not registered.

    Parameters
    ----------
    name
        ``name`` or ``name:option``.

    Returns
    -------
    tuple
        The class and the option (None without one).
    """
    family, _, option = str(name).partition(":")
    cls = BACKENDS.get(family)
    if cls is None or cls.takes_option != bool(option):
        raise InvalidInputError(f"unknown QP backend {name!r}; choose one of {available_backends()}")
    return cls, option or None


def make_backend(name: str, settings: MpcSettings, qp: QpData) -> QpBackend:
    """Build the backend called ``name`` for the sparsity pattern of ``qp``.

    Parameters
    ----------
    name
        A registered backend name (see :func:`available_backends`).
    settings
        The MPC's settings.
    qp
        A QP of the pattern.

    Returns
    -------
    QpBackend
        The backend, set up on ``qp``.
    """
    cls, option = check_backend_name(name)
    return cls(settings, qp, option)

