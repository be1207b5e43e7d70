r"""Affine arithmetic (Stolfi, de Figueiredo) over an SX instruction list, batched over boxes.

Each work-vector value over a box ``X`` (centre ``m``, radii ``r``) is an affine form

.. math::  \hat x = x_0 + \sum_i x_i \varepsilon_i + [-e, e],\qquad \varepsilon_i \in [-1, 1],

one noise symbol per input coordinate of non-zero width (``x_j = m_j + r_j \varepsilon_j``),
**together with** an interval ``[lo, hi]`` (the interval operation of
:mod:`~vpf_sym.certify.interval` on the inputs' intervals, intersected with the form's hull).
The form keeps the first-order correlations that the interval chain loses (the dependency
problem of long chains such as the CRBA of ``D(q)``); the interval is used for the nonlinear
remainders, where it is often the tighter of the two.

Nonlinear operations expand about a float point ``p`` of the value's interval:

- ``x y = x_0 y_0 + x_0 (y - y_0) + y_0 (x - x_0) + (x - x_0)(y - y_0)``, the last product
  enclosed from the intervals of ``x - x_0`` and ``y - y_0`` (``[lo - x_0, hi - x_0]``
  intersected with the form's radius);
- unary ``f`` (``sq, sqrt, inv, sin, cos, exp``):
  ``f(x) = f(p) + f'(p)(x - p) + \tfrac12 f''(\xi)(x - p)^2``, ``\xi`` in ``[lo, hi]``,
  with ``f(p)``, ``f'(p)`` enclosed in intervals at the degenerate point (rigorous rounding),
  ``f''`` over ``[lo, hi]`` in intervals, and the slope a float ``alpha ~ f'(p)`` (the rest
  ``(f'(p) - alpha)(x - p)`` goes into ``e``); a Chebyshev-like centring of the remainder.
  Where ``f''`` is unbounded on ``[lo, hi]`` (``sqrt`` at 0, ``1/x`` across 0) the value is
  the interval alone (no noise);
- every other operation: the interval operation, as a form without noise terms.

The operations are replayed over a ``casadi.Function`` by
:class:`~vpf_sym.certify._affine_eval.AffineEvaluator` (which also lifts the errors of
trigonometric arguments to noise symbols of their own).

Rounding: every float coefficient is computed by at most three roundings to nearest, each
with relative error ``<= 2^-53``; the error radius ``e`` receives ``2^-50`` times the sum of
the magnitudes of the terms (a margin of > 2x, also covering the summation over the noise
terms) plus ``tiny`` per operation (underflow), and the sums that make ``e`` are scaled by
``1 + 2^-50``. Non-finite values make the form the interval alone. The hull ``x_0 +- (sum
|x_i| + e)`` is rounded outward.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import casadi as ca
import numpy as np

from vpf_sym.certify import interval as iv
from vpf_sym.certify import interval_elementary as ie
from vpf_sym.certify.interval import Interval, _down, _up

__all__ = ["Affine"]

_RND = 2.0**-50  # relative rounding allowance of a coefficient (module docstring)
_GROW = 1.0 + 2.0**-50  # upward scaling of a sum of a few non-negative terms
_TINY = np.finfo(float).tiny  # absolute allowance for underflow, per operation


class Affine(NamedTuple):
    """A batch of affine forms with intervals: ``c`` (nb,), ``a`` (nb, K), ``e`` (nb,) >= 0,
    ``lo``/``hi`` (nb,); the value lies in ``c + a eps +- e`` and in ``[lo, hi]``."""

    c: np.ndarray
    a: np.ndarray
    e: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @property
    def interval(self) -> Interval:
        return Interval(self.lo, self.hi)


def _radius(x: Affine) -> np.ndarray:
    """Upper bound of ``sum |x_i| + e`` (nb,)."""
    return (np.abs(x.a).sum(axis=1) + x.e) * _GROW + _TINY


def _make(c, a, e, box: Interval) -> Affine:
    """Form ``(c, a, e)`` with the interval ``box`` intersected with its hull; rows with
    non-finite parts become the interval alone."""
    with np.errstate(all="ignore"):
        rad = (np.abs(a).sum(axis=1) + e) * _GROW + _TINY
        lo = _down(c - rad)
        hi = _up(c + rad)
        bad = ~(np.isfinite(c) & np.isfinite(rad) & np.isfinite(lo) & np.isfinite(hi))
    if np.any(bad):
        return _fix(Affine(c, a, e, box.lo, box.hi), bad)
    hull = iv.intersect(box, Interval(lo, hi))
    return Affine(c, a, e, hull.lo, hull.hi)


def _fix(x: Affine, bad: np.ndarray) -> Affine:
    """Rows ``bad`` become the interval alone: ``c`` its midpoint, no noise, ``e`` the radius
    (infinite for an unbounded interval)."""
    lo, hi = x.lo, x.hi
    with np.errstate(all="ignore"):
        mid = 0.5 * lo + 0.5 * hi
        fin = np.isfinite(mid)
        mid = np.where(fin, mid, 0.0)
        rad = np.where(fin, _up(np.maximum(hi - mid, mid - lo)), np.inf)
    c = np.where(bad, mid, x.c)
    a = np.where(bad[:, None], 0.0, x.a)
    e = np.where(bad, rad, x.e)
    return Affine(c, a, e, lo, hi)


def _interval_only(box: Interval, k: int) -> Affine:
    nb = box.lo.shape[0]
    z = np.zeros(nb)
    return _fix(Affine(z, np.zeros((nb, k)), z, box.lo, box.hi), np.ones(nb, dtype=bool))


def _const(v: float, nb: int, k: int) -> Affine:
    c = np.full(nb, v)
    return Affine(c, np.zeros((nb, k)), np.zeros(nb), c, c)


def neg(x: Affine) -> Affine:
    return Affine(-x.c, -x.a, x.e, -x.hi, -x.lo)


def add(x: Affine, y: Affine) -> Affine:
    with np.errstate(all="ignore"):
        c = x.c + y.c
        a = x.a + y.a
        rnd = _RND * (np.abs(c) + np.abs(a).sum(axis=1))
        e = (x.e + y.e) * _GROW + rnd + _TINY
    return _make(c, a, e, iv.add(x.interval, y.interval))


def sub(x: Affine, y: Affine) -> Affine:
    return add(x, neg(y))


def twice(x: Affine) -> Affine:
    with np.errstate(all="ignore"):
        return _make(2.0 * x.c, 2.0 * x.a, 2.0 * x.e, iv.twice(x.interval))


def _dev(x: Affine, p: np.ndarray) -> Interval:
    """Enclosure of ``x - p`` over the box: the interval's, intersected with the form's."""
    rad = _radius(x)
    with np.errstate(all="ignore"):
        d_iv = iv.sub(x.interval, Interval(p, p))
        d_af = iv.add(Interval(x.c - p, x.c - p), Interval(-rad, rad))  # (c - p) rounded: widen
        d_af = Interval(_down(d_af.lo), _up(d_af.hi))
    return iv.intersect(d_iv, d_af)


def _centre(r: Interval) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint and an upper bound of the radius of ``r`` about it."""
    with np.errstate(all="ignore"):
        mid = 0.5 * r.lo + 0.5 * r.hi
        rad = _up(np.maximum(r.hi - mid, mid - r.lo))
    return mid, rad


def mul(x: Affine, y: Affine) -> Affine:
    box = iv.mul(x.interval, y.interval)
    with np.errstate(all="ignore"):
        xc, yc = x.c[:, None], y.c[:, None]
        c = x.c * y.c
        a = xc * y.a + yc * x.a
        q = iv.mul(_dev(x, x.c), _dev(y, y.c))  # (x - x0)(y - y0), second order
        qm, qr = _centre(q)
        c2 = c + qm
        rnd = _RND * (np.abs(c2) + np.abs(qm) + (np.abs(xc * y.a) + np.abs(yc * x.a)).sum(axis=1))
        e = (np.abs(x.c) * y.e + np.abs(y.c) * x.e + qr) * _GROW + rnd + _TINY
        # the linear parts x0 (y - y0) and y0 (x - x0) carry the error radii of y and x;
        # the product of the errors is inside q
    return _make(c2, a, np.where(np.isnan(e), np.inf, e), box)


def scale(x: Affine, k: float) -> Affine:
    """``k x`` for a float ``k``."""
    with np.errstate(all="ignore"):
        c, a = k * x.c, k * x.a
        rnd = _RND * (np.abs(c) + np.abs(a).sum(axis=1))
        e = abs(k) * x.e * _GROW + rnd + _TINY
    return _make(c, a, e, iv.mul(x.interval, Interval(np.array(k), np.array(k))))


def shift(x: Affine, k: float) -> Affine:
    """``x + k`` for a float ``k``."""
    with np.errstate(all="ignore"):
        c = x.c + k
        e = x.e * _GROW + _RND * np.abs(c) + _TINY
    return _make(c, x.a, e, iv.add(x.interval, Interval(np.array(k), np.array(k))))


# f, f' and f'' as interval functions (f'' only over the value's interval)
def _sq_d(a: Interval) -> Interval:
    return iv.twice(a)


def _sq_dd(a: Interval) -> Interval:
    two = np.full(a.lo.shape, 2.0)
    return Interval(two, two)


def _sqrt_d(a: Interval) -> Interval:
    return iv.inv(iv.twice(iv.sqrt(a)))


def _sqrt_dd(a: Interval) -> Interval:  # -1 / (4 x^1.5)
    s = iv.sqrt(a)
    return iv.neg(iv.inv(iv.mul(Interval(np.array(4.0), np.array(4.0)), iv.mul(a, s))))


def _inv_d(a: Interval) -> Interval:
    return iv.neg(iv.inv(iv.sq(a)))


def _inv_dd(a: Interval) -> Interval:
    return iv.twice(iv.inv(iv.mul(a, iv.sq(a))))


def _neg_of(f: Callable[[Interval], Interval]) -> Callable[[Interval], Interval]:
    return lambda a: iv.neg(f(a))


# op -> (f, f', f'', domain lower bound (exclusive), or None)
_TAYLOR: dict[int, tuple] = {
    ca.OP_SQ: (iv.sq, _sq_d, _sq_dd),
    ca.OP_SQRT: (iv.sqrt, _sqrt_d, _sqrt_dd),
    ca.OP_INV: (iv.inv, _inv_d, _inv_dd),
    ca.OP_SIN: (ie.sin, ie.cos, _neg_of(ie.sin)),
    ca.OP_COS: (ie.cos, _neg_of(ie.sin), _neg_of(ie.cos)),
    ca.OP_EXP: (ie.exp, ie.exp, ie.exp),
}


def taylor(x: Affine, f, df, ddf) -> Affine:
    """``f(x)`` by the second-order Taylor expansion about ``p = clip(x0, lo, hi)`` (module
    docstring); rows where ``f``'s enclosures are not finite: the interval alone."""
    box = f(x.interval)
    with np.errstate(all="ignore"):
        p = np.clip(x.c, x.lo, x.hi)
        pt = Interval(p, p)
        fp, dp = f(pt), df(pt)
        fm, fr = _centre(fp)
        alpha, ar = _centre(dp)
        dx = _dev(x, p)
        dmag = np.maximum(np.abs(dx.lo), np.abs(dx.hi))
        d2 = iv.sq(dx)  # (x - p)^2
        rem = iv.mul(iv.mul(Interval(np.array(0.5), np.array(0.5)), ddf(x.interval)), d2)
        rm, rr = _centre(rem)
        # alpha (x - p) = alpha x0 - alpha p + alpha sum x_i eps_i + alpha [-e, e]
        c = alpha * x.c - alpha * p + fm + rm
        a = alpha[:, None] * x.a
        rnd = _RND * (np.abs(c) + np.abs(alpha * x.c) + np.abs(alpha * p) + np.abs(fm)
                      + np.abs(rm) + np.abs(a).sum(axis=1))
        e = (np.abs(alpha) * x.e + fr + ar * dmag + rr) * _GROW + rnd + _TINY
    # rows with a non-finite part (f'' unbounded on the interval, ...) become the interval
    # alone inside _make: never intersect the interval with such a form
    return _make(c, a, np.where(np.isnan(e), np.inf, e), box)
