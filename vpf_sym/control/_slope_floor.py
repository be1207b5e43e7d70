"""Positive floor of the level slope of the N-D orthant table interpolants (private).

Issue #4, the Gamma_delta end. ``Q_n = -grad V1n / |grad V1n|`` (MATH.md [13]) of an N-D table
field (:mod:`._orthant_chart`) has the normal component ``-F_s s' / |grad V1n|`` (boxes: the
chart's tangential terms are orthogonal to ``e_n`` outside the box; ellipsoid rays: only on the
end levels, where the tangential slopes vanish), with ``F_s = dV1n/ds`` the tensor cubic's
level slope. Every table column decreases (the build's decrease rule), yet ``F_s`` can come out
positive: the tangential cubic Lagrange weights have negative lobes (-0.0625 per axis at
mid-cell, a negative mass of ~1 at N = 6), and next to the 4-6-axis corners of the 6-D ur5 box
the node slopes differ by up to 300x (end slopes -4.7e-4 .. -0.158), so the mix changes sign
between nodes (``Q_n . e_n <= 0`` at 243 of 20,000 points on Gamma_delta and 141 at 0.8 delta,
with the face and piece blends; there the level cubic itself overshoots to a positive slope at
780 of 100,842 nodes).

The remedy, per face and piece interpolant (so the face and piece blends inherit it): a
reference slope ``r`` that is negative whenever the stencil's columns decrease,

* along the level: ``(1 - S) D_k + S D_(k+1)`` with ``D_l = (F_(l+1) - F_l) (nq - 1)`` the
  forward secant (the last level: the last secant), ``k = floor(us)``, ``S = smoothstep(us -
  k)``: only levels ``k .. k + 2``, all inside every level stencil of ``level_start``, so the
  same at every stencil switch (C1 in ``s``);
* along each slot: the C1 nonnegative partition of unity ``h(t) = 1 - smoothstep(|t|)`` on
  the stencil's nodes, at the local coordinate ``u' = sum_a (a - 1) w_a`` (the cubic weights
  ``w`` reproduce linear functions; clipped to the stencil's ``[-1, 2]``),

and the floored slope ``F_s' = -smax(-F_s, -FLOOR r)``, a C1 max with a quadratic blend of
half-width ``eps = FLOOR_EPS FLOOR |r|``. Bounds: ``F_s'`` is ``F_s`` bit for bit where ``-F_s
>= (1 + FLOOR_EPS) FLOOR |r|`` (3/4 of the reference's magnitude); ``F_s' <= -FLOOR |r| < 0``
everywhere else; and ``|F_s' - F_s| <= |F_s - r|``, the disagreement of two interpolants of the
same slope (so no more than the sum of their interpolation errors; the reference's is first
order, ``h/2 |V_ss|`` along the level). ``V1n`` itself is unchanged. Near the interior
level nodes where the level stencil switches, ``F_s`` is first the C1 blend of the two
stencils' slopes (:mod:`._orthant_blends`, ``LAM``), then floored here (session 7).

Measured (6-D ur5 box, 20,000 points at each of q / delta = 1, 0.97, 0.9, 0.8, 0.6, 0.4,
session 6): ``Q_n . e_n <= 0`` at 243 / 4 / 0 / 141 / 0 / 0 points without the floor, 0 with
it; where it moves ``Q_n`` (43 % of the points at 0.97 delta, median 0.16 deg; 2 % at 0.9 and
0.8; none below) the angle to a direct BEM gradient drops (80 most-moved points at 0.8 delta:
median 122 -> 54 deg, at 0.97: 47.6 -> 17.5; 80 random moved points at 0.97: 13.0 -> 12.7,
closer at 55); 4-D box and ellipsoid stand-ins unchanged, 5-D box: 5.4 % of the points at 0.97
delta moved by <= 0.033 deg, closer to the BEM at 72 of 80. Cost: compiled 6-D sample 25 -> 30
us. Identical arithmetic in the numba kernel (:mod:`._jit_orthant`) and the SX twin
(:mod:`._sx_spatial_nd`).
"""

from __future__ import annotations

import math

import numpy as np

FLOOR = 0.5  # the level slope is kept <= FLOOR x the reference (negative) slope
FLOOR_EPS = 0.5  # half-width of the C1 max's blend, relative to FLOOR |r|


def hat_rows(W: np.ndarray) -> np.ndarray:
    """Nonnegative C1 slot weights (m, 4) of cubic weight rows ``W`` (m, 4) (module doc)."""
    up = np.clip(W[:, 2] + 2.0 * W[:, 3] - W[:, 0], -1.0, 2.0)
    a = np.minimum(np.abs(up[:, None] - np.arange(-1.0, 3.0)[None]), 1.0)
    return 1.0 - a * a * (3.0 - 2.0 * a)


def hat_row1(w) -> list[float]:
    """Scalar :func:`hat_rows` of one weight row ``w`` (4,)."""
    up = min(max(w[2] + 2.0 * w[3] - w[0], -1.0), 2.0)
    out = []
    for node in (-1.0, 0.0, 1.0, 2.0):
        a = min(abs(up - node), 1.0)
        out.append(1.0 - a * a * (3.0 - 2.0 * a))
    return out


def secant_rows(us: np.ndarray, iq0: np.ndarray, nq: int) -> np.ndarray:
    """Level weights (m, 4) of the reference slope on the level stencil starting at ``iq0``
    (m,), ``us = s (nq - 1)`` (m,), in d/ds units (module docstring)."""
    m = len(us)
    k = np.clip(np.floor(us), 0, nq - 2).astype(int)
    t = np.clip(us - k, 0.0, 1.0)
    S = t * t * (3.0 - 2.0 * t)
    off = k - iq0
    o2 = np.where(k + 1 >= nq - 1, off, off + 1)
    R = np.zeros((m, 4))
    r = np.arange(m)
    R[r, off] -= 1.0 - S
    R[r, off + 1] += 1.0 - S
    R[r, o2] -= S
    R[r, o2 + 1] += S
    return R * (nq - 1)


def secant_row1(us: float, iq0: int, nq: int) -> list[float]:
    """Scalar :func:`secant_rows`."""
    k = min(max(math.floor(us), 0), nq - 2)
    t = min(max(us - k, 0.0), 1.0)
    S = t * t * (3.0 - 2.0 * t)
    off = k - iq0
    o2 = off if k + 1 >= nq - 1 else off + 1
    R = [0.0] * 4
    R[off] -= 1.0 - S
    R[off + 1] += 1.0 - S
    R[o2] -= S
    R[o2 + 1] += S
    return [v * (nq - 1) for v in R]


def floor_slope(ds: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Floored level slope (m,) from the cubic's ``ds`` and the reference ``ref`` (m,)."""
    a, c = -ds, -FLOOR * ref
    eps = FLOOR_EPS * np.abs(c)
    d = a - c
    t = np.clip(d / np.maximum(eps, 1e-300), -1.0, 1.0)
    mid = 0.5 * (a + c) + 0.25 * eps * (1.0 + t * t)
    return -np.where(np.abs(d) >= eps, np.maximum(a, c), mid)


def floor_slope1(ds: float, ref: float) -> float:
    """Scalar :func:`floor_slope`."""
    a, c = -ds, -FLOOR * ref
    eps = FLOOR_EPS * abs(c)
    d = a - c
    if abs(d) >= eps:
        return -max(a, c)
    t = min(max(d / max(eps, 1e-300), -1.0), 1.0)
    return -(0.5 * (a + c) + 0.25 * eps * (1.0 + t * t))
