"""QP backends: each is built once for a sparsity pattern and then updated in place every cycle.

One module per backend (qpsolvers' layout), each with its own frozen options dataclass:

* ``osqp`` (:mod:`.osqp_`): osqp-python with a persistent workspace (vectors and matrix values
  updated, primal and dual warm start);
* ``casadi-osqp`` (:mod:`.casadi_osqp`): CasADi's conic interface with its OSQP plugin, wrapped
  in one CasADi function called through a zero-copy buffer;
* ``piqp`` (:mod:`.piqp_`): the PIQP interior-point solver with a persistent workspace;
* ``osqp-piqp`` (:mod:`.osqp_piqp`): OSQP capped at ``max_iter`` iterations, PIQP for the QPs
  it does not finish (the planner's default);
* ``osqp-setup-every-cycle`` (:mod:`.osqp_setup_every_cycle`): OSQP set up from scratch every
  cycle (how several stacks call it);
* ``qpsolvers:<solver>`` (:mod:`.qpsolvers_`): any solver that qpsolvers reaches (for
  cross-checks; no warm start).

The base class, its result and the registry are in :mod:`.base`. A new backend is one module
with a :class:`QpBackend` subclass decorated with :func:`register_backend`.
"""

from planner.mpc.backends.base import (
    BACKENDS,
    BackendOptions,
    QpBackend,
    QpSolution,
    available_backends,
    check_backend_name,
    make_backend,
    register_backend,
)
from planner.mpc.backends.casadi_osqp import CasadiOsqpBackend, CasadiOsqpOptions
from planner.mpc.backends.osqp_ import OsqpBackend, OsqpOptions
from planner.mpc.backends.osqp_piqp import OsqpPiqpBackend, OsqpPiqpOptions
from planner.mpc.backends.osqp_setup_every_cycle import OsqpSetupEveryCycleBackend
from planner.mpc.backends.piqp_ import PiqpBackend, PiqpOptions
from planner.mpc.backends.qpsolvers_ import QpsolversBackend, QpsolversOptions, exact_qp_solution

__all__ = [
    "BACKENDS",
    "BackendOptions",
    "CasadiOsqpBackend",
    "CasadiOsqpOptions",
    "OsqpBackend",
    "OsqpOptions",
    "OsqpPiqpBackend",
    "OsqpPiqpOptions",
    "OsqpSetupEveryCycleBackend",
    "PiqpBackend",
    "PiqpOptions",
    "QpBackend",
    "QpSolution",
    "QpsolversBackend",
    "QpsolversOptions",
    "available_backends",
    "check_backend_name",
    "exact_qp_solution",
    "make_backend",
    "register_backend",
]
