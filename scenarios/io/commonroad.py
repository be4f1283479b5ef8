"""CommonRoad XML scenarios (extra ``commonroad``), read and written by :mod:`scenarios.commonroad_io`.

The conversion module is imported on the first file, so registering the format costs nothing
and a machine without commonroad-io gets the extra's install hint only when it reads one.
"""

from __future__ import annotations

from pathlib import Path

from scenarios.io import ScenarioFormat, register_format
from scenarios.spec import ScenarioSpec

__all__ = ["read_commonroad_scenario", "write_commonroad_scenario"]


def read_commonroad_scenario(path: Path) -> ScenarioSpec:
    """A CommonRoad XML as a scenario (:func:`scenarios.commonroad_io.load_commonroad`)."""
    from scenarios.commonroad_io import load_commonroad

    return load_commonroad(path)


def write_commonroad_scenario(spec: ScenarioSpec, path: Path) -> Path:
    """Write ``spec`` as a CommonRoad XML (:func:`scenarios.commonroad_io.save_commonroad`)."""
    from scenarios.commonroad_io import save_commonroad

    return save_commonroad(spec, path)


register_format(ScenarioFormat("commonroad", (".xml",), "a CommonRoad scenario (XML)",
                               read=read_commonroad_scenario, write=write_commonroad_scenario))
