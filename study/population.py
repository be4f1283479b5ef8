"""Populations of simulated drivers: a TOML config of parameter distributions and the draws.

The default config (``default_population.toml`` next to this module) is calibrated to the
paper's Table 1 and documents the source of every number. A user config has the same shape:
``[population]`` (``name``, ``description``) and one ``[parameters.<DriverParams field>]`` table
per parameter with ``distribution = "normal" | "uniform" | "constant"`` and its numbers.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from preempt_base import InvalidInputError, ScenarioFileError
from scenarios.documents import read_document
from study.driver import DriverParams

__all__ = [
    "DEFAULT_POPULATION_FILE",
    "ParameterDistribution",
    "PopulationConfig",
    "default_population_config",
    "draw_population",
    "load_population_config",
]

DEFAULT_POPULATION_FILE = "default_population.toml"
_KINDS = {"normal": ("mean", "sd"), "uniform": ("low", "high"), "constant": ("value",)}


@dataclass(frozen=True)
class ParameterDistribution:
    """How one driver parameter varies across the population."""

    distribution: str
    """``"normal"``, ``"uniform"`` or ``"constant"``."""
    mean: float = math.nan
    """Mean (normal) [parameter's unit]."""
    sd: float = math.nan
    """Standard deviation (normal), non-negative."""
    low: float = math.nan
    """Lower end (uniform)."""
    high: float = math.nan
    """Upper end (uniform)."""
    value: float = math.nan
    """The value (constant)."""
    min: float = -math.inf
    """Draws below are clipped to this (normal)."""
    max: float = math.inf
    """Draws above are clipped to this (normal)."""
    source: str = ""
    """Where the numbers come from."""

    def __post_init__(self) -> None:
        if self.distribution not in _KINDS:
            raise InvalidInputError(
                f"distribution must be one of {sorted(_KINDS)}, got {self.distribution!r}"
            )
        for key in _KINDS[self.distribution]:
            if not math.isfinite(getattr(self, key)):
                raise InvalidInputError(f"a {self.distribution} distribution needs a finite {key!r}")
        if self.distribution == "normal" and self.sd < 0:
            raise InvalidInputError(f"sd must be >= 0, got {self.sd:g}")
        if self.distribution == "uniform" and self.high < self.low:
            raise InvalidInputError(f"high must be >= low, got low={self.low:g}, high={self.high:g}")
        if self.min > self.max:
            raise InvalidInputError(f"min must be <= max, got min={self.min:g}, max={self.max:g}")

    @property
    def expected(self) -> float:
        """Central value (mean, mid-range, or the constant)."""
        if self.distribution == "normal":
            return min(max(self.mean, self.min), self.max)
        if self.distribution == "uniform":
            return 0.5 * (self.low + self.high)
        return self.value

    def draw(self, rng: np.random.Generator) -> float:
        """One value.

        Parameters
        ----------
        rng
            The random generator to draw from.
        """
        if self.distribution == "normal":
            return float(np.clip(rng.normal(self.mean, self.sd), self.min, self.max))
        if self.distribution == "uniform":
            return float(rng.uniform(self.low, self.high))
        return float(self.value)

    def to_dict(self) -> dict:
        """The fields that matter for this kind, for manifests."""
        out: dict = {"distribution": self.distribution}
        for key in (*_KINDS[self.distribution], "min", "max"):
            value = getattr(self, key)
            if math.isfinite(value):
                out[key] = value
        if self.source:
            out["source"] = self.source
        return out


@dataclass(frozen=True)
class PopulationConfig:
    """A named set of parameter distributions."""

    name: str
    """Label of the population."""
    description: str
    """What the population represents."""
    parameters: dict[str, ParameterDistribution]
    """DriverParams field name -> distribution; unlisted fields keep their defaults."""
    path: str = ""
    """File it was read from (empty for one built in code)."""

    def __post_init__(self) -> None:
        known = set(DriverParams.field_names())
        unknown = sorted(set(self.parameters) - known)
        if unknown:
            raise InvalidInputError(f"unknown driver parameters {unknown}; known: {sorted(known)}")

    def expected_params(self) -> DriverParams:
        """The driver with every parameter at its central value."""
        return DriverParams(**{k: v.expected for k, v in self.parameters.items()})

    def to_dict(self) -> dict:
        """A JSON-friendly description, for manifests and reports."""
        return {
            "name": self.name,
            "description": self.description,
            "path": self.path,
            "parameters": {k: v.to_dict() for k, v in self.parameters.items()},
        }


def load_population_config(path: str | os.PathLike) -> PopulationConfig:
    """Read a population config (TOML).

    Parameters
    ----------
    path
        A population TOML file.

    Raises
    ------
    ScenarioFileError
        If the file cannot be read or parsed, or a table or field is wrong (naming file and field).
    """
    path = Path(path)
    data = read_document(path, "population config", fmt="toml")
    return _config_from_dict(data, str(path))


def default_population_config() -> PopulationConfig:
    """The shipped population calibrated to the paper's Table 1."""
    text = resources.files("study").joinpath(DEFAULT_POPULATION_FILE).read_text(encoding="utf-8")
    return _config_from_dict(tomllib.loads(text), f"study/{DEFAULT_POPULATION_FILE}")


def _config_from_dict(data: dict, where: str) -> PopulationConfig:
    head = data.get("population", {})
    if not isinstance(head, dict):
        raise ScenarioFileError(f"{where}: field 'population' must be a table")
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise ScenarioFileError(f"{where}: field 'parameters' must be a table")
    known = set(DriverParams.field_names())
    allowed = {f.name for f in dataclasses.fields(ParameterDistribution)}
    out: dict[str, ParameterDistribution] = {}
    for name, table in params.items():
        field_name = f"parameters.{name}"
        if name not in known:
            raise ScenarioFileError(
                f"{where}: field {field_name!r}: unknown driver parameter; known: {sorted(known)}"
            )
        if not isinstance(table, dict):
            raise ScenarioFileError(f"{where}: field {field_name!r} must be a table")
        extra = sorted(set(table) - allowed)
        if extra:
            raise ScenarioFileError(
                f"{where}: field {field_name!r}: unknown keys {extra}; allowed {sorted(allowed)}"
            )
        kwargs: dict[str, Any] = {}  # str and float fields, checked one by one above
        for key, value in table.items():
            if key in ("distribution", "source"):
                if not isinstance(value, str):
                    raise ScenarioFileError(f"{where}: field '{field_name}.{key}' must be a string")
                kwargs[key] = value
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ScenarioFileError(
                    f"{where}: field '{field_name}.{key}' must be a number, got {value!r}"
                )
            else:
                kwargs[key] = float(value)
        if "distribution" not in kwargs:
            raise ScenarioFileError(f"{where}: field '{field_name}.distribution' is missing")
        try:
            out[name] = ParameterDistribution(**kwargs)
            # Check the central value is a valid driver parameter now, not at draw time.
            DriverParams(**{name: out[name].expected})
        except InvalidInputError as error:
            raise ScenarioFileError(f"{where}: field {field_name!r}: {error}") from None
    return PopulationConfig(
        str(head.get("name", Path(where).stem)), str(head.get("description", "")), out, where
    )


def draw_population(config: PopulationConfig, n_drivers: int, seed: int) -> list[DriverParams]:
    """Draw ``n_drivers`` drivers; driver ``i`` only depends on ``(seed, i)``.

    Parameters
    ----------
    config
        The population's parameter distributions.
    n_drivers
        How many drivers to draw.
    seed
        Seed of the population; driver ``i`` depends only on it and ``i``.
    """
    if not isinstance(n_drivers, int) or n_drivers < 1:
        raise InvalidInputError(f"n_drivers must be a positive integer, got {n_drivers!r}")
    children = np.random.SeedSequence([int(seed), 1]).spawn(n_drivers)
    drivers = []
    for i, child in enumerate(children):
        rng = np.random.default_rng(child)
        values = {name: dist.draw(rng) for name, dist in sorted(config.parameters.items())}
        try:
            drivers.append(DriverParams(**values))
        except InvalidInputError as error:
            raise InvalidInputError(f"driver {i} drawn from {config.path or config.name}: {error}") from None
    return drivers
