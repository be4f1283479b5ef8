"""The shared base of every package: the project's exception tree and input validation.

Every error the library raises derives from :class:`PlannerError`; bad input raises
:class:`InvalidInputError` (also a ``ValueError``), bad files :class:`ModelFileError` or
:class:`ScenarioFileError`, and outputs that cannot be written :class:`OutputError`
(:mod:`preempt_base.atomic` writes every output atomically). :mod:`preempt_base.validation` holds the
checks whose messages name the field, the value and what is allowed.
"""

from preempt_base.errors import (
    InfeasibleError,
    InvalidInputError,
    ModelFileError,
    OutputError,
    PlannerError,
    ScenarioFileError,
    SolverError,
)
from preempt_base.json_output import JsonObject, JsonValue
from preempt_base.registry import Registry
from preempt_base.validation import require_finite, require_finite_array, require_range

__all__ = [
    "InfeasibleError",
    "InvalidInputError",
    "JsonObject",
    "JsonValue",
    "ModelFileError",
    "OutputError",
    "PlannerError",
    "Registry",
    "ScenarioFileError",
    "SolverError",
    "require_finite",
    "require_finite_array",
    "require_range",
]
