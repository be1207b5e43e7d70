"""Interval evaluation of a CasADi SX ``Function`` by walking its instruction list.

An SX ``Function`` is a straight-line program: each instruction reads work-vector slots and writes
one (``f.instruction_id(k)`` is a ``casadi.OP_*`` code; see ``/work/shared/TECH_NOTES.md``).
:class:`SXIntervalEvaluator` compiles that list once into a Python op list and replays it with
the outward-rounded interval operations of :mod:`vpf_sym.certify.interval`, each slot holding an
array of shape ``(nboxes,)``: one pass bounds the function over a whole batch of boxes.

:class:`IntervalFunction` adds the **centred (mean-value) form** for a function of one vector
input ``x`` (n,):

.. math::  f(X) \\subset f(c) + J(X)\\,(X - c),\\qquad c = \\operatorname{mid} X,

with the Jacobian ``J`` built symbolically by CasADi and itself evaluated in intervals, ``f(c)``
evaluated in intervals on the degenerate box ``[c, c]`` (so rounding stays rigorous), and the
result intersected with the natural extension. Its overestimation shrinks like ``width^2``
(natural extension: like ``width``), which is what makes branch-and-bound converge. The form needs
the mean-value theorem, which holds for Lipschitz functions with the Clarke gradient (``fabs``,
``fmin``, ``fmax``: CasADi's derivative enclosures contain it) but not across jumps; functions with
discontinuous operations (comparisons, ``if_else``, ``floor``, ``sign``, ...) fall back to the
natural extension unless declared continuous.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify import interval_elementary as ie
from vpf_sym.certify.interval import Interval
from vpf_sym.exceptions import InputError

if TYPE_CHECKING:
    from vpf_sym.certify._affine_eval import AffineEvaluator

__all__ = ["IntervalFunction", "SXIntervalEvaluator", "UnsupportedOperationError"]


class UnsupportedOperationError(InputError):
    """An SX instruction has no interval implementation. Attributes: op (code), name."""

    def __init__(self, op: int, name: str, function: str):
        self.op = op
        self.name = name
        super().__init__(
            f"function '{function}' uses {name} (casadi op {op}), which has no interval "
            "implementation: rewrite the expression without it"
        )


_UNARY: dict[int, Callable[[Interval], Interval]] = {
    ca.OP_ASSIGN: lambda a: a,
    ca.OP_NEG: iv.neg,
    ca.OP_SQ: iv.sq,
    ca.OP_SQRT: iv.sqrt,
    ca.OP_TWICE: iv.twice,
    ca.OP_INV: iv.inv,
    ca.OP_FABS: iv.abs_,
    ca.OP_SIGN: iv.sign,
    ca.OP_FLOOR: iv.floor,
    ca.OP_CEIL: iv.ceil,
    ca.OP_NOT: iv.not_,
    ca.OP_EXP: ie.exp,
    ca.OP_EXPM1: ie.expm1,
    ca.OP_LOG: ie.log,
    ca.OP_LOG1P: ie.log1p,
    ca.OP_SIN: ie.sin,
    ca.OP_COS: ie.cos,
    ca.OP_TAN: ie.tan,
    ca.OP_ASIN: ie.asin,
    ca.OP_ACOS: ie.acos,
    ca.OP_ATAN: ie.atan,
    ca.OP_SINH: ie.sinh,
    ca.OP_COSH: ie.cosh,
    ca.OP_TANH: ie.tanh,
    ca.OP_ASINH: ie.asinh,
    ca.OP_ACOSH: ie.acosh,
    ca.OP_ATANH: ie.atanh,
    ca.OP_ERF: ie.erf,
    ca.OP_ERFINV: ie.erfinv,
}

_BINARY: dict[int, Callable[[Interval, Interval], Interval]] = {
    ca.OP_ADD: iv.add,
    ca.OP_SUB: iv.sub,
    ca.OP_MUL: iv.mul,
    ca.OP_DIV: iv.div,
    ca.OP_POW: iv.power,
    ca.OP_CONSTPOW: iv.power,
    ca.OP_FMIN: iv.fmin,
    ca.OP_FMAX: iv.fmax,
    ca.OP_LT: iv.lt,
    ca.OP_LE: iv.le,
    ca.OP_EQ: iv.eq,
    ca.OP_NE: iv.ne,
    ca.OP_AND: iv.and_,
    ca.OP_OR: iv.or_,
    ca.OP_IF_ELSE_ZERO: iv.if_else_zero,
    ca.OP_COPYSIGN: iv.copysign,
    ca.OP_FMOD: iv.fmod,
    ca.OP_ATAN2: ie.atan2,
    ca.OP_HYPOT: ie.hypot,
}

# Operations with jumps: the mean-value form does not apply across them.
_DISCONTINUOUS = frozenset(
    {
        ca.OP_SIGN, ca.OP_FLOOR, ca.OP_CEIL, ca.OP_NOT, ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE,
        ca.OP_AND, ca.OP_OR, ca.OP_IF_ELSE_ZERO, ca.OP_COPYSIGN, ca.OP_FMOD,
    }
)


def _op_name(op: int) -> str:
    for name in dir(ca):
        if name.startswith("OP_") and getattr(ca, name) == op:
            return name
    return f"OP_{op}"


def _as_sx_function(f: ca.Function) -> ca.Function:
    if not isinstance(f, ca.Function):
        raise InputError(f"expected a casadi.Function, got {type(f).__name__}")
    if f.is_a("SXFunction"):
        return f
    try:
        return f.expand()
    except RuntimeError as e:
        raise InputError(
            f"function '{f.name()}' cannot be expanded to SX for interval evaluation: {e}"
        ) from e


class SXIntervalEvaluator:
    """Replays an SX ``Function``'s algorithm in interval arithmetic over a batch of boxes.

    Args:
        f: a ``casadi.Function`` (MX functions are expanded to SX).

    Attributes:
        function: the SX function.
        discontinuous: whether the algorithm uses an operation with jumps.
    """

    def __init__(self, f: ca.Function):
        self.function = _as_sx_function(f)
        self._program: list[tuple] = []
        consts: dict[int, float] = {}
        ops_seen: set[int] = set()
        fn = self.function
        for k in range(fn.n_instructions()):
            op = fn.instruction_id(k)
            ins = list(fn.instruction_input(k))
            outs = list(fn.instruction_output(k))
            ops_seen.add(op)
            if op == ca.OP_INPUT:
                self._program.append(("in", outs[0], ins[0], ins[1]))
                consts.pop(outs[0], None)
            elif op == ca.OP_OUTPUT:
                self._program.append(("out", ins[0], outs[0], outs[1]))
            elif op == ca.OP_CONST:
                value = float(fn.instruction_constant(k))
                self._program.append(("const", outs[0], value))
                consts[outs[0]] = value
            elif op in _UNARY:
                self._program.append(("op", outs[0], _UNARY[op], (ins[0],)))
                consts.pop(outs[0], None)
            elif op in _BINARY:
                call = _BINARY[op]
                if op in (ca.OP_POW, ca.OP_CONSTPOW) and ins[1] in consts:
                    # a constant exponent: integer or real power with the value known now
                    self._program.append(("op", outs[0], partial(_const_pow, y=consts[ins[1]]),
                                          (ins[0],)))
                else:
                    self._program.append(("op", outs[0], call, (ins[0], ins[1])))
                consts.pop(outs[0], None)
            else:
                raise UnsupportedOperationError(op, _op_name(op), fn.name())
        self.discontinuous = bool(ops_seen & _DISCONTINUOUS)
        self._out_nnz = [fn.sparsity_out(i).nnz() for i in range(fn.n_out())]
        self._in_nnz = [fn.sparsity_in(i).nnz() for i in range(fn.n_in())]
        self._affine: AffineEvaluator | None = None

    def _affine_evaluator(self) -> AffineEvaluator:
        if self._affine is None:
            from vpf_sym.certify._affine_eval import AffineEvaluator

            self._affine = AffineEvaluator(self)
        return self._affine

    def affine(self, *inputs: Interval) -> list[Interval]:
        """As :meth:`__call__`, in affine arithmetic with intervals
        (:class:`~vpf_sym.certify._affine.AffineEvaluator`; built on first use): keeps the
        first-order correlations of long chains, so its enclosures are usually tighter."""
        return self._affine_evaluator()(*inputs)

    def _affine_forms(self, *inputs: Interval):
        """The affine output forms and their noise columns (``AffineEvaluator.forms``)."""
        return self._affine_evaluator().forms(*inputs)

    def __call__(self, *inputs: Interval) -> list[Interval]:
        """Enclose every output nonzero over a batch of boxes.

        Args:
            *inputs: one :class:`Interval` per function input, with ``lo``/``hi`` of shape
                ``(nboxes, nnz_i)`` (the input's nonzeros, column-major as CasADi stores them).

        Returns:
            One :class:`Interval` per output, ``lo``/``hi`` of shape ``(nboxes, nnz_out)``.
        """
        if len(inputs) != len(self._in_nnz):
            raise InputError(
                f"function '{self.function.name()}' has {len(self._in_nnz)} inputs, "
                f"got {len(inputs)}"
            )
        nboxes = None
        for i, x in enumerate(inputs):
            if x.lo.ndim != 2 or x.lo.shape[1] != self._in_nnz[i] or x.hi.shape != x.lo.shape:
                raise InputError(
                    f"input {i} of '{self.function.name()}' must have bounds of shape "
                    f"(nboxes, {self._in_nnz[i]}), got {x.lo.shape}"
                )
            nboxes = x.lo.shape[0] if nboxes is None else nboxes
        n = 1 if nboxes is None else nboxes
        out_lo = [np.zeros((n, m)) for m in self._out_nnz]
        out_hi = [np.zeros((n, m)) for m in self._out_nnz]
        work: dict[int, Interval] = {}
        for instr in self._program:
            kind = instr[0]
            if kind == "op":
                _, o, call, args = instr
                work[o] = call(*(work[a] for a in args))
            elif kind == "in":
                _, o, i, el = instr
                work[o] = Interval(inputs[i].lo[:, el], inputs[i].hi[:, el])
            elif kind == "const":
                c = np.array(instr[2])
                work[instr[1]] = Interval(c, c)
            else:
                _, s, i, el = instr
                out_lo[i][:, el] = work[s].lo
                out_hi[i][:, el] = work[s].hi
        return [Interval(lo, hi) for lo, hi in zip(out_lo, out_hi, strict=True)]


def _const_pow(a: Interval, y: float) -> Interval:
    return iv.pow_real(a, y)


@dataclass(frozen=True)
class _Parts:
    f: SXIntervalEvaluator
    jac: SXIntervalEvaluator
    jac_rows: np.ndarray
    jac_cols: np.ndarray


class IntervalFunction:
    """Enclosures of ``y = f(x)``, ``x`` (n,), ``y`` (m,): natural and centred forms.

    Args:
        f: ``casadi.Function`` with one dense vector input (n,) and one output (m,) (or a scalar).
        continuous: declare ``f`` Lipschitz-continuous so the centred form is used even though
            its algorithm has discontinuous operations; ``None`` decides from the algorithm.
        affine: also intersect with the affine-arithmetic enclosure (:mod:`._affine`): ~5x
            the cost of a natural pass, much tighter on long chains (the ur5 inertia ``D(q)``:
            1.5-2x the sampled range instead of 2.5-5x for the centred form).

    Attributes:
        n, m: input and output sizes.
        function: the SX function; ``jacobian``: its SX Jacobian function ``(m, n)``.
        centred: whether :meth:`enclose` uses the mean-value form.
    """

    def __init__(self, f: ca.Function, continuous: bool | None = None, affine: bool = False):
        self.affine = bool(affine)
        fn = _as_sx_function(f)
        if fn.n_in() != 1 or fn.n_out() != 1:
            raise InputError(
                f"function '{fn.name()}' must have one input and one output, "
                f"has {fn.n_in()} and {fn.n_out()}"
            )
        sp_in, sp_out = fn.sparsity_in(0), fn.sparsity_out(0)
        if not sp_in.is_dense() or not sp_in.is_vector():
            raise InputError(f"the input of '{fn.name()}' must be a dense vector")
        if not sp_out.is_vector():
            raise InputError(f"the output of '{fn.name()}' must be a vector or a scalar")
        self.function = fn
        self.n = sp_in.numel()
        self.m = sp_out.numel()
        x = ca.SX.sym("x", self.n)
        y = ca.densify(fn(x))
        self.function = ca.Function(fn.name(), [x], [y])
        jac = ca.jacobian(y, x)
        self.jacobian = ca.Function(f"{fn.name()}_jac", [x], [jac])
        rows, cols = jac.sparsity().get_triplet()
        evaluator = SXIntervalEvaluator(self.function)
        self._parts = _Parts(evaluator, SXIntervalEvaluator(self.jacobian),
                             np.asarray(rows, dtype=int), np.asarray(cols, dtype=int))
        self.centred = not evaluator.discontinuous if continuous is None else bool(continuous)

    @classmethod
    def from_expr(cls, x: ca.SX, expr: ca.SX, name: str = "f", **kwargs) -> IntervalFunction:
        """Build from an SX expression ``expr`` of the SX symbol vector ``x``."""
        return cls(ca.Function(name, [x], [expr]), **kwargs)

    def __call__(self, *args):
        """Float (or SX) evaluation, as the ``casadi.Function``."""
        return self.function(*args)

    def negated(self) -> IntervalFunction:
        """``-f`` (for infima; subclasses with their own enclosures return their own kind)."""
        x = ca.SX.sym("x", self.n)
        return IntervalFunction(ca.Function(f"neg_{self.function.name()}", [x],
                                            [-self.function(x)]), continuous=self.centred,
                                affine=self.affine)

    def natural(self, box: Interval) -> Interval:
        """Natural interval extension over boxes ``box`` (``lo``/``hi`` (nboxes, n)) -> (nboxes,
        m)."""
        return self._parts.f(box)[0]

    def affine_slopes(self, box: Interval, return_forms: bool = False):
        """Natural enclosure intersected with the affine one (nb, m), and the affine slopes
        (nb, m, n) >= 0: ``|coefficient of x_j's noise symbol| / radius_j``, a first-order
        sensitivity ``~ |df/dx_j|`` without a Jacobian pass, plus the nonlinear error shared
        in proportion to the widths (a split heuristic, not a bound). ``return_forms``: also
        the output's :class:`~vpf_sym.certify._affine.Affine` forms."""
        box = _check_box(box, self.n)
        forms, cols = self._parts.f._affine_forms(box)
        out = forms[0]
        enc = iv.intersect(self.natural(box), Interval(out.lo, out.hi))
        nb = box.lo.shape[0]
        slopes = np.zeros((nb, self.m, self.n))
        from vpf_sym.certify._residual_ops import _affine_slopes

        ka = cols.size  # the input symbols; the lifted ones (after them) count as error
        err = out.e + np.abs(out.a[:, :, ka:]).sum(axis=2)
        slopes[:, :, cols] = _affine_slopes(out.a[:, :, :ka], err,
                                            0.5 * (box.hi - box.lo)[:, cols])
        return (enc, slopes, out) if return_forms else (enc, slopes)

    def jacobian_enclosure(self, box: Interval) -> Interval:
        """Enclosure of the Jacobian over each box: ``lo``/``hi`` of shape (nboxes, m, n)."""
        nb = box.lo.shape[0]
        nz = self._parts.jac(box)[0]
        lo = np.zeros((nb, self.m, self.n))
        hi = np.zeros((nb, self.m, self.n))
        lo[:, self._parts.jac_rows, self._parts.jac_cols] = nz.lo
        hi[:, self._parts.jac_rows, self._parts.jac_cols] = nz.hi
        return Interval(lo, hi)

    def enclose(self, box: Interval, with_jacobian: bool = False):
        """Tightest available enclosure of ``f`` over each box.

        Args:
            box: ``lo``/``hi`` of shape (nboxes, n).
            with_jacobian: also return the Jacobian enclosure (nboxes, m, n) (used to choose the
                split direction).

        Returns:
            The enclosure (nboxes, m), and the Jacobian enclosure if asked.
        """
        box = _check_box(box, self.n)
        nat = self.natural(box)
        if self.affine:
            nat = iv.intersect(nat, self._parts.f.affine(box)[0])
            if not with_jacobian:  # the centred form's Jacobian pass costs more than it adds
                return nat
        if not (self.centred or with_jacobian):
            return nat
        jac = self.jacobian_enclosure(box)
        if not self.centred:
            return nat, jac
        c = np.clip(box.mid, box.lo, box.hi)  # inside the box despite rounding
        fc = self.natural(Interval(c, c))
        dx = iv.sub(box, Interval(c, c))  # encloses x - c for every x in the box
        terms = iv.mul(jac, Interval(dx.lo[:, None, :], dx.hi[:, None, :]))
        lo = fc.lo + 0.0
        hi = fc.hi + 0.0
        for j in range(self.n):  # interval sum over the columns, rounded outward
            s = iv.add(Interval(lo, hi), Interval(terms.lo[:, :, j], terms.hi[:, :, j]))
            lo, hi = s.lo, s.hi
        enc = iv.intersect(nat, Interval(lo, hi))
        return (enc, jac) if with_jacobian else enc

    def evaluate(self, points: np.ndarray) -> np.ndarray:
        """Plain float evaluation at points (k, n) -> (k, m) (CasADi, no enclosure)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return np.asarray(self.function(pts.T)).T.reshape(pts.shape[0], self.m)


def _check_box(box: Interval, n: int) -> Interval:
    lo, hi = np.asarray(box.lo, dtype=float), np.asarray(box.hi, dtype=float)
    if lo.ndim == 1:
        lo, hi = lo[None, :], hi[None, :]
    if lo.shape != hi.shape or lo.ndim != 2 or lo.shape[1] != n:
        raise InputError(f"boxes must have bounds of shape (nboxes, {n}), got {lo.shape}")
    return Interval(lo, hi)


def as_interval_function(f, continuous: bool | None = None) -> IntervalFunction:
    """Return ``f`` as an :class:`IntervalFunction` (pass-through if it already is one)."""
    if isinstance(f, IntervalFunction):
        return f
    return IntervalFunction(f, continuous=continuous)

