"""Leave one scene out: how well a model for an unseen occluder predicts that occluder's behaviour.

For each of the study's scenes in turn, the scene's own model is removed from the set (each
model is trained on its own scene's demonstrations only, so this is training without the scene),
and the remaining models of its road type predict it, once with the nearest-model rule and once
conditioned on the hazard's features (:mod:`constraints.conditioning`). The prediction is
compared with the scene's own model:

* **key-frame distance**: root mean square difference of the mean lateral offset [m] (the path
  placed as the generator places it, with the width shift) and of the mean speed [m/s] at the
  own model's key-frames from its D_thresh point to its active end, and the D_thresh error [m];
* **corridor overlap**: the learned envelope's body corridor for the scene's hazard, from either
  set, as intersection over union of the two corridors summed over the knots where both bound
  the road (1 = the same corridor).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from constraints import EnvelopeGenerator, GeneratorSettings, ScenarioModelSet
from preempt_base import InvalidInputError
from scenarios import study_scenario

__all__ = ["LosoRow", "format_loso", "leave_one_scene_out"]

_METHODS = ("nearest", "conditioned")
_LEAD_M = 60.0  # the ego starts this far before the hazard, ahead of every D_thresh point
_HORIZON_M = 130.0  # the envelope covers the whole stretch a study hazard restricts
_KNOTS = 521  # one knot every 0.25 m over the horizon


@dataclass(frozen=True)
class LosoRow:
    """One held-out scene predicted by one method."""

    scene: str
    """The held-out scene."""
    method: str
    """``"nearest"`` or ``"conditioned"``."""
    predicted_by: str
    """Name of the model used (a trained one, or the conditioned blend)."""
    lateral_rms_m: float
    """RMS difference of the mean lateral offset at the own model's key-frames [m]."""
    speed_rms_mps: float
    """RMS difference of the mean speed there [m/s]."""
    d_thresh_error_m: float
    """Predicted minus own D_thresh [m]."""
    corridor_iou: float
    """Intersection over union of the two envelopes' body corridors (1 = identical)."""
    outside: tuple[str, ...]
    """Features the prediction flagged as outside the trained range."""


def _corridor_iou(a_lo: np.ndarray, a_hi: np.ndarray, b_lo: np.ndarray, b_hi: np.ndarray) -> float:
    both = np.isfinite(a_lo) & np.isfinite(a_hi) & np.isfinite(b_lo) & np.isfinite(b_hi)
    if not both.any():
        return float("nan")
    inter = np.maximum(np.minimum(a_hi, b_hi) - np.maximum(a_lo, b_lo), 0.0)[both]
    union = (np.maximum(a_hi, b_hi) - np.minimum(a_lo, b_lo))[both]
    return float(inter.sum() / union.sum())


def leave_one_scene_out(models: ScenarioModelSet, settings: GeneratorSettings | None = None
                        ) -> tuple[LosoRow, ...]:
    """Every scene of ``models`` held out and predicted by both methods (module docstring).

    Parameters
    ----------
    models
        Models of the study scenes (names as :func:`scenarios.study_scenario` knows them), at
        least two per road type.
    settings
        Generator settings (``model_selection`` is set per method).
    """
    if not isinstance(models, ScenarioModelSet):
        raise InvalidInputError(f"models must be a ScenarioModelSet, got {type(models).__name__}")
    base = replace(settings or GeneratorSettings(), grid_points=_KNOTS)
    rows = []
    for own in models:
        others = tuple(m for m in models if m.name != own.name and m.road_type == own.road_type)
        if len(others) < 2:
            raise InvalidInputError(f"scene {own.name!r} needs at least two other models of its road "
                                    f"type to be predicted, got {len(others)}")
        spec = study_scenario(own.name, emergence_probability=0.0)
        hazard = spec.hazards[0]
        args = (hazard.s_m - _LEAD_M, 0.0, 0.0, 10.0, [hazard], own.road_type, spec.road, _HORIZON_M)
        truth = EnvelopeGenerator(ScenarioModelSet((own,)), replace(base, model_selection="nearest"))
        reference = truth.generate(*args)
        truth_choice = truth.choose_model(hazard, own.road_type, spec.road.lane_width_m)
        y = own.keyframe_y_m[(own.keyframe_y_m >= -own.d_thresh_m) & (own.keyframe_y_m <= own.active_end_m)]
        x_own, _, v_own, _ = own.evaluate(y)
        for method in _METHODS:
            generator = EnvelopeGenerator(ScenarioModelSet(others), replace(base, model_selection=method))
            choice = generator.choose_model(hazard, own.road_type, spec.road.lane_width_m)
            x_pred, _, v_pred, _ = choice.model.evaluate(y)
            shift = choice.lateral_shift_m - truth_choice.lateral_shift_m
            envelope = generator.generate(*args)
            rows.append(LosoRow(
                own.name, method, choice.model.name,
                float(np.sqrt(np.mean((x_pred + shift - x_own) ** 2))),
                float(np.sqrt(np.mean((v_pred - v_own) ** 2))),
                float(choice.model.d_thresh_m - own.d_thresh_m),
                _corridor_iou(envelope.lateral_lower_m, envelope.lateral_upper_m,
                              reference.lateral_lower_m, reference.lateral_upper_m),
                choice.outside,
            ))
    return tuple(rows)


def format_loso(rows: tuple[LosoRow, ...]) -> str:
    """The table: one line per held-out scene and method, then the means per method."""
    lines = [f"{'held-out scene':16s} {'method':12s} {'lateral RMS [m]':>15s} {'speed RMS [m/s]':>15s} "
             f"{'D_thresh err [m]':>16s} {'corridor IoU':>12s}  outside / predicted by"]
    for r in rows:
        lines.append(f"{r.scene:16s} {r.method:12s} {r.lateral_rms_m:15.3f} {r.speed_rms_mps:15.3f} "
                     f"{r.d_thresh_error_m:16.2f} {r.corridor_iou:12.3f}  "
                     f"{','.join(r.outside) or '-'} / {r.predicted_by}")
    for method in _METHODS:
        mine = [r for r in rows if r.method == method]
        if mine:
            lines.append(
                f"{'mean':16s} {method:12s} {np.mean([r.lateral_rms_m for r in mine]):15.3f} "
                f"{np.mean([r.speed_rms_mps for r in mine]):15.3f} "
                f"{np.mean([abs(r.d_thresh_error_m) for r in mine]):16.2f} "
                f"{np.mean([r.corridor_iou for r in mine]):12.3f}  (D_thresh: mean |error|)")
    return "\n".join(lines)
