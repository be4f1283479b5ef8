"""Scenario models: the mean and standard deviation of clustered key-frames, and their file format.

A :class:`ScenarioModel` describes how the demonstrators drove past one kind of hazard on one
kind of road: at mean key-frames placed at hazard-relative distances ``y`` [m] (negative before
the hazard's centre), the mean and standard deviation of the lateral offset from the hazard's
centre ``x`` [m] (hazard-centric frame, positive left, for a hazard parked on the right) and of the
speed [m/s]. Between key-frames the values follow natural cubic splines, tabulated once when the
model is built so that evaluation is a table look-up.

A :class:`ScenarioModelSet` is what one JSON file holds (format :data:`MODEL_FILE_FORMAT`,
version :data:`MODEL_FILE_VERSION`); :func:`default_models` loads the file shipped with the
package.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from preempt_base import InvalidInputError, JsonObject, JsonValue, ModelFileError
from preempt_base.atomic import atomic_write_text
from preempt_base.validation import require_range
from scenarios import read_document

__all__ = ["MODEL_FILE_FORMAT", "MODEL_FILE_VERSION", "ScenarioModel", "ScenarioModelSet", "default_models"]

MODEL_FILE_FORMAT = "preemptive-planner/scenario-models"
"""Value of the ``format`` field of a model file."""
MODEL_FILE_VERSION = 1
"""Version of the model file layout this code reads and writes."""

_TABLE_STEP_M = 0.05  # spline tabulation step; linear look-up between steps errs < 1e-4 m here
_ARRAY_FIELDS = ("keyframe_y_m", "keyframe_y_std_m", "lateral_mean_m", "lateral_std_m",
                 "speed_mean_mps", "speed_std_mps")
_ROAD_TYPES = ("uni", "bi")
# Size limits checked at load, so a hostile or corrupt file fails with a message instead of
# tabulating for hours (a 1e12 m key-frame span once asked for 146 TiB): the training window is
# at most 1 km either side of the hazard, and training keeps at most a few dozen key-frames.
MAX_KEYFRAME_Y_M = 1e3
"""Largest hazard-relative key-frame distance a model may hold, either side [m]."""
MAX_KEYFRAMES = 10_000
"""Most key-frames one model may hold."""
MAX_MODELS = 1_000
"""Most models one file may hold."""
_VALUE_RANGES: dict[str, tuple[float, float, str]] = {
    "keyframe_y_m": (-MAX_KEYFRAME_Y_M, MAX_KEYFRAME_Y_M, "m"),
    "keyframe_y_std_m": (0.0, MAX_KEYFRAME_Y_M, "m"),
    "lateral_mean_m": (-50.0, 50.0, "m"),
    "lateral_std_m": (0.0, 50.0, "m"),
    "speed_mean_mps": (0.0, 70.0, "m/s"),
    "speed_std_mps": (0.0, 70.0, "m/s"),
}
"""Allowed range of every entry of each array field."""


@dataclass(frozen=True, eq=False)
class ScenarioModel:
    """Mean key-frames of one scenario (see the module docstring)."""

    name: str
    """Scenario name, e.g. ``"van-near-uni"``."""
    road_type: str
    """``"uni"`` (one-way, no opposing traffic) or ``"bi"`` (two-way)."""
    hazard_length_m: float
    """Mean length of the training hazards along the road [m]."""
    hazard_width_m: float
    """Mean width of the training hazards across the road [m]."""
    hazard_intrusion_m: float
    """Mean distance the hazards' lane-side flank reached past the ego lane's edge onto the lane
    (negative: it stood that far off the lane, on the curb) [m]."""
    demo_vehicle_width_m: float
    """Body width of the car the demonstrations were driven with [m]; the learned centre
    bounds are widened by half of it to become body bounds."""
    keyframe_y_m: np.ndarray
    """Hazard-relative distance of every mean key-frame, strictly increasing, shape (K,) [m]."""
    keyframe_y_std_m: np.ndarray
    """Standard deviation of that distance over demonstrations, shape (K,) [m]."""
    lateral_mean_m: np.ndarray
    """Mean lateral offset of the car from the hazard's centre, shape (K,) [m]."""
    lateral_std_m: np.ndarray
    """Standard deviation of the lateral offset, shape (K,) [m]."""
    speed_mean_mps: np.ndarray
    """Mean speed, shape (K,) [m/s]."""
    speed_std_mps: np.ndarray
    """Standard deviation of the speed, shape (K,) [m/s]."""
    d_thresh_m: float
    """Distance before the hazard's centre at which the evasive behaviour starts (D_thresh) [m]."""
    active_end_m: float
    """Hazard-relative distance after which the behaviour is over [m]."""
    n_demonstrations: int = 0
    """Number of demonstrations the model was trained on."""
    driver_ids: tuple[str, ...] = ()
    """Drivers whose demonstrations were used."""
    _table: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInputError(f"name must be a non-empty string, got {self.name!r}")
        if self.road_type not in _ROAD_TYPES:
            raise InvalidInputError(f"road_type must be one of {_ROAD_TYPES}, got {self.road_type!r}")
        require_range("hazard_length_m", self.hazard_length_m, 0.0, 100.0, unit="m")
        require_range("hazard_width_m", self.hazard_width_m, 0.0, 20.0, unit="m")
        require_range("hazard_intrusion_m", self.hazard_intrusion_m, -20.0, 20.0, unit="m")
        require_range("demo_vehicle_width_m", self.demo_vehicle_width_m, 0.0, 5.0, unit="m")
        require_range("d_thresh_m", self.d_thresh_m, -1e3, 1e3, unit="m")
        require_range("active_end_m", self.active_end_m, -1e3, 1e3, unit="m")
        arrays = {}
        for name in _ARRAY_FIELDS:
            try:
                value = np.array(getattr(self, name), dtype=float, copy=True).reshape(-1)
            except (TypeError, ValueError):
                raise InvalidInputError(f"{name} of model {self.name!r} must be a list of numbers") from None
            if value.size > MAX_KEYFRAMES:
                raise InvalidInputError(f"{name} of model {self.name!r} has {value.size} entries; "
                                        f"at most {MAX_KEYFRAMES} are allowed")
            if not np.isfinite(value).all():
                raise InvalidInputError(f"{name} of model {self.name!r} must be finite")
            low, high, unit = _VALUE_RANGES[name]
            outside = np.flatnonzero((value < low) | (value > high))
            if outside.size:
                raise InvalidInputError(
                    f"{name} of model {self.name!r} must lie in [{low:g}, {high:g}] {unit}; entry "
                    f"{int(outside[0])} is {value[outside[0]]:g} {unit}")
            value.setflags(write=False)
            arrays[name] = value
            object.__setattr__(self, name, value)
        k = arrays["keyframe_y_m"].size
        if k < 2:
            raise InvalidInputError(f"model {self.name!r} needs at least 2 key-frames, got {k}")
        for name, value in arrays.items():
            if value.size != k:
                raise InvalidInputError(
                    f"{name} of model {self.name!r} has {value.size} entries, expected {k}")
        if (np.diff(arrays["keyframe_y_m"]) <= 0).any():
            raise InvalidInputError(f"keyframe_y_m of model {self.name!r} must be strictly increasing")
        count = self.n_demonstrations
        if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 0:
            raise InvalidInputError(f"n_demonstrations of model {self.name!r} must be a non-negative "
                                    f"integer, got {self.n_demonstrations!r}")
        if isinstance(self.driver_ids, str | bytes) or not all(
                isinstance(d, str | int | np.integer) and not isinstance(d, bool) for d in self.driver_ids):
            raise InvalidInputError(f"driver_ids of model {self.name!r} must be a list of ids "
                                    f"(strings or integers), got {self.driver_ids!r}")
        object.__setattr__(self, "driver_ids", tuple(str(d) for d in self.driver_ids))
        object.__setattr__(self, "n_demonstrations", int(self.n_demonstrations))
        object.__setattr__(self, "_table", self._tabulate())

    def _tabulate(self) -> np.ndarray:
        """Rows y, lateral mean, lateral std, speed mean, speed std on a fine uniform grid."""
        y = self.keyframe_y_m
        values = np.column_stack([self.lateral_mean_m, self.lateral_std_m, self.speed_mean_mps,
                                  self.speed_std_mps])
        spline = CubicSpline(y, values, axis=0, bc_type="natural")
        n = max(2, math.ceil((y[-1] - y[0]) / _TABLE_STEP_M) + 1)
        grid = np.linspace(y[0], y[-1], n)
        table = spline(grid)
        # Cubic interpolation of standard deviations can dip below zero between key-frames.
        table[:, 1] = np.maximum(table[:, 1], 0.0)
        table[:, 3] = np.maximum(table[:, 3], 0.0)
        out = np.vstack([grid, table.T])
        out.setflags(write=False)
        return out

    # Queries -------------------------------------------------------------------------------
    @property
    def y_range_m(self) -> tuple[float, float]:
        """First and last key-frame distance [m]."""
        return float(self.keyframe_y_m[0]), float(self.keyframe_y_m[-1])

    @property
    def demo_half_width_m(self) -> float:
        """Half the demonstration car's width [m]."""
        return 0.5 * self.demo_vehicle_width_m

    @property
    def tabulated_y_m(self) -> np.ndarray:
        """Where :meth:`evaluate`'s look-up has its nodes [m] (read-only).

        Between two of them every value is linear, so the values at these and at an interval's
        ends bound the values over the interval.
        """
        return self._table[0]

    def evaluate(self, y_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Spline values at hazard-relative distances ``y_m`` [m].

        Returns lateral mean [m], lateral std [m], speed mean [m/s] and speed std [m/s]; values
        are held constant outside :attr:`y_range_m`.

        Parameters
        ----------
        y_m
            Hazard-frame distances along the road [m], a number or an array.
        """
        y = np.atleast_1d(np.asarray(y_m, dtype=float))
        t = self._table
        return (np.interp(y, t[0], t[1]), np.interp(y, t[0], t[2]), np.interp(y, t[0], t[3]),
                np.interp(y, t[0], t[4]))

    def evaluate_speed(self, y_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Speed mean and std [m/s] at hazard-relative distances ``y_m`` [m], as :meth:`evaluate`.

        Half its work, for callers that take the lateral side from elsewhere (the learned
        envelope's body corridor).

        Parameters
        ----------
        y_m
            Hazard-frame distances along the road [m], a number or an array.
        """
        y = np.atleast_1d(np.asarray(y_m, dtype=float))
        t = self._table
        return np.interp(y, t[0], t[3]), np.interp(y, t[0], t[4])

    # Serialisation -------------------------------------------------------------------------
    def to_dict(self) -> JsonObject:
        """Plain JSON-ready dictionary (floats written with full precision)."""
        out: JsonObject = {
            "name": self.name,
            "road_type": self.road_type,
            "hazard_length_m": float(self.hazard_length_m),
            "hazard_width_m": float(self.hazard_width_m),
            "hazard_intrusion_m": float(self.hazard_intrusion_m),
            "demo_vehicle_width_m": float(self.demo_vehicle_width_m),
            "d_thresh_m": float(self.d_thresh_m),
            "active_end_m": float(self.active_end_m),
            "n_demonstrations": self.n_demonstrations,
            "driver_ids": list(self.driver_ids),
        }
        for name in _ARRAY_FIELDS:
            out[name] = [float(v) for v in getattr(self, name)]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> ScenarioModel:
        """Inverse of :meth:`to_dict`; raises :class:`InvalidInputError` on bad content.

        Parameters
        ----------
        data
            The mapping :meth:`to_dict` writes.
        """
        if not isinstance(data, Mapping):
            raise InvalidInputError(f"a model entry must be an object, got {type(data).__name__}")
        required = ("name", "road_type", "hazard_length_m", "hazard_width_m", "hazard_intrusion_m",
                    "demo_vehicle_width_m", "d_thresh_m", "active_end_m", *_ARRAY_FIELDS)
        missing = [key for key in required if key not in data]
        if missing:
            raise InvalidInputError(f"model entry {data.get('name', '?')!r} lacks fields {missing}")
        # Read from a mapping of unknown content; each value is checked below before use.
        kwargs: dict[str, Any] = {key: data[key] for key in required}
        for key in ("hazard_length_m", "hazard_width_m", "hazard_intrusion_m", "demo_vehicle_width_m",
                    "d_thresh_m", "active_end_m"):
            if isinstance(kwargs[key], bool) or not isinstance(kwargs[key], int | float):
                raise InvalidInputError(f"{key} of model {data['name']!r} must be a number")
        for key in _ARRAY_FIELDS:
            value = kwargs[key]
            if not isinstance(value, list) or not all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in value
            ):
                raise InvalidInputError(f"{key} of model {data['name']!r} must be a list of numbers")
        if not isinstance(data["name"], str):
            raise InvalidInputError(f"name of a model must be a string, got {data['name']!r}")
        kwargs["n_demonstrations"] = data.get("n_demonstrations", 0)
        driver_ids = data.get("driver_ids", [])
        if not isinstance(driver_ids, list):
            raise InvalidInputError(f"driver_ids of model {data['name']!r} must be a list, "
                                    f"got {type(driver_ids).__name__}")
        kwargs["driver_ids"] = tuple(driver_ids)
        unknown = sorted(set(data) - set(required) - {"n_demonstrations", "driver_ids"})
        if unknown:
            raise InvalidInputError(f"model {data['name']!r} has unknown fields {unknown}")
        return cls(**kwargs)


@dataclass(frozen=True)
class ScenarioModelSet:
    """The scenario models of one model file."""

    models: tuple[ScenarioModel, ...]
    """One model per scenario, names unique."""
    metadata: Mapping[str, JsonValue] = field(default_factory=dict)
    """Free-form provenance (training settings, the dataset's name and checksums); no time or
    machine path, so that the file is reproducible."""

    def __post_init__(self) -> None:
        models = tuple(self.models)
        if not models:
            raise InvalidInputError("a model set needs at least one scenario model")
        if not all(isinstance(m, ScenarioModel) for m in models):
            raise InvalidInputError("models must be ScenarioModel instances")
        names = [m.name for m in models]
        if len(set(names)) != len(names):
            raise InvalidInputError(f"model names must be unique, got {names}")
        object.__setattr__(self, "models", tuple(sorted(models, key=lambda m: m.name)))
        object.__setattr__(self, "metadata", dict(self.metadata))

    def __iter__(self) -> Iterator[ScenarioModel]:
        return iter(self.models)

    def __len__(self) -> int:
        return len(self.models)

    @property
    def names(self) -> tuple[str, ...]:
        """Scenario names, sorted."""
        return tuple(m.name for m in self.models)

    def __getitem__(self, name: str) -> ScenarioModel:
        for model in self.models:
            if model.name == name:
                return model
        raise InvalidInputError(f"no scenario model named {name!r}; available: {list(self.names)}")

    def for_road_type(self, road_type: str) -> tuple[ScenarioModel, ...]:
        """Models trained on roads of ``road_type``.

        Parameters
        ----------
        road_type
            ``"uni"`` or ``"bi"``.
        """
        return tuple(m for m in self.models if m.road_type == road_type)

    # Files ---------------------------------------------------------------------------------
    def to_dict(self) -> JsonObject:
        """The JSON document of this set."""
        return {"format": MODEL_FILE_FORMAT, "version": MODEL_FILE_VERSION,
                "metadata": dict(self.metadata), "models": [m.to_dict() for m in self.models]}

    def save(self, path: str | Path) -> Path:
        """Write the set as one JSON file, atomically (parents created); returns the path.

        Parameters
        ----------
        path
            The JSON file to write.

        Raises
        ------
        OutputError
            The file cannot be written (the message names the path and why).
        """
        # Sorted keys and Python's shortest round-trip float text: the same set is the same
        # file, byte for byte, whatever order its metadata was built in.
        return atomic_write_text(
            path, json.dumps(self.to_dict(), indent=1, allow_nan=False, sort_keys=True) + "\n"
        )

    @classmethod
    def from_dict(cls, document: object, origin: str = "<memory>") -> ScenarioModelSet:
        """Validate and build a set from a parsed JSON document; :class:`ModelFileError` if bad.

        Parameters
        ----------
        document
            The parsed JSON document.
        origin
            Where it came from, named in error messages.
        """
        if not isinstance(document, Mapping):
            raise ModelFileError(f"{origin}: a model file must hold a JSON object")
        if document.get("format") != MODEL_FILE_FORMAT:
            raise ModelFileError(
                f"{origin}: field 'format' is {document.get('format')!r}, expected {MODEL_FILE_FORMAT!r}")
        version = document.get("version")
        if version != MODEL_FILE_VERSION:
            raise ModelFileError(
                f"{origin}: model file version {version!r} is not supported; this version reads "
                f"version {MODEL_FILE_VERSION} (retrain with `preempt train`)")
        entries = document.get("models")
        if not isinstance(entries, list) or not entries:
            raise ModelFileError(f"{origin}: field 'models' must be a non-empty list")
        if len(entries) > MAX_MODELS:
            raise ModelFileError(f"{origin}: {len(entries)} models; at most {MAX_MODELS} are allowed")
        models = []
        for index, entry in enumerate(entries):
            try:
                models.append(ScenarioModel.from_dict(entry))
            except InvalidInputError as error:
                raise ModelFileError(f"{origin}: models[{index}]: {error}") from error
        metadata = document.get("metadata", {})
        if not isinstance(metadata, Mapping):
            raise ModelFileError(f"{origin}: field 'metadata' must be an object")
        try:
            return cls(tuple(models), metadata)
        except InvalidInputError as error:
            raise ModelFileError(f"{origin}: {error}") from error

    @classmethod
    def load(cls, path: str | Path) -> ScenarioModelSet:
        """Read and validate a model file; raises :class:`ModelFileError` when it is unusable.

        Parameters
        ----------
        path
            A model JSON file.
        """
        path = Path(path)
        document = read_document(path, "model file", ModelFileError, fmt="json")
        return cls.from_dict(document, origin=str(path))


def default_models() -> ScenarioModelSet:
    """The model set shipped with the package (trained on the default simulated study)."""
    resource = resources.files("constraints") / "data" / "default_models.json"
    with resources.as_file(resource) as path:
        return ScenarioModelSet.load(path)

