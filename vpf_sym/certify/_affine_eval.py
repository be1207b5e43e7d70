"""Replay of an SX instruction list in affine arithmetic (:mod:`~vpf_sym.certify._affine`).

The error radius ``e`` is one number per value, with no correlation. Where it would hurt most,
it is *lifted*: the argument ``x`` of a ``sin`` or ``cos`` that is computed from the inputs
(e.g. a joint angle ``q_i(y)`` of a chart) gets a new noise symbol ``eta`` with coefficient
``e`` (``x = x_0 + sum x_i eps_i + e eta``, exact: ``eta`` is the scaled error itself), shared
by every use of ``x``: ``sin^2 + cos^2`` and the rotation products of a kinematic chain then
cancel to first order in that error too (ur5 band, ``D(q(y))`` through the ball chart over
a box of half-width 0.2: largest error radius 0.21 -> 0.05, against a sampled nonlinearity of
0.02; ~10 % more time per evaluation). Such symbols follow the input symbols
(:meth:`AffineEvaluator.forms`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify._affine import (
    _TAYLOR,
    Affine,
    _const,
    _interval_only,
    add,
    mul,
    neg,
    scale,
    shift,
    sub,
    taylor,
    twice,
)
from vpf_sym.certify.interval import Interval, _up

if TYPE_CHECKING:
    from vpf_sym.certify.sx_interval import SXIntervalEvaluator

__all__ = ["AffineEvaluator"]

# arguments of these operations get their error radius as a noise symbol of their own
_LIFT = (ca.OP_SIN, ca.OP_COS)


class AffineEvaluator:
    """Replays an SX ``Function`` (one or more inputs) in affine arithmetic with intervals.

    Args:
        interval_evaluator: the :class:`~vpf_sym.certify.sx_interval.SXIntervalEvaluator` of
            the function (its SX function, and its compiled interval operations, used for the
            operations without an affine rule).
    """

    def __init__(self, interval_evaluator: SXIntervalEvaluator):
        from vpf_sym.certify.sx_interval import _BINARY, _UNARY

        ev = interval_evaluator  # its compiled program: the interval operations to fall back on
        self._in_nnz = ev._in_nnz
        self._out_nnz = ev._out_nnz
        fn = ev.function
        prog: list[tuple] = []
        writer: dict[int, tuple[int, int]] = {}  # slot -> (instruction, op) that wrote it
        lift: dict[int, int] = {}  # producing instruction -> its lifted noise column
        for k, compiled in zip(range(fn.n_instructions()), ev._program, strict=True):
            op = fn.instruction_id(k)
            ins = list(fn.instruction_input(k))
            outs = list(fn.instruction_output(k))
            if op in _LIFT and ins[0] in writer and writer[ins[0]][1] not in (
                    ca.OP_INPUT, ca.OP_CONST):
                # a trigonometric argument computed from the inputs: its error radius becomes
                # a noise symbol of its own (shared by the sin and cos of it)
                lift.setdefault(writer[ins[0]][0], len(lift))
            if op != ca.OP_OUTPUT:
                writer[outs[0]] = (k, op)
            if op == ca.OP_INPUT:
                prog.append(("in", outs[0], ins[0], ins[1]))
            elif op == ca.OP_OUTPUT:
                prog.append(("out", ins[0], outs[0], outs[1]))
            elif op == ca.OP_CONST:
                prog.append(("const", outs[0], float(fn.instruction_constant(k))))
            elif op in (ca.OP_ASSIGN,):
                prog.append(("assign", outs[0], ins[0]))
            elif op in (ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV):
                prog.append(("bin", outs[0], op, ins[0], ins[1]))
            elif op in (ca.OP_NEG, ca.OP_TWICE) or op in _TAYLOR:
                src = writer.get(ins[0], (-1, -1))[0] if op in _LIFT else -1
                prog.append(("un", outs[0], op, ins[0], lift.get(src, -1)))
            elif op in _UNARY or op in _BINARY:  # interval only, as the interval evaluator
                prog.append(("iv", outs[0], compiled[2], compiled[3]))
            else:  # pragma: no cover - SXIntervalEvaluator already refused it
                raise ValueError(f"unsupported op {op}")
        self._program = prog
        self.n_lifted = len(lift)

    def __call__(self, *inputs: Interval) -> list[Interval]:
        """Enclosures of every output nonzero over a batch of boxes: the hull of the affine
        form intersected with its interval; shapes as
        :meth:`~vpf_sym.certify.sx_interval.SXIntervalEvaluator.__call__`."""
        forms, _ = self.forms(*inputs)
        return [Interval(f.lo, f.hi) for f in forms]

    def forms(self, *inputs: Interval) -> tuple[list[Affine], np.ndarray]:
        """The output forms, stacked per output: ``c`` (nb, m), ``a`` (nb, m, K), ``e``, ``lo``,
        ``hi`` (nb, m); the first noise symbols are the input coordinates (in input order)
        that have a non-zero width in some box; their indices (into the inputs' concatenated
        nonzeros) are returned too (``len(cols) <= K``). The last :attr:`n_lifted` symbols
        are the lifted errors of trigonometric arguments (module docstring)."""
        nb = inputs[0].lo.shape[0] if inputs else 1
        widths = [x.hi - x.lo for x in inputs]
        # one noise symbol per input coordinate that has a non-zero width in some box
        active = [np.flatnonzero(np.any(w > 0, axis=0)) for w in widths]
        col: list[dict[int, int]] = []
        K = 0
        for act in active:
            col.append({int(j): K + n for n, j in enumerate(act)})
            K += act.size
        K_in = K
        K += self.n_lifted
        lifted = np.zeros(self.n_lifted, dtype=bool)
        outs = [Affine(np.zeros((nb, m)), np.zeros((nb, m, K)), np.zeros((nb, m)),
                       np.zeros((nb, m)), np.zeros((nb, m))) for m in self._out_nnz]
        work: dict[int, Affine | float] = {}

        def form(s: int) -> Affine:
            v = work[s]
            return v if isinstance(v, Affine) else _const(v, nb, K)

        for ins in self._program:
            kind = ins[0]
            if kind == "bin":
                _, o, op, i, j = ins
                u, v = work[i], work[j]
                if isinstance(u, float) and isinstance(v, float):
                    work[o] = _binary_const(op, u, v, nb, K)
                elif isinstance(u, Affine) and isinstance(v, float) and op in (
                        ca.OP_ADD, ca.OP_SUB, ca.OP_MUL):
                    work[o] = scale(u, v) if op == ca.OP_MUL else shift(
                        u, v if op == ca.OP_ADD else -v)
                elif isinstance(v, Affine) and isinstance(u, float) and op in (
                        ca.OP_ADD, ca.OP_MUL):
                    work[o] = shift(v, u) if op == ca.OP_ADD else scale(v, u)
                else:
                    work[o] = _binary(op, form(i), form(j))
            elif kind == "un":
                _, o, op, i, li = ins
                x = form(i)
                if li >= 0 and not lifted[li]:  # x's error radius -> its own noise symbol
                    lifted[li] = True
                    a = x.a.copy()
                    a[:, K_in + li] = np.where(np.isfinite(x.e), x.e, 0.0)
                    x = Affine(x.c, a, np.where(np.isfinite(x.e), 0.0, x.e), x.lo, x.hi)
                    work[i] = x
                if op == ca.OP_NEG:
                    work[o] = neg(x)
                elif op == ca.OP_TWICE:
                    work[o] = twice(x)
                else:
                    work[o] = taylor(x, *_TAYLOR[op])
            elif kind == "in":
                _, o, i, el = ins
                lo, hi = inputs[i].lo[:, el], inputs[i].hi[:, el]
                mid = np.clip(0.5 * lo + 0.5 * hi, lo, hi)
                a = np.zeros((nb, K))
                if el in col[i]:
                    a[:, col[i][el]] = np.where(widths[i][:, el] > 0,
                                                _up(np.maximum(hi - mid, mid - lo)), 0.0)
                work[o] = Affine(mid, a, np.zeros(nb), lo, hi)
            elif kind == "const":
                work[ins[1]] = ins[2]
            elif kind == "assign":
                work[ins[1]] = work[ins[2]]
            elif kind == "iv":
                _, o, call, args = ins
                work[o] = _interval_only(call(*(form(i).interval for i in args)), K)
            else:
                _, s, i, el = ins
                x = form(s)
                for dst, src in zip(outs[i], x, strict=True):
                    if dst.ndim == 2:
                        dst[:, el] = src
                    else:
                        dst[:, el, :] = src
        start = np.cumsum([0] + [x.lo.shape[1] for x in inputs])
        cols = np.concatenate([start[i] + act for i, act in enumerate(active)] or [[]])
        return outs, cols.astype(int)


def _binary(op: int, x: Affine, y: Affine) -> Affine:
    if op == ca.OP_ADD:
        return add(x, y)
    if op == ca.OP_SUB:
        return sub(x, y)
    if op == ca.OP_MUL:
        return mul(x, y)
    z = mul(x, taylor(y, *_TAYLOR[ca.OP_INV]))  # division: x (1/y), and the interval x / y
    box = iv.intersect(iv.div(x.interval, y.interval), z.interval)
    return Affine(z.c, z.a, z.e, box.lo, box.hi)


def _binary_const(op: int, u: float, v: float, nb: int, k: int) -> Affine:
    """Two constants: the interval operation on degenerate intervals (rounding rigorous)."""
    from vpf_sym.certify.sx_interval import _BINARY

    a = Interval(np.full(nb, u), np.full(nb, u))
    b = Interval(np.full(nb, v), np.full(nb, v))
    return _interval_only(_BINARY[op](a, b), k)
