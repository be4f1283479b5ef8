"""The project's own scenario files: TOML and JSON documents of :meth:`ScenarioSpec.to_dict`."""

from __future__ import annotations

from pathlib import Path

from preempt_base import ScenarioFileError
from preempt_base.atomic import atomic_write_text
from preempt_base.json_output import to_json
from scenarios import _toml
from scenarios.documents import read_document
from scenarios.io import ScenarioFormat, register_format
from scenarios.spec import ScenarioSpec, scenario_from_dict

__all__ = ["read_document_scenario", "write_json_scenario", "write_toml_scenario"]


def read_document_scenario(path: Path) -> ScenarioSpec:
    """A scenario from a TOML or JSON document (the layout :meth:`ScenarioSpec.to_dict` writes).

    Raises
    ------
    ScenarioFileError
        If the file is missing, not valid TOML/JSON, or a field is missing or out of range (the
        message names the file and the field).
    """
    data = read_document(path, "scenario file")
    if not isinstance(data, dict):
        raise ScenarioFileError(f"{path}: top level must be a table/object, got {type(data).__name__}")
    return scenario_from_dict(data, path)


def write_toml_scenario(spec: ScenarioSpec, path: Path) -> Path:
    """Write ``spec`` as TOML, atomically; returns the path."""
    return atomic_write_text(path, _toml.dumps(spec.to_dict()))


def write_json_scenario(spec: ScenarioSpec, path: Path) -> Path:
    """Write ``spec`` as strict JSON (``null`` for an undefined number), atomically; returns the path."""
    return atomic_write_text(path, to_json(spec.to_dict(), indent=2) + "\n")


register_format(ScenarioFormat("toml", (".toml",), "the project's scenario file (TOML)",
                               read=read_document_scenario, write=write_toml_scenario))
register_format(ScenarioFormat("json", (".json",), "the project's scenario file (JSON)",
                               read=read_document_scenario, write=write_json_scenario))
