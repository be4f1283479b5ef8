"""The ego body's dimensions as the body-aware generators take them, checked once."""

from __future__ import annotations

from preempt_base.validation import require_range

__all__ = ["require_body_dimensions"]


def require_body_dimensions(body_front_m: float, rear_overhang_m: float, width_m: float
                            ) -> tuple[float, float, float]:
    """``(body_front_m, rear_overhang_m, width_m)`` checked against their allowed ranges [m].

    Rear axle to front bumper in (0, 30], rear axle to rear bumper in [0, 30], width in (0, 10].

    Raises
    ------
    InvalidInputError
        A dimension outside its range, or not a finite number.
    """
    return (require_range("body_front_m", body_front_m, 0.0, 30.0, unit="m"),
            require_range("rear_overhang_m", rear_overhang_m, 0.0, 30.0, low_inclusive=True, unit="m"),
            require_range("width_m", width_m, 0.0, 10.0, unit="m"))
