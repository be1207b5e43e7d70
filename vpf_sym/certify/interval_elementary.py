"""Interval arithmetic on numpy arrays, outward rounded: the elementary (transcendental) functions.

numpy's ``exp, log, sin, cos, ...`` are not correctly rounded: they call glibc's libm (claimed
< 1 ulp) or numpy's own SIMD kernels (AVX2/AVX-512 variants documented at up to 4 ulp); on this
kind of machine numpy and Python's ``math`` differ by up to 3 ulp (``tanh``). Every bound computed
with one of them is therefore widened by ``_LIBM_REL`` = 8 ulp relative (twice the largest
documented error) and one more ulp outward. Periodic functions additionally get ``_ABS_SLACK``
absolute slack (a guard for argument reduction of large arguments) and give up (full range) beyond
``_TRIG_MAX_ARG``.

Ranges use the exact monotonicity structure of each function: monotone functions map endpoints;
``sin``/``cos`` add the extrema at the critical points ``k pi/2`` inside the interval; ``tan``
returns the whole line across a pole; ``cosh`` has its minimum at 0; ``atan2`` uses the box
corners away from the origin and the branch cut.
"""

from __future__ import annotations

import numpy as np
import scipy.special as sps

from vpf_sym.certify.interval import Interval, _clean, _down, _mig_mag, _up

__all__ = [
    "acos",
    "acosh",
    "asin",
    "asinh",
    "atan",
    "atan2",
    "atanh",
    "cos",
    "cosh",
    "erf",
    "erfinv",
    "exp",
    "expm1",
    "hypot",
    "log",
    "log1p",
    "sin",
    "sinh",
    "tan",
    "tanh",
]

_INF = np.inf
_LIBM_REL = 8.0 * np.finfo(float).eps
# scipy's erfinv (Boost/Cephes rational approximations + Newton) is documented at a few ulp;
# give it a wider margin since it is not a libm function.
_ERFINV_REL = 64.0 * np.finfo(float).eps
_ABS_SLACK = 2.0**-60
# Slack (relative to max(1, |x|)) when deciding whether a critical point k*pi/2 lies inside
# [lo, hi]: covers the rounding of (x - offset) / period. Including a point that is just outside
# only loosens the bound by O(slack^2) (the function is flat there); it never loses soundness.
_CRIT_SLACK = 1e-9
_TRIG_MAX_ARG = 1e8
_PI_UP = float(np.nextafter(np.pi, _INF))  # np.pi < pi, so this is > pi
_HALF_PI_UP = float(np.nextafter(np.pi / 2, _INF))


def _lo(x: np.ndarray, rel: float = _LIBM_REL, slack: float = 0.0) -> np.ndarray:
    """A lower bound of the exact value of a libm result ``x`` (error <= rel/2 relative)."""
    with np.errstate(invalid="ignore"):
        y = np.where(np.isfinite(x), x - (np.abs(x) * rel + slack), x)
    return _down(y)


def _hi(x: np.ndarray, rel: float = _LIBM_REL, slack: float = 0.0) -> np.ndarray:
    """An upper bound of the exact value of a libm result ``x``."""
    with np.errstate(invalid="ignore"):
        y = np.where(np.isfinite(x), x + (np.abs(x) * rel + slack), x)
    return _up(y)


def _increasing(fn, a: Interval, rel: float = _LIBM_REL) -> Interval:
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return Interval(_lo(fn(a.lo), rel), _hi(fn(a.hi), rel))


def _restrict(a: Interval, lo: float, hi: float) -> tuple[Interval, np.ndarray]:
    """Clip ``a`` to the domain ``[lo, hi]``; also return where ``a`` misses the domain."""
    undefined = (a.hi < lo) | (a.lo > hi)
    return Interval(np.clip(a.lo, lo, hi), np.clip(a.hi, lo, hi)), undefined


def _whole_where(r: Interval, undefined: np.ndarray) -> Interval:
    return Interval(np.where(undefined, -_INF, r.lo), np.where(undefined, _INF, r.hi))


# --- exponential family -----------------------------------------------------------------------


def exp(a: Interval) -> Interval:
    """``exp(a)`` (increasing, positive)."""
    r = _increasing(np.exp, a)
    return Interval(np.maximum(r.lo, 0.0), r.hi)


def expm1(a: Interval) -> Interval:
    """``exp(a) - 1`` (increasing, > -1)."""
    r = _increasing(np.expm1, a)
    return Interval(np.maximum(r.lo, -1.0), r.hi)


def log(a: Interval) -> Interval:
    """``log(a)`` over ``a > 0`` (``-inf`` lower bound when ``a`` reaches 0)."""
    d, undefined = _restrict(a, 0.0, _INF)
    return _whole_where(_increasing(np.log, d), undefined)


def log1p(a: Interval) -> Interval:
    """``log(1 + a)`` over ``a > -1``."""
    d, undefined = _restrict(a, -1.0, _INF)
    return _whole_where(_increasing(np.log1p, d), undefined)


def sinh(a: Interval) -> Interval:
    """``sinh(a)`` (increasing)."""
    return _increasing(np.sinh, a)


def cosh(a: Interval) -> Interval:
    """``cosh(a)`` (even, minimum 1 at 0)."""
    mig, mag = _mig_mag(a)
    with np.errstate(over="ignore"):
        return Interval(np.maximum(_lo(np.cosh(mig)), 1.0), _hi(np.cosh(mag)))


def tanh(a: Interval) -> Interval:
    """``tanh(a)`` (increasing, in ``[-1, 1]``)."""
    r = _increasing(np.tanh, a)
    return Interval(np.maximum(r.lo, -1.0), np.minimum(r.hi, 1.0))


def asinh(a: Interval) -> Interval:
    """``asinh(a)`` (increasing)."""
    return _increasing(np.arcsinh, a)


def acosh(a: Interval) -> Interval:
    """``acosh(a)`` over ``a >= 1`` (increasing, >= 0)."""
    d, undefined = _restrict(a, 1.0, _INF)
    r = _increasing(np.arccosh, d)
    return _whole_where(Interval(np.maximum(r.lo, 0.0), r.hi), undefined)


def atanh(a: Interval) -> Interval:
    """``atanh(a)`` over ``-1 < a < 1`` (increasing; infinite at +-1)."""
    d, undefined = _restrict(a, -1.0, 1.0)
    return _whole_where(_increasing(np.arctanh, d), undefined)


def erf(a: Interval) -> Interval:
    """``erf(a)`` (increasing, in ``[-1, 1]``)."""
    r = _increasing(sps.erf, a)
    return Interval(np.maximum(r.lo, -1.0), np.minimum(r.hi, 1.0))


def erfinv(a: Interval) -> Interval:
    """``erfinv(a)`` over ``-1 <= a <= 1`` (increasing; infinite at +-1)."""
    d, undefined = _restrict(a, -1.0, 1.0)
    return _whole_where(_increasing(sps.erfinv, d, _ERFINV_REL), undefined)


# --- trigonometric family ---------------------------------------------------------------------


def _hits(a: Interval, offset: float, period: float) -> np.ndarray:
    """Where ``[lo, hi]`` (possibly) contains a point ``offset + k * period``, k integer.

    Conservative: may answer True for a point within ``_CRIT_SLACK * max(1, |x|)`` outside.
    """
    scale = _CRIT_SLACK * np.maximum(1.0, np.maximum(np.abs(a.lo), np.abs(a.hi)))
    with np.errstate(invalid="ignore"):
        k = np.ceil((a.lo - scale - offset) / period)
        return offset + k * period <= a.hi + scale


def _trig(a: Interval, fn, offset_max: float, offset_min: float) -> Interval:
    """Range of ``sin`` or ``cos`` (period 2 pi) with maxima at ``offset_max + 2 k pi``."""
    with np.errstate(invalid="ignore"):
        f_lo, f_hi = fn(a.lo), fn(a.hi)
    lo = _lo(np.minimum(f_lo, f_hi), slack=_ABS_SLACK)
    hi = _hi(np.maximum(f_lo, f_hi), slack=_ABS_SLACK)
    two_pi = 2.0 * np.pi
    lo = np.where(_hits(a, offset_min, two_pi), -1.0, lo)
    hi = np.where(_hits(a, offset_max, two_pi), 1.0, hi)
    full = ~np.isfinite(a.lo) | ~np.isfinite(a.hi) | (a.hi - a.lo >= two_pi)
    full |= np.maximum(np.abs(a.lo), np.abs(a.hi)) > _TRIG_MAX_ARG
    lo = np.where(full, -1.0, np.maximum(lo, -1.0))
    hi = np.where(full, 1.0, np.minimum(hi, 1.0))
    return Interval(lo, hi)


def sin(a: Interval) -> Interval:
    """``sin(a)``: endpoint values, plus +-1 where ``pi/2 + 2k pi`` / ``-pi/2 + 2k pi`` lie
    inside."""
    return _trig(a, np.sin, 0.5 * np.pi, -0.5 * np.pi)


def cos(a: Interval) -> Interval:
    """``cos(a)``: endpoint values plus +-1 where ``2k pi`` / ``pi + 2k pi`` lie inside."""
    return _trig(a, np.cos, 0.0, np.pi)


def tan(a: Interval) -> Interval:
    """``tan(a)``: increasing between poles; ``[-inf, inf]`` where a pole ``pi/2 + k pi`` may lie
    inside."""
    with np.errstate(invalid="ignore"):
        r = Interval(_lo(np.tan(a.lo), slack=_ABS_SLACK), _hi(np.tan(a.hi), slack=_ABS_SLACK))
    pole = _hits(a, 0.5 * np.pi, np.pi) | (a.hi - a.lo >= np.pi)
    pole |= ~np.isfinite(a.lo) | ~np.isfinite(a.hi)
    pole |= np.maximum(np.abs(a.lo), np.abs(a.hi)) > _TRIG_MAX_ARG
    return Interval(np.where(pole, -_INF, r.lo), np.where(pole, _INF, r.hi))


def asin(a: Interval) -> Interval:
    """``asin(a)`` over ``[-1, 1]`` (increasing)."""
    d, undefined = _restrict(a, -1.0, 1.0)
    r = _increasing(np.arcsin, d)
    r = Interval(np.maximum(r.lo, -_HALF_PI_UP), np.minimum(r.hi, _HALF_PI_UP))
    return _whole_where(r, undefined)


def acos(a: Interval) -> Interval:
    """``acos(a)`` over ``[-1, 1]`` (decreasing)."""
    d, undefined = _restrict(a, -1.0, 1.0)
    r = Interval(_lo(np.arccos(d.hi)), _hi(np.arccos(d.lo)))
    r = Interval(np.maximum(r.lo, 0.0), np.minimum(r.hi, _PI_UP))
    return _whole_where(r, undefined)


def atan(a: Interval) -> Interval:
    """``atan(a)`` (increasing, in ``(-pi/2, pi/2)``)."""
    r = _increasing(np.arctan, a)
    return Interval(np.maximum(r.lo, -_HALF_PI_UP), np.minimum(r.hi, _HALF_PI_UP))


def atan2(y: Interval, x: Interval) -> Interval:
    """``atan2(y, x)`` in ``[-pi, pi]``.

    Off the origin and the branch cut (``x < 0, y = 0``) the angle is continuous on the box, and
    the angular extent of a convex set seen from the origin is reached at its corners, so the
    range is the hull of the four corner angles. Boxes that contain the origin or cross the cut
    get ``[-pi, pi]``.
    """
    y_lo, y_hi, x_lo, x_hi = np.broadcast_arrays(y.lo, y.hi, x.lo, x.hi)
    with np.errstate(invalid="ignore"):
        c = np.stack(
            [np.arctan2(y_lo, x_lo), np.arctan2(y_lo, x_hi), np.arctan2(y_hi, x_lo),
             np.arctan2(y_hi, x_hi)]
        )
    lo = np.maximum(_lo(c.min(axis=0)), -_PI_UP)
    hi = np.minimum(_hi(c.max(axis=0)), _PI_UP)
    y_has_zero = (y_lo <= 0.0) & (y_hi >= 0.0)
    full = y_has_zero & (x_lo < 0.0)  # crosses the cut, or contains the origin
    full |= y_has_zero & (x_lo <= 0.0) & (x_hi >= 0.0)
    full |= ~(np.isfinite(y_lo) & np.isfinite(y_hi) & np.isfinite(x_lo) & np.isfinite(x_hi))
    return Interval(np.where(full, -_PI_UP, lo), np.where(full, _PI_UP, hi))


def hypot(a: Interval, b: Interval) -> Interval:
    """``sqrt(a^2 + b^2)`` (increasing in ``|a|`` and ``|b|``)."""
    mig_a, mag_a = _mig_mag(a)
    mig_b, mag_b = _mig_mag(b)
    with np.errstate(over="ignore"):
        lo = np.maximum(_lo(np.hypot(mig_a, mig_b)), 0.0)
        hi = _hi(np.hypot(mag_a, mag_b))
    return _clean(lo, hi)
