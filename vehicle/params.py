"""Vehicle parameters: geometry and actuator limits, with presets."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from preempt_base.errors import InvalidInputError
from preempt_base.validation import require_range

__all__ = ["VehicleParams"]

_FT = 0.3048  # [m] per foot; the CommonRoad parameter sets give axle distances in feet


@dataclass(frozen=True)
class VehicleParams:
    """Geometry and actuator limits of a car, SI units.

    The kinematic model's reference point is the middle of the rear axle; ``lf_m`` and
    ``lr_m`` locate the centre of gravity between the axles, so ``wheelbase_m == lf_m + lr_m``.
    """

    lf_m: float = 1.20
    """Distance from the centre of gravity to the front axle [m]."""
    lr_m: float = 1.60
    """Distance from the centre of gravity to the rear axle [m]."""
    length_m: float = 4.70
    """Overall body length [m]."""
    width_m: float = 1.85
    """Overall body width [m]."""
    rear_overhang_m: float = 0.95
    """Distance from the rear axle to the rear bumper [m]."""
    max_steer_rad: float = math.radians(35.0)
    """Largest front-wheel steering angle magnitude [rad], strictly below pi/2."""
    max_steer_rate_radps: float = 0.6
    """Largest steering-angle rate magnitude [rad/s]."""
    max_accel_mps2: float = 3.0
    """Largest forward acceleration [m/s^2]."""
    max_decel_mps2: float = 4.0
    """Largest comfortable deceleration, a positive number [m/s^2]."""
    max_emergency_decel_mps2: float = 8.0
    """Largest emergency deceleration, a positive number, at least ``max_decel_mps2`` [m/s^2]."""
    max_speed_mps: float = 30.0
    """Largest forward speed [m/s]."""
    name: str = field(default="midsize-sedan", compare=False)
    """A label for reports."""

    def __post_init__(self) -> None:
        require_range("lf_m", self.lf_m, 0.0, 10.0, unit="m")
        require_range("lr_m", self.lr_m, 0.0, 10.0, unit="m")
        require_range("length_m", self.length_m, 0.0, 30.0, unit="m")
        require_range("width_m", self.width_m, 0.0, 5.0, unit="m")
        require_range("rear_overhang_m", self.rear_overhang_m, 0.0, 10.0, low_inclusive=True,
                      unit="m")
        require_range("max_steer_rad", self.max_steer_rad, 0.0, math.pi / 2, high_inclusive=False,
                      unit="rad")
        require_range("max_steer_rate_radps", self.max_steer_rate_radps, 0.0, 20.0, unit="rad/s")
        require_range("max_accel_mps2", self.max_accel_mps2, 0.0, 30.0, unit="m/s^2")
        require_range("max_decel_mps2", self.max_decel_mps2, 0.0, 30.0, unit="m/s^2")
        require_range("max_emergency_decel_mps2", self.max_emergency_decel_mps2,
                      0.0, 30.0, unit="m/s^2")
        require_range("max_speed_mps", self.max_speed_mps, 0.0, 150.0, unit="m/s")
        if self.max_emergency_decel_mps2 < self.max_decel_mps2:
            raise InvalidInputError(
                "max_emergency_decel_mps2 must be >= max_decel_mps2 "
                f"({self.max_emergency_decel_mps2:g} < {self.max_decel_mps2:g} m/s^2)"
            )
        if self.rear_overhang_m + self.wheelbase_m > self.length_m:
            raise InvalidInputError(
                "length_m must cover the rear overhang and the wheelbase: "
                f"{self.length_m:g} m < {self.rear_overhang_m:g} + {self.wheelbase_m:g} m"
            )

    @property
    def wheelbase_m(self) -> float:
        """Distance between the axles [m]."""
        return self.lf_m + self.lr_m

    @property
    def half_width_m(self) -> float:
        """Half of the body width [m]."""
        return 0.5 * self.width_m

    @property
    def body_front_m(self) -> float:
        """Distance from the rear axle (reference point) forward to the front bumper [m]."""
        return self.length_m - self.rear_overhang_m

    # Presets -------------------------------------------------------------------------------
    @classmethod
    def midsize_sedan(cls) -> VehicleParams:
        """A generic mid-size sedan with comfortable limits (the project's default)."""
        return cls()

    @classmethod
    def ford_escort(cls) -> VehicleParams:
        """CommonRoad vehicle 1 (Ford Escort): geometry and steering limits from its parameter set.

        Longitudinal limits are those of a comfortable road car; CommonRoad's 11.5 m/s^2 is the
        tyre-force bound, kept here as the emergency deceleration.
        """
        lf, lr, length = 2.9 * _FT, 4.95 * _FT, 4.298
        return cls(lf_m=lf, lr_m=lr, length_m=length, width_m=1.674,
                   rear_overhang_m=0.5 * (length - lf - lr), max_steer_rad=0.910,
                   max_steer_rate_radps=0.4, max_accel_mps2=3.0, max_decel_mps2=4.0,
                   max_emergency_decel_mps2=11.5, max_speed_mps=45.8, name="ford-escort")

    @classmethod
    def bmw_320i(cls) -> VehicleParams:
        """CommonRoad vehicle 2 (BMW 320i): geometry and steering limits from its parameter set."""
        lf, lr, length = 3.793293 * _FT, 4.667707 * _FT, 4.508
        return cls(lf_m=lf, lr_m=lr, length_m=length, width_m=1.610,
                   rear_overhang_m=0.5 * (length - lf - lr), max_steer_rad=1.066,
                   max_steer_rate_radps=0.4, max_accel_mps2=3.0, max_decel_mps2=4.0,
                   max_emergency_decel_mps2=11.5, max_speed_mps=50.8, name="bmw-320i")

    @classmethod
    def vw_vanagon(cls) -> VehicleParams:
        """CommonRoad vehicle 3 (VW Vanagon): geometry and steering limits from its parameter set."""
        lf, lr, length = 3.775563 * _FT, 4.334437 * _FT, 4.569
        return cls(lf_m=lf, lr_m=lr, length_m=length, width_m=1.844,
                   rear_overhang_m=0.5 * (length - lf - lr), max_steer_rad=1.023,
                   max_steer_rate_radps=0.4, max_accel_mps2=3.0, max_decel_mps2=4.0,
                   max_emergency_decel_mps2=11.5, max_speed_mps=41.7, name="vw-vanagon")

    @classmethod
    def from_wheelbase(cls, wheelbase_m: float, lr_fraction: float = 0.55, **fields: float | str
                       ) -> VehicleParams:
        """Parameters with a given wheelbase.

        The centre of gravity ``lr_fraction`` of it ahead of the rear axle; other ``fields`` as keyword
        arguments.

        Parameters
        ----------
        wheelbase_m
            Distance between the axles, in (0, 20] [m].
        lr_fraction
            Share of the wheelbase from the rear axle to the centre of gravity, in (0, 1).
        **fields
            Any other field of :class:`VehicleParams` by name.
        """
        require_range("wheelbase_m", wheelbase_m, 0.0, 20.0, unit="m")
        require_range("lr_fraction", lr_fraction, 0.0, 1.0, high_inclusive=False)
        return cls(lf_m=(1.0 - lr_fraction) * wheelbase_m, lr_m=lr_fraction * wheelbase_m,
                   **fields)  # type: ignore[arg-type]

    @classmethod
    def preset(cls, name: str) -> VehicleParams:
        """Return a preset by name: ``midsize-sedan``, ``ford-escort``, ``bmw-320i``, ``vw-vanagon``.

        Parameters
        ----------
        name
            ``"midsize-sedan"``, ``"ford-escort"``, ``"bmw-320i"`` or ``"vw-vanagon"``.
        """
        presets = {
            "midsize-sedan": cls.midsize_sedan,
            "ford-escort": cls.ford_escort,
            "bmw-320i": cls.bmw_320i,
            "vw-vanagon": cls.vw_vanagon,
        }
        try:
            return presets[name]()
        except KeyError:
            raise InvalidInputError(
                f"unknown vehicle preset {name!r}; choose one of {sorted(presets)}"
            ) from None
