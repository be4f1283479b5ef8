"""Each backend's options: taken from the MPC's settings field by field, checked when built."""

from __future__ import annotations

import dataclasses

import numpy as np
import osqp
import pytest

from planner import MpcSettings
from planner.mpc import (
    BACKENDS,
    BackendOptions,
    CasadiOsqpBackend,
    OsqpBackend,
    OsqpPiqpBackend,
    OsqpSetupEveryCycleBackend,
    PiqpBackend,
    QpBackend,
    QpsolversBackend,
)
from planner.mpc.backends import (
    CasadiOsqpOptions,
    OsqpOptions,
    OsqpPiqpOptions,
    PiqpOptions,
    QpsolversOptions,
)
from preempt_base import InvalidInputError

# Settings with every solver field away from its default, so that a field taken from the wrong
# setting (or from a default) shows.
SETTINGS = MpcSettings(eps_abs=2e-4, eps_rel=3e-4, polishing=False, max_iter=321, check_termination=7,
                       osqp_scaling=4, osqp_rho=0.3, osqp_adaptive_rho=False, osqp_check_dualgap=False,
                       time_limit_s=0.02, warm_start=False, osqp_corner_row_weight=2.0,
                       max_iter_after_handover=17, piqp_eps_abs=1e-6, piqp_eps_rel=1e-7)

# The reference: which MpcSettings field each option comes from, written out independently.
SOURCES = {
    OsqpOptions: {"eps_abs": "eps_abs", "eps_rel": "eps_rel", "polishing": "polishing",
                  "max_iter": "max_iter", "check_termination": "check_termination",
                  "scaling": "osqp_scaling", "rho": "osqp_rho", "adaptive_rho": "osqp_adaptive_rho",
                  "check_dualgap": "osqp_check_dualgap", "time_limit_s": "time_limit_s",
                  "warm_start": "warm_start", "corner_row_weight": "osqp_corner_row_weight"},
    CasadiOsqpOptions: {"eps_abs": "eps_abs", "eps_rel": "eps_rel", "polishing": "polishing",
                        "max_iter": "max_iter", "warm_start": "warm_start"},
    PiqpOptions: {"eps_abs": "piqp_eps_abs", "eps_rel": "piqp_eps_rel", "max_iter": "max_iter"},
    OsqpPiqpOptions: {"max_iter": "max_iter", "max_iter_after_handover": "max_iter_after_handover"},
    QpsolversOptions: {"eps_abs": "eps_abs", "eps_rel": "eps_rel", "polishing": "polishing",
                       "max_iter": "max_iter"},
}


@pytest.mark.parametrize("options_type", list(SOURCES), ids=lambda t: t.__name__)
def test_options_come_from_their_settings_field_by_field(options_type: type[BackendOptions]) -> None:
    options = options_type.from_settings(SETTINGS)
    assert {f.name for f in dataclasses.fields(options)} == set(SOURCES[options_type])
    for name, source in SOURCES[options_type].items():
        assert getattr(options, name) == getattr(SETTINGS, source), name


def test_piqp_iterations_are_capped_at_500() -> None:
    assert PiqpOptions.from_settings(MpcSettings(max_iter=4000)).max_iter == 500


@pytest.mark.parametrize("backend", [OsqpBackend, CasadiOsqpBackend, PiqpBackend, OsqpPiqpBackend,
                                     OsqpSetupEveryCycleBackend, QpsolversBackend], ids=lambda b: b.name)
def test_every_registered_backend_names_its_options(backend: type[QpBackend]) -> None:
    assert BACKENDS.get(backend.name) is backend
    assert issubclass(backend.options_type, BackendOptions)
    assert dataclasses.is_dataclass(backend.options_type)
    assert backend.options_type.__dataclass_params__.frozen  # type: ignore[attr-defined]


@pytest.mark.parametrize(("options_type", "field", "value", "message"), [
    (OsqpOptions, "eps_abs", 0.0, r"eps_abs must lie in \(0, 1\]"),
    (OsqpOptions, "max_iter", 0, r"max_iter must be an integer in \[1, 10000000\]"),
    (OsqpOptions, "check_termination", 2.5, r"check_termination must be an integer"),
    (OsqpOptions, "scaling", True, r"scaling must be an integer"),
    (OsqpOptions, "rho", -1.0, r"rho must lie in \(0, 1e\+06\]"),
    (OsqpOptions, "time_limit_s", 61.0, r"time_limit_s must lie in \[0, 60\] s"),
    (OsqpOptions, "corner_row_weight", float("nan"), r"corner_row_weight"),
    (OsqpOptions, "warm_start", 1, r"warm_start must be True or False"),
    (CasadiOsqpOptions, "eps_rel", 2.0, r"eps_rel must lie in \[0, 1\]"),
    (CasadiOsqpOptions, "polishing", "yes", r"polishing must be True or False"),
    (PiqpOptions, "max_iter", 501, r"max_iter must be an integer in \[1, 500\]"),
    (PiqpOptions, "eps_abs", -1e-9, r"eps_abs must lie in \(0, 1\]"),
    (OsqpPiqpOptions, "max_iter_after_handover", 0, r"max_iter_after_handover must be an integer"),
    (QpsolversOptions, "max_iter", -3, r"max_iter must be an integer"),
])
def test_options_are_checked_when_built(options_type: type[BackendOptions], field: str, value: object,
                                        message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        options_type(**{field: value})  # type: ignore[call-arg]


def test_osqp_setup_keywords_are_osqps_own_settings() -> None:
    keywords = OsqpOptions.from_settings(SETTINGS).setup_keywords()
    assert keywords == {"verbose": False, "eps_abs": 2e-4, "eps_rel": 3e-4, "polishing": False,
                        "max_iter": 321, "check_termination": 7, "scaling": 4, "rho": 0.3,
                        "adaptive_rho": False, "check_dualgap": False, "warm_starting": False,
                        "time_limit": 0.02}
    assert "time_limit" not in OsqpOptions().setup_keywords()  # 0 means no limit
    # OSQP itself accepts every keyword (an unknown one would raise).
    solver = osqp.OSQP()
    import scipy.sparse as sp

    solver.setup(sp.csc_matrix(np.eye(1)), np.zeros(1), sp.csc_matrix(np.eye(1)), -np.ones(1),
                 np.ones(1), **keywords)
    assert solver.settings.max_iter == 321 and solver.settings.check_termination == 7


def test_qpsolvers_runs_osqp_at_the_mpcs_tolerances_and_others_tight() -> None:
    options = QpsolversOptions.from_settings(SETTINGS)
    assert options.tolerances("osqp") == {"eps_abs": 2e-4, "eps_rel": 3e-4, "polishing": False,
                                          "max_iter": 321}
    assert options.tolerances("piqp")["eps_abs"] == 1e-10
    assert options.tolerances("no-such-solver") == {}
