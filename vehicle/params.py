"""Vehicle parameters: geometry and actuator limits, with presets."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from preempt_base.errors import InvalidInputError
from preempt_base.validation import require_range

__all__ = ["VehicleParams"]

_FT = 0.3048  # [m] per foot; the CommonRoad parameter sets give axle distances in feet

_CR_FRICTION = 11.5
"""CommonRoad's ``a_max`` of its three vehicles: the friction circle's radius [m/s^2]."""
_CR_LATERAL_ACCEL = 5.0
"""Lateral acceleration the planner may ask of a CommonRoad vehicle [m/s^2]: a firm evasive
swerve (the emergency generator assumes 4), leaving most of the circle to braking."""
_CR_EMERGENCY_DECEL = math.floor(10 * math.sqrt(_CR_FRICTION ** 2 - _CR_LATERAL_ACCEL ** 2)) / 10
"""10.3 m/s^2: the hardest braking that, with :data:`_CR_LATERAL_ACCEL`, stays within the
circle, so that any acceleration the planner's box allows is one CommonRoad's KS check accepts."""
_CR_TYRES = {"friction_accel_mps2": _CR_FRICTION, "max_lateral_accel_mps2": _CR_LATERAL_ACCEL,
             "max_emergency_decel_mps2": _CR_EMERGENCY_DECEL}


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
    friction_accel_mps2: float = math.inf
    """Radius of the tyres' friction circle [m/s^2]: the longitudinal and the lateral
    acceleration together stay within it (CommonRoad's ``a_max``, which its KS feasibility
    check applies as ``a^2 + (v^2 tan(delta) / wheelbase)^2 <= a_max^2``). With
    ``max_lateral_accel_mps2`` it must hold ``max_emergency_decel_mps2^2 +
    max_lateral_accel_mps2^2 <= friction_accel_mps2^2``, so that the planner's box of
    accelerations lies inside the circle; inf: no friction circle."""
    max_lateral_accel_mps2: float = math.inf
    """Largest lateral acceleration ``v^2 tan(delta) / wheelbase`` the planner asks for
    [m/s^2]; it bounds the steering angle at speed (see :meth:`steer_limit_rad`). inf: only
    ``max_steer_rad``."""
    max_jerk_mps3: float = math.inf
    """Largest change of the acceleration per second the planner asks for from one control
    period to the next [m/s^3]: brakes and engine build up force over a fraction of a second.
    inf (every preset): none, the acceleration may jump between two periods. CommonRoad's KS
    check holds one input per step of the file's grid, so a jump inside a step fails it; a
    limit helps on a 0.2 s grid and hurts on a 0.25 s one (docs/commonroad.md, "KS
    feasibility")."""
    switching_speed_mps: float = math.inf
    """Speed above which the engine's power, not the tyres, limits forward acceleration: above
    it the largest forward acceleration is ``friction_accel_mps2 * switching_speed_mps / v``
    (CommonRoad's ``v_switch``; see :meth:`accel_limit_mps2`) [m/s]. inf: ``max_accel_mps2``
    at every speed."""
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
        units = {"friction_accel_mps2": "m/s^2", "max_lateral_accel_mps2": "m/s^2",
                 "max_jerk_mps3": "m/s^3", "switching_speed_mps": "m/s"}
        for name, unit in units.items():
            value = getattr(self, name)
            if value != math.inf:  # inf: the limit is not modelled
                require_range(name, value, 0.0, 1000.0 if name == "max_jerk_mps3" else 150.0, unit=unit)
        lateral = 0.0 if math.isinf(self.max_lateral_accel_mps2) else self.max_lateral_accel_mps2
        if math.hypot(self.max_emergency_decel_mps2, lateral) > self.friction_accel_mps2 * (1 + 1e-12):
            raise InvalidInputError(
                "max_emergency_decel_mps2 and max_lateral_accel_mps2 must lie within the friction "
                f"circle: hypot({self.max_emergency_decel_mps2:g}, {self.max_lateral_accel_mps2:g}) > "
                f"friction_accel_mps2 = {self.friction_accel_mps2:g} m/s^2"
            )
        if math.isfinite(self.switching_speed_mps) and math.isinf(self.friction_accel_mps2):
            raise InvalidInputError("switching_speed_mps needs a finite friction_accel_mps2 (the "
                                    "power limit is friction_accel_mps2 * switching_speed_mps / v)")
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

    def steer_limit_rad(self, speed_mps: float) -> float:
        """Largest steering angle magnitude at a speed [rad].

        ``min(max_steer_rad, atan(max_lateral_accel_mps2 * wheelbase_m / v^2))``: the angle
        at which the kinematic model's lateral acceleration ``v^2 tan(delta) / wheelbase``
        reaches ``max_lateral_accel_mps2``.

        Parameters
        ----------
        speed_mps
            Forward speed [m/s].

        Returns
        -------
        float
            The bound [rad].
        """
        return min(self.max_steer_rad,
                   math.atan2(self.max_lateral_accel_mps2 * self.wheelbase_m, speed_mps * speed_mps))

    def accel_limit_mps2(self, speed_mps: float) -> float:
        """Largest forward acceleration at a speed [m/s^2].

        ``max_accel_mps2``, and above ``switching_speed_mps`` at most
        ``friction_accel_mps2 * switching_speed_mps / v`` (the power limit of CommonRoad's
        vehicle models).

        Parameters
        ----------
        speed_mps
            Forward speed [m/s].

        Returns
        -------
        float
            The bound [m/s^2].
        """
        if speed_mps <= self.switching_speed_mps:
            return self.max_accel_mps2
        return min(self.max_accel_mps2, self.friction_accel_mps2 * self.switching_speed_mps / speed_mps)

    # Presets -------------------------------------------------------------------------------
    @classmethod
    def midsize_sedan(cls) -> VehicleParams:
        """A generic mid-size sedan with comfortable limits (the project's default)."""
        return cls()

    @classmethod
    def ford_escort(cls) -> VehicleParams:
        """CommonRoad vehicle 1 (Ford Escort): geometry and steering limits from its parameter set.

        Longitudinal limits are those of a comfortable road car. CommonRoad's 11.5 m/s^2 is the
        tyres' friction circle and its ``v_switch`` the power limit's switching speed; the
        emergency deceleration and the lateral acceleration share the circle
        (:data:`_CR_LATERAL_ACCEL`, :data:`_CR_EMERGENCY_DECEL`).
        """
        lf, lr, length = 2.9 * _FT, 4.95 * _FT, 4.298
        return cls(lf_m=lf, lr_m=lr, length_m=length, width_m=1.674,
                   rear_overhang_m=0.5 * (length - lf - lr), max_steer_rad=0.910,
                   max_steer_rate_radps=0.4, max_accel_mps2=3.0, max_decel_mps2=4.0,
                   max_speed_mps=45.8, switching_speed_mps=4.755, name="ford-escort", **_CR_TYRES)

    @classmethod
    def bmw_320i(cls) -> VehicleParams:
        """CommonRoad vehicle 2 (BMW 320i): geometry, steering and tyre limits from its parameter set.

        As :meth:`ford_escort`, with ``parameters_vehicle2``'s values.
        """
        lf, lr, length = 3.793293 * _FT, 4.667707 * _FT, 4.508
        return cls(lf_m=lf, lr_m=lr, length_m=length, width_m=1.610,
                   rear_overhang_m=0.5 * (length - lf - lr), max_steer_rad=1.066,
                   max_steer_rate_radps=0.4, max_accel_mps2=3.0, max_decel_mps2=4.0,
                   max_speed_mps=50.8, switching_speed_mps=7.319, name="bmw-320i", **_CR_TYRES)

    @classmethod
    def vw_vanagon(cls) -> VehicleParams:
        """CommonRoad vehicle 3 (VW Vanagon): geometry, steering and tyre limits from its parameter set.

        As :meth:`ford_escort`, with ``parameters_vehicle3``'s values.
        """
        lf, lr, length = 3.775563 * _FT, 4.334437 * _FT, 4.569
        return cls(lf_m=lf, lr_m=lr, length_m=length, width_m=1.844,
                   rear_overhang_m=0.5 * (length - lf - lr), max_steer_rad=1.023,
                   max_steer_rate_radps=0.4, max_accel_mps2=3.0, max_decel_mps2=4.0,
                   max_speed_mps=41.7, switching_speed_mps=7.824, name="vw-vanagon", **_CR_TYRES)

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
