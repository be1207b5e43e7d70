"""Interval arithmetic: the piecewise and logical operations (exact, no rounding needed), and
``fmod``. Re-exported by :mod:`vpf_sym.certify.interval`, which documents the conventions."""

from __future__ import annotations

import numpy as np

from vpf_sym.certify.interval import _INF, Interval, _mig_mag, mul, sub

# --- piecewise and logical operations (exact) -------------------------------------------------


def fmin(a: Interval, b: Interval) -> Interval:
    """``min(a, b)`` elementwise (exact)."""
    return Interval(np.minimum(a.lo, b.lo), np.minimum(a.hi, b.hi))


def fmax(a: Interval, b: Interval) -> Interval:
    """``max(a, b)`` elementwise (exact)."""
    return Interval(np.maximum(a.lo, b.lo), np.maximum(a.hi, b.hi))


def sign(a: Interval) -> Interval:
    """``sign(a)`` (non-decreasing, so exact from the endpoints)."""
    return Interval(np.sign(a.lo), np.sign(a.hi))


def floor(a: Interval) -> Interval:
    """``floor(a)`` (exact)."""
    return Interval(np.floor(a.lo), np.floor(a.hi))


def ceil(a: Interval) -> Interval:
    """``ceil(a)`` (exact)."""
    return Interval(np.ceil(a.lo), np.ceil(a.hi))


def _truth(certain_true: np.ndarray, certain_false: np.ndarray) -> Interval:
    """The hull of the possible truth values in ``{0, 1}``."""
    lo = np.where(certain_true, 1.0, 0.0)
    hi = np.where(certain_false, 0.0, 1.0)
    return Interval(lo, hi)


def lt(a: Interval, b: Interval) -> Interval:
    """``a < b`` as ``[0, 0]``, ``[1, 1]`` or ``[0, 1]``."""
    return _truth(a.hi < b.lo, a.lo >= b.hi)


def le(a: Interval, b: Interval) -> Interval:
    """``a <= b`` as a {0, 1} hull."""
    return _truth(a.hi <= b.lo, a.lo > b.hi)


def eq(a: Interval, b: Interval) -> Interval:
    """``a == b`` as a {0, 1} hull."""
    same = (a.lo == a.hi) & (b.lo == b.hi) & (a.lo == b.lo)
    return _truth(same, (a.hi < b.lo) | (b.hi < a.lo))


def ne(a: Interval, b: Interval) -> Interval:
    """``a != b`` as a {0, 1} hull."""
    return not_(eq(a, b))


def _is_zero(a: Interval) -> np.ndarray:
    return (a.lo == 0.0) & (a.hi == 0.0)


def _nonzero(a: Interval) -> np.ndarray:
    return (a.lo > 0.0) | (a.hi < 0.0)


def not_(a: Interval) -> Interval:
    """Logical ``!a`` (``a == 0``) as a {0, 1} hull."""
    return _truth(_is_zero(a), _nonzero(a))


def and_(a: Interval, b: Interval) -> Interval:
    """Logical ``a && b`` as a {0, 1} hull."""
    return _truth(_nonzero(a) & _nonzero(b), _is_zero(a) | _is_zero(b))


def or_(a: Interval, b: Interval) -> Interval:
    """Logical ``a || b`` as a {0, 1} hull."""
    return _truth(_nonzero(a) | _nonzero(b), _is_zero(a) & _is_zero(b))


def if_else_zero(c: Interval, x: Interval) -> Interval:
    """``x if c != 0 else 0``: ``x`` where ``c`` is surely nonzero, ``0`` where surely zero,
    else the hull of ``x`` and 0."""
    nz, z = _nonzero(c), _is_zero(c)
    lo = np.where(nz, x.lo, np.where(z, 0.0, np.minimum(x.lo, 0.0)))
    hi = np.where(nz, x.hi, np.where(z, 0.0, np.maximum(x.hi, 0.0)))
    return Interval(*np.broadcast_arrays(lo, hi))


def copysign(a: Interval, b: Interval) -> Interval:
    """``|a|`` with the sign of ``b``; the symmetric hull where ``b``'s sign is unknown
    (``b`` touching 0, since ``copysign(x, -0.0)`` is negative)."""
    mig, mag = _mig_mag(a)
    pos, negative = b.lo > 0.0, b.hi < 0.0
    lo = np.where(pos, mig, np.where(negative, -mag, -mag))
    hi = np.where(pos, mag, np.where(negative, -mig, mag))
    return Interval(*np.broadcast_arrays(lo, hi))


def fmod(a: Interval, b: Interval) -> Interval:
    """``fmod(a, b) = a - trunc(a / b) b``.

    Where ``b`` is one nonzero value and ``trunc(a / b)`` is the same integer ``n`` over the
    whole of ``a`` (checked with a safety margin), it is ``a - n b``: exact up to rounding.
    Elsewhere the conservative: sign of ``a`` and ``|fmod| <= min(|a|, |b|)``.
    ``[-inf, inf]`` where ``b`` is 0 (undefined).
    """
    _, mag_a = _mig_mag(a)
    _, mag_b = _mig_mag(b)
    m = np.minimum(mag_a, mag_b)
    lo = np.where(a.lo >= 0.0, 0.0, -m)
    hi = np.where(a.hi <= 0.0, 0.0, m)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        t_lo, t_hi = a.lo / b.lo, a.hi / b.lo
        n = np.trunc(t_lo)
        # the quotient must stay clear of an integer by far more than its rounding error
        margin = 1e-9 * np.maximum(1.0, np.abs(t_lo) + np.abs(t_hi))
        same = (b.lo == b.hi) & (b.lo != 0.0) & np.isfinite(t_lo) & np.isfinite(t_hi)
        same &= (np.trunc(t_hi) == n) & (np.abs(t_lo - n) > margin) & (np.abs(t_hi - n) > margin)
        same &= np.abs(t_lo - (n + np.sign(t_lo))) > margin
        same &= np.abs(t_hi - (n + np.sign(t_hi))) > margin
        shift = mul(Interval(n, n), Interval(b.lo, b.lo))
        r = sub(a, shift)
    lo = np.where(same, np.maximum(lo, r.lo), lo)
    hi = np.where(same, np.minimum(hi, r.hi), hi)
    zero = (b.lo == 0.0) & (b.hi == 0.0)
    lo, hi = np.broadcast_arrays(np.where(zero, -_INF, lo), np.where(zero, _INF, hi))
    return Interval(lo, hi)
