"""Interval arithmetic on numpy arrays, outward rounded: the algebraic operations.

An :class:`Interval` is a pair of float arrays ``lo <= hi`` of the same shape: one interval per
entry, so one call processes a whole batch of boxes. Every operation returns an enclosure of the
exact range ``{op(x, y) : x in X, y in Y}``:

- The IEEE operations ``+ - * /`` and ``sqrt`` are correctly rounded (to nearest), so the exact
  result lies within half an ulp of the float one; moving each bound outward by at least one ulp
  makes the enclosure rigorous (:func:`_down`, :func:`_up`).
- Results that are exact (negation, ``abs``, ``min``, ``max``, ``floor``, comparisons) are not
  widened.
- Transcendental functions live in :mod:`vpf_sym.certify.interval_elementary` (numpy's kernels are
  not correctly rounded; they are widened more).

Conventions (documented once, used everywhere):

- ``0 * inf = 0`` inside products (the interval convention: a zero factor is exactly zero).
- Division by an interval that contains 0 gives the whole line ``[-inf, inf]`` (no error flag:
  a consumer that bounds something just sees an uninformative bound).
- Where the operation is undefined on part of the interval (``sqrt`` of negatives, ``log`` of
  non-positives, ``asin`` outside ``[-1, 1]``) the result encloses the range over the part where it
  is defined (the natural-domain convention of IEEE 1788). Where it is undefined on the whole
  interval the result is ``[-inf, inf]``: never an empty set that could let a caller prune.
- No operation returns NaN for NaN-free input; ``inf - inf`` situations become ``[-inf, inf]``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vpf_sym.exceptions import InputError

__all__ = [
    "Interval",
    "abs_",
    "add",
    "and_",
    "ceil",
    "copysign",
    "div",
    "eq",
    "floor",
    "fmax",
    "fmin",
    "fmod",
    "hull",
    "if_else_zero",
    "intersect",
    "interval",
    "inv",
    "le",
    "lt",
    "mul",
    "ne",
    "neg",
    "not_",
    "or_",
    "pow_int",
    "pow_real",
    "power",
    "sign",
    "sq",
    "sqrt",
    "sub",
    "twice",
]

_INF = np.inf


class Interval(NamedTuple):
    """A batch of closed intervals ``[lo, hi]`` (arrays of one shape, ``lo <= hi``)."""

    lo: np.ndarray
    hi: np.ndarray

    @property
    def mid(self) -> np.ndarray:
        """Midpoints (finite where both bounds are finite)."""
        return 0.5 * self.lo + 0.5 * self.hi

    @property
    def width(self) -> np.ndarray:
        """Widths ``hi - lo`` (rounded to nearest: a diagnostic, not a bound)."""
        return self.hi - self.lo

    def contains(self, x) -> np.ndarray:
        """Boolean array: ``lo <= x <= hi`` (broadcasting)."""
        return (self.lo <= x) & (x <= self.hi)


def interval(lo, hi=None) -> Interval:
    """Build an :class:`Interval` from bounds (``hi=None``: degenerate intervals ``[lo, lo]``).

    Raises:
        InputError: shapes differ, a bound is NaN, or ``lo > hi`` somewhere.
    """
    lo_arr = np.array(lo, dtype=float)
    hi_arr = lo_arr.copy() if hi is None else np.array(hi, dtype=float)
    if lo_arr.shape != hi_arr.shape:
        raise InputError(
            f"interval bounds must have one shape, got {lo_arr.shape} and {hi_arr.shape}"
        )
    if np.any(np.isnan(lo_arr)) or np.any(np.isnan(hi_arr)):
        raise InputError("interval bounds must not be NaN")
    if np.any(lo_arr > hi_arr):
        raise InputError("interval lower bounds must be <= upper bounds")
    return Interval(lo_arr, hi_arr)


# Half an ulp of x is at most |x| 2^-53 (normal numbers). Multiplying by 1 -+ 2^-51 (both exact
# floats) moves x by 4 |x| 2^-53, and the rounding of that product by at most |x| 2^-53 (1 + 2^-51)
# back: the result stays beyond the exact value. Subtracting the smallest subnormal covers
# subnormal x and 0.
_REL = 2.0**-51
_F_LO, _F_HI = 1.0 - _REL, 1.0 + _REL
_TINY = 5e-324
_MAX = np.finfo(float).max


def _down(x: np.ndarray) -> np.ndarray:
    """A lower bound of the exact value of a correctly rounded result ``x``.

    ``min(x (1 - 2^-51), x (1 + 2^-51)) - tiny`` (that is ``x - 2^-51 |x| - tiny``, rounded
    down; cheaper than ``np.nextafter``, and no ``inf - inf``). An overflowed ``+inf`` becomes
    the largest float (the exact value may be finite). Callers ignore overflow flags.
    """
    y = np.minimum(x * _F_LO, x * _F_HI)
    y = y - _TINY
    return np.minimum(y, _MAX)


def _up(x: np.ndarray) -> np.ndarray:
    """An upper bound of the exact value of a correctly rounded result ``x`` (mirror of
    :func:`_down`)."""
    y = np.maximum(x * _F_LO, x * _F_HI)
    y = y + _TINY
    return np.maximum(y, -_MAX)


def _clean(lo: np.ndarray, hi: np.ndarray) -> Interval:
    """Replace any NaN bound (``inf - inf``, ``inf / inf``) by the whole line."""
    with np.errstate(all="ignore"):
        maybe = np.isnan(np.sum(lo) + np.sum(hi))  # NaN entries (or an inf - inf sum) only
    if maybe:
        bad = np.isnan(lo) | np.isnan(hi)
        if np.any(bad):
            lo = np.where(bad, -_INF, lo)
            hi = np.where(bad, _INF, hi)
    return Interval(lo, hi)


def hull(a: Interval, b: Interval) -> Interval:
    """Smallest interval containing ``a`` and ``b``."""
    return Interval(np.minimum(a.lo, b.lo), np.maximum(a.hi, b.hi))


def intersect(a: Interval, b: Interval) -> Interval:
    """Intersection of two enclosures of the same quantity (never empty for valid enclosures).

    Where rounding made the two disjoint (impossible in exact arithmetic when both enclose the
    same value), the hull is returned instead, so the result is always a valid enclosure.
    """
    lo = np.maximum(a.lo, b.lo)
    hi = np.minimum(a.hi, b.hi)
    bad = lo > hi
    if np.any(bad):
        lo = np.where(bad, np.minimum(a.lo, b.lo), lo)
        hi = np.where(bad, np.maximum(a.hi, b.hi), hi)
    return Interval(lo, hi)


# --- the field operations --------------------------------------------------------------------


def neg(a: Interval) -> Interval:
    """``-a`` (exact)."""
    return Interval(-a.hi, -a.lo)


def add(a: Interval, b: Interval) -> Interval:
    """``a + b``."""
    with np.errstate(all="ignore"):
        return _clean(_down(a.lo + b.lo), _up(a.hi + b.hi))


def sub(a: Interval, b: Interval) -> Interval:
    """``a - b``."""
    with np.errstate(all="ignore"):
        return _clean(_down(a.lo - b.hi), _up(a.hi - b.lo))


def twice(a: Interval) -> Interval:
    """``2 a`` (exact; an overflowed lower bound must not become ``+inf``)."""
    with np.errstate(over="ignore"):
        lo = 2.0 * a.lo
        hi = 2.0 * a.hi
    return Interval(np.where(lo == np.inf, _MAX, lo), np.where(hi == -np.inf, -_MAX, hi))


def mul(a: Interval, b: Interval) -> Interval:
    """``a * b``: min and max of the four corner products, with ``0 * inf = 0``.

    A corner product ``0 * inf`` is NaN, and ``fmin``/``fmax`` skip it: that is exact, because a
    zero endpoint times a finite other endpoint (or a sign-opposite infinity) already supplies
    the value 0 or the unbounded side, and lower bounds are never ``+inf`` (rounding maps an
    overflowed lower bound to the largest float). Only ``[0, 0] * [+-inf, +-inf]`` gives four NaNs,
    which becomes the whole line.
    """
    with np.errstate(all="ignore"):
        p1, p2, p3, p4 = a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi
        lo = np.fmin(np.fmin(p1, p2), np.fmin(p3, p4))
        hi = np.fmax(np.fmax(p1, p2), np.fmax(p3, p4))
        return _clean(_down(lo), _up(hi))


def _contains_zero(b: Interval) -> np.ndarray:
    return (b.lo <= 0.0) & (b.hi >= 0.0)


def div(a: Interval, b: Interval) -> Interval:
    """``a / b``; ``[-inf, inf]`` where ``b`` contains 0."""
    with np.errstate(all="ignore"):
        p1, p2, p3, p4 = a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi
        lo = _down(np.minimum(np.minimum(p1, p2), np.minimum(p3, p4)))  # NaN (inf/inf) stays
        hi = _up(np.maximum(np.maximum(p1, p2), np.maximum(p3, p4)))
    zero = _contains_zero(b)
    lo = np.where(zero, -_INF, lo)
    hi = np.where(zero, _INF, hi)
    return _clean(lo, hi)


def inv(a: Interval) -> Interval:
    """``1 / a``; ``[-inf, inf]`` where ``a`` contains 0."""
    with np.errstate(all="ignore"):
        lo = _down(1.0 / a.hi)
        hi = _up(1.0 / a.lo)
    zero = _contains_zero(a)
    return Interval(np.where(zero, -_INF, lo), np.where(zero, _INF, hi))


def _mig_mag(a: Interval) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest ``|x|`` over each interval."""
    mag = np.maximum(np.abs(a.lo), np.abs(a.hi))
    mig = np.where(_contains_zero(a), 0.0, np.minimum(np.abs(a.lo), np.abs(a.hi)))
    return mig, mag


def sq(a: Interval) -> Interval:
    """``a ** 2`` (tight: ``[0, ...]`` when ``a`` contains 0)."""
    mig, mag = _mig_mag(a)
    with np.errstate(all="ignore"):
        return Interval(np.maximum(_down(mig * mig), 0.0), _up(mag * mag))


def abs_(a: Interval) -> Interval:
    """``|a|`` (exact)."""
    mig, mag = _mig_mag(a)
    return Interval(mig, mag)


def sqrt(a: Interval) -> Interval:
    """``sqrt(a)`` over ``a`` restricted to ``[0, inf)`` (``sqrt`` is correctly rounded)."""
    with np.errstate(all="ignore"):
        lo = np.maximum(_down(np.sqrt(np.maximum(a.lo, 0.0))), 0.0)
        hi = _up(np.sqrt(np.maximum(a.hi, 0.0)))
    undefined = a.hi < 0.0
    return Interval(np.where(undefined, -_INF, lo), np.where(undefined, _INF, hi))


# numpy's ``power`` calls C ``pow`` per element (not correctly rounded; glibc claims < 1 ulp, SIMD
# variants a few ulps). Bounds computed with it are widened by _POW_REL relative plus one ulp.
_POW_REL = 8.0 * np.finfo(float).eps


def _down_rel(x: np.ndarray, rel: float) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        y = np.where(np.isfinite(x), x - np.abs(x) * rel, x)
    return _down(y)


def _up_rel(x: np.ndarray, rel: float) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        y = np.where(np.isfinite(x), x + np.abs(x) * rel, x)
    return _up(y)


def pow_int(a: Interval, n) -> Interval:
    """``a ** n`` for integer ``n`` (scalar or array broadcasting with ``a``).

    Even ``n``: ``[mig^n, mag^n]``; odd ``n``: monotone; ``n = 0``: ``[1, 1]``; ``n < 0``:
    ``1 / a^|n|`` (``[-inf, inf]`` where ``a`` contains 0).
    """
    n = np.asarray(n, dtype=float)
    if np.any(n != np.round(n)):
        raise InputError("pow_int needs integer exponents; use pow_real for real ones")
    m = np.abs(n)
    mig, mag = _mig_mag(a)
    even = np.mod(m, 2.0) == 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        lo_even, hi_even = np.power(mig, m), np.power(mag, m)
        lo_odd, hi_odd = np.power(a.lo, m), np.power(a.hi, m)
    lo = np.where(even, lo_even, lo_odd)
    hi = np.where(even, hi_even, hi_odd)
    lo = np.where(even, np.maximum(_down_rel(lo, _POW_REL), 0.0), _down_rel(lo, _POW_REL))
    hi = _up_rel(hi, _POW_REL)
    # x**0 == 1 exactly (C pow(0, 0) == 1 too)
    lo = np.where(m == 0.0, 1.0, lo)
    hi = np.where(m == 0.0, 1.0, hi)
    pos = Interval(*np.broadcast_arrays(lo, hi))
    if np.all(n >= 0.0):
        return pos
    neg_part = inv(pos)
    return Interval(np.where(n < 0.0, neg_part.lo, pos.lo), np.where(n < 0.0, neg_part.hi, pos.hi))


def pow_real(a: Interval, y: float) -> Interval:
    """``a ** y`` for one real constant ``y`` over ``a`` restricted to ``[0, inf)``.

    Integer ``y`` is sent to :func:`pow_int` (defined for negative bases as well).
    """
    y = float(y)
    if y == round(y):
        return pow_int(a, y)
    lo_b = np.maximum(a.lo, 0.0)
    hi_b = np.maximum(a.hi, 0.0)
    with np.errstate(divide="ignore", over="ignore"):
        if y > 0.0:
            lo, hi = np.power(lo_b, y), np.power(hi_b, y)
        else:
            lo, hi = np.power(hi_b, y), np.power(lo_b, y)
    lo = np.maximum(_down_rel(lo, _POW_REL), 0.0)
    hi = _up_rel(hi, _POW_REL)
    undefined = a.hi < 0.0
    return Interval(np.where(undefined, -_INF, lo), np.where(undefined, _INF, hi))


def power(a: Interval, b: Interval) -> Interval:
    """``a ** b`` with both arguments intervals (CasADi ``OP_POW``).

    Where ``b`` is one integer the integer power is used (negative bases allowed, as in C
    ``pow``); elsewhere ``exp(b log a)`` over ``a > 0``.
    """
    from vpf_sym.certify import interval_elementary as elem

    b_lo, b_hi = np.broadcast_arrays(b.lo, b.hi)
    integer = (b_lo == b_hi) & (b_lo == np.round(b_lo)) & np.isfinite(b_lo)
    general = elem.exp(mul(b, elem.log(a)))
    if not np.any(integer):
        return general
    n = np.where(integer, b_lo, 0.0)
    ip = pow_int(a, n)
    return Interval(np.where(integer, ip.lo, general.lo), np.where(integer, ip.hi, general.hi))


# The piecewise and logical operations live in a private module (size); they are part of this
# module's API. Imported last: they use the definitions above.
from vpf_sym.certify._interval_logic import (  # noqa: E402
    and_,
    ceil,
    copysign,
    eq,
    floor,
    fmax,
    fmin,
    fmod,
    if_else_zero,
    le,
    lt,
    ne,
    not_,
    or_,
    sign,
)
