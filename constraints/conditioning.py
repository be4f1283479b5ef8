"""Scenario models for hazards the study never had: the learned models conditioned on the hazard.

The study has four scenes per road type, a 2 x 2 design: a van (5.2 m) or a truck (9 m), near
(its flank 10 % of its width onto the lane) or far (0.3 m beyond the lane's edge). A parked car,
a bus or a van half on the pavement is none of them. :func:`condition_model` builds a model for
any hazard from the models of its road type as a **regression of the models' profiles on the
hazard's features**, length and intrusion onto the lane (its closeness):

* each model is a point ``f_i = (length, intrusion)``, scaled by the spread of the models'
  features so both count alike;
* the basis is ``1``, every feature that varies across the models and, with four or more models
  and two varying features, their product (bilinear); the weights of the models at a query
  ``q`` are ``w(q) = phi(q) Phi^+`` (``Phi`` the basis at the models, ``^+`` the pseudo-inverse),
  so on the study's 2 x 2 design this is bilinear interpolation, with three models a plane
  through them and with more a least-squares fit;
* the conditioned model's mean and spread of lateral offset and speed are ``sum_i w_i`` of the
  models' curves at every ``y`` (the models' tabulated splines, resampled every
  :data:`RESAMPLE_STEP_M`), and so are its D_thresh, active end and hazard size.

At a model's own features the weights are that model's indicator and the model itself is
returned, unchanged; inside the design's rectangle the weights lie in ``[0, 1]``, so the
conditioned curves lie between the models'. A query outside the trained range (by more than
the tolerances) is clamped to it, so no behaviour beyond the demonstrated ones is invented, and
the feature is named in :attr:`ConditionedModel.outside`.

Width is not a regression feature: in the study it goes with length (van 2.0 m, truck 2.5 m),
so the data cannot tell their effects apart. The envelope generator keeps the learned clearance
to the flank of a wider or narrower hazard by shifting the path by half the width difference,
and a width outside the trained range is named like the other features.

Chosen by measurement over the "nearest model" rule (``preempt bench envelope-loso``: train
without one scene, predict it, compare with its own model), see ``docs/benchmark.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from constraints.model import ScenarioModel
from preempt_base import InvalidInputError

__all__ = ["FEATURES", "RESAMPLE_STEP_M", "ConditionedModel", "condition_model", "model_weights"]

FEATURES = ("length", "width", "intrusion")
"""Names of the hazard features, in the order of the tolerance and feature vectors."""
RESAMPLE_STEP_M = 0.25
"""Spacing of the conditioned model's key-frames [m]: the natural spline through them follows
the weighted curves to well under a millimetre."""
_SNAP = 1e-9  # weights this close to an indicator are that model (round-off of the pseudo-inverse)


@dataclass(frozen=True)
class ConditionedModel:
    """A model for one hazard and how it was made."""

    model: ScenarioModel
    """The conditioned model (one of the trained models itself at its own features)."""
    weights: tuple[tuple[str, float], ...]
    """Name and weight of every trained model that entered, weights summing to 1."""
    outside: tuple[str, ...]
    """Features (of :data:`FEATURES`) outside the trained range by more than their tolerance, or
    ``"road-type"`` when no model of the road type exists; empty when in distribution."""


def _features(models: Sequence[ScenarioModel]) -> np.ndarray:
    return np.array([[m.hazard_length_m, m.hazard_width_m, m.hazard_intrusion_m] for m in models])


def model_weights(models: Sequence[ScenarioModel], length_m: float, intrusion_m: float) -> np.ndarray:
    """Weights of ``models`` at a hazard of this length and intrusion [m] (module docstring).

    The query is used as given (no clamping); the weights sum to 1 and reproduce the models'
    features that vary: ``sum_i w_i f_i = q``.

    Parameters
    ----------
    models
        The models of one road type.
    length_m
        Length of the hazard [m].
    intrusion_m
        How far the hazard's flank reaches onto the lane [m].
    """
    if not models:
        raise InvalidInputError("conditioning needs at least one scenario model")
    points = _features(models)[:, [0, 2]]
    query = np.array([length_m, intrusion_m], dtype=float)
    if not np.isfinite(query).all():
        raise InvalidInputError(f"hazard features must be finite, got length {length_m!r}, "
                                f"intrusion {intrusion_m!r}")
    low, spread = points.min(axis=0), np.ptp(points, axis=0)
    varying = spread > 1e-9
    scaled = (points[:, varying] - low[varying]) / spread[varying]
    at = (query[varying] - low[varying]) / spread[varying]

    def basis(x: np.ndarray) -> np.ndarray:
        columns = [np.ones(len(x)), *x.T]
        if x.shape[1] == 2 and len(models) >= 4:
            columns.append(x[:, 0] * x[:, 1])
        return np.column_stack(columns)

    weights = basis(at[None, :]) @ np.linalg.pinv(basis(scaled))
    return weights[0]


def condition_model(models: Sequence[ScenarioModel], length_m: float, width_m: float,
                    intrusion_m: float, tolerances_m: Sequence[float] = (1.0, 0.3, 0.3),
                    ) -> ConditionedModel:
    """The model for a hazard of these features, from ``models`` of one road type.

    Parameters
    ----------
    models
        Trained models of the hazard's road type.
    length_m, width_m
        The hazard's size along and across the road [m].
    intrusion_m
        How far its lane-side flank reaches onto the ego lane [m] (negative: clear of it).
    tolerances_m
        How far outside the trained range each feature of :data:`FEATURES` may lie before it is
        named in :attr:`ConditionedModel.outside` [m].
    """
    if len(tolerances_m) != len(FEATURES):
        raise InvalidInputError(f"tolerances_m needs one value per feature {FEATURES}, "
                                f"got {len(tolerances_m)}")
    models = tuple(models)
    query = np.array([length_m, width_m, intrusion_m], dtype=float)
    points = _features(models)
    low, high = points.min(axis=0), points.max(axis=0)
    tolerance = np.asarray(tolerances_m, dtype=float)
    outside = tuple(name for name, q, lo, hi, tol in zip(FEATURES, query, low, high, tolerance,
                                                         strict=True)
                    if q < lo - tol or q > hi + tol)
    clamped = np.minimum(np.maximum(query, low), high)
    weights = model_weights(models, float(clamped[0]), float(clamped[2]))
    named = tuple((m.name, float(w)) for m, w in zip(models, weights, strict=True))
    exact = int(np.argmax(weights))
    indicator = np.zeros(len(models))
    indicator[exact] = 1.0
    if np.max(np.abs(weights - indicator)) < _SNAP:
        return ConditionedModel(models[exact], ((models[exact].name, 1.0),), outside)
    return ConditionedModel(_blend(models, weights), named, outside)


def _blend(models: Sequence[ScenarioModel], weights: np.ndarray) -> ScenarioModel:
    """The weighted sum of the models' curves, key-frames every :data:`RESAMPLE_STEP_M`."""
    start = min(m.y_range_m[0] for m in models)
    end = max(m.y_range_m[1] for m in models)
    y = np.linspace(start, end, max(2, math.ceil((end - start) / RESAMPLE_STEP_M) + 1))
    curves = np.zeros((4, y.size))
    for model, weight in zip(models, weights, strict=True):
        curves += weight * np.vstack(model.evaluate(y))
    # Extrapolating weights (a plane through three models) can push a spread or a speed below
    # zero; the model's ranges do not allow that.
    curves[1:] = np.maximum(curves[1:], 0.0)

    def mix(name: str) -> float:
        return float(sum(w * getattr(m, name) for m, w in zip(models, weights, strict=True)))

    y_std = np.zeros(y.size)  # resampled positions are exact, not averages over demonstrations
    return ScenarioModel(
        name="conditioned(" + ", ".join(f"{m.name} {w:+.3f}" for m, w in
                                        zip(models, weights, strict=True) if abs(w) > _SNAP) + ")",
        road_type=models[0].road_type,
        hazard_length_m=max(mix("hazard_length_m"), 1e-3),
        hazard_width_m=max(mix("hazard_width_m"), 1e-3),
        hazard_intrusion_m=mix("hazard_intrusion_m"),
        demo_vehicle_width_m=mix("demo_vehicle_width_m"),
        keyframe_y_m=y,
        keyframe_y_std_m=y_std,
        lateral_mean_m=curves[0],
        lateral_std_m=curves[1],
        speed_mean_mps=curves[2],
        speed_std_mps=curves[3],
        d_thresh_m=mix("d_thresh_m"),
        active_end_m=mix("active_end_m"),
        n_demonstrations=sum(m.n_demonstrations for m, w in zip(models, weights, strict=True)
                             if abs(w) > _SNAP),
    )
