"""Nearest point on an axis-aligned ellipsoid surface (private kernel of ``obstacles``).

For ``y`` (relative to the centre) the nearest surface point is ``p_i = a_i^2 y_i/(a_i^2 + t)``
with ``t`` the unique root in ``(-min a_i^2, inf)`` of ``f(t) = sum (a_i y_i/(a_i^2+t))^2 - 1``
(``t > 0`` outside, ``t < 0`` inside). ``f`` is convex and decreasing there, so Newton started
left of the root increases monotonically to it; a bisection guard keeps it in the bracket.
A zero component along the shortest axis is nudged by ``1e-12 a_min`` (distance is continuous,
the error is that small) so the root always exists in the open interval.
"""

from __future__ import annotations

import math

import numpy as np

_MAX_ITER = 200
_RTOL = 1e-15


def ellipsoid_nearest(y: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest surface points ``p`` (m, N) of points ``y`` (m, N) and the inside flag (m,)."""
    y = np.array(y, dtype=float)
    a = np.asarray(a, dtype=float)
    a2 = a**2
    k = int(np.argmin(a))
    small = np.abs(y[:, k]) < 1e-12 * a[k]
    y[small, k] = np.where(y[small, k] < 0, -1e-12, 1e-12) * a[k]
    inside = np.sum((y / a) ** 2, axis=1) < 1.0
    # bracket [lo, hi] with f(lo) >= 0 >= f(hi)
    lo = np.where(inside, -a2[k] + a[k] * np.abs(y[:, k]), 0.0)
    hi = np.where(inside, 0.0, a.max() * np.linalg.norm(y, axis=1))
    t = lo.copy()
    for _ in range(_MAX_ITER):
        den = a2[None] + t[:, None]
        r = (a[None] * y) / den
        f = np.sum(r**2, axis=1) - 1.0
        fp = -2.0 * np.sum(r**2 / den, axis=1)
        lo = np.where(f > 0, t, lo)
        hi = np.where(f <= 0, t, hi)
        tn = t - f / fp
        bad = ~((tn >= lo) & (tn <= hi)) | ~np.isfinite(tn)
        tn = np.where(bad, 0.5 * (lo + hi), tn)
        done = np.abs(tn - t) <= _RTOL * (np.abs(t) + a2.min())
        t = tn
        if np.all(done):
            break
    p = a2[None] * y / (a2[None] + t[:, None])
    return p, inside


def ellipsoid_nearest1(y: list[float], a: list[float]) -> tuple[float, list[float]]:
    """Scalar signed distance ``q_n`` and ``e_n`` of the point ``c + y`` to the ellipsoid with
    semi-axes ``a`` (the safeguarded Newton iteration of
    :func:`~vpf_sym.control._ellipsoid.ellipsoid_nearest` on ``sum (a y/(a^2 + t))^2 = 1``)."""
    n = len(y)
    a2 = [v * v for v in a]
    k = min(range(n), key=lambda t: a[t])
    y = list(y)
    if abs(y[k]) < 1e-12 * a[k]:
        y[k] = (-1e-12 if y[k] < 0 else 1e-12) * a[k]
    inside = sum((y[t] / a[t]) ** 2 for t in range(n)) < 1.0
    lo = -a2[k] + a[k] * abs(y[k]) if inside else 0.0
    hi = 0.0 if inside else max(a) * math.sqrt(sum(v * v for v in y))
    tt = lo
    for _ in range(200):
        r = [a[t] * y[t] / (a2[t] + tt) for t in range(n)]
        f = sum(v * v for v in r) - 1.0
        fp = -2.0 * sum(r[t] ** 2 / (a2[t] + tt) for t in range(n))
        if f > 0:
            lo = tt
        else:
            hi = tt
        tn = tt - f / fp if fp != 0 else math.nan
        if not (lo <= tn <= hi) or not math.isfinite(tn):
            tn = 0.5 * (lo + hi)
        done = abs(tn - tt) <= 1e-15 * (abs(tt) + min(a2))
        tt = tn
        if done:
            break
    p = [a2[t] * y[t] / (a2[t] + tt) for t in range(n)]
    d = [y[t] - p[t] for t in range(n)]
    dist = math.sqrt(sum(v * v for v in d))
    gf = [p[t] / a2[t] for t in range(n)]
    ng = math.sqrt(sum(v * v for v in gf))
    e = [v / dist for v in d] if dist > 1e-14 and not inside else [v / ng for v in gf]
    return (-dist if inside else dist), e
