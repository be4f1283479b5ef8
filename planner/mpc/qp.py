"""The sparse QP of one real-time iteration, with a fixed sparsity pattern updated in place.

Decision vector ``z`` (all blocks stacked in this order):

* ``X``: states ``x_0 .. x_N`` (5 each), the along-road position relative to the current one;
* ``U``: inputs ``u_0 .. u_{N-1}`` (acceleration, steering rate);
* ``EL``: lateral slack ``e_1 .. e_N`` [m] of the body-corridor constraints;
* ``EV``: speed slack ``e^v_1 .. e^v_N`` [m/s] of the speed band.

Constraints ``l <= A z <= u`` (row blocks in this order): initial state; linearised dynamics
``x_{k+1} = A_k x_k + B_k u_k + c_k``; the four body corners inside the corridor (soft);
the speed band (soft); actuator limits on the inputs (hard); steering-angle and speed limits on
the states (hard); slack >= 0.

The body corner at longitudinal offset ``l`` from the rear axle (front bumper or rear bumper)
and side ``sigma = +1`` (left) or ``-1`` (right) has the lateral offset
``d + l sin(psi) + sigma w cos(psi)`` (``w`` the half width), linearised around the
linearisation point's heading error. The corridor for a knot is the tightest corridor over the
stretch of road the body covers (from the rear to the front bumper), so the whole rectangle is
inside whenever its four corners are.

The dynamics come from :meth:`vehicle.KinematicBicycle.linearization_function`, mapped over the
horizon inside one (optionally compiled) CasADi function that is called through a zero-copy
buffer, so no NumPy <-> CasADi conversion happens per cycle.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.sparse as sp

from constraints import Envelope
from planner.compiled_cache import compiled_function, default_cache
from planner.mpc.corridor import CORRIDOR_KNOTS, corridor_function
from planner.mpc.limits import speed_dependent_bounds
from planner.mpc.settings import MpcSettings
from preempt_base import InvalidInputError
from vehicle import FrenetState, KinematicBicycle, VehicleParams

__all__ = ["AssemblyInput", "MpcQp", "QpData", "QpLayout", "bounds_at", "corridor_over_body", "shift_blocks"]

NX, NU = len(FrenetState), 2
_S, _D, _PSI, _V, _STEER = (FrenetState.S, FrenetState.D, FrenetState.HEADING_ERROR,
                            FrenetState.SPEED, FrenetState.STEER)
_FP_ROWS = 4  # body corners: front-right, rear-right, front-left, rear-left
_ASSEMBLY_CACHE: dict[tuple[Any, ...], ca.Function] = {}
_CONSISTENCY_CACHE: dict[tuple[Any, ...], ca.Function] = {}
_CORRIDOR_CACHE: dict[tuple[Any, ...], ca.Function] = {}
_SPEED_CHECK_CACHE: dict[tuple[Any, ...], ca.Function] = {}
_TERMINAL_TABLES: dict[tuple[float, ...], dict[tuple[float, float], np.ndarray]] = {}


@dataclass(frozen=True)
class QpData:
    """One QP ``min 1/2 z'Pz + q'z  s.t.  lower <= Az <= upper``; the matrices keep a fixed sparsity."""

    P: sp.csc_matrix
    """Upper triangle of the Hessian, CSC with sorted indices."""
    q: np.ndarray
    """Linear cost, shape (n,)."""
    A: sp.csc_matrix
    """Constraint matrix, CSC with sorted indices."""
    lower: np.ndarray
    """Lower bounds, shape (m,); ``-inf`` where unbounded."""
    upper: np.ndarray
    """Upper bounds, shape (m,); ``+inf`` where unbounded."""
    P_changed: bool
    """True when ``P``'s values differ from the previous QP of the same builder."""
    finite: bool | None = None
    """Whether ``P``, ``q`` and ``A`` hold only finite values and the bounds no NaN, as the
    builder found while writing them; None when nobody checked (see :meth:`is_finite`). It
    describes the builder's arrays: a copy with other arrays (``dataclasses.replace``) should
    set it back to None."""

    def is_finite(self) -> bool:
        """True when ``P``, ``q`` and ``A`` are finite and no bound is NaN (bounds may be infinite).

        Takes :attr:`finite` when the builder set it, else checks the arrays.
        """
        if self.finite is not None:
            return self.finite
        # A sum is finite exactly when every term is (short of an overflow, which is no usable
        # QP either).
        return (math.isfinite(float(self.q.sum()) + float(self.A.data.sum()) + float(self.P.data.sum()))
                and not np.isnan(self.lower).any() and not np.isnan(self.upper).any())


@dataclass(frozen=True)
class AssemblyInput:
    """The blocks of the compiled assembly's input vector ``w``: names, sizes and slices.

    The one place that knows where each block lives: :meth:`MpcQp._build_assembly` splits the
    symbolic input with :meth:`split` and the per-cycle update writes through :meth:`view`.
    Blocks, in order (knots 1..N unless said otherwise):

    * ``states``: linearisation states ``x_0 .. x_N``, column-major (5 each; ``s`` relative to
      the measured one);
    * ``inputs``: linearisation inputs ``u_0 .. u_{N-1}`` (2 each);
    * ``curvature``: path curvature at ``x_0 .. x_{N-1}`` [1/m];
    * ``state``: the measured state (5);
    * ``lateral_lower``, ``lateral_upper``, ``speed_lower``, ``speed_upper``: the corridor over
      the body's stretch;
    * ``lateral_reference``, ``speed_reference``;
    * ``previous_input``: the input applied in the previous cycle (2);
    * ``terminal``: the terminal weight of (d, psi, v, steer), column-major (16);
    * ``speed_slope``: the slopes of the speed lower and upper rows along the road (2 x N; read
      only with ``MpcSettings.speed_band_slope``).
    """

    horizon_steps: int
    """Horizon N."""
    blocks: tuple[tuple[str, int], ...] = field(init=False)
    """(name, size) of every block, in order (derived from :attr:`horizon_steps`)."""
    slices: dict[str, slice] = field(init=False, repr=False, compare=False)
    """Where each block lives in ``w`` (derived)."""

    #: The corridor and the references: consecutive blocks the look-up writes at once.
    REFERENCES: ClassVar[tuple[str, ...]] = ("lateral_lower", "lateral_upper", "speed_lower",
                                             "speed_upper", "lateral_reference", "speed_reference")

    def __post_init__(self) -> None:
        n = self.horizon_steps
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise InvalidInputError(f"horizon_steps must be an integer of at least 2, got {n!r}")
        blocks = (("states", NX * (n + 1)), ("inputs", NU * n), ("curvature", n), ("state", NX),
                  *((name, n) for name in self.REFERENCES), ("previous_input", NU),
                  ("terminal", (NX - 1) ** 2), ("speed_slope", 2 * n))
        slices, at = {}, 0
        for name, size in blocks:
            slices[name] = slice(at, at + size)
            at += size
        object.__setattr__(self, "blocks", blocks)
        object.__setattr__(self, "slices", slices)

    @property
    def size(self) -> int:
        """Length of ``w``."""
        return sum(size for _, size in self.blocks)

    def span(self, first: str, last: str) -> slice:
        """The slice from block ``first`` to block ``last`` (both included).

        Parameters
        ----------
        first, last
            Block names, ``first`` not after ``last``.

        Returns
        -------
        slice
            Where the blocks lie in ``w``.
        """
        start, stop = self.slices[first].start, self.slices[last].stop
        if stop <= start:
            raise InvalidInputError(f"block {first!r} comes after {last!r}")
        return slice(start, stop)

    def view(self, w: np.ndarray, name: str) -> np.ndarray:
        """Block ``name`` of an input vector (a view, for writing in place).

        Parameters
        ----------
        w
            An input vector of this layout, shape (:attr:`size`,).
        name
            A block name.

        Returns
        -------
        numpy.ndarray
            The block.
        """
        return w[self.slices[name]]

    def split(self, w: ca.MX) -> dict[str, ca.MX]:
        """The blocks of a symbolic input vector, by name.

        Parameters
        ----------
        w
            A CasADi column of length :attr:`size`.

        Returns
        -------
        dict
            Block name -> its part of ``w``.
        """
        offsets = [0]
        for _, size in self.blocks:
            offsets.append(offsets[-1] + size)
        parts = ca.vertsplit(w, offsets)
        return {name: part for (name, _), part in zip(self.blocks, parts, strict=True)}


class QpLayout:
    """Index arithmetic of the decision vector and the constraint rows for horizon ``N``.

    Parameters
    ----------
    horizon_steps
        Horizon ``N``: the number of steps (knots ``0 .. N`` of the states).
    """

    def __init__(self, horizon_steps: int) -> None:
        n = self.N = horizon_steps
        self.x0 = 0
        self.u0 = NX * (n + 1)
        self.el0 = self.u0 + NU * n
        self.ev0 = self.el0 + n
        self.n_variables = self.ev0 + n
        self.row_init = 0
        self.row_dyn = NX
        self.row_fp = self.row_dyn + NX * n
        self.row_speed = self.row_fp + _FP_ROWS * n
        self.row_input = self.row_speed + 2 * n
        self.row_state = self.row_input + NU * n
        self.row_slack = self.row_state + 2 * n
        self.n_constraints = self.row_slack + 2 * n
        # (start, knots, width) of every block, for shifting a solution by one step.
        self.primal_blocks = ((self.x0, n + 1, NX), (self.u0, n, NU), (self.el0, n, 1),
                              (self.ev0, n, 1))
        self.dual_blocks = ((self.row_dyn, n, NX), (self.row_fp, n, _FP_ROWS),
                            (self.row_speed, n, 2), (self.row_input, n, NU),
                            (self.row_state, n, 2), (self.row_slack, n, 1),
                            (self.row_slack + n, n, 1))
        # The shifts as one gather each: 0.8 us against 5.7 us block by block (N = 50).
        self._primal_shift = shift_blocks(np.arange(self.n_variables), self.primal_blocks)
        self._dual_shift = shift_blocks(np.arange(self.n_constraints), self.dual_blocks)

    def states(self, z: np.ndarray) -> np.ndarray:
        """The state block of a solution, shape (N+1, 5) (a view).

        Parameters
        ----------
        z
            A decision vector of this layout, shape (:attr:`n_variables`,).

        Returns
        -------
        numpy.ndarray
            States ``x_0 .. x_N``, one row each.
        """
        return z[self.x0:self.u0].reshape(self.N + 1, NX)

    def inputs(self, z: np.ndarray) -> np.ndarray:
        """The input block of a solution, shape (N, 2) (a view).

        Parameters
        ----------
        z
            A decision vector of this layout, shape (:attr:`n_variables`,).

        Returns
        -------
        numpy.ndarray
            Inputs ``u_0 .. u_{N-1}`` (acceleration [m/s^2], steering rate [rad/s]), one row each.
        """
        return z[self.u0:self.el0].reshape(self.N, NU)

    def lateral_slack(self, z: np.ndarray) -> np.ndarray:
        """Lateral slack ``e_1 .. e_N`` [m] (a view).

        Parameters
        ----------
        z
            A decision vector of this layout, shape (:attr:`n_variables`,).

        Returns
        -------
        numpy.ndarray
            The lateral slack, shape (N,).
        """
        return z[self.el0:self.ev0]

    def speed_slack(self, z: np.ndarray) -> np.ndarray:
        """Speed slack ``e^v_1 .. e^v_N`` [m/s] (a view).

        Parameters
        ----------
        z
            A decision vector of this layout, shape (:attr:`n_variables`,).

        Returns
        -------
        numpy.ndarray
            The speed slack, shape (N,).
        """
        return z[self.ev0:self.n_variables]

    def shift_primal(self, z: np.ndarray) -> np.ndarray:
        """A solution moved one step ahead in time (the last knot repeated).

        Parameters
        ----------
        z
            A decision vector of this layout, shape (:attr:`n_variables`,).

        Returns
        -------
        numpy.ndarray
            A new vector of the same shape: each block's knot ``k + 1`` at knot ``k``.
        """
        return z[self._primal_shift]

    def shift_dual(self, y: np.ndarray) -> np.ndarray:
        """Constraint multipliers moved one step ahead in time (the last knot repeated).

        The initial-state rows are kept as they are.

        Parameters
        ----------
        y
            Multipliers of this layout's constraint rows, shape (:attr:`n_constraints`,).

        Returns
        -------
        numpy.ndarray
            A new vector of the same shape: each row block's knot ``k + 1`` at knot ``k``.
        """
        return y[self._dual_shift]


def shift_blocks(vector: np.ndarray, blocks: tuple[tuple[int, int, int], ...]) -> np.ndarray:
    """A copy of ``vector`` with every (start, knots, width) block moved one knot earlier.

    Each block holds ``knots`` consecutive groups of ``width`` entries; the last group is kept.

    Parameters
    ----------
    vector
        A one-dimensional array holding the blocks.
    blocks
        ``(start, knots, width)`` of every block: its first index in ``vector``, its number of
        knots and the entries per knot.

    Returns
    -------
    numpy.ndarray
        The shifted copy, of the shape of ``vector``; entries outside the blocks unchanged.
    """
    out = vector.copy()
    for start, knots, width in blocks:
        block = out[start:start + knots * width].reshape(knots, width)
        block[:-1] = block[1:].copy()
    return out


class _Pattern:
    """Builds a sparse matrix from COO blocks once, and remembers where each block's values go."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._vals: list[np.ndarray] = []
        self._count = 0
        self.slices: dict[str, slice] = {}

    def add(self, name: str, rows: np.ndarray, cols: np.ndarray, vals: np.ndarray | float) -> None:
        rows, cols = np.broadcast_arrays(np.asarray(rows, int), np.asarray(cols, int))
        values = np.broadcast_to(np.asarray(vals, float), rows.shape)
        rows, cols = rows.ravel(), cols.ravel()
        self._rows.append(rows)
        self._cols.append(cols)
        self._vals.append(values.ravel().copy())
        self.slices[name] = slice(self._count, self._count + rows.size)
        self._count += rows.size

    def finish(self) -> tuple[sp.csc_matrix, np.ndarray]:
        """The CSC matrix and ``position[i]``: where COO entry ``i`` lives in ``.data``."""
        rows, cols = np.concatenate(self._rows), np.concatenate(self._cols)
        labels = np.arange(1, rows.size + 1, dtype=float)
        labelled = sp.coo_matrix((labels, (rows, cols)), shape=self.shape).tocsc()
        labelled.sort_indices()
        if labelled.nnz != rows.size:
            raise RuntimeError("duplicate entries in a QP sparsity pattern")
        order = labelled.data.astype(int) - 1
        position = np.empty_like(order)
        position[order] = np.arange(order.size)
        matrix = labelled.copy()
        matrix.data = np.concatenate(self._vals)[order]
        return matrix, position


def bounds_at(envelope: Envelope, s_m: np.ndarray) -> np.ndarray:
    """All four bounds at positions ``s_m`` at once (see :meth:`constraints.Envelope.bounds_at`).

    Parameters
    ----------
    envelope
        The envelope to read.
    s_m
        Positions along the road [m], shape (n,).

    Returns
    -------
    numpy.ndarray
        Lateral lower, lateral upper [m], speed lower, speed upper [m/s], shape (4, n).
    """
    return envelope.bounds_at(s_m)


def corridor_over_body(envelope: Envelope, s_m: np.ndarray, rear_m: float, front_m: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tightest bounds over the stretch ``[s - rear_m, s + front_m]`` for each position ``s``.

    Bounds are piecewise linear between knots, so the extremes over a stretch are attained at
    its ends or at a knot inside it. Where the speed band is crossed over a stretch (its lower
    bound somewhere above its upper bound somewhere else), the lower bound drops to the upper
    one, the aggregator's rule (:func:`constraints.repair_envelope`); the lateral corridor is
    left as it is (the body then does not fit, which the QP's slack shows).

    Parameters
    ----------
    envelope
        The envelope to read.
    s_m
        Positions of the body's reference point (the rear axle) along the road [m], a number or
        an array of any shape.
    rear_m
        Distance from the reference point back to the rear bumper [m].
    front_m
        Distance from the reference point forward to the front bumper [m].

    Returns
    -------
    tuple of numpy.ndarray
        Lateral lower, lateral upper [m], speed lower, speed upper [m/s], each of the shape of
        ``s_m`` (at least one-dimensional).
    """
    s = np.atleast_1d(np.asarray(s_m, float))
    count = s.size
    ends = np.concatenate([s - rear_m, s + front_m])
    at = bounds_at(envelope, ends)
    lower = np.maximum(at[0::2, :count], at[0::2, count:])  # lateral lower, speed lower
    upper = np.minimum(at[1::2, :count], at[1::2, count:])  # lateral upper, speed upper
    knots = envelope.s_m
    # Knots strictly inside each stretch form the index range [first, last).
    first = np.searchsorted(knots, ends[:count], side="right")
    last = np.searchsorted(knots, ends[count:], side="left")
    has = last > first
    if has.any():
        # reduceat over the pairs (first, last) reduces values[first:last] at the even results;
        # the padded copy keeps ``last == K`` a valid index.
        values = envelope.stacked_bounds
        padded = np.hstack([values, values[:, -1:]])
        pairs = np.empty(2 * count, dtype=np.intp)
        pairs[0::2], pairs[1::2] = first, last
        inner_lower = np.maximum.reduceat(padded[0::2], pairs, axis=1)[:, 0::2]
        inner_upper = np.minimum.reduceat(padded[1::2], pairs, axis=1)[:, 0::2]
        lower = np.where(has, np.maximum(lower, inner_lower), lower)
        upper = np.where(has, np.minimum(upper, inner_upper), upper)
    # A braking band that falls along the road, lower = upper after the aggregator's repair
    # (an emergency stop under a speed floor), is otherwise crossed over every stretch: the
    # speed slack is then active at every knot, and OSQP needs hundreds of iterations.
    np.minimum(lower[1], upper[1], out=lower[1])
    shape = np.shape(s_m)
    return (lower[0].reshape(shape), upper[0].reshape(shape), lower[1].reshape(shape),
            upper[1].reshape(shape))


def _affine_step(model: KinematicBicycle, dt_s: float) -> ca.Function:
    """One step ``(x, u, kappa) -> (A, B, c)`` of the linearised model, in SX."""
    lin = model.linearization_function(dt_s)
    xs, us, ks = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("kappa")
    x_next, a_step, b_step = lin(xs, us, ks)
    return ca.Function("mpc_affine_step", [xs, us, ks],
                       [ca.densify(a_step), ca.densify(b_step), x_next - a_step @ xs - b_step @ us])


def _compiled(name: str, inputs: list[ca.MX], outputs: list[ca.MX], jit: bool) -> ca.Function:
    """A CasADi function, compiled to C when ``jit`` (interpreted without a working compiler).

    The compiled code comes from the per-machine cache (:mod:`planner.compiled_cache`), so
    only the first process on a machine pays for the compiler.
    """
    function = ca.Function(name, inputs, outputs)
    return compiled_function(function) if jit else function


def _scatter(template: np.ndarray, parts: list[tuple[np.ndarray, ca.MX]]) -> ca.MX:
    """``template`` with each part's values written at its positions.

    Assignments into the template's copy, which CasADi's code does in place. The template
    plus a constant 0/1 scatter matrix times the values, as before, also copied the matrix into
    the work vector on every call: 32 against 43 us an assembly, warm (N = 50, compiled).
    """
    out = ca.MX(ca.DM(np.array(template, float)))
    for positions, values in parts:
        out[[int(i) for i in positions]] = values
    return out


class MpcQp:
    """Builds the QP of one real-time iteration, updating a fixed sparsity pattern in place.

    Parameters
    ----------
    params
        Vehicle geometry and limits (footprint, actuator bounds).
    settings
        Horizon and weights.
    """

    def __init__(self, params: VehicleParams, settings: MpcSettings) -> None:
        self.params = params
        self.settings = settings
        self.model = KinematicBicycle(params, "frenet")
        self.layout = lay = QpLayout(settings.horizon_steps)
        n = self.N = settings.horizon_steps
        # Structural sparsity of the step Jacobians (entries that can be non-zero).
        lin = self.model.linearization_function(settings.dt_s)
        self._a_mask = np.array(ca.DM(lin.sparsity_out(1), 1)) != 0
        self._b_mask = np.array(ca.DM(lin.sparsity_out(2), 1)) != 0
        self._build_constraint_pattern(lay, n)
        self._build_cost_pattern(lay, n)
        self._terminal_cache: dict[tuple[float, float], np.ndarray] = {}
        self._precompute_terminal_weights()
        self._terminal_key: tuple[float, float] | None = None
        self.q = np.zeros(lay.n_variables)
        self.l = np.zeros(lay.n_constraints)
        self.u = np.zeros(lay.n_constraints)
        self._fill_constant_bounds(lay, n)
        # The whole per-cycle assembly (linearisation, corner rows, bounds, linear cost) is one
        # compiled function writing straight into the QP's arrays; Python only looks up the
        # corridor and the references. Measured on the learned policy's closed loop: the
        # NumPy assembly took about as long as OSQP's own solve.
        self.inputs = inputs = AssemblyInput(n)
        self._assembly = self._build_assembly()
        self._a_in = np.zeros(inputs.size)
        # The blocks the update writes every cycle, as views (see AssemblyInput).
        self._w_lin_x = inputs.view(self._a_in, "states").reshape(n + 1, NX)
        self._w_lin_u = inputs.view(self._a_in, "inputs")
        self._w_kappa = inputs.view(self._a_in, "curvature")
        self._w_state = inputs.view(self._a_in, "state")
        self._w_previous_input = inputs.view(self._a_in, "previous_input")
        self._w_terminal = inputs.view(self._a_in, "terminal")
        self._w_speed_slope = inputs.view(self._a_in, "speed_slope")
        self._a_buffer, self._assemble = self._assembly.buffer()
        # CasADi's type stubs ask for a size; the binding takes it from the buffer.
        self._a_buffer.set_arg(0, memoryview(self._a_in))  # type: ignore[call-arg, arg-type]
        self._unfit = np.zeros(1)
        for index, array in enumerate((self.A.data, self.l, self.u, self.q, self._unfit)):
            self._a_buffer.set_res(index, memoryview(array))  # type: ignore[call-arg, arg-type]
        self._p_finite = bool(np.isfinite(self.P.data).all())
        # The consistency check reads the QP the assembly last wrote, in place (no copy).
        self._consistency = self._build_consistency()
        self._c_z = np.zeros(lay.n_variables)
        self._c_gap = np.zeros(1)
        self._c_buffer, self._check = self._consistency.buffer()
        for index, array in enumerate((self.A.data, self.l, self.u, self._c_z)):
            self._c_buffer.set_arg(index, memoryview(array))  # type: ignore[call-arg, arg-type]
        self._c_buffer.set_res(0, memoryview(self._c_gap))  # type: ignore[call-arg, arg-type]
        self._v_out = np.zeros(1)
        self._v_buffer, self._check_speed = self._build_speed_check().buffer()
        speed_arrays = [self.l, self.u, self._c_z]
        if settings.speed_band_slope:
            speed_arrays.append(self._w_speed_slope)
        for index, array in enumerate(speed_arrays):
            self._v_buffer.set_arg(index, memoryview(array))  # type: ignore[call-arg, arg-type]
        self._v_buffer.set_res(0, memoryview(self._v_out))  # type: ignore[call-arg, arg-type]
        # The corridor and the references at knots 1..N occupy six consecutive blocks of the
        # assembly's input; the compiled look-up (jit only: interpreted it is slower than NumPy)
        # writes them there.
        self._references = self._a_in[inputs.span("lateral_lower", "speed_reference")]
        self._corridor_call: Any = None
        self._corridor_finite_call: Any = None
        if settings.jit:
            k = CORRIDOR_KNOTS
            general, finite = self._build_corridor(finite=False), self._build_corridor(finite=True)
            self._k_in = np.zeros(general.size1_in(0))
            self._k_buffers = [function.buffer() for function in (general, finite)]
            self._k_dense = np.zeros(1)
            for buffer, _ in self._k_buffers:
                buffer.set_arg(0, memoryview(self._k_in))  # type: ignore[call-arg, arg-type]
                buffer.set_res(0, memoryview(self._references))  # type: ignore[call-arg, arg-type]
                buffer.set_res(1, memoryview(self._k_dense))  # type: ignore[call-arg, arg-type]
                if settings.speed_band_slope:
                    buffer.set_res(2, memoryview(self._w_speed_slope))  # type: ignore[call-arg, arg-type]
            self._corridor_call, self._corridor_finite_call = (call for _, call in self._k_buffers)
            self._k_s, self._k_knots = self._k_in[:n], self._k_in[n:n + k]
            self._k_values = self._k_in[n + k:n + 5 * k].reshape(4, k)
            self._k_wanted = self._k_in[n + 5 * k:2 * n + 5 * k]
            # Knots past the envelope's last are +inf and their values 0 (see corridor_function;
            # the look-up for finite envelopes reads the value after the last knot, times 0):
            # written once, and again only where a longer envelope of an earlier cycle left real
            # ones.
            self._k_knots[:] = np.inf
            self._k_count = 0

    # Pattern construction ------------------------------------------------------------------
    def _build_constraint_pattern(self, lay: QpLayout, n: int) -> None:
        pat = _Pattern((lay.n_constraints, lay.n_variables))
        k = np.arange(n)
        i5 = np.arange(NX)
        pat.add("init", lay.row_init + i5, lay.x0 + i5, 1.0)
        # x_{k+1} - A_k x_k - B_k u_k = c_k
        rows = lay.row_dyn + NX * k[:, None] + i5[None, :]
        pat.add("dyn_next", rows, lay.x0 + NX * (k[:, None] + 1) + i5[None, :], 1.0)
        ai, aj = np.nonzero(self._a_mask)
        pat.add("dyn_A", lay.row_dyn + NX * k[:, None] + ai[None, :],
                lay.x0 + NX * k[:, None] + aj[None, :], 0.0)
        bi, bj = np.nonzero(self._b_mask)
        pat.add("dyn_B", lay.row_dyn + NX * k[:, None] + bi[None, :],
                lay.u0 + NU * k[:, None] + bj[None, :], 0.0)
        # body corners at knots 1..N: coefficient 1 on d, a_c on psi, +1 (lower) / -1 (upper) on e
        c4 = np.arange(_FP_ROWS)
        fp_rows = lay.row_fp + _FP_ROWS * k[:, None] + c4[None, :]
        x_k1 = lay.x0 + NX * (k[:, None] + 1)
        pat.add("fp_d", fp_rows, np.broadcast_to(x_k1 + 1, fp_rows.shape), 1.0)
        pat.add("fp_psi", fp_rows, np.broadcast_to(x_k1 + 2, fp_rows.shape), 0.0)
        pat.add("fp_e", fp_rows, np.broadcast_to(lay.el0 + k[:, None], fp_rows.shape),
                np.array([1.0, 1.0, -1.0, -1.0])[None, :])
        sp_rows = lay.row_speed + 2 * k[:, None] + np.arange(2)[None, :]
        pat.add("speed_v", sp_rows, np.broadcast_to(x_k1 + 3, sp_rows.shape), 1.0)
        pat.add("speed_e", sp_rows, np.broadcast_to(lay.ev0 + k[:, None], sp_rows.shape),
                np.array([1.0, -1.0])[None, :])
        if self.settings.speed_band_slope:  # -g on s: the band's first-order term (knot-major)
            pat.add("speed_s", sp_rows, np.broadcast_to(x_k1, sp_rows.shape), 0.0)
        pat.add("input", lay.row_input + np.arange(NU * n), lay.u0 + np.arange(NU * n), 1.0)
        st_rows = lay.row_state + 2 * k[:, None] + np.arange(2)[None, :]
        pat.add("state", st_rows, x_k1 + np.array([4, 3])[None, :], 1.0)
        pat.add("slack", lay.row_slack + np.arange(2 * n), lay.el0 + np.arange(2 * n), 1.0)
        self.A, position = pat.finish()
        self._pos_dyn_A = position[pat.slices["dyn_A"]]
        self._pos_dyn_B = position[pat.slices["dyn_B"]]
        self._pos_fp_psi = position[pat.slices["fp_psi"]]
        self._pos_speed_s = position[pat.slices["speed_s"]] if "speed_s" in pat.slices else None

    def _build_cost_pattern(self, lay: QpLayout, n: int) -> None:
        st = self.settings
        pat = _Pattern((lay.n_variables, lay.n_variables))
        stage = 2.0 * np.array([st.weight_position_regularization, st.weight_lateral,
                                st.weight_heading, st.weight_speed, st.weight_steer])
        idx = lay.x0 + np.arange(NX * n)  # x_0 .. x_{N-1}
        pat.add("stage", idx, idx, np.tile(stage, n))
        # terminal: s diagonal, then the full upper triangle of the (d, psi, v, steer) block
        xn = lay.x0 + NX * n
        pat.add("terminal_s", np.array([xn]), np.array([xn]), stage[0])
        ti, tj = np.triu_indices(NX - 1)
        pat.add("terminal", xn + 1 + ti, xn + 1 + tj, 0.0)
        w_in = np.array([st.weight_accel, st.weight_steer_rate])
        w_ch = np.array([st.weight_accel_change, st.weight_steer_rate_change])
        diag = np.tile(w_in + w_ch, (n, 1))
        diag[:-1] += w_ch  # u_k appears in the changes (k-1, k) and (k, k+1); u_{-1} is given
        iu = lay.u0 + np.arange(NU * n)
        pat.add("input", iu, iu, 2.0 * diag.ravel())
        pat.add("input_change", iu[:-NU], iu[NU:], np.tile(-2.0 * w_ch, n - 1))
        ie = lay.el0 + np.arange(2 * n)
        pat.add("slack", ie, ie, 2.0 * st.weight_slack_l2)
        self.P, position = pat.finish()
        self._pos_terminal = position[pat.slices["terminal"]]
        self._terminal_iu = (ti, tj)

    def _fill_constant_bounds(self, lay: QpLayout, n: int) -> None:
        p, st = self.params, self.settings
        inf = np.inf
        decel = p.max_emergency_decel_mps2 if st.use_emergency_braking else p.max_decel_mps2
        lo_in = np.tile([-decel, -p.max_steer_rate_radps], n)
        hi_in = np.tile([p.max_accel_mps2, p.max_steer_rate_radps], n)
        self.l[lay.row_input:lay.row_state] = lo_in
        self.u[lay.row_input:lay.row_state] = hi_in
        self.l[lay.row_state:lay.row_slack] = np.tile([-p.max_steer_rad, 0.0], n)
        self.u[lay.row_state:lay.row_slack] = np.tile([p.max_steer_rad, p.max_speed_mps], n)
        self.l[lay.row_slack:] = 0.0
        self.u[lay.row_slack:] = inf
        # one-sided rows: right corners and the speed floor have no upper bound, and so on
        self.u[lay.row_fp:lay.row_speed].reshape(n, _FP_ROWS)[:, :2] = inf
        self.l[lay.row_fp:lay.row_speed].reshape(n, _FP_ROWS)[:, 2:] = -inf
        self.u[lay.row_speed:lay.row_input:2] = inf
        self.l[lay.row_speed + 1:lay.row_input:2] = -inf
        # slack enters the cost linearly (exact penalty)
        self.q[lay.el0:] = st.weight_slack_l1

    def _build_assembly(self) -> ca.Function:
        """CasADi function ``w -> (A.data, l, u, q, unfit)`` of one cycle (see :meth:`update`).

        ``w`` stacks the linearisation states (``s`` relative to the current one) and inputs,
        the curvature per step, the measured state, the corridor (lateral lower, upper, speed
        lower, upper at knots 1..N), the lateral and speed references at knots 1..N, the
        previous input and the terminal weight (column-major).

        Its cost is mostly memory traffic: every intermediate vector of the CasADi graph is a
        slot of the work vector, which OSQP's solve has pushed out of the caches by the next
        cycle. Writing in place (:func:`_scatter`), a step kernel that gives A.data's values as
        they are stored, and the unfit test on the written values only took the work vector
        from 26,000 to 8,400 doubles, and a call from about 40 to 27 us warm and from 60-70 to
        45 us with the caches cold (N = 50, compiled, alternating runs).
        """
        key = (self.params, self.settings)
        if key in _ASSEMBLY_CACHE:
            return _ASSEMBLY_CACHE[key]
        lay, n, p, st = self.layout, self.N, self.params, self.settings
        w = ca.MX.sym("w", self.inputs.size)
        parts = self.inputs.split(w)
        x_flat, u_flat, kappa, state = (parts[name] for name in ("states", "inputs", "curvature", "state"))
        lo, hi, vlo, vhi, d_ref, v_ref = (parts[name] for name in AssemblyInput.REFERENCES)
        u_prev, terminal = parts["previous_input"], parts["terminal"]
        X = ca.reshape(x_flat, NX, n + 1)
        # The step kernel gives the structural non-zeros of -A_k and -B_k in the pattern's
        # order, so the mapped kernel's columns are already the values of A.data's dynamics
        # entries, knot after knot: no gather and no negation over the horizon afterwards.
        ai, aj = np.nonzero(self._a_mask)
        bi, bj = np.nonzero(self._b_mask)
        xs, us, ks = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("kappa")
        a_step, b_step, c_step = _affine_step(self.model, st.dt_s)(xs, us, ks)
        entries = ca.Function("mpc_step_entries", [xs, us, ks], [
            -ca.vertcat(*[a_step[i, j] for i, j in zip(ai.tolist(), aj.tolist(), strict=True)]),
            -ca.vertcat(*[b_step[i, j] for i, j in zip(bi.tolist(), bj.tolist(), strict=True)]),
            c_step])
        a_entries, b_entries, affine = entries.map(n)(X[:, :n], ca.reshape(u_flat, NU, n),
                                                      ca.reshape(kappa, 1, n))
        psi = X[int(_PSI), 1:].T
        lon = (p.body_front_m, -p.rear_overhang_m, p.body_front_m, -p.rear_overhang_m)
        side = (-p.half_width_m, -p.half_width_m, p.half_width_m, p.half_width_m)
        sin, cos = ca.sin(psi), ca.cos(psi)
        slope = [lon[c] * cos - side[c] * sin for c in range(_FP_ROWS)]
        offset = [lon[c] * sin + side[c] * cos - slope[c] * psi for c in range(_FP_ROWS)]
        # (knot, corner) in knot-major order, as the pattern's rows
        slope_vec = ca.vec(ca.horzcat(*slope).T)
        a_values = [(self._pos_dyn_A, ca.vec(a_entries)), (self._pos_dyn_B, ca.vec(b_entries)),
                    (self._pos_fp_psi, slope_vec)]
        if self._pos_speed_s is not None:
            # v - g s against the band at the linearisation position minus g times it
            # (MpcSettings.speed_band_slope); s is relative to the measured state, as here.
            g_lo, g_hi = ca.vertsplit(parts["speed_slope"], [0, n, 2 * n])
            s_knots = X[int(_S), 1:].T
            a_values.append((self._pos_speed_s, -ca.vec(ca.horzcat(g_lo, g_hi).T)))
            vlo, vhi = vlo - g_lo * s_knots, vhi - g_hi * s_knots
        a_data = _scatter(self.A.data, a_values)
        knots = np.arange(n)
        fp = lay.row_fp + _FP_ROWS * knots
        init = ca.vertcat(0.0, state[1:])
        equality = (np.concatenate([np.arange(NX), lay.row_dyn + np.arange(NX * n)]),
                    ca.vertcat(init, ca.vec(affine)))
        low_values = [equality, (fp, lo - offset[0]), (fp + 1, lo - offset[1]),
                      (lay.row_speed + 2 * knots, vlo)]
        up_values = [equality, (fp + 2, hi - offset[2]), (fp + 3, hi - offset[3]),
                     (lay.row_speed + 2 * knots + 1, vhi)]
        # The friction circle's steering bound, the power and the jerk limit (planner/mpc/limits.py).
        decel = p.max_emergency_decel_mps2 if st.use_emergency_braking else p.max_decel_mps2
        low_limits, up_limits = speed_dependent_bounds(
            p, lay.row_state + 2 * knots, lay.row_input + NU * knots, X[int(_V), 1:].T,
            ca.vertcat(state[int(_V)], X[int(_V), 1:n].T), u_prev[0], st.dt_s, decel)
        lower = _scatter(self.l, low_values + low_limits)
        upper = _scatter(self.u, up_values + up_limits)
        template_q = self.q.copy()
        template_q[:lay.el0] = 0.0
        inner = np.arange(1, n)
        w_reg = st.weight_position_regularization
        terminal_ref = ca.vertcat(d_ref[n - 1], 0.0, v_ref[n - 1], 0.0)
        q_rows = np.concatenate([lay.x0 + NX * np.arange(n + 1) + int(_S),
                                 lay.x0 + NX * inner + int(_D), lay.x0 + NX * inner + int(_V),
                                 lay.x0 + NX * n + 1 + np.arange(NX - 1), lay.u0 + np.arange(NU)])
        q_values = ca.vertcat(
            -2.0 * w_reg * X[int(_S), :].T, -2.0 * st.weight_lateral * d_ref[:n - 1],
            -2.0 * st.weight_speed * v_ref[:n - 1],
            -2.0 * ca.mtimes(ca.reshape(terminal, NX - 1, NX - 1), terminal_ref),
            -2.0 * ca.DM([st.weight_accel_change, st.weight_steer_rate_change]) * u_prev)
        q = _scatter(template_q, [(q_rows, q_values)])
        # 1 when the QP is unfit for a solver: QpData.is_finite's test, on the values this
        # function writes (the templates' are finite, and their bounds' infinities are meant).
        # NaN comes in through the curvature or a state the model cannot handle
        # (1 - kappa d = 0). A 1-norm is finite exactly when every entry is, and
        # ``|v| <= inf`` is false exactly for NaN (CasADi folds ``v == v`` to true); norms and
        # a minimum are single operations, where sums are products with a constant row of ones
        # that the code copies in on every call.
        written = [values for _, values in a_values] + [q_values]
        not_nan = [ca.mmin(ca.fabs(values) <= ca.inf) for _, values in low_values + up_values[1:]]
        unfit = ca.logic_or(ca.logic_not(sum(ca.norm_1(values) for values in written) < ca.inf),
                            ca.logic_not(ca.mmin(ca.vertcat(*not_nan)) > 0.0))
        function = _compiled(f"mpc_assembly_{n}", [w],
                             [ca.densify(a_data), ca.densify(lower), ca.densify(upper), ca.densify(q),
                              unfit], st.jit)
        _ASSEMBLY_CACHE[key] = function
        return function

    def _build_consistency(self) -> ca.Function:
        """CasADi function ``(A.data, l, u, z) -> gap`` (see :meth:`implied_corner_gap`).

        It reads the QP's own rows: the initial-state row gives ``x_0``, the dynamics rows
        ``x_{k+1} - A_k x_k - B_k u_k = c_k`` (``A_k``, ``B_k`` from ``A``'s values at the
        pattern's positions, ``c_k`` from their bound) are rolled forward with ``z``'s inputs,
        and the corner rows (coefficient 1 on ``d``, the slope from ``A`` on ``psi``, +-1 on
        the slack) are compared with their bounds. The coefficient of ``x_{k+1}`` (and of
        ``x_0`` in the initial-state row) is the pattern's constant 1.
        """
        key = (self.params, self.settings)
        if key in _CONSISTENCY_CACHE:
            return _CONSISTENCY_CACHE[key]
        lay, n = self.layout, self.N
        # One knot's step x_{k+1} = c_k + A_k x_k + B_k u_k on the structural non-zeros only,
        # with A_k, B_k as the QP stores them (negated, in the pattern's row-major order).
        ai, aj = np.nonzero(self._a_mask)
        bi, bj = np.nonzero(self._b_mask)
        xs, a_k, b_k = ca.SX.sym("x", NX), ca.SX.sym("a", ai.size), ca.SX.sym("b", bi.size)
        c_k, u_k = ca.SX.sym("c", NX), ca.SX.sym("u", NU)
        x_next = [c_k[i] for i in range(NX)]
        for entry, (i, j) in enumerate(zip(ai.tolist(), aj.tolist(), strict=True)):
            x_next[i] -= a_k[entry] * xs[j]
        for entry, (i, j) in enumerate(zip(bi.tolist(), bj.tolist(), strict=True)):
            x_next[i] -= b_k[entry] * u_k[j]
        step = ca.Function("mpc_row_step", [xs, a_k, b_k, c_k, u_k], [ca.vertcat(*x_next)])
        a_data = ca.MX.sym("a_data", self.A.nnz)
        lower, upper = ca.MX.sym("l", lay.n_constraints), ca.MX.sym("u", lay.n_constraints)
        z = ca.MX.sym("z", lay.n_variables)
        # A fold over the knots (mapaccum: one small kernel in a loop), not N unrolled steps:
        # measured in the learned policy's closed loop (N = 50, C), median 12.6 us against
        # 13-14 us a call (the unrolled code is faster warm, 1.9 us against 2.9 us, but three
        # times larger and slower with the caches cold after OSQP) and 0.2 s against 0.5 s to
        # compile. Reading A, B, c from the QP's arrays, rather than re-linearising from the
        # assembly's input (forward-mode tangent step, or the mapped _affine_step), saves the
        # model's RK4 derivatives: 3 us against 8 us (tangent) and 14 us (mapped) warm.
        states = step.mapaccum("mpc_implied_states", n)(
            lower[lay.row_init:lay.row_init + NX],
            ca.reshape(a_data[self._pos_dyn_A.tolist()], ai.size, n),
            ca.reshape(a_data[self._pos_dyn_B.tolist()], bi.size, n),
            ca.reshape(lower[lay.row_dyn:lay.row_fp], NX, n),
            ca.reshape(z[lay.u0:lay.el0], NU, n))
        # corner rows in the pattern's (knot, corner) order: (4, N) column-major
        d = ca.repmat(states[int(_D), :], _FP_ROWS, 1)
        psi = ca.repmat(states[int(_PSI), :], _FP_ROWS, 1)
        slope = ca.reshape(a_data[self._pos_fp_psi.tolist()], _FP_ROWS, n)
        slack = ca.DM([1.0, 1.0, -1.0, -1.0]) @ z[lay.el0:lay.ev0].T
        rows = ca.vec(d + slope * psi + slack)
        gap = ca.vertcat(lower[lay.row_fp:lay.row_speed] - rows, rows - upper[lay.row_fp:lay.row_speed])
        function = _compiled(f"mpc_consistency_{n}", [a_data, lower, upper, z],
                             [ca.fmax(0.0, ca.mmax(gap))], self.settings.jit)
        _CONSISTENCY_CACHE[key] = function
        return function

    def _build_speed_check(self) -> ca.Function:
        """CasADi function ``(l, u, z) -> violation`` (see :meth:`speed_rows_violation`)."""
        key = (self.params, self.settings)
        if key not in _SPEED_CHECK_CACHE:
            lay, n = self.layout, self.N
            lower, upper = ca.MX.sym("l", lay.n_constraints), ca.MX.sym("u", lay.n_constraints)
            z = ca.MX.sym("z", lay.n_variables)
            speeds = z[lay.x0 + NX + int(_V):lay.x0 + NX * n:NX]  # knots 1..N-1
            slack = z[lay.ev0:lay.ev0 + n - 1]
            rows = lay.row_speed + 2 * np.arange(n - 1)
            inputs = [lower, upper, z]
            row_lower = row_upper = speeds
            if self.settings.speed_band_slope:  # the rows hold v - g s (MpcSettings.speed_band_slope)
                slope = ca.MX.sym("g", 2 * n)
                positions = z[lay.x0 + NX + int(_S):lay.x0 + NX * n:NX]
                row_lower = speeds - slope[:n - 1] * positions
                row_upper = speeds - slope[n:2 * n - 1] * positions
                inputs.append(slope)
            violation = ca.fmax(ca.mmax(row_upper - slack - upper[(rows + 1).tolist()]),
                                ca.mmax(lower[rows.tolist()] - row_lower - slack))
            _SPEED_CHECK_CACHE[key] = _compiled(f"mpc_speed_check_{n}", inputs, [violation],
                                                self.settings.jit)
        return _SPEED_CHECK_CACHE[key]

    def _build_corridor(self, finite: bool) -> ca.Function:
        """The compiled :func:`planner.mpc.corridor.corridor_function` of this vehicle and horizon."""
        p = self.params
        slope = self.settings.speed_band_slope
        key = (self.N, p.rear_overhang_m, p.body_front_m, p.half_width_m, p.max_speed_mps, finite, slope)
        if key not in _CORRIDOR_CACHE:
            function = corridor_function(*key)
            packed = ca.MX.sym("corridor_in", function.size1_in(0))
            name = f"mpc_corridor_{'finite_' if finite else ''}{'slope_' if slope else ''}{self.N}"
            _CORRIDOR_CACHE[key] = _compiled(name, [packed], function.call([packed]), jit=True)
        return _CORRIDOR_CACHE[key]

    def _compiled_references(self, envelope: Envelope, s_m: np.ndarray,
                             lateral_ref_m: float | np.ndarray | None, speed_ref_mps: float) -> bool:
        """Corridor and references by the compiled look-up; False when it can't.

        It can't for a stretch of the body with more than
        :data:`~planner.mpc.corridor.STRETCH_KNOTS` knots inside (then the references hold
        nothing of use), nor for a window of more than :data:`CORRIDOR_KNOTS` knots (then
        nothing is written). A longer envelope than :data:`CORRIDOR_KNOTS` is handed over as
        the window of its knots that the body's stretches reach (from the last knot at or
        before the first stretch's start to the first at or after the last one's end), which
        gives the same bounds: every stretch end lies on the same segment, and the same knots
        lie inside every stretch.
        """
        if self._corridor_call is None:
            return False
        knots, values = envelope.s_m, envelope.stacked_bounds
        count = knots.size
        if count > CORRIDOR_KNOTS:
            p = self.params
            first = max(int(np.searchsorted(knots, s_m.min() - p.rear_overhang_m, side="right")) - 1,
                        0)
            last = min(int(np.searchsorted(knots, s_m.max() + p.body_front_m, side="left")),
                       count - 1)
            if last - first + 1 > CORRIDOR_KNOTS:
                return False
            knots, values = knots[first:last + 1], values[:, first:last + 1]
            count = knots.size
        self._k_knots[:count] = knots
        if count < self._k_count:
            self._k_knots[count:self._k_count] = np.inf
            self._k_values[:, count:self._k_count] = 0.0
        self._k_count = count
        self._k_values[:, :count] = values
        self._k_s[:] = s_m
        st = self.settings
        if lateral_ref_m is None:
            self._k_wanted[:] = st.lateral_offset_m
            self._k_in[-2] = 1.0 if st.lateral_reference == "centre" else 0.0
        else:
            if isinstance(lateral_ref_m, np.ndarray) and lateral_ref_m.shape == (self.N + 1,):
                self._k_wanted[:] = lateral_ref_m[1:]  # what the stack passes: 2 us less
            else:
                self._k_wanted[:] = np.broadcast_to(np.asarray(lateral_ref_m, float),
                                                    (self.N + 1,))[1:]
            self._k_in[-2] = 0.0
        self._k_in[-1] = speed_ref_mps
        # The look-up without the rule for infinities for a finite envelope (every aggregate of
        # the study's closed loops): measured on its own, about 25 against 35-45 us a call warm
        # and 40 against 70 us with the caches cold.
        (self._corridor_finite_call if envelope.finite else self._corridor_call)()
        return not self._k_dense[0]  # a stretch with more than STRETCH_KNOTS knots: NumPy's look-up

    def references(self, envelope: Envelope, s_m: np.ndarray, lateral_ref_m: float | np.ndarray | None,
                   speed_ref_mps: float) -> np.ndarray:
        """Corridor and references at the knots ``s_m`` (N,) in NumPy, shape (6, N).

        Rows: lateral lower, upper, speed lower, upper over the body's stretch
        (:func:`corridor_over_body`), lateral reference (:meth:`lateral_reference`) and speed
        reference (the wanted speed clipped into the band and to the vehicle's limit). The
        compiled look-up computes the same; this is its reference and its fallback.

        Parameters
        ----------
        envelope
            Valid envelope (no crossed bounds).
        s_m
            Along-road positions of knots 1..N (absolute, the rear axle) [m], shape (N,).
        lateral_ref_m
            Lateral reference [m]: a number, or one per knot 0..N, shape (N+1,) (knot 0 unused);
            None for the setting's rule (see :meth:`lateral_reference`).
        speed_ref_mps
            Desired speed [m/s].

        Returns
        -------
        numpy.ndarray
            The six rows above at knots 1..N, shape (6, N).
        """
        p = self.params
        lo, hi, vlo, vhi = corridor_over_body(envelope, s_m, p.rear_overhang_m, p.body_front_m)
        d_ref = self.lateral_reference(lo, hi, lateral_ref_m)
        # np.clip's own definition, without its Python-level dispatch (4 us a call)
        v_ref = np.minimum(np.maximum(np.minimum(np.maximum(float(speed_ref_mps), vlo), vhi), 0.0),
                           p.max_speed_mps)
        return np.vstack([lo, hi, vlo, vhi, d_ref, v_ref])

    @property
    def corridor(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Lateral lower, upper, speed lower, upper at knots 1..N of the last :meth:`update` (copies)."""
        rows = self._references.reshape(6, self.N)
        return rows[0].copy(), rows[1].copy(), rows[2].copy(), rows[3].copy()

    def speed_rows_violation(self, z: np.ndarray) -> float:
        """How far ``z`` leaves the last :meth:`update`'s speed band at knots 1..N-1 [m/s].

        The speed rows' own measure, ``max(v - e - upper, lower - v - e)`` over those knots
        with ``z``'s speeds ``v`` and speed slack ``e`` (negative when all are inside; with
        ``MpcSettings.speed_band_slope`` the rows' ``v - g s`` in place of ``v``). Knot N
        is left out: a warm start shifted from the last plan has nothing of its own there.
        One compiled call: about 6 us in the closed loop, copy of ``z`` included, against 16 us
        for the same in NumPy.

        Parameters
        ----------
        z
            A decision vector of this layout, shape (n_variables,).
        """
        return self._evaluated(z, self._check_speed, self._v_out)

    def _evaluated(self, z: np.ndarray, call: Callable[[], object], out: np.ndarray) -> float:
        """Copy ``z`` into the checks' input, run the compiled ``call``, and return its result."""
        if np.shape(z) != self._c_z.shape:
            raise InvalidInputError(f"z must have shape {self._c_z.shape}, got {np.shape(z)}")
        self._c_z[:] = z
        call()
        return float(out[0])

    @property
    def lateral_ref(self) -> np.ndarray:
        """Lateral reference at knots 1..N of the last :meth:`update` [m] (a copy)."""
        return self._references.reshape(6, self.N)[4].copy()

    @property
    def speed_ref(self) -> np.ndarray:
        """Speed reference at knots 1..N of the last :meth:`update` [m/s] (a copy)."""
        return self._references.reshape(6, self.N)[5].copy()

    # Terminal cost -------------------------------------------------------------------------
    def _terminal_table_key(self) -> tuple[float, ...]:
        st, p = self.settings, self.params
        return (p.wheelbase_m, p.max_speed_mps, st.dt_s, st.weight_lateral, st.weight_heading,
                st.weight_speed, st.weight_steer, st.weight_accel, st.weight_steer_rate,
                float(st.terminal_lqr))

    def _precompute_terminal_weights(self) -> None:
        """Solve the Riccati equation for every cached speed on a straight road, up front.

        LAPACK wakes its worker threads, which spin for a while afterwards and slow the
        following cycles down on a busy machine; doing it here keeps that out of the loop. The
        table is shared by all controllers of the same vehicle, step and weights, and kept in
        the per-machine cache (:meth:`planner.compiled_cache.CompiledCache.array`): solving
        it took 0.9-2 s of every process's first controller.
        """
        table_key = self._terminal_table_key()
        if table_key not in _TERMINAL_TABLES:
            keys = [self._terminal_cache_key(float(speed), 0.0)
                    for speed in np.arange(1.0, self.params.max_speed_mps + 0.5, 0.5)]
            weights = default_cache().array(
                "mpc_terminal_weights", {"table": table_key, "params": repr(self.params), "keys": keys},
                lambda: np.stack([self._solve_terminal_weight(key) for key in keys]))
            _TERMINAL_TABLES[table_key] = dict(zip(keys, weights, strict=True))
        self._terminal_cache = _TERMINAL_TABLES[table_key]

    def _solve_terminal_weight(self, key: tuple[float, float]) -> np.ndarray:
        st = self.settings
        if not st.terminal_lqr:
            return np.diag([st.weight_lateral, st.weight_heading, st.weight_speed, st.weight_steer])
        x = np.array([0.0, 0.0, 0.0, key[0], 0.0])
        lin = self.model.linearization_function(st.dt_s)
        _, a, b = (np.asarray(m) for m in lin(x, np.zeros(NU), key[1]))
        q = np.diag([max(st.weight_lateral, 1e-6), max(st.weight_heading, 1e-6),
                     max(st.weight_speed, 1e-6), max(st.weight_steer, 1e-6)])
        r = np.diag([max(st.weight_accel, 1e-6), max(st.weight_steer_rate, 1e-6)])
        # The discrete LQR's cost-to-go, as python-control's dlqr computes it without Slycot
        # (the zero cross-weight passed explicitly, as dlqr does); calling SciPy directly
        # saves importing python-control (and matplotlib with it) at start-up.
        weight = scipy.linalg.solve_discrete_are(a[1:, 1:], b[1:, :], q, r, s=np.zeros((NX - 1, NU)))
        return 0.5 * (weight + weight.T)

    def terminal_weight(self, speed_mps: float, curvature: float) -> np.ndarray:
        """Discrete-LQR cost-to-go of the (d, psi, v, steer) dynamics at a speed, shape (4, 4).

        The discrete algebraic Riccati equation's solution for the model linearised at that
        speed (rounded to 0.5 m/s) and curvature (rounded to 5e-3 1/m), straight with zero
        steering. The along-road position is left out: nothing depends on it and it is not
        penalised, so it would make the Riccati equation ill-posed.

        Parameters
        ----------
        speed_mps
            Speed of the linearisation point [m/s]; taken as at least 1 m/s.
        curvature
            Path curvature of the linearisation point [1/m]; a non-finite value is taken as 0.

        Returns
        -------
        numpy.ndarray
            The weight of (d, psi, v, steer), symmetric, shape (4, 4); the diagonal of the stage
            weights when ``settings.terminal_lqr`` is off.
        """
        return self._cached_terminal_weight(self._terminal_cache_key(speed_mps, curvature))

    def _cached_terminal_weight(self, key: tuple[float, float]) -> np.ndarray:
        """:meth:`terminal_weight` of a cache key, solved on the first request."""
        weight = self._terminal_cache.get(key)
        if weight is None:
            weight = self._terminal_cache[key] = self._solve_terminal_weight(key)
        return weight

    @staticmethod
    def _terminal_cache_key(speed_mps: float, curvature: float) -> tuple[float, float]:
        # The cost-to-go varies slowly with speed and curvature: one per 0.5 m/s and 5e-3 1/m
        # (200 m radius), so the Riccati equation is solved (and the Hessian refactorised) only
        # now and then. Each solve also wakes LAPACK's worker threads, which then spin for a
        # while and slow the next cycles down on a busy machine.
        # (A non-finite curvature shows up in the dynamics, which the controller rejects.)
        curvature = curvature if math.isfinite(curvature) else 0.0
        return (0.5 * round(2.0 * max(speed_mps, 1.0)), 5e-3 * round(200.0 * curvature))

    # Per-cycle assembly --------------------------------------------------------------------
    def update(
        self,
        state: np.ndarray,
        x_lin: np.ndarray,
        u_lin: np.ndarray,
        curvature: float | Callable[[np.ndarray], np.ndarray],
        envelope: Envelope,
        speed_ref_mps: float,
        lateral_ref_m: float | np.ndarray | None,
        previous_input: np.ndarray,
    ) -> QpData:
        """Assemble the QP around a linearisation trajectory.

        Parameters
        ----------
        state
            Measured Frenet state (absolute ``s``), shape (5,).
        x_lin, u_lin
            Linearisation trajectory, shapes (N+1, 5) (absolute ``s``) and (N, 2).
        curvature
            Path curvature: a number or a vectorised ``kappa(s)`` [1/m].
        envelope
            Valid envelope (no crossed bounds).
        speed_ref_mps
            Desired speed [m/s]; clipped into the speed band at each knot.
        lateral_ref_m
            Lateral reference (scalar or per knot, shape (N+1,)), or None for the setting's rule.
        previous_input
            The input applied in the previous cycle (for the input-change penalty).
        """
        n = self.N
        s_origin = float(state[_S])
        s_lin = x_lin[:, _S]
        if callable(curvature):
            kappa_all = np.broadcast_to(np.asarray(curvature(s_lin), float), (n + 1,))
            self._w_kappa[:], kappa_terminal = kappa_all[:n], float(kappa_all[n])
        else:
            kappa_terminal = float(curvature)
            self._w_kappa[:] = kappa_terminal
        # The corridor and references land in their blocks of the assembly's input.
        if not self._compiled_references(envelope, s_lin[1:], lateral_ref_m, float(speed_ref_mps)):
            self._references.reshape(6, n)[:] = self.references(envelope, s_lin[1:], lateral_ref_m,
                                                                speed_ref_mps)
            self._w_speed_slope[:] = 0.0  # the NumPy look-up has no slope (MpcSettings.speed_band_slope)
        key = self._terminal_cache_key(float(self._references[-1]), kappa_terminal)
        # Its block of the input (and of P) is rewritten only when the cost-to-go changes, which
        # is now and then (see _terminal_cache_key).
        changed = key != self._terminal_key
        if changed:
            terminal = self._cached_terminal_weight(key)
            self._w_terminal[:] = terminal.ravel(order="F")
            ti, tj = self._terminal_iu
            self.P.data[self._pos_terminal] = 2.0 * terminal[ti, tj]
            self._p_finite = bool(np.isfinite(self.P.data).all())
            self._terminal_key = key
        xs = self._w_lin_x
        xs[:] = x_lin
        xs[:, _S] -= s_origin
        self._w_lin_u[:] = u_lin.ravel()
        self._w_state[:] = state
        self._w_previous_input[:] = previous_input
        self._assemble()
        return QpData(P=self.P, q=self.q, A=self.A, lower=self.l, upper=self.u, P_changed=changed,
                      finite=self._p_finite and not self._unfit[0])

    def linearization_primal(self, lateral_slack_m: np.ndarray, speed_slack_mps: np.ndarray
                             ) -> np.ndarray:
        """The last :meth:`update`'s linearisation point as a QP variable vector, (n_variables,).

        States (along-road position relative to the measured one) and inputs as the assembly
        took them, then the slacks ``e_1 .. e_{N-1}`` given (N-1,) each and 0 at knot N: the
        warm start of a cycle linearised around the last plan.

        Parameters
        ----------
        lateral_slack_m
            Lateral slack at knots 1..N-1 [m], shape (N-1,).
        speed_slack_mps
            Speed slack at knots 1..N-1 [m/s], shape (N-1,).

        Returns
        -------
        numpy.ndarray
            A new decision vector of this layout, shape (n_variables,).
        """
        lay = self.layout
        z = np.empty(lay.n_variables)
        z[:lay.el0] = self._a_in[self.inputs.span("states", "inputs")]
        z[lay.el0:lay.ev0 - 1] = lateral_slack_m
        z[lay.ev0:-1] = speed_slack_mps
        z[lay.ev0 - 1] = z[-1] = 0.0
        return z

    def implied_corner_gap(self, z: np.ndarray) -> float:
        """How far the states implied by ``z``'s inputs put the body outside the corner rows [m].

        The states are rolled through the last :meth:`update`'s linear dynamics rows from its
        initial-state row, using only ``z``'s inputs (``z``'s own states are ignored); the
        four corner rows are then evaluated on them with ``z``'s lateral slack and compared
        with that QP's bounds. Returns ``max(0, lower - row, row - upper)`` over all corner
        rows: 0 when they are all met.

        Parameters
        ----------
        z
            A decision vector of this layout, shape (n_variables,).
        """
        return self._evaluated(z, self._check, self._c_gap)

    def lateral_reference(self, lo: np.ndarray, hi: np.ndarray,
                          lateral_ref_m: float | np.ndarray | None) -> np.ndarray:
        """Lateral reference at knots 1..N, clipped into the corridor the body allows [m].

        The wanted offset is clipped into ``[lo + w, hi - w]`` (``w`` the half width); where
        the body does not fit, it is the middle of that range (if both ends are finite).

        Parameters
        ----------
        lo, hi
            Lateral lower and upper bound over the body's stretch at knots 1..N [m], shape (N,).
        lateral_ref_m
            Wanted offset [m]: a number, or one per knot 0..N, shape (N+1,) (knot 0 unused);
            None for the setting's rule (``centre``: the middle of ``[lo, hi]`` where both are
            finite, else ``lateral_offset_m``; ``offset``: ``lateral_offset_m``).

        Returns
        -------
        numpy.ndarray
            The reference, shape (N,).
        """
        st, w = self.settings, self.params.half_width_m
        n = self.N
        if lateral_ref_m is not None:
            ref = np.broadcast_to(np.asarray(lateral_ref_m, float), (n + 1,))[1:]
        elif st.lateral_reference == "centre":
            both = np.isfinite(lo) & np.isfinite(hi)
            ref = np.where(both, 0.5 * (np.where(both, lo, 0.0) + np.where(both, hi, 0.0)),
                           st.lateral_offset_m)
        else:
            ref = np.full(n, st.lateral_offset_m)
        low, high = lo + w, hi - w
        room = low <= high
        clipped = np.minimum(np.maximum(ref, low), high)
        if room.all():  # the usual case; the centre below costs as much again
            return clipped
        bounded = np.isfinite(low) & np.isfinite(high)
        centre = np.where(bounded, 0.5 * (np.where(bounded, low, 0.0) + np.where(bounded, high, 0.0)),
                          ref)
        return np.where(room, clipped, centre)

    def unshift_states(self, z: np.ndarray, s_origin: float) -> np.ndarray:
        """The solution's states with the absolute along-road position restored, (N+1, 5).

        Parameters
        ----------
        z
            A decision vector of this layout, shape (n_variables,).
        s_origin
            The measured along-road position the states' ``s`` is relative to [m].

        Returns
        -------
        numpy.ndarray
            States ``x_0 .. x_N`` (a copy), one row each.
        """
        states = self.layout.states(z).copy()
        states[:, _S] += s_origin
        return states
