"""Nearest point on an axis-aligned ellipsoid surface (private kernel of ``obstacles``).

For ``y`` (relative to the centre) the nearest surface point is ``p_i = a_i^2 y_i/(a_i^2 + t)``
with ``t`` the unique root in ``(-min a_i^2, inf)`` of ``f(t) = sum (a_i y_i/(a_i^2+t))^2 - 1``
(``t > 0`` outside, ``t < 0`` inside). ``f`` is convex and decreasing there, so Newton started
left of the root increases monotonically to it; a bisection guard keeps it in the bracket.
A zero component along the shortest axis is nudged by ``1e-12 a_min`` (distance is continuous,
the error is that small) so the root always exists in the open interval.
"""

from __future__ import annotations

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
