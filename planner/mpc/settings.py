"""Settings of the model-predictive controller: horizon, cost weights, solver options."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from preempt_base import InvalidInputError
from preempt_base.validation import require_range

__all__ = ["LateralReference", "MpcSettings"]

LateralReference = Literal["centre", "offset"]
"""How the lateral reference is chosen: the envelope's centre or a preferred offset."""


@dataclass(frozen=True)
class MpcSettings:
    """Horizon, cost weights and solver options of :class:`planner.MpcController`.

    Weights multiply squared errors in SI units; the stage cost at knot ``k`` is
    ``w_lateral (d - d_ref)^2 + w_heading psi^2 + w_speed (v - v_ref)^2 + w_steer delta^2
    + w_accel a^2 + w_steer_rate r^2 + w_accel_change (a_k - a_{k-1})^2
    + w_steer_rate_change (r_k - r_{k-1})^2 + w_slack_l1 e + w_slack_l2 e^2``.
    """

    horizon_steps: int = 50
    """Number of prediction steps N (the horizon is ``horizon_steps * dt_s``)."""
    dt_s: float = 0.1
    """Prediction step [s]."""
    backend: str = "osqp"
    """QP backend: a name registered in :data:`planner.mpc.BACKENDS` (``osqp``, ``piqp``,
    ``casadi-osqp``...) or ``qpsolvers:<solver>`` (e.g. ``qpsolvers:clarabel``); see
    :func:`planner.available_backends`."""
    sqp_iterations: int = 1
    """QP solves per cycle; 1 is the real-time iteration, more re-linearise around the last QP
    solution. A warm cycle may take one more (:attr:`relinearize_tolerance_m`)."""
    cold_start_sqp_iterations: int = 3
    """Most QP solves of a cycle without a trusted previous plan (the first, or after a bad state;
    fewer once they converge, :attr:`cold_start_tolerance_m`):
    the first linearisation is a coasting guess, around which the body rows are far from
    exact during a manoeuvre (a cold plan put the body 0.5 m outside the corridor where the
    third re-linearisation is within millimetres)."""
    cold_start_tolerance_m: float = 0.05
    """A cold start's re-linearisations end early once a QP solve moved the planned positions
    (along-road position and lateral offset, at every knot) by less than this from its
    linearisation point [m]; 0 always runs :attr:`cold_start_sqp_iterations`. One steady
    real-time-iteration cycle moves them about as much (learned closed loop, 8 scenarios x 3
    seeds: median 5 mm, 90th percentile 3.5 cm along the road and 5.6 cm across), and every
    following cycle re-linearises. Measured there: in a calm episode's first cycle the second
    solve moves the plan 2-3 cm along the road and under 1 mm across, a third 0.6-0.7 cm."""
    relinearize_tolerance_m: float = 0.1
    """A warm cycle is solved once more, linearised around its own plan, when that plan moved
    some knot's along-road position by more than this from the linearisation point and its
    body (exact corners) is then more than :attr:`consistency_tolerance_m` outside the
    corridor there, beyond its slack [m]; a large value never does. The QP's corridor rows
    hold the bounds at the linearisation point's positions, so a plan that lands elsewhere
    was held to another stretch of road. Found by the footprint test: a speed cap slowed the
    plan by 0.17 m at the horizon's end, beside a corridor ramp of slope 0.45, and left its
    body 1.5 cm outside with no slack (0.3 cm after the second round)."""
    relinearize_max_move_m: float = 1.0
    """No second round (:attr:`relinearize_tolerance_m`) for a plan that moved further than this
    along the road [m]. Such a plan is an emergency stop's (the speed band fell under the last
    plan), which the following cycles re-linearise in turn. Measured on the learned closed loop
    (8 scenarios x 3 seeds), without this bound: 54 second rounds, all in emergency stops, 51
    of them after a move of more than 1 m; they took the cycle's p99 from 2.8 to 3.8 times
    its median, and after 28 moves of more than 10 m the plan was still outside in 20."""
    untrusted_slack_m: float = 1.0
    """A plan whose body is more than this outside its corridor somewhere in the horizon
    (lateral slack) is no linearisation point for the next cycle, which starts cold instead
    (a coasting rollout and :attr:`cold_start_sqp_iterations` rounds) [m]. Found on a restart
    after a stop (``network`` variation 13, seed 136, time-to-arrival trigger, every pedestrian
    walking out; ``learned-oncoming``): the QP linearised around the standing car gave a plan
    4.4 m outside, and every later cycle, linearised around the last plan shifted, stayed
    4-5 m outside for 35 cycles, handed to PIQP each time, until the car swerved into the road's
    edge at 9.5 m/s. Starting cold after the first such plan, it reaches the goal. A body that
    fits its corridor needs no slack; where the corridor is narrower than the car the slack is
    the shortfall, decimetres."""
    lateral_reference: LateralReference = "centre"
    """``centre``: track the middle of the envelope; ``offset``: track ``lateral_offset_m``."""
    lateral_offset_m: float = 0.0
    """Preferred lateral offset of the rear-axle reference point [m] (``offset`` mode, and the
    fallback where the envelope is unbounded on a side)."""
    weight_lateral: float = 1.0
    """Weight of the lateral error [1/m^2]."""
    weight_heading: float = 1.0
    """Weight of the heading error [1/rad^2]."""
    weight_speed: float = 1.0
    """Weight of the speed error [s^2/m^2]."""
    weight_steer: float = 0.1
    """Weight of the steering angle [1/rad^2]."""
    weight_accel: float = 0.1
    """Weight of the acceleration [s^4/m^2]."""
    weight_steer_rate: float = 1.0
    """Weight of the steering rate [s^2/rad^2]."""
    weight_accel_change: float = 0.5
    """Weight of the change of acceleration between steps (jerk-like) [s^4/m^2]."""
    weight_steer_rate_change: float = 5.0
    """Weight of the change of steering rate between steps [s^2/rad^2]."""
    weight_position_regularization: float = 1e-4
    """Small weight on the along-road position's deviation from the linearisation point; keeps the
    Hessian positive definite (an unpenalised ``s`` makes it singular) [1/m^2]."""
    weight_slack_l1: float = 100.0
    """Exact (L1) penalty on envelope slack [1/m]; large enough that a reachable envelope is met
    exactly (the multipliers of the corridor rows stay well below it). Measured on the learned
    policy's closed loop (8 study scenarios x 3 seeds, 3,398 QPs): 1,000 spread the multipliers
    over 1e3-2e4 and loosened OSQP's relative dual tolerance (it scales with the 1,000 in q):
    75 QPs over 1,000 iterations and plans up to 9 cm from the exact solution; 100 gives none
    over 1,000 (p99 230) and the same envelope violation (0.0 cm), 30 cuts the tail further but
    lost 2 cm of minimum hazard clearance. Not exact for the corner rows everywhere: they hold
    every corner to the tightest bound over the road the body covers, and with the ``centre``
    reference and a corridor that opens into the next lane within a body length of the car
    (the solver benchmark's hazard envelope, hazard at 41.5 m, 10 m long, passing at 6.25 m/s)
    the centre's pull outweighs 100 and an exact QP solve trades 2.26 cm of the rows; the car's
    rectangle itself stays inside the corridor's polygon. 300 meets the rows but multiplied lane
    keeping's PIQP hand-overs (7 to 132 over 8 scenarios x 3 seeds)."""
    weight_slack_l2: float = 10.0
    """Quadratic penalty on envelope slack [1/m^2] (100 was measured to slow ADMM on QPs with
    active slack without changing the closed loop)."""
    terminal_lqr: bool = True
    """Use the discrete LQR cost-to-go of the linearised model as terminal cost; otherwise the
    stage weights."""
    use_emergency_braking: bool = True
    """Allow decelerations down to ``max_emergency_decel_mps2`` (else ``max_decel_mps2``)."""
    warm_start: bool = True
    """Warm start every QP from the previous solution shifted by one step (primal and dual)."""
    eps_abs: float = 1e-3
    """Absolute tolerance of the iterative QP solvers. With polishing, OSQP's solution is then
    exact whenever the active set is guessed right (a failed polish is re-solved 100x tighter);
    without polishing, 1e-3 leaves centimetres of error during a manoeuvre (1e-5 stays within
    1 mm but needs up to 250 iterations where the active set changes)."""
    eps_rel: float = 1e-3
    """Relative tolerance of the iterative QP solvers."""
    polishing: bool = True
    """Let OSQP polish its solution (an active-set refinement after the ADMM iterations)."""
    consistency_tolerance_m: float = 0.003
    """``osqp-piqp`` only: an OSQP solution whose inputs, driven through the QP's own dynamics,
    put a body corner further than this outside its row (beyond the slack) goes to PIQP [m].
    ADMM meets each dynamics row only to its tolerance, and the residuals compound along the
    horizon; 3 mm leaves room for the linearisation error within the 1 cm promise."""
    max_off_corridor_m: float = 5.0
    """Farthest the rear axle may be outside the corridor at its own position (beyond the
    lateral bounds there) for :meth:`MpcController.solve` to plan [m]. Beyond it the state is
    not one the QP's linearisation speaks for (100 m outside, OSQP reported "solved" with full
    throttle): the plan brakes with the steering held and says ``off-corridor``. 5 m is more
    than a lane and a half: a swerve or an emergency corridor never asks for that much in one
    cycle."""
    consistency_refine_iterations: int = 25
    """``osqp-piqp`` only: before such a QP goes to PIQP, OSQP continues from where it stopped at
    10x tighter tolerances for at most this many iterations, and the solution is kept if it
    passes the check then (0: straight to PIQP). Measured on the learned closed loop: most such
    QPs pass after 10-20 more iterations (0.15-0.35 ms), where PIQP takes 1.6 ms."""
    max_iter: int = 4000
    """Iteration limit of the iterative QP solvers."""
    max_iter_after_handover: int = 25
    """``osqp-piqp`` only: OSQP's iteration limit in the cycles right after a hand-over to PIQP,
    until OSQP solves one again within it. Hand-overs come in runs (an emergency stop changes
    the active set for several cycles). Measured on the learned closed loop (8 scenarios x 3
    seeds, full limit): of the 70 cycles after a hand-over, 38 used all 200 iterations and went
    to PIQP again, the others needed 20-225 (median 150), where PIQP takes about as long as 80.
    25 is above the 10-20 iterations of a steady cycle, so OSQP takes over again when the
    manoeuvre is over."""
    direct_handover_speed_mps: float = 1.0
    """``osqp-piqp`` only: a warm-started cycle whose warm start (the last plan, shifted) leaves
    the new speed band by more than this, slack included, at a knot the last plan covered
    (1..N-1), goes to PIQP at once, without OSQP's attempt [m/s]; a large value sends none.
    The band moves like this when an emergency stop begins (the limit drops under the plan)
    or ends (a lower bound rises over a standing car), and ADMM then needs hundreds of
    iterations. Measured on 8 scenarios x 3 seeds against a large value, interleaved: the
    learned policy's p99 cycle 3.06 against 3.24 ms, with 198 against 203 hand-overs; lane
    keeping the same p99 (2.75 against 2.73 ms) with 188 against 15 hand-overs (its emergency
    band drops every second cycle, and OSQP solved those QPs in 40-180 iterations)."""
    direct_handover_speed_after_handover_mps: float = 0.01
    """``osqp-piqp`` only: the same rule as :attr:`direct_handover_speed_mps`, with this
    threshold, in the cycles right after a hand-over (OSQP on :attr:`max_iter_after_handover`)
    [m/s]. Measured on the learned closed loop (8 scenarios x 3 seeds): of the 124 such cycles
    OSQP solved 24 in time, and their warm starts left the band by at most 0.001 m/s; of the 100
    it did not solve, 52 left it by 0.02-1.0 m/s, and each cost 0.6 ms of OSQP before PIQP."""
    check_termination: int = 10
    """OSQP checks its termination criteria every this many iterations."""
    time_limit_s: float = 0.0
    """Wall-clock limit per QP solve [s]; 0 means none."""
    osqp_scaling: int = 10
    """OSQP's Ruiz equilibration iterations (0 switches scaling off)."""
    osqp_rho: float = 0.1
    """OSQP's initial ADMM step size rho."""
    osqp_adaptive_rho: bool = True
    """Let OSQP adapt rho (each change refactorises the KKT matrix)."""
    osqp_check_dualgap: bool = True
    """Let OSQP 1.x also require a small duality gap before it stops."""
    osqp_corner_row_weight: float = 1.0
    """``osqp`` and ``osqp-piqp`` only: OSQP is given the body-corner rows multiplied by this
    (their bounds too, and their multipliers divided by it), so that its stopping test holds
    them this many times tighter; 1 gives OSQP the QP as it is. OSQP tests the rows' residual
    against ``eps_abs`` plus ``eps_rel`` times the largest row value, which is the speed (about
    11 m/s): about 1.2 cm in metres, where :attr:`consistency_tolerance_m` asks 3 mm of the
    corners. Its equilibration (:attr:`osqp_scaling`) undoes most of the weight inside the
    iterations, so it is mostly where OSQP stops that changes."""
    piqp_eps_abs: float = 1e-8
    """PIQP's absolute tolerance, on its residuals and on the duality gap (PIQP's default)."""
    piqp_eps_rel: float = 1e-9
    """PIQP's relative tolerance, on its residuals and on the duality gap (PIQP's default)."""
    jit: bool = True
    """Compile the fused linearisation function to C (needs a C compiler; falls back to the
    CasADi virtual machine if compiling fails)."""
    speed_band_slope: bool = False
    """Linearise the speed band along the road too: each speed row bounds ``v - g s`` by the
    band at the linearisation position minus ``g`` times it, ``g`` the band's slope there
    (where it falls, 0 where it rises), so a plan that travels further than the linearisation
    meets the lower band it reaches. Without it the band is looked up at the linearisation
    positions only, and an emergency stop's plans alternate between a full and a gentle stop,
    the gentle one above the band at its own positions (see ``docs/mpc-low-level.md``). The
    NumPy look-up (envelopes the compiled one does not take) keeps slope 0. Off by default: on
    two of the nine real CommonRoad streets the ego then brakes harder and is hit from behind,
    or a contact becomes the ego's (``docs/mpc-low-level.md``)."""

    @classmethod
    def realtime(cls) -> MpcSettings:
        """The planner's preset (what :class:`planner.PlannerSettings` uses).

        Horizon N = 50 steps of 0.1 s; warm-started OSQP without polishing (tens of iterations per
        cycle), capped at 200 iterations, with PIQP for the QPs it does not finish by then (about 5 %
        of the learned policy's cycles in the study's closed loops, nearly all in emergency stops,
        where the active set changes) and for the solutions whose inputs do not keep the body inside
        through the QP's own dynamics (``MpcSettings.consistency_tolerance_m``): the cycle stays
        bounded and those plans are exact to a millimetre (see ``planner.mpc.OsqpPiqpBackend``).

        Three solver settings were chosen on the learned closed loop (8 study scenarios x 3 seeds,
        variants interleaved episode by episode). OSQP checks for termination every 7 iterations
        (warm-started QPs mostly converge within 7 to 14; checks every 4, 5, 6, 7, 8, 10 and 12 gave
        cycle medians of 1.15, 1.12, 1.16, 1.10, 1.11, 1.18 and 1.22 ms in one run, solver medians
        0.62, 0.59, 0.62, 0.56, 0.58, 0.64 and 0.69 ms), and PIQP stops at 1e-6 / 1e-7 instead of its
        1e-8 / 1e-9 (on the 178 QPs it was handed: 12 instead of 14 iterations, 1.59 against 1.72 ms,
        plans within 0.09 cm of the tighter ones); both held on seeds 3-5. OSQP is given the body-
        corner rows weighted by 2 (``MpcSettings.osqp_corner_row_weight``), so that it stops with them
        within about 6 mm instead of 1.2 cm: 170 instead of 180 QPs handed to PIQP, the p99 cycle 2.56
        against 2.73 ms at the same median; on 30 random scenarios it was not chosen on, 42 against 53
        hand-overs and 2.38 against 2.80 ms. The plans then stop about twice as far from the exact QP
        solution (study: 90th percentile 0.34 against 0.18 cm laterally).

        OSQP equilibrates with 2 Ruiz passes instead of its 10 (:attr:`osqp_scaling`). OSQP redoes
        the equilibration whenever the matrices change, which is every cycle here: of the 300 us
        its matrix update took, about 230 were the ten passes. On the learned closed loop (8 study
        scenarios x 3 seeds, busy other core, interleaved) the solver's median fell from 0.83 to
        0.63 ms and the cycle's from 2.13 to 1.91 ms, with the same iterations p99 (56), 170
        against 167 hand-overs, and no body outside the envelope. It held on 7 other families
        (the out-of-training scenes, ``parked-row``, ``network``, ``random``; 3 seeds): solver
        0.58 against 0.78 ms, the same 63 hand-overs and iterations p99. One pass was as fast but
        doubled the hand-overs there (125) and raised the iterations p99 to 66.
        """
        return cls(polishing=False, backend="osqp-piqp", max_iter=200, check_termination=7,
                   piqp_eps_abs=1e-6, piqp_eps_rel=1e-7, osqp_corner_row_weight=2.0, osqp_scaling=2)

    def __post_init__(self) -> None:
        if not isinstance(self.horizon_steps, int) or not 2 <= self.horizon_steps <= 1000:
            raise InvalidInputError(
                f"horizon_steps must be an integer in [2, 1000], got {self.horizon_steps!r}"
            )
        require_range("dt_s", self.dt_s, 0.0, 2.0, unit="s")
        if not isinstance(self.backend, str) or not self.backend:
            raise InvalidInputError(f"backend must be a non-empty string, got {self.backend!r}")
        if not isinstance(self.sqp_iterations, int) or not 1 <= self.sqp_iterations <= 50:
            raise InvalidInputError(
                f"sqp_iterations must be an integer in [1, 50], got {self.sqp_iterations!r}"
            )
        if (not isinstance(self.cold_start_sqp_iterations, int)
                or not 1 <= self.cold_start_sqp_iterations <= 50):
            raise InvalidInputError("cold_start_sqp_iterations must be an integer in [1, 50], got "
                                    f"{self.cold_start_sqp_iterations!r}")
        require_range("relinearize_tolerance_m", self.relinearize_tolerance_m, 0.0, 1e9,
                      low_inclusive=True, unit="m")
        require_range("relinearize_max_move_m", self.relinearize_max_move_m, 0.0, 1e9,
                      low_inclusive=True, unit="m")
        require_range("untrusted_slack_m", self.untrusted_slack_m, 0.0, 1e9, unit="m")
        require_range("cold_start_tolerance_m", self.cold_start_tolerance_m, 0.0, 10.0,
                      low_inclusive=True, unit="m")
        if self.lateral_reference not in ("centre", "offset"):
            raise InvalidInputError(
                f"lateral_reference must be 'centre' or 'offset', got {self.lateral_reference!r}"
            )
        require_range("lateral_offset_m", self.lateral_offset_m, -50.0, 50.0, unit="m")
        for name in ("weight_lateral", "weight_heading", "weight_speed", "weight_steer",
                     "weight_accel", "weight_steer_rate", "weight_accel_change",
                     "weight_steer_rate_change", "weight_slack_l1", "weight_slack_l2"):
            require_range(name, getattr(self, name), 0.0, 1e9, low_inclusive=True)
        require_range("weight_position_regularization", self.weight_position_regularization,
                      0.0, 1e3)
        if self.weight_accel + self.weight_accel_change <= 0.0 or (
                self.weight_steer_rate + self.weight_steer_rate_change <= 0.0):
            raise InvalidInputError(
                "each input needs a positive weight: weight_accel + weight_accel_change and "
                "weight_steer_rate + weight_steer_rate_change must be > 0"
            )
        require_range("eps_abs", self.eps_abs, 0.0, 1.0)
        require_range("eps_rel", self.eps_rel, 0.0, 1.0, low_inclusive=True)
        require_range("consistency_tolerance_m", self.consistency_tolerance_m, 0.0, 1.0, unit="m")
        require_range("max_off_corridor_m", self.max_off_corridor_m, 0.0, 1e3, unit="m")
        if (not isinstance(self.consistency_refine_iterations, int)
                or not 0 <= self.consistency_refine_iterations <= 10_000):
            raise InvalidInputError("consistency_refine_iterations must be an integer in [0, 10000], "
                                    f"got {self.consistency_refine_iterations!r}")
        if not isinstance(self.max_iter, int) or not 1 <= self.max_iter <= 10_000_000:
            raise InvalidInputError(f"max_iter must be an integer in [1, 1e7], got {self.max_iter!r}")
        if (not isinstance(self.max_iter_after_handover, int)
                or not 1 <= self.max_iter_after_handover <= 10_000_000):
            raise InvalidInputError("max_iter_after_handover must be an integer in [1, 1e7], got "
                                    f"{self.max_iter_after_handover!r}")
        if not isinstance(self.check_termination, int) or not 1 <= self.check_termination <= 1000:
            raise InvalidInputError(
                f"check_termination must be an integer in [1, 1000], got {self.check_termination!r}"
            )
        require_range("time_limit_s", self.time_limit_s, 0.0, 60.0, low_inclusive=True, unit="s")
        require_range("direct_handover_speed_mps", self.direct_handover_speed_mps, 0.0, 1e9,
                      low_inclusive=True, unit="m/s")
        require_range("direct_handover_speed_after_handover_mps",
                      self.direct_handover_speed_after_handover_mps, 0.0, 1e9, low_inclusive=True,
                      unit="m/s")
        if not isinstance(self.osqp_scaling, int) or not 0 <= self.osqp_scaling <= 100:
            raise InvalidInputError(f"osqp_scaling must be an integer in [0, 100], got {self.osqp_scaling!r}")
        require_range("osqp_rho", self.osqp_rho, 0.0, 1e6)
        require_range("osqp_corner_row_weight", self.osqp_corner_row_weight, 0.0, 1e3)
        require_range("piqp_eps_abs", self.piqp_eps_abs, 0.0, 1.0)
        require_range("piqp_eps_rel", self.piqp_eps_rel, 0.0, 1.0, low_inclusive=True)
        for name in ("osqp_adaptive_rho", "osqp_check_dualgap", "polishing", "warm_start",
                     "terminal_lqr", "use_emergency_braking", "jit", "speed_band_slope"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidInputError(f"{name} must be True or False, got {getattr(self, name)!r}")

    @property
    def horizon_s(self) -> float:
        """Prediction horizon [s]."""
        return self.horizon_steps * self.dt_s
